"""Silo discharge: a flat-bottomed silo emptying through a circular orifice in its floor (the mass flow
rate against Beverloo's law), and a heap drained through a trapdoor (a base partly removed).

The rig: a floor at z = 0 that is an annulus (``add_disc``) round an orifice of diameter D_o =
``orifice.diameter``, the orifice closed by a flush door (a disc of the same diameter), and, with
``silo.wall``, a cylinder wall of radius ``silo.radius`` standing on the floor.  The grains are poured
in from above as the poured pile pours (``pour.*``: a following cylinder, here inside the silo) and
settle (``settle.*``); then the door slides aside at ``door.speed`` until it is clear of the orifice,
and the grains run out.  A grain has passed the orifice when its top is below the floor's plane; the
scene samples every ``discharge.sample`` seconds and stops when every grain has passed, when none has
passed for ``discharge.idle`` seconds (a heap drained to its crater, or an arch), or after
``discharge.max_time``.

The mass flow rate W is the slope of the mass that has passed against time, fitted by least squares
between the moments when ``discharge.from`` and ``discharge.to`` (0.2 and 0.7) of the grains that pass in
all had passed: the steady flow, after the start-up and before the flow dies out (a flat-bottomed silo keeps
a dead zone at its corners, a drained heap its crater's walls).  Beverloo's law (Beverloo, Leniger &
van de Velde 1961, Chem. Eng. Sci. 15; as in Nedderman 1992, Statics and Kinematics of Granular
Materials, ch. 10):

    W_B = C rho_b sqrt(g) (D_o - k d)^(5/2),        C = ``beverloo.c`` (0.58), k = ``beverloo.k`` (1.5)

with d the mean grain diameter and rho_b the fill's bulk density, measured before the door opens: the
grains' volume with centres between 0.1 and 0.8 of the fill's height (the mean of its height map over
the silo's section), over that slice of the silo.  The law holds for D_o >~ 6 d and a silo wider than
about 2.5 D_o (and a fill higher than about its width, where the flow rate no longer depends on it).

Run it:  rollsim run silo --case silo --out out/silo
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

import rollsim as rs
from rollsim.engine.flags import is_active, is_moving
from rollsim.params import Case, Param, exact
from rollsim.measure.repose import height_map
from rollsim.measure.settling import settle

from rollsim.scenes import poured_pile as pp
from rollsim.scenes.pile.insertion import Pour, insertion_sites
from rollsim.scenes.pile.setup import grain_material, grains_unused, wall_material

NAME = "silo"
DESCRIPTION = "a flat-bottomed silo discharging through an orifice (Beverloo), and a heap drained through a trapdoor"

SHARED = ("particles.", "contact.", "material.", "rolling.", "pour.", "settle.", "neighbours.", "sleep.", "time.")
OWN = {"time.dt": {"default": 4e-5}, "precision": {"default": "float32"}, "settle.ke": {"default": 1e-9},
       "pour.count": {"default": 3000}, "pour.rate": {"default": 5000.0}, "pour.radius": {"default": 0.026},
       "seed": {"help": "random seed (radii and insertion positions)"},
       "output.frame_interval": {"default": 0.1}, "output.render": {"help": "draw silo.png (the mass passed against time)"}}
PARAMS = [dataclasses.replace(p, **OWN.get(p.key, {})) for p in pp.PARAMS
          if p.key.startswith(SHARED) or p.key in OWN] + [
    Param("silo.wall", True, "-", "a silo (a cylinder wall round the floor) or none: a heap on the floor drained "
          "through the trapdoor", kind=bool),
    Param("silo.radius", 0.032, "m", "inner radius of the silo's wall", lo=0, lo_open=True, hi=100),
    Param("silo.height", 0.2, "m", "height of the silo's wall (it must hold the pour)", lo=0, lo_open=True, hi=100),
    Param("floor.radius", 0.036, "m", "outer radius of the floor round the orifice", lo=0, lo_open=True, hi=100),
    Param("orifice.diameter", 0.024, "m", "diameter D_o of the orifice (and its door)", lo=0, lo_open=True, hi=100),
    Param("door.speed", 0.5, "m/s", "the door slides aside (along x) at this speed until it clears the orifice",
          lo=0, lo_open=True, hi=100),
    Param("discharge.max_time", 6.0, "s", "stop the discharge after this long", lo=0, lo_open=True, hi=1e4),
    Param("discharge.idle", 0.5, "s", "stop when no grain has passed the orifice for this long", lo=0, lo_open=True,
          hi=1e4),
    Param("discharge.sample", 0.005, "s", "time between the samples of the grains that have passed", lo=0,
          lo_open=True, hi=10),
    Param("discharge.from", 0.2, "-", "the flow rate is fitted from when this fraction of the grains that pass in all "
          "has passed", lo=0, hi=1),
    Param("discharge.to", 0.7, "-", "to when this fraction has", lo=0, hi=1),
    Param("beverloo.c", 0.58, "-", "Beverloo's C", lo=0, lo_open=True, hi=10),
    Param("beverloo.k", 1.5, "-", "Beverloo's k (the empty annulus, in grain diameters)", lo=0, hi=10),
]

CASES = {
    "silo": Case("a silo of radius 32 mm (16 grain diameters across) with an orifice of 24 mm (6 d: 2.7 D_o across), "
                 "3000 spheres of radius 2 mm poured in at 5000/s and settled (a fill about 55 mm high), the door slid "
                 "aside at 0.5 m/s; dt 4e-5 s, float32, settled at 1e-9 J per grain", {}),
    "heap": Case("a heap of 3000 spheres poured onto a floor of radius 90 mm with a trapdoor of 24 mm under its middle, "
                 "settled, the trapdoor slid aside: the heap drains through it until a crater remains (a base partly "
                 "removed)", {"silo.wall": False, "floor.radius": 0.09, "pour.radius": 0.02, "pour.rate": 5000.0}),
}

RESULTS = (["mass_flow_rate", "flow_rate", "beverloo_ratio", "n_drained", "remaining_height", "fill_height",
            "bulk_density", "discharge_time", "flow_stopped", "sim_time", "steps"],
           ("mass_flow_rate", None, "mass_flow_rate"))
AGGREGATES = [("mass_flow_rate", "mass_flow_rate"), ("n_drained", "n_drained"), ("remaining_height", "remaining_height")]


def unused(cfg: dict) -> dict:
    """The settings this configuration does not read: the grains' law's (``setup.grains_unused``), and without
    a wall the wall's and Beverloo's (a heap has no Beverloo rate)."""
    out = grains_unused(cfg)
    if not cfg["silo.wall"]:
        for k in ("silo.radius", "silo.height", "beverloo.c", "beverloo.k"):
            out[k] = "silo.wall = false: a heap on the floor (set silo.wall=true for a silo)"
    return out


def inner_radius(cfg: dict) -> float:
    """What holds the pour: the silo's wall, or without it the floor."""
    return cfg["silo.radius"] if cfg["silo.wall"] else cfg["floor.radius"]


