"""A flat-bottomed silo discharging through a circular orifice: the mass flow rate against Beverloo's law
(Beverloo, Leniger & van de Velde 1961; Nedderman 1992, ch. 10),

    W_B = C rho_b sqrt(g) (D_o - k d)^(5/2),    C = 0.58, k = 1.5 for spheres,

rho_b the fill's bulk density, d the grains' diameter, D_o the orifice's.

What it shows: walls of three kinds (a floor annulus, a flush door disc that slides aside, a cylinder),
a lattice fill settled in place, then a door opened by ``move_wall`` and the passages gathered in
``loop``; the flow rate fitted by the built-in silo's own block (``rollsim.scenes.silo.flow_rate``: the
slope of the mass passed against time between 20 % and 70 % of the grains that pass).  At the defaults
(d 3 mm, D_o 6 d, a silo 2.7 D_o wide, about 2400 grains) a run takes about a minute.

    rollsim run examples/silo_beverloo.py --out out/silo
    rollsim sweep examples/silo_beverloo.py --grid silo.orifice=0.015,0.018,0.021 --seeds 3 --out out/silo-d
"""

import math

import numpy as np

import rollsim as rs
from rollsim.engine.flags import is_active
from rollsim.engine.materials import damping_from_restitution
from rollsim.params import Param
from rollsim.scenes.blocks import kinetic_energy_per_grain, lattice_fill, move_wall
from rollsim.scenes.silo import flow_rate

NAME = "silo-beverloo"
PARAMS = [
    Param("silo.orifice", 0.018, "m", "orifice diameter D_o", lo=0, lo_open=True, hi=1),
    Param("silo.radius", 0.024, "m", "the silo's inner radius", lo=0, lo_open=True, hi=1),
    Param("silo.fill_height", 0.05, "m", "the lattice fill's height before it settles", lo=0, lo_open=True, hi=1),
    Param("particles.radius", 0.0015, "m", "grain radius (uniform in r (1 +- 0.1))", lo=0, lo_open=True, hi=0.1),
    Param("contact.mu", 0.5, "-", "sliding friction (grains and walls)", lo=0, hi=10),
    Param("rolling.mu_r", 0.1, "-", "rolling friction (epsd, eta_r 0.3)", lo=0, lo_open=True, hi=1),
    Param("seed", 1, "-", "random seed (radii and the lattice's jitter)", kind=int, lo=0, hi=2**31 - 1),
    Param("time.t_end", 4.0, "s", "simulated time at most", lo=0, lo_open=True, hi=100),
]
RESULTS = ["beverloo_ratio", "mass_flow_rate", "beverloo_mass_flow_rate", "bulk_density"]
RHO, DOOR = 2500.0, 1  # grain density [kg/m^3]; the door's wall index


def build(cfg, threads=1):
    rng = np.random.default_rng(cfg["seed"])
    r0, rs_, r_o = cfg["particles.radius"], cfg["silo.radius"], cfg["silo.orifice"] / 2
    x = lattice_fill((-rs_, -rs_, 0.0), (rs_, rs_, cfg["silo.fill_height"]), 1.1 * r0, rng=rng)
    x = x[np.hypot(x[:, 0], x[:, 1]) < rs_ - 1.2 * r0]
    m0 = RHO * 4 / 3 * math.pi * r0**3
    b = rs.ModelBuilder(precision="float64")
    grain, wall = (b.add_material(rs.Material(n, RHO)) for n in ("grain", "wall"))
    for other, mstar in ((grain, m0 / 2), (wall, m0)):
        cn = damping_from_restitution(0.5, 1e4, mstar)
        b.set_contact(grain, other, rs.ContactParams(kn=1e4, kt=0.8e4, cn=cn, ct=0.5 * cn, mu=cfg["contact.mu"],
                                                     rolling=rs.Rolling("epsd", mu_r=cfg["rolling.mu_r"], eta_r=0.3)))
    b.add_disc((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), rs_ + 4 * r0, wall, inner_radius=r_o)  # the floor round the orifice
    b.add_disc((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), r_o + 2 * r0, wall, moving=True)  # the door, flush with it
    b.add_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), rs_, wall, length=1.2 * cfg["silo.fill_height"])
    b.set_domain((-rs_ - 8 * r0, -rs_ - 8 * r0, -0.03), (rs_ + 8 * r0, rs_ + 8 * r0, 1.3 * cfg["silo.fill_height"]))
    b.add_spheres(x, r0 * (1 + 0.1 * rng.uniform(-1, 1, len(x))), grain)
    model, state = b.finalize()
    return rs.Solver(model, state, dt=2.5e-5, gravity=(0.0, 0.0, -9.81), threads=threads)


def control(cfg, solver, loop):
    st, m = solver.state, solver.model
    x, r = st.particle_x.numpy().astype(float), m.radius_np
    if loop.setdefault("phase", "settle") == "settle":
        if solver.time > 0.15 and kinetic_energy_per_grain(solver, rotation=False) < 1e-8:
            top = float(np.percentile(x[:, 2] + r, 95))  # the fill's level (its few highest grains aside)
            mid = (x[:, 2] > 0.1 * top) & (x[:, 2] < 0.8 * top)
            loop["bulk_density"] = float(np.sum(m.mass_np[mid]) / (math.pi * cfg["silo.radius"] ** 2 * 0.7 * top))
            loop["open"], loop["passed"], loop["phase"] = solver.time, {}, "discharge"
            d = 2 * cfg["particles.radius"]
            move_wall(solver, loop, DOOR, velocity=(0.5, 0.0, 0.0),
                      window=(solver.time, solver.time + (cfg["silo.orifice"] + 2 * d) / 0.5))
        return False
    gone = (x[:, 2] + r < 0.0) | ~is_active(st.particle_flags.numpy())  # below the floor, or out of the domain
    for i in np.flatnonzero(gone):
        loop["passed"].setdefault(str(int(i)), solver.time)
    last = max(loop["passed"].values(), default=loop["open"])
    return len(loop["passed"]) >= 0.9 * len(x) or solver.time - max(last, loop["open"] + 0.1) > 0.2


def measure(cfg, solver, loop):
    m, d = solver.model, 2 * cfg["particles.radius"]
    ids = np.array([int(i) for i in loop.get("passed", {})], dtype=np.int64)
    times = np.array(list(loop.get("passed", {}).values()), dtype=float)
    w, _ = flow_rate(times, m.mass_np[ids] if len(ids) else np.zeros(0), (0.2, 0.7))
    w_b = 0.58 * loop.get("bulk_density", math.nan) * math.sqrt(9.81) * (cfg["silo.orifice"] - 1.5 * d) ** 2.5
    return {"mass_flow_rate": w, "beverloo_mass_flow_rate": w_b, "beverloo_ratio": w / w_b,
            "bulk_density": loop.get("bulk_density", math.nan), "n_passed": int(len(ids)),
            "n_grains": int(m.particle_count)}


def report(s):
    return (f"mass flow rate {s['mass_flow_rate'] * 1e3:.2f} g/s, Beverloo {s['beverloo_mass_flow_rate'] * 1e3:.2f} "
            f"g/s (ratio {s['beverloo_ratio']:.3f}); {s['n_passed']} of {s['n_grains']} grains passed")


if __name__ == "__main__":
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
