"""What each contact-law feature costs: the force + integration kernels on N independent balls
rolling on a plate (one wall contact each, no particle pairs), one law per run, measured side by
side and interleaved (the machine is shared and noisy), median of the repeats.

    python bench/contact_law_cost.py [--n 100000] [--steps 200] [--repeats 5]

A law without rolling resistance compiles no rolling code (wp.static), so 'none' vs 'epsd' is
the price of the feature; 'all four, pair uses none' compiles every rolling model behind a runtime
switch while the pairs use none: the price of a runtime branch instead of compile-time selection.
"""

import argparse
import statistics
import time

import numpy as np
import warp as wp

import rollsim as rs
from rollsim.kernels.forces import launch_step

R = 0.002


def build(rolling_by_material, n, precision="float64"):
    b = rs.ModelBuilder(precision=precision, particle_pairs=False)
    floor = b.add_material(rs.Material("floor", 2500.0))
    mats = []
    for k, roll in enumerate(rolling_by_material):
        m = b.add_material(rs.Material(f"m{k}", 2500.0))
        b.set_contact(m, floor, rs.ContactParams(kn=1e4, kt=2857.0, cn=0.3, ct=0.1, mu=0.5, rolling=roll))
        mats.append(m)
    b.add_plane((0, 0, 0), (0, 0, 1), floor)
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.full(n, R * 0.999)])
    v = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n), np.zeros(n)])
    w = rng.uniform(-50, 50, (n, 3))
    per = n // len(mats)
    for k, m in enumerate(mats):
        sl = slice(k * per, (k + 1) * per if k < len(mats) - 1 else n)
        b.add_spheres(x[sl], R, m, v=v[sl], omega=w[sl])
    model, state = b.finalize()
    return model, state


def time_steps(model, state, steps, dt=1e-5):
    law = model.law
    g = model.vec3(0.0, 0.0, -9.81)
    launch_step(law, model, state, g, dt)  # warm-up (compile/load)
    wp.synchronize()
    t = time.perf_counter()
    for _ in range(steps):
        launch_step(law, model, state, g, dt)  # forces and integration: one fused kernel without pairs
    wp.synchronize()
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--precision", default="float64")
    a = ap.parse_args()
    none = rs.Rolling()
    variants = {
        "no friction, no rolling": (None, [none]),
        "tangential, rolling none": ("t", [none]),
        "tangential + cdt": ("t", [rs.Rolling("cdt", mu_r=0.1)]),
        "tangential + epsd": ("t", [rs.Rolling("epsd", mu_r=0.1, eta_r=0.3)]),
        "tangential + paper": ("t", [rs.Rolling("paper", gamma=0.1, c_r=1e-6, zeta_r=3.0)]),
        "all four compiled, pairs use none": ("t", [none, rs.Rolling("cdt", mu_r=0.1),
                                                    rs.Rolling("epsd", mu_r=0.1, eta_r=0.3),
                                                    rs.Rolling("paper", gamma=0.1, c_r=1e-6),
                                                    rs.Rolling("viscous", mu_r=0.1, c_r=1e-6)]),
    }
    built = {}
    for name, (tang, rolls) in variants.items():
        model, state = build(rolls, a.n, a.precision)
        if name.startswith("all four"):
            # every particle uses the "none" material (index 1) while all four models are compiled in
            model.particle_material.assign(np.full(a.n, 1, dtype=np.int32))
        if tang is None:
            b = rs.ModelBuilder(precision=a.precision, particle_pairs=False)
            floor = b.add_material(rs.Material("floor", 2500.0))
            m = b.add_material(rs.Material("m", 2500.0))
            b.set_contact(m, floor, rs.ContactParams(kn=1e4, cn=0.3))
            b.add_plane((0, 0, 0), (0, 0, 1), floor)
            rng = np.random.default_rng(1)
            b.add_spheres(np.column_stack([rng.uniform(-1, 1, a.n), rng.uniform(-1, 1, a.n),
                                           np.full(a.n, R * 0.999)]), R, m)
            model, state = b.finalize()
        built[name] = (model, state)
    times = {k: [] for k in built}
    for _ in range(a.repeats):
        for name, (model, state) in built.items():
            times[name].append(time_steps(model, state, a.steps))
    base = statistics.median(times["tangential, rolling none"])
    print(f"N = {a.n} balls, {a.steps} steps, {a.precision}, median of {a.repeats} interleaved repeats")
    print(f"{'law':36s} {'law tuple':44s} {'M particle-steps/s':>18s} {'time / (tangential, none)':>26s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        law = built[name][0].law
        desc = f"tang={law.tangential} rolling={law.rolling}"
        print(f"{name:36s} {desc:44s} {a.n * a.steps / med / 1e6:18.2f} {med / base:26.3f}")


if __name__ == "__main__":
    main()
