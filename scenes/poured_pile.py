"""Poured pile: spheres poured from a small cylinder onto a base settle into a cone; its angle of repose.

Base: ``flat`` (an infinite plane z = 0; particles that roll beyond the domain are removed)
or ``rough`` (a hexagonal layer of fixed spheres of the mean radius on a disc of radius
``base.radius``, nothing below it: particles that fall over the rim are removed).

Pour: ``pour.count`` particles at ``pour.rate`` per second, inserted every ``pour.interval``
seconds as a batch at random non-overlapping places in a vertical cylinder of radius
``pour.radius`` and height ``pour.height`` on the pour axis, moving down at ``pour.speed``.
With ``pour.follow=true`` the cylinder's bottom is kept ``pour.gap`` above the pile top
(the highest settled particle near the axis, |v| < 0.05 m/s), a gentle pour; otherwise it
stays at ``pour.z``.  Then the pile settles until the kinetic energy per particle stays
below ``settle.ke`` for ``settle.hold`` seconds (or ``settle.max_time`` passes).

The host touches the device only between batches (insertion, frames, the settle check):
no per-step round trips, no per-particle Python.

Run it:  python scenes/poured_pile.py --case rough --out out/pile
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

import rollsim as rs
from rollsim.analysis import angle_of_repose
from rollsim.kernels.particles import make_particle_kernels
from rollsim.params import Case, Param

NAME = "poured-pile"
DESCRIPTION = "spheres poured onto a flat or rough base: angle of repose vs rolling resistance"
ROLL_MODELS = tuple(m.value for m in rs.RollingModel)

PARAMS = [
    Param("particles.radius", 0.002, "m", "mean particle radius", lo=0, lo_open=True, hi=1.0),
    Param("particles.radius_spread", 0.0, "-", "radii uniform in r (1 +- spread): 0 monodisperse, 0.5 is 3:1",
          lo=0, hi=0.5),
    Param("particles.density", 2500.0, "kg/m^3", "particle density", lo=0, lo_open=True, hi=1e5),
    Param("contact.kn", 1e4, "N/m", "normal stiffness", lo=0, lo_open=True, hi=1e12),
    Param("contact.kt_over_kn", 2.0 / 7.0, "-", "tangential / normal stiffness", lo=0, hi=10),
    Param("contact.restitution", 0.5, "-", "normal coefficient of restitution (sets c_n per pair, absolute damping)",
          lo=0.01, hi=1.0),
    Param("contact.ct_over_cn", 0.0, "-", "tangential / normal damping coefficient", lo=0, hi=10),
    Param("contact.mu", 0.5, "-", "friction coefficient (particles, base and floor)", lo=0, hi=10),
    Param("rolling.model", "epsd", "-", "rolling-resistance model", kind=str, choices=ROLL_MODELS),
    Param("rolling.mu_r", 0.1, "-", "rolling coefficient (cdt, viscous, epsd); 0 switches rolling resistance off",
          lo=0, hi=1),
    Param("rolling.eta_r", 0.3, "-", "epsd: rolling damping ratio", lo=0, hi=100),
    Param("rolling.c_r", 0.0, "N m s/rad", "viscous, paper: rolling damping", lo=0, hi=1e9),
    Param("rolling.gamma", 0.0, "-", "paper: rolling stiffness coefficient", lo=0, hi=1e6),
    Param("rolling.zeta_r", 3.0, "-", "paper: rolling limit factor", lo=0, lo_open=True, allow_inf=True),
    Param("base.kind", "rough", "-", "'flat' (plane z = 0) or 'rough' (fixed spheres on a disc)", kind=str,
          choices=("flat", "rough")),
    Param("base.radius", 0.05, "m", "rough: disc radius; flat: half-width of the domain", lo=0, lo_open=True, hi=100),
    Param("pour.count", 600, "-", "particles poured", kind=int, lo=1, hi=10_000_000),
    Param("pour.rate", 2000.0, "1/s", "particles inserted per second", lo=0, lo_open=True, hi=1e9),
    Param("pour.interval", 0.01, "s", "time between insertion batches", lo=0, lo_open=True, hi=10),
    Param("pour.radius", 0.015, "m", "radius of the insertion cylinder", lo=0, lo_open=True, hi=100),
    Param("pour.height", 0.02, "m", "height of the insertion cylinder", lo=0, lo_open=True, hi=100),
    Param("pour.follow", True, "-", "keep the cylinder's bottom pour.gap above the pile top", kind=bool),
    Param("pour.gap", 0.02, "m", "gap between pile top and cylinder bottom (pour.follow)", lo=0, hi=100),
    Param("pour.z", 0.10, "m", "bottom of the cylinder when pour.follow is false", lo=0, hi=100),
    Param("pour.speed", 0.3, "m/s", "initial downward speed of inserted particles", lo=0, hi=100),
    Param("settle.ke", 1e-10, "J", "settled when the kinetic energy per particle stays below this", lo=0,
          lo_open=True),
    Param("settle.hold", 0.05, "s", "for this long", lo=0, hi=100),
    Param("settle.max_time", 2.0, "s", "give up settling after this long (the summary says so)", lo=0, hi=1e4),
    Param("time.dt", 1e-5, "s", "time step (auto: time.dt_fraction x the stability limit)", lo=0, lo_open=True,
          nullable=True),
    Param("time.dt_fraction", rs.solver.DEFAULT_DT_FRACTION, "-", "fraction of the limit for an automatic dt",
          lo=0, lo_open=True, hi=1),
    Param("time.force_dt", False, "-", "accept a dt above the stability limit", kind=bool),
    Param("precision", "float64", "-", "floating-point precision of the kernels", kind=str,
          choices=("float32", "float64")),
    Param("seed", 1, "-", "random seed (radii and insertion positions)", kind=int, lo=0, hi=2**63 - 1),
    Param("output.frame_interval", 0.05, "s", "simulated time between VTK frames (0: final state only)", lo=0),
    Param("output.render", True, "-", "render pile.png off-screen with PyVista", kind=bool),
]

CASES = {
    "flat": Case("600 spheres poured onto a flat floor (low mu_r: the bottom layer rolls away, a flat mound)",
                 {"base.kind": "flat", "base.radius": 0.1, "pour.count": 600, "settle.max_time": 1.0}),
    "rough": Case("600 spheres poured gently onto a rough base of radius 50 mm: a cone (about a minute)",
                  {"base.kind": "rough", "base.radius": 0.05, "pour.count": 600}),
    "compare-rough": Case("the LIGGGHTS comparison (bench/liggghts_pile.py): as rough, from a fixed cylinder "
                          "(bottom 50 mm above the base) so that both codes pour alike; exactly 1 s of settling in both",
                          {"base.kind": "rough", "base.radius": 0.05, "pour.count": 600, "pour.follow": False,
                           "pour.z": 0.05, "settle.ke": 1e-30, "settle.hold": 1.0, "settle.max_time": 1.0}),
    "compare-flat": Case("as compare-rough on a flat floor", {"base.kind": "flat", "base.radius": 0.1,
                                                              "pour.count": 600, "pour.follow": False,
                                                              "pour.z": 0.05, "settle.ke": 1e-30,
                                                              "settle.hold": 1.0, "settle.max_time": 1.0}),
    "peer-rough": Case("the set-up of shared/reference/peers.md: 4000 spheres, r 2 mm, rough base of radius 60 mm, "
                       "2000/s from a cylinder kept 20 mm above the pile (slow: tens of minutes)",
                       {"base.kind": "rough", "base.radius": 0.06, "pour.count": 4000}),
}


def _damping(e, kn, mstar):
    """c_n giving restitution e for a linear spring-dashpot of reduced mass m* (verification.md 3.3)."""
    if e >= 1.0:
        return 0.0
    zeta = -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2)
    return 2.0 * zeta * math.sqrt(mstar * kn)


def hex_layer(radius_disc, r):
    """Centres of a hexagonal close-packed layer of spheres of radius r on a disc (z = r)."""
    pitch = 2.0 * r
    ny = int(radius_disc / (pitch * math.sqrt(3) / 2)) + 1
    nx = int(radius_disc / pitch) + 1
    pts = []
    for j in range(-ny, ny + 1):
        y = j * pitch * math.sqrt(3) / 2
        off = 0.5 * pitch * (j % 2)
        xs = np.arange(-nx, nx + 1) * pitch + off
        pts.append(np.column_stack([xs, np.full_like(xs, y)]))
    p = np.concatenate(pts)
    p = p[np.hypot(p[:, 0], p[:, 1]) <= radius_disc - r]
    return np.column_stack([p, np.full(len(p), r)])


def _contact(cfg, mstar):
    kn = cfg["contact.kn"]
    cn = _damping(cfg["contact.restitution"], kn, mstar)
    model = cfg["rolling.model"] if cfg["rolling.mu_r"] > 0 or cfg["rolling.model"] == "paper" else "none"
    rolling = rs.Rolling(model=model, mu_r=cfg["rolling.mu_r"], eta_r=cfg["rolling.eta_r"], c_r=cfg["rolling.c_r"],
                         gamma=cfg["rolling.gamma"], zeta_r=cfg["rolling.zeta_r"])
    return rs.ContactParams(kn=kn, kt=cfg["contact.kt_over_kn"] * kn, cn=cn, ct=cfg["contact.ct_over_cn"] * cn,
                            mu=cfg["contact.mu"], rolling=rolling)


def build(cfg: dict):
    rng = np.random.default_rng(cfg["seed"])
    r0 = cfg["particles.radius"]
    w = cfg["particles.radius_spread"]
    n = cfg["pour.count"]
    radii = r0 * (1.0 + w * rng.uniform(-1.0, 1.0, n))
    rho = cfg["particles.density"]
    m0 = rho * 4.0 / 3.0 * math.pi * r0**3
    b = rs.ModelBuilder(precision=cfg["precision"])
    grain = b.add_material(rs.Material("grain", rho))
    b.set_contact(grain, grain, _contact(cfg, m0 / 2.0))
    rb = cfg["base.radius"]
    # domain top: the insertion cylinder at its highest.  A following cylinder rises with the pile, whose
    # height is bounded by a 60-degree cone holding every particle at a packing fraction of 0.6 (and, on
    # a rough base, by the base radius x tan 60); the cell list covers the domain, so a tight box is a
    # fast one.  (H of a cone of volume V and angle a: (3 V tan^2 a / pi)^(1/3).)
    volume = n * 4.0 / 3.0 * math.pi * float(np.mean(radii**3)) / 0.6
    cone = (3.0 * volume * 3.0 / math.pi) ** (1.0 / 3.0)
    if cfg["pour.follow"]:
        h_max = (min(cone, rb * math.sqrt(3.0)) if cfg["base.kind"] == "rough" else cone) + 2 * r0 + cfg["pour.gap"]
    else:
        h_max = cfg["pour.z"]
    z_hi = h_max + cfg["pour.height"] + 4 * r0
    if cfg["base.kind"] == "flat":
        floor = b.add_material(rs.Material("floor", rho))
        b.set_contact(grain, floor, _contact(cfg, m0))
        b.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), floor)
        b.set_domain((-rb, -rb, -4 * r0), (rb, rb, z_hi))
        n_base = 0
    else:
        base = hex_layer(rb, r0)
        b.add_spheres(base, r0, grain, fixed=True)
        n_base = len(base)
        b.set_domain((-rb - 4 * r0, -rb - 4 * r0, -0.02), (rb + 4 * r0, rb + 4 * r0, z_hi))
    # the poured particles, reserved inactive; insertion activates them in order
    park = np.zeros((n, 3))
    first = int(b.add_spheres(park, radii, grain, active=False)[0])
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=cfg["time.dt"], dt_fraction=cfg["time.dt_fraction"],
                       gravity=(0.0, 0.0, -9.81), force_dt=cfg["time.force_dt"])
    return solver, first, n_base, radii, rng


class Pour:
    """Host-side insertion: places a batch of particles without overlaps, then activates it on the device."""

    def __init__(self, cfg, solver, first, radii, rng, z_base):
        self.cfg, self.solver, self.first, self.radii, self.rng = cfg, solver, first, radii, rng
        self.inserted = 0
        self.z_base = z_base
        self.activate = make_particle_kernels(solver.law)
        self.due = 0.0  # fractional particles owed by the rate

    def region_bottom(self, x, v, active):
        if not self.cfg["pour.follow"]:
            return self.cfg["pour.z"]
        rc = self.cfg["pour.radius"]
        near = active & (np.hypot(x[:, 0], x[:, 1]) < rc + 4 * self.cfg["particles.radius"]) & \
            (np.linalg.norm(v, axis=1) < 0.05)
        top = self.z_base if not np.any(near) else float(np.max(x[near, 2] + self.solver.model.radius_np[near]))
        return max(top, self.z_base) + self.cfg["pour.gap"]

    def insert(self, dt_elapsed):
        cfg = self.cfg
        n_total = len(self.radii)
        self.due += cfg["pour.rate"] * dt_elapsed
        want = min(int(self.due), n_total - self.inserted)
        if want <= 0:
            return 0
        st = self.solver.state
        flags = st.particle_flags.numpy()
        x = st.particle_x.numpy().astype(float)
        v = st.particle_v.numpy().astype(float)
        active = (flags & 1) != 0
        zb = self.region_bottom(x, v, active & ((flags & 2) == 0))
        rc, hc = cfg["pour.radius"], cfg["pour.height"]
        if zb + hc > float(self.solver.model.grid.hi_np[2]):
            raise rs.SimulationError(f"the pile grew higher than expected: the insertion cylinder (top at "
                                     f"{zb + hc:.3g} m) leaves the domain (top {self.solver.model.grid.hi_np[2]:.3g} m)")
        rmax = float(self.radii.max())
        # candidate sites: a jittered lattice of pitch 2.05 r_max inside the cylinder (no mutual overlaps)
        pitch = 2.05 * rmax
        g = np.arange(-rc + rmax, rc - rmax + 1e-12, pitch)
        gz = np.arange(zb + rmax, zb + hc - rmax + 1e-12, pitch)
        if len(g) == 0 or len(gz) == 0:
            raise rs.ConfigError("pour.radius/pour.height", (rc, hc), f"a cylinder that holds a particle of radius "
                                 f"{rmax:.3g} m")
        cand = np.stack(np.meshgrid(g, g, gz, indexing="ij"), -1).reshape(-1, 3)
        cand = cand[np.hypot(cand[:, 0], cand[:, 1]) <= rc - rmax]
        cand += self.rng.uniform(-0.02, 0.02, cand.shape) * rmax
        # drop sites that overlap particles already in (or near) the cylinder
        near = active & (x[:, 2] > zb - 2 * rmax) & (np.hypot(x[:, 0], x[:, 1]) < rc + 2 * rmax)
        if np.any(near):
            d = np.linalg.norm(cand[:, None, :] - x[None, near, :], axis=2)
            clear = np.all(d > rmax + self.solver.model.radius_np[near][None, :] + 1e-9, axis=1)
            cand = cand[clear]
        k = min(want, len(cand))
        if k == 0:
            return 0  # the cylinder is full this time; the rate debt carries over
        pick = cand[self.rng.choice(len(cand), size=k, replace=False)]
        vel = np.zeros((k, 3))
        vel[:, 2] = -cfg["pour.speed"]
        ft = np.float64 if self.solver.law.precision == "float64" else np.float32
        vec3 = self.solver.model.vec3
        dev = self.solver.model.device
        wp.launch(self.activate, dim=k, inputs=[self.first + self.inserted, wp.array(pick.astype(ft), dtype=vec3, device=dev),
                                               wp.array(vel.astype(ft), dtype=vec3, device=dev), st.particle_flags,
                                               st.particle_x, st.particle_v, st.particle_omega, st.particle_q],
                  device=dev)
        self.inserted += k
        self.due -= k
        return k


def simulate(cfg: dict, *, progress: bool = False, frame_cb=None):
    """Pour, settle, measure.  frame_cb(solver) is called every output.frame_interval."""
    solver, first, n_base, radii, rng = build(cfg)
    model, state = solver.model, solver.state
    z_base = 0.0 if cfg["base.kind"] == "flat" else 2.0 * cfg["particles.radius"]
    pour = Pour(cfg, solver, first, radii, rng, z_base)
    dt = solver.dt
    batch = max(1, int(round(cfg["pour.interval"] / dt)))
    frame_every = int(round(cfg["output.frame_interval"] / dt)) if cfg["output.frame_interval"] > 0 else 0
    n = len(radii)
    particle_steps = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, unit=" sim-ms", leave=False, mininterval=0.5)
    t0 = time.perf_counter()
    next_frame = 0

    def moving_count():
        f = state.particle_flags.numpy()
        return int(np.count_nonzero((f & 1) != 0) - n_base)

    def advance(steps):
        nonlocal particle_steps, next_frame
        active = moving_count()
        solver.run(steps=steps)
        particle_steps += active * steps
        if frame_cb is not None and frame_every and solver.steps_done >= next_frame:
            frame_cb(solver)
            next_frame = solver.steps_done + frame_every
        if bar is not None:
            bar.update(steps * dt * 1e3)
            wall = time.perf_counter() - t0
            bar.set_postfix(t=f"{solver.time:.3f}s", particles=active, inserted=pour.inserted,
                            Mps=f"{particle_steps / max(wall, 1e-9) / 1e6:.2f}")

    pour.insert(cfg["pour.interval"])
    pour_guard = 0
    while pour.inserted < n:
        advance(batch)
        before = pour.inserted
        pour.insert(batch * dt)
        pour_guard = 0 if pour.inserted > before else pour_guard + 1
        if pour_guard > 1000:
            raise rs.SimulationError("the insertion cylinder stays full: lower pour.rate or raise pour.speed")
    pour_end = solver.time
    # settle: kinetic energy per moving particle below the threshold for settle.hold seconds
    hold_steps = max(1, int(round(cfg["settle.hold"] / dt)))
    check = max(1, min(batch, hold_steps))
    calm_for = 0
    settled = False
    ke_per = math.nan
    while solver.time - pour_end < cfg["settle.max_time"]:
        advance(check)
        en = solver.energy()
        e, cnt = en["kinetic"], en["count"]
        ke_per = e / max(cnt, 1.0)
        calm_for = calm_for + check if ke_per < cfg["settle.ke"] else 0
        if calm_for >= hold_steps:
            settled = True
            break
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    flags = state.particle_flags.numpy()
    x = state.particle_x.numpy().astype(float)
    moving = ((flags & 1) != 0) & ((flags & 2) == 0)
    rep = angle_of_repose(x[moving], model.radius_np[moving], z0=z_base)
    counts = state.contact_count.numpy()
    summary = rep.as_dict() | {
        "n_inserted": pour.inserted,
        "n_in_pile": int(moving.sum()),
        "n_removed": int(state.removed.numpy()[0]),
        "n_base_particles": n_base,
        "pour_time": pour_end,
        "sim_time": solver.time,
        "steps": solver.steps_done,
        "dt": dt,
        "dt_limit": solver.limit.dt,
        "dt_limit_mode": solver.limit.mode,
        "settled": settled,
        "final_ke_per_particle": ke_per,
        "wall_time_s": wall,
        "particle_steps_per_s": particle_steps / wall if wall > 0 else None,
        "mean_contacts_per_particle": float(counts[moving].mean()) if moving.any() else 0.0,
        "contact_law": {"precision": solver.law.precision, "tangential": solver.law.tangential,
                        "rolling": list(solver.law.rolling)},
    }
    return summary, rep, solver


def particle_point_data(model, state):
    flags = state.particle_flags.numpy()
    sel = (flags & 1) != 0
    pd = {
        "radius": model.radius_np[sel],
        "velocity": state.particle_v.numpy()[sel].astype(float),
        "angular_velocity": (state.particle_omega.numpy()[sel].astype(float) if state.particle_omega is not None
                             else np.zeros((int(sel.sum()), 3))),
        "id": np.flatnonzero(sel).astype(np.int32),
        "contact_count": state.contact_count.numpy()[sel].astype(np.int32),
        "fixed": ((flags[sel] & 2) != 0).astype(np.int32),
    }
    return state.particle_x.numpy()[sel].astype(float), pd


def run(cfg: dict, out: Path, case: str | None = None, *, progress: bool = True) -> dict:
    from rollsim.output import write_csv, write_json, write_pvd, write_vtu

    out = Path(out)
    entries = []

    def frame(solver):
        pts, pd = particle_point_data(solver.model, solver.state)
        name = f"frames/pile_{len(entries):05d}.vtu"
        write_vtu(out / name, pts, pd)
        entries.append((solver.time, name))
        write_pvd(out / "pile.pvd", entries)

    summary, rep, solver = simulate(cfg, progress=progress, frame_cb=frame)
    pts, pd = particle_point_data(solver.model, solver.state)
    write_vtu(out / "final.vtu", pts, pd)
    entries.append((solver.time, "final.vtu"))
    write_pvd(out / "pile.pvd", entries)
    write_csv(out / "profile.csv", {"r": rep.profile_r, "h": rep.profile_h, "fitted": rep.fit_mask.astype(float)})
    _plot_profile(out / "profile.png", rep, case)
    if cfg["output.render"]:
        from rollsim.render import render_pile

        render_pile(out / "final.vtu", out / "pile.png", color_by="height", title=f"{NAME} {case or ''}: "
                    f"angle {summary['angle_of_repose_deg']:.1f} deg, height {summary['pile_height'] * 1e3:.1f} mm")
    write_json(out / "summary.json", summary | {"scene": NAME, "case": case, "config": cfg})
    return summary


def _plot_profile(path, rep, case):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rollsim.output import atomic_path

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    ax.plot(rep.profile_r * 1e3, rep.profile_h * 1e3, "o-", ms=3, label="surface (max z + r per bin)")
    m = rep.fit_mask
    if np.isfinite(rep.slope):
        rr = rep.profile_r[m]
        ax.plot(rr * 1e3, (rep.intercept + rep.slope * rr) * 1e3, "r-", lw=2,
                label=f"fit 20-80 % of H: {rep.angle_deg:.1f}°")
    ax.set_xlabel("distance from the axis [mm]")
    ax.set_ylabel("height above the base [mm]")
    ax.set_title(f"{NAME} {case or ''}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def report(summary: dict) -> str:
    return (f"angle of repose {summary['angle_of_repose_deg']:.1f} deg (quadrants +- "
            f"{summary['quadrant_std_deg']:.1f}), height {summary['pile_height'] * 1e3:.1f} mm, base radius "
            f"{summary['pile_base_radius'] * 1e3:.1f} mm; {summary['n_in_pile']} in the pile, "
            f"{summary['n_removed']} removed; {summary['steps']} steps in {summary['wall_time_s']:.1f} s "
            f"({summary['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s)"
            + ("" if summary["settled"] else "; NOT settled within settle.max_time"))


if __name__ == "__main__":
    from rollsim.cli import scene_main

    sys.exit(scene_main(sys.modules[__name__]))