def domain_top(cfg: dict) -> float:
    """The insertion cylinder at its highest: above a column of the fill (packing 0.5) heaped at 60 degrees over
    what holds it, or, on a bare floor, above a 60-degree cone of the fill."""
    r0, n = cfg["particles.radius"], cfg["pour.count"]
    volume = n * 4.0 / 3.0 * math.pi * r0**3 * (1.0 + cfg["particles.radius_spread"] ** 2) / 0.5
    big_r = inner_radius(cfg)
    cone = (9.0 * volume / math.pi) ** (1.0 / 3.0)
    top = volume / (math.pi * big_r**2) + big_r * math.sqrt(3.0) if cone / math.sqrt(3.0) > big_r else cone
    return (top + cfg["pour.gap"] if cfg["pour.follow"] else cfg["pour.z"]) + cfg["pour.height"] + 6 * r0


def check(cfg: dict):
    from rollsim.errors import ConfigError

    rmax = cfg["particles.radius"] * (1.0 + cfg["particles.radius_spread"])
    if cfg["orifice.diameter"] < 4 * rmax:
        raise ConfigError("orifice.diameter", cfg["orifice.diameter"], f">= 4 r_max = {exact(4 * rmax)} m (two grains)")
    if cfg["floor.radius"] <= cfg["orifice.diameter"] / 2 + 2 * rmax:
        raise ConfigError("floor.radius", cfg["floor.radius"], f"> orifice.diameter / 2 + 2 r_max = "
                          f"{exact(cfg['orifice.diameter'] / 2 + 2 * rmax)} m (a floor round the orifice)")
    if cfg["silo.wall"]:
        if not (cfg["orifice.diameter"] / 2 + 2 * rmax <= cfg["silo.radius"] <= cfg["floor.radius"]):
            raise ConfigError("silo.radius", cfg["silo.radius"], f"between orifice.diameter / 2 + 2 r_max = "
                              f"{exact(cfg['orifice.diameter'] / 2 + 2 * rmax)} m and floor.radius = "
                              f"{exact(cfg['floor.radius'])} m (the wall stands on the floor)")
        if cfg["silo.height"] < domain_top(cfg):
            raise ConfigError("silo.height", cfg["silo.height"], f">= {exact(domain_top(cfg))} m (the wall must reach "
                              f"above the insertion cylinder at its highest)")
    if cfg["pour.radius"] + rmax > inner_radius(cfg):
        raise ConfigError("pour.radius", cfg["pour.radius"], f"<= {exact(inner_radius(cfg) - rmax)} m (the pour "
                          f"falls inside the silo, or onto the floor)")
    if insertion_sites(cfg) < cfg["pour.rate"] * cfg["pour.interval"]:
        raise ConfigError("pour.rate", cfg["pour.rate"], f"<= {exact(insertion_sites(cfg) / cfg['pour.interval'])} "
                          f"1/s (a batch must fit the insertion cylinder's places)")
    if not cfg["discharge.from"] < cfg["discharge.to"]:
        raise ConfigError("discharge.to", cfg["discharge.to"], f"> discharge.from = {exact(cfg['discharge.from'])}")


