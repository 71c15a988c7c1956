"""Steady flow down an inclined chute: a layer of grains on a rough bed, periodic along and across the
slope, and its velocity profile against Bagnold's (Silbert et al. 2001, Phys. Rev. E 64, 051302; GDR
MiDi 2004, Eur. Phys. J. E 14, 341).

What it shows: a periodic domain (``set_domain(periodic=...)``), a rough bed of fixed spheres, gravity
tilted by the chute's angle theta instead of a tilted floor, and a profile gathered in ``loop`` once the
flow is steady.  In steady, dense flow the shear stress grows linearly with depth and the inertial
number is constant through the layer (Bagnold scaling), so the velocity down the slope at height z
above the bed of a layer h thick is

    u(z) = u_s [1 - (1 - z / h)^(3/2)]

The summary gives the profile's least-squares fit to that form (its amplitude u_s, the RMS misfit
relative to u_s: bagnold_misfit, and the exponent that fits best), and whether the flow was steady
(the surface speed in the sampling window's two halves within 10 %).  At the defaults (theta 26 deg, a
layer of 20 d on a bed of fixed spheres, 1100 grains) a run takes about half a minute.  (Thinner layers,
near where the flow stops, shear almost linearly: at 7 d and 30 deg the best exponent is 0.8.)

    rollsim run examples/chute_bagnold.py --out out/chute
    rollsim sweep examples/chute_bagnold.py --grid chute.angle=25,26,27 --out out/chute-angle
"""

import math

import numpy as np

import rollsim as rs
from rollsim.engine.flags import is_moving
from rollsim.engine.materials import damping_from_restitution
from rollsim.params import Param
from rollsim.scenes.blocks import lattice_fill

NAME = "chute-bagnold"
PARAMS = [
    Param("chute.angle", 26.0, "deg", "the chute's inclination theta", lo=0, hi=60),
    Param("chute.height", 0.16, "m", "the lattice fill's height above the bed before it flows", lo=0, lo_open=True),
    Param("contact.mu", 0.5, "-", "sliding friction (grains and bed)", lo=0, hi=10),
    Param("rolling.mu_r", 0.05, "-", "rolling friction (epsd, eta_r 0.3)", lo=0, lo_open=True, hi=1),
    Param("seed", 1, "-", "random seed (radii, the bed and the lattice's jitter)", kind=int, lo=0, hi=2**31 - 1),
    Param("time.t_end", 4.0, "s", "simulated time (the profile is averaged over its last half)", lo=0,
          lo_open=True, hi=100),
    Param("output.check_interval", 0.02, "s", "simulated time between samples of the profile", lo=0, lo_open=True),
]
RESULTS = ["bagnold_misfit", "surface_speed", "layer_height", "bagnold_exponent"]
R0, RHO, LX, LY = 0.002, 2500.0, 0.04, 0.02


def build(cfg, threads=1):
    rng = np.random.default_rng(cfg["seed"])
    b = rs.ModelBuilder(precision="float64")
    grain = b.add_material(rs.Material("grain", RHO))
    m0 = RHO * 4 / 3 * math.pi * R0**3
    cn = damping_from_restitution(0.5, 1e4, m0 / 2)
    b.set_contact(grain, grain, rs.ContactParams(kn=1e4, kt=0.8e4, cn=cn, ct=0.5 * cn, mu=cfg["contact.mu"],
                                                 rolling=rs.Rolling("epsd", mu_r=cfg["rolling.mu_r"], eta_r=0.3)))
    gx, gy = np.meshgrid(np.arange(R0, LX, 2 * R0), np.arange(R0, LY, 2 * R0), indexing="ij")
    bed = np.column_stack([gx.ravel(), gy.ravel(), rng.uniform(-R0, R0, gx.size)])  # a bumpy touching monolayer
    x = lattice_fill((0.0, 0.0, 2 * R0), (LX, LY, cfg["chute.height"]), 1.1 * R0, rng=rng)
    b.set_domain((0.0, 0.0, -3 * R0), (LX, LY, 3 * cfg["chute.height"]), periodic=(True, True, False))
    b.add_spheres(bed, np.full(len(bed), R0), grain, fixed=True)
    b.add_spheres(x, R0 * (1 + 0.1 * rng.uniform(-1, 1, len(x))), grain)
    model, state = b.finalize()
    th = math.radians(cfg["chute.angle"])
    return rs.Solver(model, state, dt=2e-5, gravity=(9.81 * math.sin(th), 0.0, -9.81 * math.cos(th)), threads=threads)


def control(cfg, solver, loop):
    """Over the last half of the run, the moving grains' mean speed down the slope in layers 1 d thick."""
    if solver.time < cfg["time.t_end"] / 2:
        return False
    mov = is_moving(solver.state.particle_flags.numpy())
    x, v = solver.state.particle_x.numpy()[mov], solver.state.particle_v.numpy()[mov]
    edges = np.arange(R0, 3 * cfg["chute.height"], 2 * R0)  # from the bed's mean top
    k = np.digitize(x[:, 2], edges) - 1
    loop.setdefault("u", []).append([float(v[k == j, 0].mean()) if np.any(k == j) else None for j in range(len(edges))])
    loop.setdefault("n", []).append([int(np.sum(k == j)) for j in range(len(edges))])
    loop["edges"] = edges.tolist()
    return False


def fit(z, u, h, p=1.5):
    shape = 1 - (1 - z / h) ** p
    u_s = float(np.sum(u * shape) / np.sum(shape**2))
    return u_s, float(np.sqrt(np.mean((u - u_s * shape) ** 2)))


def measure(cfg, solver, loop):
    edges = np.array(loop["edges"])
    n = np.array(loop["n"], float).mean(axis=0)
    u = np.array([[np.nan if a is None else a for a in row] for row in loop["u"]], float)
    top = int(np.flatnonzero(n >= 0.5 * n.max()).max())  # the layer: bins at least half as full as the fullest
    z, h = 0.5 * (edges[:-1] + edges[1:])[: top + 1] - R0, float(edges[top + 1] - R0)
    um = np.nanmean(u, axis=0)[: top + 1]
    halves = [fit(z, np.nanmean(part, axis=0)[: top + 1], h)[0] for part in np.array_split(u, 2)]
    u_s, rms = fit(z, um, h)
    grid = np.linspace(0.8, 2.5, 69)  # the exponent that fits best (Bagnold: 3/2)
    best = float(grid[int(np.argmin([fit(z, um, h, p)[1] for p in grid]))])
    return {"surface_speed": u_s, "layer_height": h, "bagnold_misfit": rms / u_s, "bagnold_exponent": best,
            "steady": bool(abs(halves[1] - halves[0]) <= 0.1 * u_s), "speed_halves": halves,
            "samples": len(loop["u"]), "profile_z": z.tolist(), "profile_u": um.tolist()}


def report(s):
    return (f"layer {s['layer_height'] * 1e3:.1f} mm, surface speed {s['surface_speed']:.3f} m/s "
            f"({'steady' if s['steady'] else 'NOT steady'}); Bagnold's profile fits to {100 * s['bagnold_misfit']:.1f} % "
            f"of it (best exponent {s['bagnold_exponent']:.2f}, Bagnold 1.5)")


if __name__ == "__main__":
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
