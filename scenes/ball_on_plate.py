"""Ball on plate: one sphere rolling (or sliding, or bouncing) on an infinite plane.

The source paper's single-ball cases (``shared/paper-cases.md``) are the named cases.
The ball starts at x = 0 on the plate z = 0 (normal +z), at the static overlap
m g / k_n with zero normal velocity (so the normal ringing does not modulate mu F_n;
``ball.drop_height`` lifts it instead), moving along +x.

Spin sign (``ball.spin_convention``):
  rolling  omega0 > 0 spins the ball in the sense that rolls it towards +x
           (pure rolling is v0 = omega0 R; omega along +y in 3D);
  ccw      the paper read as a 2D code, x right, y up, counter-clockwise positive:
           omega0 > 0 is back-spin for motion towards +x (slip v0 + omega0 R).
Outputs always report omega in the rolling sense (pure rolling forward: v = omega R).

Run it:  rollsim run ball-on-plate --case fig6 --out out/fig6
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

import rollsim as rs
from rollsim.params import Case, Param

NAME = "ball-on-plate"
DESCRIPTION = "one sphere on a plate: the source paper's rolling cases (slip to rolling, rolling resistance)"

KN = 10822786.69  # N/m, the paper's K_n (= pi/2 x 6.89e6)
ROLL_MODELS = tuple(m.value for m in rs.RollingModel)

PARAMS = [
    Param("ball.radius", 0.1, "m", "ball radius R", lo=0, lo_open=True, hi=10.0),
    Param("ball.density", 1946.0, "kg/m^3", "ball density", lo=0, lo_open=True, hi=1e5),
    Param("ball.v0", 1.0, "m/s", "initial centre velocity along +x", lo=-100, hi=100),
    Param("ball.omega0", 0.0, "rad/s", "initial spin (sign per ball.spin_convention)", lo=-1e4, hi=1e4),
    Param("ball.spin_convention", "rolling", "-", "sign of omega0: 'rolling' (omega0 > 0 rolls towards +x) or "
          "'ccw' (2D counter-clockwise positive: back-spin)", kind=str, choices=("rolling", "ccw")),
    Param("ball.drop_height", 0.0, "m", "gap between ball and plate at the start (0: resting at the static overlap)",
          lo=0, hi=100),
    Param("ball.vz0", 0.0, "m/s", "initial centre velocity along the plate normal (negative: towards it)",
          lo=-100, hi=100),
    Param("contact.model", "linear", "-", "contact law: 'linear' (K_n, K_s, C_n, C_s below) or 'hertz' "
          "(Hertz-Mindlin from E, nu and the restitution)", kind=str, choices=("linear", "hertz")),
    Param("material.youngs_modulus", 1e7, "Pa", "hertz: Young's modulus E of ball and plate", lo=0, lo_open=True,
          hi=1e13),
    Param("material.poisson_ratio", 0.3, "-", "hertz: Poisson's ratio nu of ball and plate", lo=-1, lo_open=True,
          hi=0.5),
    Param("contact.restitution", 1.0, "-", "hertz: coefficient of restitution e (Tsuji damping)", lo=0,
          lo_open=True, hi=1.0),
    Param("contact.restitution_mode", "tsuji", "-", "hertz: how contact.restitution sets the damping: 'tsuji' (Tsuji's "
          "beta, as LIGGGHTS: an impact clipped at zero force returns a little more) or 'exact' (the beta whose "
          "clipped impact returns contact.restitution: rollsim/engine/restitution.py)", kind=str, choices=("tsuji", "exact")),
    Param("contact.tension", False, "-", "let the damped normal force pull (negative) at the end of a contact, as "
          "LIGGGHTS does unless limitForce is on (default: clipped at zero)", kind=bool),
    Param("contact.kn", KN, "N/m", "normal stiffness K_n", lo=0, lo_open=True, hi=1e12),
    Param("contact.kt", KN, "N/m", "tangential stiffness K_s", lo=0, hi=1e12),
    Param("contact.cn", 1637.58, "N s/m", "normal damping C_n", lo=0, hi=1e9),
    Param("contact.ct", 163.758, "N s/m", "tangential damping C_s", lo=0, hi=1e9),
    Param("contact.mu", 0.8, "-", "Coulomb friction coefficient", lo=0, hi=10),
    Param("rolling.model", "none", "-", "rolling-resistance model", kind=str, choices=ROLL_MODELS),
    Param("rolling.mu_r", 0.0, "-", "cdt/viscous/epsd: limit torque mu_r R* F_n", lo=0, hi=1),
    Param("rolling.eta_r", 0.0, "-", "epsd: rolling damping ratio (C_r = eta_r 2 sqrt(I_r k_r))", lo=0, hi=100),
    Param("rolling.c_r", 0.0, "N m s/rad", "viscous/paper: absolute rolling damping C_r", lo=0, hi=1e9),
    Param("rolling.gamma", 0.0, "-", "paper: rolling stiffness K_r = gamma K_n d R", lo=0, hi=1e6),
    Param("rolling.zeta_r", 3.0, "-", "paper: rolling limit (B zeta_r / 2) F_n (inf: no slider)", lo=0,
          lo_open=True, allow_inf=True),
    Param("rolling.width", "chord", "m", "paper: contact width B: 'chord' (2 sqrt(2 R d - d^2)), 'hertz' "
          "(2 sqrt(R d)) or a length", lo=0, lo_open=True, hi=10, also=("chord", "hertz")),
    Param("gravity", 9.81, "m/s^2", "gravitational acceleration (along -z)", lo=0, hi=1000),
    Param("time.t_end", 0.3, "s", "simulated time", lo=0, lo_open=True, hi=1e4),
    Param("time.dt", None, "s", "time step (auto: time.dt_fraction x the stability limit)", lo=0, lo_open=True,
          nullable=True),
    Param("time.dt_fraction", rs.engine.solver.DEFAULT_DT_FRACTION, "-", "fraction of the stability limit used for an "
          "automatic dt", lo=0, lo_open=True, hi=1),
    Param("time.force_dt", False, "-", "accept a dt above the stability limit", kind=bool),
    Param("precision", "float64", "-", "floating-point precision of the kernels", kind=str,
          choices=("float32", "float64")),
    Param("output.samples", 5000, "-", "time-series rows (timeseries.csv, plots)", kind=int, lo=10, hi=10_000_000),
    Param("output.frames", 100, "-", "VTK frames", kind=int, lo=1, hi=100_000),
    Param("output.render", True, "-", "render ball.png off-screen with PyVista", kind=bool),
]

_RR = {"ball.v0": 0.1, "ball.omega0": 1.0, "ball.spin_convention": "ccw", "rolling.model": "paper",
       "time.t_end": 12.0}
CASES = {
    "fig5": Case("paper fig 5: V = 0, omega = 10 rad/s, no rolling resistance (expect v -> 2/7 m/s)",
                 {"ball.v0": 0.0, "ball.omega0": 10.0}),
    "fig6": Case("paper fig 6: V = 1 m/s, omega = 0 (expect v -> 5/7 m/s after 2 V / (7 mu g) = 0.0364 s)", {}),
    "fig7": Case("paper fig 7: as fig6 with mu = 0.2 (same final v, pure rolling after 0.1456 s)",
                 {"contact.mu": 0.2, "time.t_end": 0.5}),
    "fig8": Case("paper fig 8: as fig6, 'Young's modulus 6.89e6': here K_n = K_s = 6.89e6 N/m (the paper's K_n is "
                 "already pi/2 x 6.89e6, so the quoted modulus is applied as the stiffness)",
                 {"contact.kn": 6.89e6, "contact.kt": 6.89e6}),
    "fig9": Case("paper fig 9: as fig6 with another density; the paper's 1946 kg/m^3 is the baseline here (the only "
                 "density it gives), so the preset changes it to 7800 kg/m^3", {"ball.density": 7800.0}),
    "fig10": Case("paper fig 10/11: rolling spring only (gamma 0.1, zeta_r 3, C_r = C_s = 0): persistent oscillation",
                  {**_RR, "rolling.gamma": 0.1, "rolling.zeta_r": 3.0, "rolling.c_r": 0.0, "contact.ct": 0.0}),
    "fig12": Case("paper fig 12/13: rolling damper only (C_r 107.77, gamma 0, no slider, C_s = 0): stops quickly",
                  {**_RR, "rolling.gamma": 0.0, "rolling.c_r": 107.77, "rolling.zeta_r": math.inf,
                   "contact.ct": 0.0, "time.t_end": 2.0}),
    "fig12-cs": Case("paper, no figure: as fig12 with C_s = 136.758 (shear damping does not hinder rolling)",
                     {**_RR, "rolling.gamma": 0.0, "rolling.c_r": 107.77, "rolling.zeta_r": math.inf,
                      "contact.ct": 136.758, "time.t_end": 2.0}),
    "fig14": Case("paper fig 14/15: full model (C_r 0.01, C_s 136.758, gamma 0.1, zeta_r 3): reverses, then stops; "
                  "paper: max displacement 0.016 m",
                  {**_RR, "rolling.gamma": 0.1, "rolling.zeta_r": 3.0, "rolling.c_r": 0.01, "contact.ct": 136.758}),
    "fig16": Case("paper fig 16: as fig14 with zeta_r 0.3 (paper: final displacement 0.03 m)",
                  {**_RR, "rolling.gamma": 0.1, "rolling.zeta_r": 0.3, "rolling.c_r": 0.01, "contact.ct": 136.758}),
    "cdt": Case("constant directional torque, mu_r 0.05, pure rolling at 0.1 m/s (stops after 7 v0^2/(10 mu_r g) "
                "= 14.27 mm)", {"rolling.model": "cdt", "rolling.mu_r": 0.05, "ball.v0": 0.1, "ball.omega0": 1.0,
                                "time.t_end": 0.5}),
    "epsd": Case("Ai et al. 2011 EPSD, mu_r 0.1, eta_r 0.3, pure rolling at 0.1 m/s: stops, rocking decays",
                 {"rolling.model": "epsd", "rolling.mu_r": 0.1, "rolling.eta_r": 0.3, "ball.v0": 0.1,
                  "ball.omega0": 1.0, "time.t_end": 1.0}),
    "epsd-elastic": Case("EPSD, mu_r 0.1, eta_r 0 (stopping distance 7.136 mm +- R theta_y)",
                         {"rolling.model": "epsd", "rolling.mu_r": 0.1, "rolling.eta_r": 0.0, "ball.v0": 0.1,
                          "ball.omega0": 1.0, "time.t_end": 0.5}),
    "viscous": Case("viscous rolling torque C_r 0.1 N m s (capped at mu_r 0.1): omega decays with tau = 7 m R^2/(5 C_r)",
                    {"rolling.model": "viscous", "rolling.c_r": 0.1, "rolling.mu_r": 0.1, "ball.v0": 0.1,
                     "ball.omega0": 1.0, "time.t_end": 3.0}),
    "bounce": Case("elastic ball dropped 0.1 m onto the plate, no damping, no friction (energy conservation)",
                   {"ball.v0": 0.0, "ball.drop_height": 0.1, "contact.cn": 0.0, "contact.ct": 0.0,
                    "contact.mu": 0.0, "time.t_end": 3.0}),
    "hertz-impact": Case("Hertz impact: R = 10 mm, 2500 kg/m^3, E = 1e7 Pa, nu = 0.3 (ball and plate), e = 1, no "
                         "friction or gravity, 1 m/s onto the plate (t_c = 2.868 (m^2/(R E*^2 v))^(1/5) = 2.342 ms)",
                         {"contact.model": "hertz", "ball.radius": 0.01, "ball.density": 2500.0, "ball.v0": 0.0,
                          "ball.vz0": -1.0, "ball.drop_height": 1e-6, "contact.mu": 0.0, "gravity": 0.0,
                          "material.youngs_modulus": 1e7, "material.poisson_ratio": 0.3, "contact.restitution": 1.0,
                          "time.t_end": 0.006}),
}

def unused(cfg: dict) -> dict:
    """The settings this configuration does not read, key -> why (``params.refuse_unused``): the other normal
    law's (the linear law's damping is contact.cn itself: the restitution and its mode are Hertz's), the
    rolling model's, the spin convention without a spin, an automatic step's fraction with a step given."""
    from rollsim.scenes.pile.setup import rolling_unused

    out = {}
    if cfg["contact.model"] == "linear":
        for k in ("material.youngs_modulus", "material.poisson_ratio", "contact.restitution",
                  "contact.restitution_mode"):
            out[k] = ("contact.model = linear takes contact.kn, kt, cn and ct as given (its damping is contact.cn"
                      + (f" = {cfg['contact.cn']:g}" if k.startswith("contact.rest") else "")
                      + "; set contact.model=hertz for E, nu and the restitution)")
    else:
        for k in ("contact.kn", "contact.kt", "contact.cn", "contact.ct"):
            out[k] = "contact.model = hertz takes its stiffness from E and nu and its damping from contact.restitution"
    out |= rolling_unused(cfg, mu_r_switches=False)
    if cfg["ball.omega0"] == 0:
        out["ball.spin_convention"] = "ball.omega0 = 0: no spin to sign (set ball.omega0)"
    if cfg["time.dt"] is not None:
        out["time.dt_fraction"] = "time.dt is given (set time.dt=auto for a fraction of the limit)"
    return out


# what a sweep tabulates (sweep.csv; the plots' quantity, its scatter and short name) and averages over seeds
RESULTS = (["final_velocity", "time_to_pure_rolling", "max_displacement", "final_displacement", "stop_time", "steps"],
           ("max_displacement", None, "max_displacement"))
AGGREGATES = [("max_displacement", "max_displacement"), ("final_velocity", "final_velocity")]


def check(cfg: dict):
    """Rules between parameters (each parameter's own range is checked by its declaration)."""
    from rollsim.errors import ConfigError

    dt = cfg["time.dt"]
    if dt is not None and dt > cfg["time.t_end"]:
        raise ConfigError("time.dt", dt, f"<= time.t_end = {cfg['time.t_end']:g} s (at least one step)")
    if cfg["rolling.model"] == "paper" and cfg["rolling.gamma"] == 0 and cfg["rolling.c_r"] == 0:
        raise ConfigError("rolling.gamma", 0.0, "> 0, or rolling.c_r > 0: the 'paper' model with neither a rolling "
                          "spring nor a rolling damper is no rolling resistance (use rolling.model = 'none')")


def build(cfg: dict):
    """Build the model, the solver and the ball monitor from a resolved configuration."""
    R = cfg["ball.radius"]
    rho = cfg["ball.density"]
    g = cfg["gravity"]
    b = rs.ModelBuilder(precision=cfg["precision"], normal_tension=cfg["contact.tension"])
    hertz = cfg["contact.model"] == "hertz"
    elastic = {"youngs_modulus": cfg["material.youngs_modulus"], "poisson_ratio": cfg["material.poisson_ratio"]} \
        if hertz else {}
    ball = b.add_material(rs.Material("ball", rho, **elastic))
    plate = b.add_material(rs.Material("plate", rho, **elastic))
    width = cfg["rolling.width"]
    rolling = rs.Rolling(model=cfg["rolling.model"], mu_r=cfg["rolling.mu_r"], eta_r=cfg["rolling.eta_r"],
                         c_r=cfg["rolling.c_r"], gamma=cfg["rolling.gamma"], zeta_r=cfg["rolling.zeta_r"],
                         width=width)
    if hertz:
        b.set_contact(ball, plate, rs.HertzMindlin(restitution=cfg["contact.restitution"], mu=cfg["contact.mu"],
                                                   rolling=rolling, restitution_mode=cfg["contact.restitution_mode"]))
    else:
        b.set_contact(ball, plate, rs.ContactParams(kn=cfg["contact.kn"], kt=cfg["contact.kt"], cn=cfg["contact.cn"],
                                                    ct=cfg["contact.ct"], mu=cfg["contact.mu"], rolling=rolling))
    b.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), plate)
    mass = rho * 4.0 / 3.0 * math.pi * R**3
    if cfg["ball.drop_height"] > 0:
        z0 = R + cfg["ball.drop_height"]
    elif hertz:  # the static Hertz overlap, m g = (4/3) E* sqrt(R) d^(3/2)
        e_star = cfg["material.youngs_modulus"] / (2 * (1 - cfg["material.poisson_ratio"] ** 2))
        z0 = R - (3 * mass * g / (4 * e_star * math.sqrt(R))) ** (2 / 3)
    else:
        z0 = R - mass * g / cfg["contact.kn"]
    sign = 1.0 if cfg["ball.spin_convention"] == "rolling" else -1.0
    omega_y = sign * cfg["ball.omega0"]
    b.add_sphere((0.0, 0.0, z0), R, ball, v=(cfg["ball.v0"], 0.0, cfg["ball.vz0"]), omega=(0.0, omega_y, 0.0))
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=cfg["time.dt"], dt_fraction=cfg["time.dt_fraction"],
                       gravity=(0.0, 0.0, -g), force_dt=cfg["time.force_dt"])
    steps = int(round(cfg["time.t_end"] / solver.dt))
    every = max(1, steps // cfg["output.samples"])
    mon = solver.add_monitor(rs.TrackParticle(model, state, index=0, record_every=every))
    mon.allocate(steps)
    mon.launch(state, solver.dt)  # row 0: the initial state
    return solver, mon, steps


SEGMENT = 20_000  # steps between checkpoint checks (about 0.1 s of wall time)


def simulate(cfg: dict, *, progress: bool = False, checkpoint=None, resume=None):
    """Run a configuration; returns (summary dict, time series dict, solver).

    checkpoint: a ``rollsim.checkpoint.Checkpointer`` (written between segments of steps when due);
    resume: (arrays, meta) of a checkpoint of this configuration: continue from it."""
    from rollsim.io.checkpoint import restore_state, state_arrays

    solver, mon, steps = build(cfg)
    wall_before = 0.0
    if resume is not None:
        arrays, meta = resume
        restore_state(solver.state, arrays)
        mon.stats.assign(arrays["scene/monitor_stats"])
        mon.series.assign(arrays["scene/monitor_series"])
        solver.steps_done = int(meta["steps_done"])
        wall_before = float(meta["wall_time_s"])
    seg = SEGMENT if checkpoint is None else checkpoint.segment(solver.dt, SEGMENT)
    from rollsim.progress import Progress

    bar = Progress(enabled=bool(progress))
    bar.phase("roll", steps, "steps", solver.steps_done)
    t0 = time.perf_counter()
    if checkpoint is not None:
        checkpoint.start(solver.steps_done)
    while solver.steps_done < steps:
        n = min(seg, steps - solver.steps_done)
        solver.run(steps=n)
        bar.update(solver.steps_done)
        if checkpoint is not None and solver.steps_done < steps and checkpoint.due(solver.steps_done, solver.dt):
            checkpoint.write(solver.steps_done,
                             state_arrays(solver.state) | {"scene/monitor_stats": mon.stats.numpy().copy(),
                                                           "scene/monitor_series": mon.series.numpy().copy()},
                             {"steps_done": solver.steps_done, "dt": solver.dt, "steps_total": steps,
                              "wall_time_s": wall_before + time.perf_counter() - t0,
                              "progress": f"step {solver.steps_done} of {steps} "
                                          f"({100 * solver.steps_done / steps:.0f} %)"})
    bar.close()
    wall = wall_before + time.perf_counter() - t0
    t_end = steps * solver.dt
    summary = mon.summary()
    summary.update(first_impact(mon.timeseries(), cfg["ball.radius"]))
    summary.update({
        "dt": solver.dt,
        "dt_limit": solver.limit.dt,
        "dt_limit_mode": solver.limit.mode,
        "rayleigh_time": min(solver.limit.rayleigh.values()) if solver.limit.rayleigh else None,
        "steps": steps,
        "sim_time": t_end,
        "wall_time_s": wall,
        "steps_per_s": steps / wall if wall > 0 else None,
        "contact_law": {"precision": solver.law.precision, "tangential": solver.law.tangential,
                        "rolling": list(solver.law.rolling)},
    })
    return summary, mon.timeseries(), solver


def first_impact(ts: dict, radius: float) -> dict:
    """The ball's first impact on the plate (z = 0) from the time series: ``contact_time`` [s] from the
    first row with an overlap d = R - z > 0 to the first after it without one (both ends interpolated
    linearly in d between rows), ``max_overlap`` [m] (the largest d of the rows in between) and
    ``restitution`` (the normal speed after the contact over the one before it).  None each where the
    series holds no complete impact.  Exact to the sampling: with one row per step (output.samples >= the
    steps) the ends are interpolated within a step."""
    none = {"contact_time": None, "max_overlap": None, "restitution": None}
    d = radius - np.asarray(ts["z"], float)
    t = np.asarray(ts["t"], float)
    vz = np.asarray(ts["vz"], float)
    inside = np.flatnonzero(d > 0)
    if len(inside) == 0 or inside[0] == 0:
        return none  # no contact, or in contact from the start (resting)
    a = int(inside[0])
    after = np.flatnonzero(d[a:] <= 0)
    if len(after) == 0:
        return none | {"max_overlap": float(d[a:].max())}
    b = a + int(after[0])

    def cross(k):  # t where d crosses 0 between rows k - 1 and k
        return t[k - 1] + (t[k] - t[k - 1]) * d[k - 1] / (d[k - 1] - d[k])

    return {"contact_time": float(cross(b) - cross(a)), "max_overlap": float(d[a:b].max()),
            "restitution": float(abs(vz[b]) / abs(vz[a - 1])) if vz[a - 1] != 0 else None}


def write_outputs(out: Path, cfg: dict, summary: dict, ts: dict, case: str | None, extra: dict | None = None):
    """timeseries.csv, velocity.png, displacement.png, ball.png, VTK frames + ball.pvd + plate.vtu;
    summary.json last (its presence marks a complete run)."""
    from rollsim.io.output import write_csv, write_json, write_pvd, write_vtu
    from rollsim.io.plots import plot_ball

    R = cfg["ball.radius"]
    # columns t,x,v,omega,slip,slip_r: x is the displacement along the rolling direction; slip the
    # contact point's velocity v - omega (R - d/2), slip_r = v - omega R (kernels/monitor.py)
    write_csv(out / "timeseries.csv", {"t": ts["t"], "x": ts["s"], "v": ts["v"], "omega": ts["omega"],
                                       "slip": ts["slip"], "slip_r": ts["slip_r"]})
    plot_ball(ts, R, out, f"{NAME} {case or ''}".strip())
    if cfg["output.render"]:
        from rollsim.io.render import render_ball_strobe

        render_ball_strobe(ts, R, out / "ball.png", title=f"{NAME} {case or ''}".strip())
    rows = len(ts["t"])
    nf = min(cfg["output.frames"], rows)
    picks = np.unique(np.linspace(0, rows - 1, nf).round().astype(int))
    entries = []
    for k, row in enumerate(picks):
        name = f"frames/ball_{k:05d}.vtu"
        pd = {
            "radius": np.array([R]),
            "velocity": np.array([[ts["vx"][row], ts["vy"][row], ts["vz"][row]]]),
            "angular_velocity": np.array([[ts["wx"][row], ts["wy"][row], ts["wz"][row]]]),
            "orientation": np.array([[ts["qx"][row], ts["qy"][row], ts["qz"][row], ts["qw"][row]]]),
            "id": np.array([0], dtype=np.int32),
        }
        write_vtu(out / name, [[ts["x"][row], ts["y"][row], ts["z"][row]]], pd)
        entries.append((float(ts["t"][row]), name))
    write_pvd(out / "ball.pvd", entries)
    lo = min(float(np.min(ts["x"])), 0.0) - 2 * R
    hi = max(float(np.max(ts["x"])), 0.0) + 2 * R
    quad = np.array([[lo, -2 * R, 0.0], [hi, -2 * R, 0.0], [hi, 2 * R, 0.0], [lo, 2 * R, 0.0]])
    write_vtu(out / "plate.vtu", quad, cells=[("quad", np.array([[0, 1, 2, 3]]))])
    write_json(out / "summary.json", summary | {"scene": NAME, "case": case, "config": cfg} | (extra or {}))


def run(cfg: dict, out: Path, case: str | None = None, *, progress: bool = True, checkpoint=None, resume=None,
        extra=None, threads: int = 1) -> dict:
    """Simulate and write every output; summary.json last (extra: provenance etc., merged into it).
    ``threads`` is accepted for the runner's sake: one ball has no particle pairs, so one thread steps it."""
    summary, ts, _ = simulate(cfg, progress=progress, checkpoint=checkpoint, resume=resume)
    if checkpoint is not None:
        extra = (extra or {}) | {"checkpoints": checkpoint.report(summary["wall_time_s"])}
    write_outputs(Path(out), cfg, summary, ts, case, extra)
    return summary


def resources(cfg: dict) -> dict:
    """Host memory and disk this configuration needs (estimates, before anything is built)."""
    steps = cfg["time.t_end"] / (cfg["time.dt"] or 1e-6)
    rows = min(cfg["output.samples"], steps) + 1
    from rollsim.kernels.monitor import SERIES_COLUMNS

    series = rows * len(SERIES_COLUMNS) * 8
    frames = min(cfg["output.frames"], rows)
    # timeseries.csv (5 columns at %.10g), VTK frames (about 2.5 kB each), plots, checkpoints (two
    # may exist for a moment, each holding the series buffer)
    disk = rows * 90 + frames * 2600 + 600_000 + 2 * (series + 20_000)
    return {"memory_bytes": 2 * series, "disk_bytes": disk, "what": f"{rows:.0f} time-series rows, {frames} frames",
            "drivers": "output.samples / time.t_end / time.dt",
            "disk_drivers": "output.frames / output.samples (lower)"}


def report(summary: dict) -> str:
    def f(key, fmt="{:.6g}"):
        v = summary.get(key)
        return "null" if v is None else fmt.format(v)

    impact = (f"; first impact: contact {f('contact_time')} s, max overlap {f('max_overlap')} m, restitution "
              f"{f('restitution')}" if summary.get("contact_time") is not None else "")
    return (f"final v {f('final_velocity')} m/s, final omega {f('final_angular_velocity')} rad/s, "
            f"pure rolling at {f('time_to_pure_rolling')} s, max displacement {f('max_displacement')} m, "
            f"stop {f('stop_time')} s, reversals {summary['direction_reversals']}; "
            f"{summary['steps']} steps of {summary['dt']:.3g} s in {summary['wall_time_s']:.2f} s" + impact)



if __name__ == "__main__":  # python scenes/ball_on_plate.py [--case C] [--set K=V] --out DIR: as rollsim run on this file
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