def build(cfg: dict, threads: int = 1):
    """The floor round the orifice (wall 0), the door (wall 1, moving), the silo's wall (wall 2, with
    silo.wall) and the pour reserved inactive: (solver, first poured index, radii, rng)."""
    rng = np.random.default_rng(cfg["seed"])
    r0, w, n = cfg["particles.radius"], cfg["particles.radius_spread"], cfg["pour.count"]
    radii = r0 * (1.0 + w * rng.uniform(-1.0, 1.0, n))
    rho = cfg["particles.density"]
    m0 = rho * 4.0 / 3.0 * math.pi * r0**3
    sleep = (cfg["sleep.speed"], cfg["sleep.time"]) if cfg["sleep.speed"] > 0 else None
    b = rs.ModelBuilder(precision=cfg["precision"], orientation=False, sleep=sleep,
                        skin=cfg["neighbours.skin"] * float(radii.min()))
    grain = grain_material(b, cfg, m0)
    steel = wall_material(b, cfg, grain, m0, "silo")
    r_o = cfg["orifice.diameter"] / 2
    b.add_disc((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), cfg["floor.radius"], steel, inner_radius=r_o)
    b.add_disc((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), r_o, steel, moving=True)
    if cfg["silo.wall"]:
        b.add_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), cfg["silo.radius"], steel, length=cfg["silo.height"])
    half = cfg["floor.radius"] + 4 * r0
    b.set_domain((-half, -half, -8 * r0), (half, half, domain_top(cfg)))
    first = int(b.add_spheres(np.zeros((n, 3)), radii, grain, active=False)[0])
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=cfg["time.dt"], dt_fraction=cfg["time.dt_fraction"], gravity=(0.0, 0.0, -9.81),
                       force_dt=cfg["time.force_dt"], threads=threads)
    return solver, first, radii, rng


def fill_state(cfg: dict, model, state) -> dict:
    """The settled fill: its height (the mean of its height map within 0.9 of what holds it) and bulk density
    (the grains' volume with centres between 0.1 and 0.8 of that height, over that slice)."""
    mov = is_moving(state.particle_flags.numpy())
    x, r = state.particle_x.numpy().astype(float)[mov], model.radius_np[mov]
    big_r = inner_radius(cfg)
    gx, gy, gh = height_map(x, r, 0.5 * float(r.mean()))
    inside = (np.hypot(gx, gy) < 0.9 * big_r) & np.isfinite(gh)
    h = float(np.mean(np.maximum(gh[inside], 0.0))) if inside.any() else 0.0
    band = (x[:, 2] > 0.1 * h) & (x[:, 2] < 0.8 * h)
    vol = math.pi * big_r**2 * 0.7 * h if cfg["silo.wall"] else math.nan
    packing = float(np.sum(4.0 / 3.0 * math.pi * r[band] ** 3) / vol) if h > 0 else math.nan
    return {"height": h, "packing": packing, "bulk_density": packing * cfg["particles.density"]}


