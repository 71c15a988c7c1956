"""A closed rotating drum with glass end walls: the dynamic angle of the free surface as a camera sees it
through the glass (the wall view) and away from the ends (the bulk view).

What it shows: walls that spin from the start (a cylinder and two discs about y), samples gathered in
``loop`` by ``control`` once the flow is steady, and the drum's estimator (``rollsim.measure.drum_surface``: each
bin's highest grain over |x| < R/2, the profile averaged over the samples, then a line fit).  The end
walls hold the grains near them back, so the surface at the glass stands steeper than in the bulk: the
built-in ``drum --case closed`` (R 40 mm, L 40 mm, 1260 grains, 10 rpm) reads its wall view 4.1-4.4 deg
above its bulk view (``docs/bench/drum-estimators.md``).  This drum is smaller (R 30 mm, L 24 mm, about
330 grains, 20 rpm: a few seconds a revolution's worth); summary: wall_angle_deg, bulk_angle_deg and
their difference, wall_minus_bulk_deg.

    rollsim run examples/closed_drum.py --out out/closed-drum
    rollsim sweep examples/closed_drum.py --seeds 6 --set output.render=false --out out/closed-drum-ensemble
"""

import math

import numpy as np

import rollsim as rs
from rollsim.measure.drum_surface import surface_angle, surface_profile
from rollsim.engine.materials import damping_from_restitution
from rollsim.params import Param
from rollsim.scenes.blocks import lattice_fill

NAME = "closed-drum"
PARAMS = [
    Param("drum.radius", 0.03, "m", "inner radius R", lo=0, lo_open=True, hi=1),
    Param("drum.length", 0.024, "m", "inner length L between the glass ends", lo=0, lo_open=True, hi=1),
    Param("drum.fill", 0.35, "-", "the grains' volume over the drum's at packing 0.6", lo=0, lo_open=True, hi=0.6),
    Param("drum.rpm", 20.0, "1/min", "rotation speed", lo=0, lo_open=True, hi=300),
    Param("drum.warmup", 1.0, "-", "revolutions before the samples (the flow becomes steady)", lo=0, hi=100),
    Param("drum.view_depth", 0.004, "m", "the wall view: grain centres this near the front glass", lo=0, lo_open=True),
    Param("drum.bulk_margin", 0.006, "m", "the bulk view: centres at least this far from both ends", lo=0),
    Param("ends.mu", 0.3, "-", "friction of the grains on the glass ends", lo=0, hi=10),
    Param("contact.mu", 0.5, "-", "friction between grains and on the mantle", lo=0, hi=10),
    Param("rolling.mu_r", 0.1, "-", "rolling friction (epsd, eta_r 0.3) everywhere", lo=0, lo_open=True, hi=1),
    Param("seed", 1, "-", "random seed (radii and the lattice's jitter)", kind=int, lo=0, hi=2**31 - 1),
    Param("time.t_end", 6.0, "s", "simulated time (20 rpm: two revolutions)", lo=0, lo_open=True, hi=1000),
    Param("output.check_interval", 0.05, "s", "simulated time between samples of the surface", lo=0, lo_open=True),
]
RESULTS = ["wall_angle_deg", "bulk_angle_deg", "wall_minus_bulk_deg"]
R0, RHO = 0.002, 2500.0


def build(cfg, threads=1):
    rng = np.random.default_rng(cfg["seed"])
    big_r, length = cfg["drum.radius"], cfg["drum.length"]
    n = int(cfg["drum.fill"] * 0.6 * math.pi * big_r**2 * length / (4 / 3 * math.pi * R0**3))
    x = lattice_fill((-big_r, 0.0, -big_r), (big_r, length, big_r), 1.1 * R0, rng=rng)
    x = x[np.hypot(x[:, 0], x[:, 2]) < big_r - 1.2 * R0][:n]
    m0 = RHO * 4 / 3 * math.pi * R0**3
    b = rs.ModelBuilder(precision="float64")
    grain, mantle, glass = (b.add_material(rs.Material(k, RHO)) for k in ("grain", "mantle", "glass"))
    for other, mstar, mu in ((grain, m0 / 2, cfg["contact.mu"]), (mantle, m0, cfg["contact.mu"]),
                             (glass, m0, cfg["ends.mu"])):
        cn = damping_from_restitution(0.5, 1e4, mstar)
        b.set_contact(grain, other, rs.ContactParams(kn=1e4, kt=0.8e4, cn=cn, ct=0.5 * cn, mu=mu,
                                                     rolling=rs.Rolling("epsd", mu_r=cfg["rolling.mu_r"], eta_r=0.3)))
    spin = cfg["drum.rpm"] * 2 * math.pi / 60
    b.add_cylinder((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), big_r, mantle, length=length, spin=spin)
    for y in (0.0, length):  # the glass ends turn with the mantle
        b.add_disc((0.0, y, 0.0), (0.0, 1.0, 0.0), big_r, glass, spin=spin)
    pad = 2 * R0
    b.set_domain((-big_r - pad, -pad, -big_r - pad), (big_r + pad, length + pad, big_r + pad))
    b.add_spheres(x, R0 * (1 + 0.1 * rng.uniform(-1, 1, len(x))), grain)
    model, state = b.finalize()
    return rs.Solver(model, state, dt=4e-5, gravity=(0.0, 0.0, -9.81), threads=threads)


def views(cfg, x):
    y, m = x[:, 1], cfg["drum.bulk_margin"]
    return {"wall": y < cfg["drum.view_depth"], "bulk": (y >= m) & (y <= cfg["drum.length"] - m)}


def control(cfg, solver, loop):
    """After the warm-up, each view's surface profile (bins of 1.5 d over |x| < R / 2) once a check."""
    if solver.time < cfg["drum.warmup"] * 60 / cfg["drum.rpm"]:
        return False
    x, r = solver.state.particle_x.numpy().astype(float), solver.model.radius_np
    for view, sel in views(cfg, x).items():
        c, z = surface_profile(x[sel], r[sel], cfg["drum.radius"], 1.5 * 2 * R0)
        loop.setdefault(view, []).append([c.tolist(), [None if not np.isfinite(v) else float(v) for v in z]])
    return False


def measure(cfg, solver, loop):
    out = {}
    for view in ("wall", "bulk"):
        profiles = [(np.array(c), np.array([np.nan if v is None else v for v in z])) for c, z in loop.get(view, [])]
        out[f"{view}_angle_deg"] = surface_angle(profiles)[0] if profiles else math.nan
    out["wall_minus_bulk_deg"] = out["wall_angle_deg"] - out["bulk_angle_deg"]
    out["samples"] = len(loop.get("wall", []))
    out["n_grains"] = int(solver.model.particle_count)
    return out


def report(s):
    return (f"wall view {s['wall_angle_deg']:.2f} deg, bulk {s['bulk_angle_deg']:.2f} deg (wall - bulk "
            f"{s['wall_minus_bulk_deg']:+.2f}); {s['samples']} samples, {s['n_grains']} grains")


if __name__ == "__main__":
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
