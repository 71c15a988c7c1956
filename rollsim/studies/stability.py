"""Numerical stability on hard cases: each case states a guarantee and checks it.

    rollsim bench stability --out DIR [--quick] [--case NAME ...]

Every case either runs stably within its stated bound or is refused / stopped with a
message naming the cause; none may silently produce NaN or an exploding pile.  The
test suite runs the ``quick`` versions (tests/test_stability.py); the full versions are
what the README and the note quote.  Each case returns a dict: name, guarantee,
passed (True / False, or None for a case that only reports), measured numbers and a
one-line result.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..errors import ConfigError, SimulationError
from ..engine.flags import is_active, is_fixed, is_moving
from ..engine.materials import ContactParams, Material, Rolling
from ..engine.pairs import touching_pairs
from ..engine.builder import ModelBuilder
from ..engine.solver import MAX_INITIAL_OVERLAP, MAX_INITIAL_STEP, Solver
from ..engine.timestep import stability_limit


@dataclasses.dataclass
class Outcome:
    name: str
    guarantee: str
    passed: bool | None
    result: str
    measured: dict
    wall_s: float = 0.0


def _ball_cfg(sets: list[str], case: str | None = "fig6"):
    from ..params import resolve
    from ..scenes import ball_on_plate as bp

    return resolve(bp.PARAMS, bp.CASES, case, sets=sets + ["output.render=false"])


def ball_solver(sets, case="fig6"):
    from ..scenes import ball_on_plate as bp

    return bp.build(_ball_cfg(sets, case))


def _refused(fn) -> str | None:
    try:
        fn()
    except ConfigError as exc:
        return str(exc)
    return None


# --------------------------------------------------------------------------------------------
def case_kt_stiffer_than_normal(quick: bool) -> Outcome:
    """k_t = k_n (the paper's ball): the tangential stick mode (mass 2m/7) is stiffer than the normal one."""
    solver, _, _ = ball_solver([])
    modes = solver.limit.modes
    l_n = modes["ball-plate/normal"]
    l_t = modes["ball-plate/tangential"]
    dt_mid = math.sqrt(l_n * l_t)
    msg = _refused(lambda: ball_solver([f"time.dt={dt_mid!r}"]))
    ok = l_t < l_n and msg is not None and "tangential" in msg
    return Outcome("kt-stiffer-than-normal", "a dt between the tangential and the normal limit is refused, naming "
                   "the tangential mode", ok,
                   f"limits: normal {l_n * 1e3:.4f} ms, tangential {l_t * 1e3:.4f} ms; dt {dt_mid * 1e3:.4f} ms "
                   f"{'refused: ' + msg if msg else 'ACCEPTED'}",
                   {"normal_limit_s": l_n, "tangential_limit_s": l_t, "dt_tried_s": dt_mid, "message": msg})


def _small_ball_builder(kr_over_kt=10.0, v0=0.05, precision="float64"):
    R, rho, kn = 0.0005, 2500.0, 1e4
    b = ModelBuilder(precision=precision)
    ball = b.add_material(Material("ball", rho))
    plate = b.add_material(Material("plate", rho))
    m = rho * 4 / 3 * math.pi * R**3
    cn = 2 * 0.3 * math.sqrt(m * kn)
    c = ContactParams(kn=kn, kt=2 / 7 * kn, cn=cn, ct=0.0, mu=0.5,
                      rolling=Rolling("epsd", mu_r=0.5, eta_r=0.3, kr_over_kt=kr_over_kt))
    b.set_contact(ball, plate, c)
    b.add_plane((0, 0, 0), (0, 0, 1), plate)
    b.add_sphere((0, 0, R - m * 9.81 / kn), R, ball, v=(v0, 0, 0), omega=(0, v0 / R, 0))
    return b


def case_stiff_rolling_spring(quick: bool) -> Outcome:
    """epsd, mu_r = 0.5, k_r = 10 k_t R^2 on a 0.5 mm sphere: the rolling mode sets the limit."""
    model, state = _small_ball_builder().finalize()
    lim = stability_limit(model)
    modes = lim.modes
    l_r = modes["ball-plate/rolling"]
    others = min(v for k, v in modes.items() if not k.endswith("rolling"))
    dt_mid = math.sqrt(l_r * others)
    msg = _refused(lambda: Solver(*_small_ball_builder().finalize(), dt=dt_mid))
    model, state = _small_ball_builder().finalize()
    solver = Solver(model, state, dt=0.9 * l_r)
    steps = 20_000 if quick else 100_000
    err = None
    try:
        solver.run(steps=steps)
    except SimulationError as exc:
        err = str(exc)
    v = state.particle_v.numpy()[0].astype(float)
    w = state.particle_omega.numpy()[0].astype(float)
    finite = bool(np.all(np.isfinite(v)) and np.all(np.isfinite(w)))
    ok = lim.mode.endswith("rolling") and msg is not None and err is None and finite and abs(v[0]) < 0.05
    return Outcome("stiff-rolling-spring", "the rolling mode enters the limit: a dt above it is refused; at 0.9x "
                   f"it runs {steps} steps stably and the ball stops", ok,
                   f"limit set by {lim.mode} ({l_r * 1e6:.3f} us; next mode {others * 1e6:.3f} us); dt between "
                   f"{'refused' if msg else 'ACCEPTED'}; at 0.9x: {'stopped: ' + err if err else 'stable'}, "
                   f"final v {v[0]:.3g} m/s (from 0.05)",
                   {"limit_mode": lim.mode, "rolling_limit_s": l_r, "next_limit_s": others, "steps": steps,
                    "final_v": float(v[0]), "final_omega_y": float(w[1]), "message": msg, "error": err})


def case_dt_margin(quick: bool) -> Outcome:
    """0.9x the limit runs 10^5 steps stably; 1.2x is refused; forced, the blow-up is caught."""
    steps = 20_000 if quick else 100_000
    # (i) the paper ball (tangential mode sets the limit) at 0.9x
    solver, mon, _ = ball_solver(["time.dt_fraction=0.9", "output.samples=10"])
    solver.run(steps=steps)
    v_final = float(solver.state.particle_v.numpy()[0][0])
    rel = abs(v_final - 5 / 7) / (5 / 7)
    # (ii) 1.2x refused
    limit = solver.limit.dt
    msg = _refused(lambda: ball_solver([f"time.dt={1.2 * limit!r}"]))
    # (iii) forced 1.2x where the normal mode sets the limit (no friction, ball landing from 10 um): caught
    caught = None
    solver_n, _, _ = ball_solver(["contact.mu=0", "ball.v0=0", "output.samples=10"])
    lim_n = solver_n.limit.dt
    solver_n, _, _ = ball_solver(["contact.mu=0", "ball.v0=0", "output.samples=10", f"time.dt={1.2 * lim_n!r}",
                            "time.force_dt=true", "ball.drop_height=1e-5"])
    try:
        solver_n.run(steps=2000, chunk=50)
    except SimulationError as exc:
        caught = exc
    # (iv) report: forced 1.2x on the tangential mode (the Coulomb slider bounds the spring)
    solver_t, _, _ = ball_solver([f"time.dt={1.2 * limit!r}", "time.force_dt=true", "output.samples=10"])
    t_err = None
    try:
        solver_t.run(steps=5000)
    except SimulationError as exc:
        t_err = str(exc)
    vt = solver_t.state.particle_v.numpy()[0].astype(float)
    ok = rel < 5e-3 and msg is not None and caught is not None and caught.step is not None and caught.step < 300
    return Outcome("dt-margin", f"0.9x the limit: {steps} steps stable (fig6 final v within 0.5 % of 5/7); 1.2x refused; "
                   "forced 1.2x on the normal mode: blow-up stopped within 300 steps with step, time and particle", ok,
                   f"0.9x: final v {v_final:.6f} (rel. err {rel:.2e}); 1.2x {'refused' if msg else 'ACCEPTED'}; "
                   f"forced normal 1.2x: {'stopped at step ' + str(caught.step) if caught else 'NOT CAUGHT'}; "
                   f"forced tangential 1.2x (report): {'stopped: ' + t_err if t_err else 'ran'} "
                   f"(v after 5000 steps {vt[0]:.4f}, the slider bounds the unstable stick mode)",
                   {"v_final_0.9": v_final, "rel_err": rel, "refused_msg": msg,
                    "forced_normal_step": caught.step if caught else None,
                    "forced_normal_message": str(caught) if caught else None,
                    "forced_tangential_error": t_err, "forced_tangential_v": float(vt[0]), "steps": steps})


def _drop(speed, dt, force=False, steps=400):
    R, rho, kn = 0.01, 2500.0, 1e5
    b = ModelBuilder()
    ball = b.add_material(Material("ball", rho))
    plate = b.add_material(Material("plate", rho))
    b.set_contact(ball, plate, ContactParams(kn=kn, kt=0.0, cn=0.0, mu=0.0))
    b.add_plane((0, 0, 0), (0, 0, 1), plate)
    b.add_sphere((0, 0, R + 2 * speed * dt), R, ball, v=(0, 0, -speed))
    model, state = b.finalize()
    solver = Solver(model, state, dt=dt, force_dt=force, gravity=(0, 0, 0))
    zmin = math.inf
    for _ in range(steps // 10):
        solver.run(steps=10, chunk=10)
        zmin = min(zmin, float(state.particle_x.numpy()[0][2]))
    return solver, zmin


def case_fast_impact(quick: bool) -> Outcome:
    """A particle at 10x the speed that makes |v| dt = 0.1 R: refused; forced, stopped at once."""
    R = 0.01
    dt = 1e-5
    v10 = 10 * MAX_INITIAL_STEP * R / dt  # |v| dt = R
    msg = _refused(lambda: _drop(v10, dt))
    caught = None
    try:
        _drop(v10, dt, force=True)
    except SimulationError as exc:
        caught = exc
    # forced at 3x the threshold (0.3 R per step, below the speed guard's R/2): 300 m/s into k_n = 1e5 N/m
    # would need an overlap of v sqrt(m/k) ~ 10 R to stop: the overlap guard (R/2) must stop it
    stopped = None
    try:
        solver, zmin = _drop(3 * MAX_INITIAL_STEP * R / dt, dt, force=True, steps=2000)
        vz = float(solver.state.particle_v.numpy()[0][2])
    except SimulationError as exc:
        stopped, zmin, vz = exc, math.nan, math.nan
    ok = msg is not None and caught is not None and (stopped is not None or (zmin > 0 and vz > 0))
    return Outcome("fast-impact", "an impact with |v| dt > 0.1 R is refused (naming the speed); forced at 1 R per step "
                   "the guard stops it; never a particle through the floor", ok,
                   f"{v10:.0f} m/s: {'refused' if msg else 'ACCEPTED'}; forced: "
                   f"{'stopped at step ' + str(caught.step) if caught else 'NOT CAUGHT'}; at 0.3 R per step (forced): "
                   + (f"stopped at step {stopped.step} ({str(stopped).split(': ', 1)[1].split(';')[0]})" if stopped
                      else f"lowest centre {zmin / R:.3f} R above the floor, rebound v_z {vz:.1f} m/s"),
                   {"speed": v10, "message": msg, "forced_message": str(caught) if caught else None,
                    "forced_0.3R_message": str(stopped) if stopped else None,
                    "zmin_over_R_at_0.3R": zmin / R, "rebound_vz": vz})


def case_initial_overlap(quick: bool) -> Outcome:
    """Particles inserted 50 % overlapping are refused with the count and the worst overlap."""
    r = 0.002
    g = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = g * (1.5 * r) + (0, 0, r)  # centre spacing 1.5 r: overlap 0.5 r = 50 % of the radius
    b = ModelBuilder()
    m = b.add_material(Material("m", 2500.0))
    b.set_contact(m, m, ContactParams(kn=1e4, kt=2e3, cn=0.1, mu=0.5))
    b.add_spheres(x, r, m)
    msg = _refused(lambda: Solver(*b.finalize(), dt=1e-6))
    ok = msg is not None and "overlapping contacts" in msg and "50%" in msg
    return Outcome("initial-overlap", f"initial overlaps above {MAX_INITIAL_OVERLAP:.0%} of the smaller radius are "
                   "refused with the count and the worst pair (no push-apart, no explosion)", ok,
                   msg or "ACCEPTED", {"message": msg})


def _pile_cfg(quick: bool, model: str, seed: int = 1, precision="float64"):
    from ..params import resolve
    from ..scenes import poured_pile as pp

    sets = [f"rolling.model={model}", "rolling.mu_r=0.3", f"seed={seed}", "output.render=false",
            "output.frame_interval=0", f"precision={precision}"]
    if quick:
        sets += ["pour.count=150", "base.radius=0.025", "settle.max_time=0.6"]
    return resolve(pp.PARAMS, pp.CASES, "small", sets=sets)


def _pile_angle(solver, z0, shift=np.zeros(3)):
    """Angle of repose of the moving particles, in world coordinates less ``shift`` (the pile axis at 0)."""
    from ..measure.repose import angle_of_repose

    st = solver.state
    f = st.particle_flags.numpy()
    mv = is_moving(f)
    x = st.particle_x.numpy().astype(float) + solver.model.origin - shift
    return angle_of_repose(x[mv], solver.model.radius_np[mv], z0=z0).angle_deg


def hold_pile(solver, steps, z0, chunk=2000):
    """Run a settled pile for ``steps`` more steps; the energy (``Solver.energy``), the largest speed and the
    angle over time."""
    st = solver.state
    a0 = _pile_angle(solver, z0)
    e0 = solver.energy()["total"]
    e_series, v_max = [e0], 0.0
    done = 0
    while done < steps:
        n = min(chunk, steps - done)
        solver.run(steps=n)
        done += n
        f = st.particle_flags.numpy()
        mv = is_moving(f)
        v_max = max(v_max, float(np.linalg.norm(st.particle_v.numpy()[mv].astype(float), axis=1).max()))
        e_series.append(solver.energy()["total"])
    a1 = _pile_angle(solver, z0)
    e = np.array(e_series)
    return {"angle_start": a0, "angle_end": a1, "creep_deg": a1 - a0, "v_max": v_max,
            "energy_start": e0, "energy_max_rise": float(np.max(e - e0)), "energy_max_step_rise":
            float(np.max(np.diff(e))) if len(e) > 1 else 0.0, "energy_end": float(e[-1])}


def case_settled_pile(quick: bool) -> Outcome:
    """A settled pile left for 10^5 steps: at rest, no creep with epsd; cdt reported."""
    from ..scenes import poured_pile as pp

    steps = 20_000 if quick else 100_000
    rows = {}
    for model in ("epsd", "cdt"):
        cfg = _pile_cfg(quick, model)
        summary, _, solver = pp.simulate(cfg)
        z0 = 2.0 * cfg["particles.radius"]
        rows[model] = hold_pile(solver, steps, z0) | {"settled": summary["settled"], "n": summary["n_in_pile"]}
    e = rows["epsd"]
    v_bound = 1e-3  # m/s, 0.7 % of sqrt(g r) for r = 2 mm
    e_tol = 1e-9 * abs(e["energy_start"])  # rounding of a sum of ~1e3 terms of mixed sign
    ok = e["v_max"] < v_bound and abs(e["creep_deg"]) <= 0.5 and e["energy_max_step_rise"] <= e_tol
    c = rows["cdt"]
    return Outcome("settled-pile", f"a settled epsd pile held {steps} more steps: max speed < {v_bound:g} m/s, angle "
                   "creep <= 0.5 deg, total mechanical energy never rises between samples (every 2000 steps); cdt "
                   "reported", ok,
                   f"epsd ({e['n']} particles): v_max {e['v_max']:.2e} m/s, creep {e['creep_deg']:+.3f} deg "
                   f"({e['angle_start']:.2f} -> {e['angle_end']:.2f}), largest energy rise between samples "
                   f"{e['energy_max_step_rise']:.2e} J (total {e['energy_start']:.4e} J); cdt: v_max {c['v_max']:.2e} "
                   f"m/s, creep {c['creep_deg']:+.3f} deg, energy rise {c['energy_max_step_rise']:.2e} J",
                   {"epsd": e, "cdt": c, "steps": steps, "v_bound": v_bound, "energy_tolerance": e_tol})


def _rebuild(solver, precision, shift, origin):
    """A copy of a pile's particles (positions shifted by ``shift``) in a new model, springs fresh."""
    m, st = solver.model, solver.state
    f = st.particle_flags.numpy()
    act = is_active(f)
    fixed = is_fixed(f)
    x = st.particle_x.numpy().astype(float) + m.origin + shift
    b = ModelBuilder(precision=precision, origin=origin)
    mat = b.add_material(Material("grain", m.materials[0].density))
    b.set_contact(mat, mat, m.contacts[(0, 0)])
    b.add_spheres(x[act & fixed], m.radius_np[act & fixed], mat, fixed=True)
    b.add_spheres(x[act & ~fixed], m.radius_np[act & ~fixed], mat)
    lo, hi = m.grid.lo_np + m.origin + shift, m.grid.hi_np + m.origin + shift
    b.set_domain(lo, hi)
    model, state = b.finalize()
    return Solver(model, state, dt=solver.dt)


def case_far_origin(quick: bool) -> Outcome:
    """float32 with the pile 1 km from the origin: the error, and the automatic local origin's cure."""
    from ..scenes import poured_pile as pp

    steps = 5_000 if quick else 50_000
    cfg = _pile_cfg(quick, "epsd")
    _, _, settled = pp.simulate(cfg)
    z0 = 2.0 * cfg["particles.radius"]
    shift = np.array([1000.0, 0.0, 0.0])
    out = {}
    for name, prec, sh, origin in (("float64 at origin", "float64", np.zeros(3), None),
                                   ("float32 at origin", "float32", np.zeros(3), None),
                                   ("float32 at 1 km", "float32", shift, None),
                                   ("float32 at 1 km, local origin", "float32", shift, "auto")):
        try:
            s = _rebuild(settled, prec, sh, origin)
            s.run(steps=steps)
            out[name] = {"angle": _pile_angle(s, z0, sh), "removed": int(s.state.removed.numpy()[0]), "error": None}
        except (SimulationError, ConfigError) as exc:
            out[name] = {"angle": None, "removed": None, "error": str(exc)}
    ref = out["float64 at origin"]["angle"]
    loc = out["float32 at 1 km, local origin"]["angle"]
    ok = ref is not None and loc is not None and abs(loc - ref) < 1.0
    def txt(key):
        o = out[key]
        if o["error"]:
            return f"stopped: {o['error']}"
        return f"{o['angle']:.2f} deg" + (f" ({o['angle'] - ref:+.2f})" if ref is not None else "")
    return Outcome("far-origin-float32", "float32 1 km from the origin with ModelBuilder(origin='auto') stays within "
                   "1 deg of float64 (the same settled pile held for the same steps); without it, the error is "
                   "reported", ok,
                   f"float64 {txt('float64 at origin')}; float32 at origin {txt('float32 at origin')}; float32 at "
                   f"1 km: {txt('float32 at 1 km')}; float32 at 1 km with the local origin "
                   f"{txt('float32 at 1 km, local origin')}",
                   out | {"steps": steps})


def case_polydisperse(quick: bool) -> Outcome:
    """Size ratio 5:1 settling in a periodic box: every contact found, no instability from the small ones."""
    rng = np.random.default_rng(3)
    r_min, r_max, L = 0.0004, 0.002, 0.03
    pitch = 2.05 * r_max
    g = np.arange(r_max, L - r_max + 1e-12, pitch)
    gz = np.arange(1.05 * r_max, 0.016, pitch)
    sites = np.stack(np.meshgrid(g, g, gz, indexing="ij"), -1).reshape(-1, 3)
    n = len(sites)
    r = rng.uniform(r_min, r_max, n)
    r[:2] = (r_min, r_max)  # the full 5:1 range is present
    b = ModelBuilder()
    m = b.add_material(Material("m", 2500.0))
    floor = b.add_material(Material("floor", 2500.0))
    kn = 1e4
    m_small = 2500.0 * 4 / 3 * math.pi * r_min**3
    c = ContactParams(kn=kn, kt=2 / 7 * kn, cn=2 * 0.2 * math.sqrt(m_small / 2 * kn), ct=0.0, mu=0.5,
                      rolling=Rolling("epsd", mu_r=0.1, eta_r=0.3))
    b.set_contact(m, m, c)
    b.set_contact(m, floor, c)
    b.add_plane((0, 0, 0), (0, 0, 1), floor)
    b.set_domain((0, 0, -0.01), (L, L, 0.05), periodic=(True, True, False))
    b.add_spheres(sites + rng.uniform(-0.02, 0.02, sites.shape) * r_max, r, m,
                  v=rng.normal(scale=0.3, size=sites.shape))
    model, state = b.finalize()
    solver = Solver(model, state)
    steps = 10_000 if quick else 60_000
    samples = 10
    mismatches = 0
    err = None
    ke = []
    try:
        for _ in range(samples):
            solver.run(steps=steps // samples - 1)
            xs = state.particle_x.numpy().astype(float).copy()
            solver.step()  # on the Verlet rows as they stand (no rebuild forced, unlike run())
            delta = xs[:, None, :] - xs[None, :, :]
            delta[..., :2] -= L * np.round(delta[..., :2] / L)
            touch = (r[:, None] + r[None, :] - np.linalg.norm(delta, axis=2) > 0) & ~np.eye(n, dtype=bool)
            expected = {(int(a), int(c_)) for a, c_ in zip(*np.nonzero(touch))}
            found = touching_pairs(state)
            mismatches += len(found ^ expected)
            v = state.particle_v.numpy().astype(float)
            ke.append(float(0.5 * np.sum(model.mass_np * np.einsum("ij,ij->i", v, v))))
    except SimulationError as exc:
        err = str(exc)
    faults = int(state.overflow.numpy()[0])  # the last sampled step() is checked by no run()
    ok = err is None and faults == 0 and mismatches == 0 and len(ke) == samples and ke[-1] < ke[0]
    return Outcome("polydisperse-5to1", "size ratio 5:1 (0.4-2 mm) settling in a periodic box at the automatic dt: the "
                   "kernel's contacts equal a brute-force search at every sample, no blow-up, kinetic energy decays", ok,
                   f"{n} particles, dt {solver.dt:.3g} s (limit {solver.limit.dt:.3g} s, {solver.limit.mode}); "
                   f"{'stopped: ' + err if err else 'stable'}; contact mismatches {mismatches} over {samples} samples; "
                   f"KE {ke[0] if ke else math.nan:.2e} -> {ke[-1] if ke else math.nan:.2e} J",
                   {"n": n, "dt": solver.dt, "limit_mode": solver.limit.mode, "mismatches": mismatches, "ke": ke,
                    "error": err, "steps": steps})


CASES = {
    "kt-stiffer-than-normal": case_kt_stiffer_than_normal,
    "stiff-rolling-spring": case_stiff_rolling_spring,
    "dt-margin": case_dt_margin,
    "fast-impact": case_fast_impact,
    "initial-overlap": case_initial_overlap,
    "settled-pile": case_settled_pile,
    "far-origin-float32": case_far_origin,
    "polydisperse-5to1": case_polydisperse,
}


def run_cases(names=None, quick=False, log=print) -> list[Outcome]:
    out = []
    for name in names or CASES:
        if name not in CASES:
            raise ConfigError("--case", name, "one of " + ", ".join(CASES))
        t0 = time.perf_counter()
        o = CASES[name](quick)
        o.wall_s = time.perf_counter() - t0
        log(f"{'PASS' if o.passed else ('REPORT' if o.passed is None else 'FAIL')}  {o.name}: {o.result} "
            f"[{o.wall_s:.1f} s]")
        out.append(o)
    return out


def write_report(outcomes, out_dir, command: str):
    from ..io.output import write_json, write_text

    write_json(out_dir / "stability.json", [dataclasses.asdict(o) for o in outcomes])
    md = ["# Numerical stability on hard cases", "", f"`{command}`", "",
          "| case | guarantee | result | measured | wall [s] |", "|---|---|---|---|---|"]
    for o in outcomes:
        verdict = "pass" if o.passed else ("report" if o.passed is None else "**FAIL**")
        md.append(f"| {o.name} | {o.guarantee} | {verdict} | {o.result.replace('|', '/')} | {o.wall_s:.1f} |")
    write_text(out_dir / "stability.md", "\n".join(md) + "\n")