def flow_rate(times: np.ndarray, masses: np.ndarray, window) -> tuple[float, float]:
    """(W [kg/s], grains/s): least-squares slopes of the mass and of the count passed against time, over the
    passages between window[0] and window[1] of all that passed (NaN with fewer than 5 there)."""
    order = np.argsort(times, kind="stable")
    t, cum_m = times[order], np.cumsum(masses[order])
    k = np.arange(1, len(t) + 1)
    sel = (k >= window[0] * len(t)) & (k <= window[1] * len(t))
    if sel.sum() < 5 or np.ptp(t[sel]) <= 0:
        return math.nan, math.nan
    return float(np.polyfit(t[sel], cum_m[sel], 1)[0]), float(np.polyfit(t[sel], k[sel], 1)[0])


def simulate_run(cfg: dict, *, progress: bool = False, frame_cb=None, checkpoint=None, resume=None, threads: int = 1):
    """Pour, settle, open, discharge, measure: (summary, solver, frame entries).  Resumable between batches,
    settle checks and samples (the loop's variables, the pour's and the passages so far are in each
    checkpoint; the door's motion is a closed form of t, set again on resume)."""
    from rollsim.io.checkpoint import state_arrays
    from rollsim.progress import Progress
    from rollsim.scenes.blocks import frame_if_due, restore_run, steps_of

    solver, first, radii, rng = build(cfg, threads)
    model, state = solver.model, solver.state
    pour = Pour(cfg, solver, first, radii, rng, 0.0)
    dt = solver.dt
    batch = max(1, int(round(cfg["pour.interval"] / dt)))
    hold = max(1, int(round(cfg["settle.hold"] / dt)))
    check_every = max(1, min(batch, hold))
    sample = max(1, int(round(cfg["discharge.sample"] / dt)))
    frame_every = steps_of(cfg["output.frame_interval"], dt)
    r_o, d = cfg["orifice.diameter"] / 2, 2.0 * float(radii.mean())
    loop = {"phase": "start", "next_frame": 0, "entries": [], "calm_for": 0, "settled": False, "ke_per": math.nan,
            "wall_time_s": 0.0, "particle_steps": 0, "pour_end": None, "fill": None, "open": None, "passed": {},
            "last_pass": None}

    def open_door():
        o = loop["open"]
        solver.set_wall_motion(1, velocity=(cfg["door.speed"], 0.0, 0.0), window=(o["start"], o["end"]))

    meta = restore_run(solver, resume, loop)
    if meta is not None:
        pour.restore(meta["pour"])
        if loop["open"] is not None:
            open_door()
    bar = Progress(enabled=bool(progress))
    t0 = time.perf_counter()

    def wall():
        return loop["wall_time_s"] + time.perf_counter() - t0

    def advance(steps):
        active = int(np.count_nonzero(is_active(state.particle_flags.numpy())))
        solver.run(steps=steps)
        loop["particle_steps"] += active * steps
        frame_if_due(solver, loop, frame_cb, frame_every)
        bar.update(pour.inserted if loop["phase"] == "pour" else solver.time,
                   f"{loop['particle_steps'] / max(wall(), 1e-9) / 1e6:.2f} M particle-steps/s")

    def maybe_checkpoint():
        if checkpoint is not None and checkpoint.due(solver.steps_done, dt):
            checkpoint.write(solver.steps_done, state_arrays(state), {
                "steps_done": solver.steps_done, "dt": dt, "loop": loop | {"wall_time_s": wall()},
                "pour": pour.snapshot(),
                "progress": f"{loop['phase']}: {pour.inserted} poured, {len(loop['passed'])} passed, "
                            f"t = {solver.time:.4g} s simulated"})

    if checkpoint is not None:
        checkpoint.start(solver.steps_done)
    n = len(radii)
    if loop["phase"] == "start":
        pour.insert(cfg["pour.interval"])
        loop["phase"] = "pour"
    if loop["phase"] == "pour":
        bar.phase("pour", n, "particles", pour.inserted)
        while pour.inserted < n:
            advance(batch)
            pour.insert(batch * dt)
            maybe_checkpoint()
        loop["phase"], loop["pour_end"] = "settle", solver.time
    if loop["phase"] == "settle":
        bar.phase("settle", cfg["settle.max_time"], "s simulated", solver.time - loop["pour_end"], bound=True)
        settle(solver, loop, advance, start=loop["pour_end"], ke=cfg["settle.ke"], hold_steps=hold, check=check_every,
               max_time=cfg["settle.max_time"], between=maybe_checkpoint)
        loop["fill"] = fill_state(cfg, model, state) | {"n": int(np.count_nonzero(is_moving(state.particle_flags.numpy()))),
                                                       "settled": loop["settled"]}
        loop["open"] = {"start": solver.time, "end": solver.time + (2 * r_o + d) / cfg["door.speed"]}
        open_door()
        loop["phase"], loop["last_pass"] = "discharge", solver.time
    if loop["phase"] == "discharge":
        bar.phase("discharge", cfg["discharge.max_time"], "s simulated", solver.time - loop["open"]["start"], bound=True)
        while solver.time - loop["open"]["start"] < cfg["discharge.max_time"]:
            advance(sample)
            x = state.particle_x.numpy()
            below = np.flatnonzero(is_active(state.particle_flags.numpy()) & (x[:, 2] + model.radius_np < 0.0))
            new = [int(i) for i in below if str(int(i)) not in loop["passed"]]
            for i in new:
                loop["passed"][str(i)] = solver.time
            if new:
                loop["last_pass"] = solver.time
            if len(loop["passed"]) >= loop["fill"]["n"] or solver.time - loop["last_pass"] >= cfg["discharge.idle"]:
                break
            maybe_checkpoint()
        loop["phase"] = "done"
    wall_s = wall()
    bar.close()
    ids = np.array([int(i) for i in loop["passed"]], dtype=np.int64)
    times = np.array(list(loop["passed"].values()), dtype=float)
    masses = model.mass_np[ids] if len(ids) else np.zeros(0)
    fill = loop["fill"]
    w_kg, w_n = flow_rate(times, masses, (cfg["discharge.from"], cfg["discharge.to"]))
    k_d = cfg["orifice.diameter"] - cfg["beverloo.k"] * d
    w_b = cfg["beverloo.c"] * fill["bulk_density"] * math.sqrt(9.81) * max(k_d, 0.0) ** 2.5
    flags = state.particle_flags.numpy()
    x = state.particle_x.numpy().astype(float)
    left = is_moving(flags) & (x[:, 2] > 0.0)
    summary = {
        "mass_flow_rate": w_kg, "flow_rate": w_n, "beverloo_mass_flow_rate": w_b,
        "beverloo_ratio": w_kg / w_b if w_b > 0 else math.nan,
        "n_fill": fill["n"], "fill_height": fill["height"], "fill_packing": fill["packing"],
        "bulk_density": fill["bulk_density"], "fill_settled": fill["settled"],
        "n_drained": len(ids), "n_remaining": int(left.sum()),
        "remaining_height": float(np.max(x[left, 2] + model.radius_np[left])) if left.any() else 0.0,
        "discharge_time": (float(times.max()) - loop["open"]["start"]) if len(times) else math.nan,
        "flow_stopped": bool(len(ids) < fill["n"]), "door_open": loop["open"],
        "n_removed": int(state.removed.numpy()[0]), "sim_time": solver.time, "steps": solver.steps_done, "dt": dt,
        "dt_limit": solver.limit.dt, "dt_limit_mode": solver.limit.mode, "wall_time_s": wall_s,
        "particle_steps_per_s": loop["particle_steps"] / wall_s if wall_s > 0 else None,
        "passage_times": sorted(times.tolist()),
    }
    return summary, solver, loop["entries"]


