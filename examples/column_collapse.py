"""An axisymmetric granular column collapse: a tube filled with grains, lifted; the deposit's runout and
height against the aspect-ratio scalings of Lube, Huppert, Sparks & Hallworth 2004 (J. Fluid Mech. 508).

What it shows: a stage-form scene file with phases kept in ``loop`` (settle in the tube, lift it, let
the heap come to rest), a wall moved by ``move_wall`` (so a resumed run lifts it too), and a built-in
measurement (``rollsim.measure.repose.angle_of_repose``: the deposit's footprint and height).  With a = h_i / r_i
the settled fill's aspect ratio, Lube et al.'s fits over sand, rice, sugar and salt are

    (r_inf - r_i) / r_i = 1.24 a (a < 1.7), 1.6 a^(1/2) beyond;   h_inf / r_i = a (a < 0.74), 0.88 a^(1/6)

Their data scatter about these fits by some 10-20 %; the summary gives runout_ratio / lube_runout_ratio
and final_height_ratio / lube_height_ratio.  At the defaults (a tube of 10 grain diameters, 500 grains,
a near 1.5) the run takes about ten seconds.

    rollsim run examples/column_collapse.py --out out/collapse
    rollsim sweep examples/column_collapse.py --grid column.fill_height=0.04,0.07,0.1 --seeds 3 --out out/collapse-a
"""

import math

import numpy as np

import rollsim as rs
from rollsim.engine.materials import damping_from_restitution
from rollsim.params import Param
from rollsim.measure.repose import angle_of_repose
from rollsim.scenes.blocks import kinetic_energy_per_grain, lattice_fill, move_wall
from rollsim.scenes.pile.protocols import lube_scalings

NAME = "column-collapse"
PARAMS = [
    Param("column.radius", 0.02, "m", "the tube's inner radius r_i", lo=0, lo_open=True, hi=1),
    Param("column.fill_height", 0.07, "m", "the lattice fill's height before it settles", lo=0, lo_open=True, hi=1),
    Param("column.lift_speed", 1.0, "m/s", "the tube's lifting speed", lo=0, lo_open=True, hi=100),
    Param("particles.radius", 0.002, "m", "mean grain radius (uniform in r (1 +- 0.1))", lo=0, lo_open=True, hi=0.1),
    Param("contact.mu", 0.5, "-", "sliding friction (grains, floor and tube)", lo=0, hi=10),
    Param("rolling.mu_r", 0.1, "-", "rolling friction (epsd, eta_r 0.3)", lo=0, lo_open=True, hi=1),
    Param("settle.ke", 1e-9, "J", "a phase ends when the kinetic energy per grain is below this", lo=0, lo_open=True),
    Param("seed", 1, "-", "random seed (radii and the lattice's jitter)", kind=int, lo=0, hi=2**31 - 1),
    Param("time.t_end", 3.0, "s", "simulated time at most", lo=0, lo_open=True, hi=100),
]
RESULTS = ["runout_ratio", "final_height_ratio", "aspect_ratio", "runout_vs_lube", "height_vs_lube"]


def build(cfg, threads=1):
    rng = np.random.default_rng(cfg["seed"])
    r0, ri = cfg["particles.radius"], cfg["column.radius"]
    x = lattice_fill((-ri, -ri, 0.0), (ri, ri, cfg["column.fill_height"]), 1.1 * r0, rng=rng)
    x = x[np.hypot(x[:, 0], x[:, 1]) < ri - 1.15 * r0]
    radii = r0 * (1 + 0.1 * rng.uniform(-1, 1, len(x)))
    m0 = 2500.0 * 4 / 3 * math.pi * r0**3
    b = rs.ModelBuilder(precision="float64")
    grain, wall = (b.add_material(rs.Material(n, 2500.0)) for n in ("grain", "wall"))
    rolling = rs.Rolling(model="epsd", mu_r=cfg["rolling.mu_r"], eta_r=0.3)
    for other, mstar in ((grain, m0 / 2), (wall, m0)):
        cn = damping_from_restitution(0.5, 1e4, mstar)
        b.set_contact(grain, other, rs.ContactParams(kn=1e4, kt=0.8e4, cn=cn, ct=0.5 * cn, mu=cfg["contact.mu"],
                                                     rolling=rolling))
    b.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), wall)
    b.add_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), ri, wall, length=1.5 * cfg["column.fill_height"], moving=True)
    span = ri * (2 + 3.2 * math.sqrt(cfg["column.fill_height"] / ri))  # past the runout Lube et al. would give
    b.set_domain((-span, -span, -4 * r0), (span, span, 2 * cfg["column.fill_height"]))
    b.add_spheres(x, radii, grain)
    model, state = b.finalize()
    return rs.Solver(model, state, dt=4e-5, gravity=(0.0, 0.0, -9.81), threads=threads)


def fill_height(solver, ri):
    """The settled fill's height: the mean top of the grains within r_i / 2 of the axis that no grain
    above covers (the topmost grain of each 1-diameter column cell)."""
    x, r = solver.state.particle_x.numpy().astype(float), solver.model.radius_np
    near = np.hypot(x[:, 0], x[:, 1]) < ri / 2
    d = 2 * float(r.mean())
    cells = {}
    for (px, py, pz), top in zip(x[near], x[near, 2] + r[near]):
        key = (int(px // d), int(py // d))
        cells[key] = max(cells.get(key, 0.0), top)
    return float(np.mean(list(cells.values())))


def control(cfg, solver, loop):
    phase = loop.setdefault("phase", "settle")
    # translation only: a lone grain spinning about the vertical keeps its spin (no twisting resistance)
    calm = kinetic_energy_per_grain(solver, rotation=False) < cfg["settle.ke"] and solver.time > 0.1
    if phase == "settle" and calm:
        loop["h_i"] = fill_height(solver, cfg["column.radius"])
        move_wall(solver, loop, 1, velocity=(0.0, 0.0, cfg["column.lift_speed"]),
                  window=(solver.time, solver.time + 2 * cfg["column.fill_height"] / cfg["column.lift_speed"]))
        loop["phase"], loop["lift_end"] = "collapse", solver.time + 2 * cfg["column.fill_height"] / cfg["column.lift_speed"]
    elif phase == "collapse" and calm and solver.time > loop["lift_end"] + 0.05:
        loop["phase"] = "done"
        return True
    return False


def measure(cfg, solver, loop):
    x, r = solver.state.particle_x.numpy().astype(float), solver.model.radius_np
    rep = angle_of_repose(x, r, z0=0.0)
    ri, hi = cfg["column.radius"], loop.get("h_i", math.nan)
    a = hi / ri
    lube_runout, lube_height = lube_scalings(a)
    runout, height = (rep.footprint_radius - ri) / ri, rep.height / ri
    return {"aspect_ratio": a, "fill_height": hi, "runout_ratio": runout, "final_height_ratio": height,
            "lube_runout_ratio": lube_runout, "lube_height_ratio": lube_height,
            "runout_vs_lube": runout / lube_runout, "height_vs_lube": height / lube_height,
            "collapsed": loop.get("phase") == "done", "n_grains": int(len(x))}


def report(s):
    return (f"a = {s['aspect_ratio']:.2f}: runout {s['runout_ratio']:.2f} (Lube {s['lube_runout_ratio']:.2f}), height "
            f"{s['final_height_ratio']:.2f} r_i (Lube {s['lube_height_ratio']:.2f}); {s['n_grains']} grains, "
            f"{'at rest' if s['collapsed'] else 'NOT at rest by time.t_end'}")


if __name__ == "__main__":
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