def simulate(cfg: dict, *, progress: bool = False, threads: int = 1):
    return simulate_run(cfg, progress=progress, threads=threads)[:2]


def cost(cfg: dict) -> float:
    """Particle-steps (the sweep's ordering and ETA): the pour at half its grains, 0.5 s of settling and the
    discharge at Beverloo's rate with packing 0.6 (or 2 s), all of them."""
    n, dt = cfg["pour.count"], cfg["time.dt"] or 4e-5
    d = 2 * cfg["particles.radius"]
    m = cfg["particles.density"] * math.pi * d**3 / 6
    w = cfg["beverloo.c"] * 0.6 * cfg["particles.density"] * math.sqrt(9.81) * \
        max(cfg["orifice.diameter"] - cfg["beverloo.k"] * d, d) ** 2.5 / m
    return (n / cfg["pour.rate"] * n / 2 + 0.5 * n + min(n / w, 2.0) * n) / dt


def resources(cfg: dict) -> dict:
    n = cfg["pour.count"]
    fi = cfg["output.frame_interval"]
    span = n / cfg["pour.rate"] + cfg["settle.max_time"] + cfg["discharge.max_time"]
    frames = 1 + (int(span / fi) + 1 if fi > 0 else 0)
    return {"memory_bytes": 2 * n * pp.CHECKPOINT_BYTES_PER_PARTICLE + 20_000_000,
            "disk_bytes": frames * n * pp.VTU_BYTES_PER_PARTICLE + 2 * n * pp.CHECKPOINT_BYTES_PER_PARTICLE + 1_000_000,
            "what": f"{n} particles, {frames} VTK frames", "drivers": "pour.count",
            "disk_drivers": "output.frame_interval (raise)"}


def plot_discharge(path: Path, summary: dict, cfg: dict, title: str):
    """silo.png: the mass passed against time since the door opened, the fitted flow and Beverloo's."""
    from rollsim.io.plots import _plt

    plt = _plt()
    t = np.array(summary["passage_times"]) - summary["door_open"]["start"]
    m = np.arange(1, len(t) + 1)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(t, m, "k-", lw=1.2, label="grains passed")
    if math.isfinite(summary["flow_rate"]) and len(t):
        mid = np.median(t)
        k_mid = np.interp(mid, t, m)
        tt = np.array([t.min(), t.max()])
        ax.plot(tt, k_mid + summary["flow_rate"] * (tt - mid), "r--",
                label=f"fit: {summary['mass_flow_rate'] * 1e3:.1f} g/s")
        w_b = summary["beverloo_mass_flow_rate"] * summary["flow_rate"] / summary["mass_flow_rate"]
        ax.plot(tt, k_mid + w_b * (tt - mid), "b:", label=f"Beverloo: {summary['beverloo_mass_flow_rate'] * 1e3:.1f} g/s")
    ax.set_xlabel("time since the door opened [s]")
    ax.set_ylabel("grains passed")
    ax.set_title(title)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(cfg: dict, out: Path, case: str | None = None, *, progress: bool = True, checkpoint=None, resume=None,
        extra=None, threads: int = 1) -> dict:
    """Simulate and write every output (VTK frames of the grains and the walls, silo.png); summary.json last."""
    from rollsim.engine.walls import mesh

    from rollsim.scenes.pile.report import run_with_wall_frames

    return run_with_wall_frames(
        Path(out), "silo", cfg, NAME, case, simulate_run,
        lambda solver: mesh(solver.model.walls, solver.time, cfg["floor.radius"], solver.model.origin),
        lambda solver, summary, title: plot_discharge(Path(out) / "silo.png", summary, cfg, title),
        progress=progress, checkpoint=checkpoint, resume=resume, extra=extra, threads=threads)


def report(summary: dict) -> str:
    from rollsim.progress import duration

    return (f"mass flow rate {summary['mass_flow_rate'] * 1e3:.2f} g/s ({summary['flow_rate']:.0f} grains/s; Beverloo "
            f"{summary['beverloo_mass_flow_rate'] * 1e3:.2f} g/s, ratio {summary['beverloo_ratio']:.2f}); "
            f"{summary['n_drained']} of {summary['n_fill']} passed in {summary['discharge_time']:.2f} s"
            + (f", {summary['n_remaining']} left (height {summary['remaining_height'] * 1e3:.1f} mm)"
               if summary["flow_stopped"] else "")
            + f"; {summary['steps']} steps in {duration(summary['wall_time_s'])}")


if __name__ == "__main__":  # python scenes/silo.py [--case C] [--set K=V] --out DIR: as rollsim run on this file
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
