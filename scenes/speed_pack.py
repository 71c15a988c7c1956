"""The speed pack: the workload of ``rollsim bench speed`` and of the thread and bitwise tests.

A dense, settled pack of monodisperse spheres (r = 2 mm, 2500 kg/m^3) on a floor z = 0 in a box
periodic in x and y; linear spring-dashpot (k_n = 1e4 N/m, restitution 0.5), tangential history
(k_t = 2/7 k_n, mu = 0.5) and ``epsd`` rolling resistance (mu_r = 0.1, eta_r = 0.3); dt = 1e-5 s.  With
``law="hertz"`` the same pack with Hertz-Mindlin contacts (E = 1e7 Pa, nu = 0.3, e = 0.5, the same mu and
rolling resistance): the Hertz row of the benchmark.  A
1000-particle tile (0.05 m x 0.05 m) is settled once (``settled_tile``: cached in ``$ROLLSIM_CACHE``
or ~/.cache/rollsim) and tiled kx x ky (periodic, so the copies join seamlessly): N = any multiple of
1000.  ``build(x, k)`` makes the model and state.  A benchmark workload, not a case of ``rollsim run``
(it defines no ``run``, so ``rollsim list`` does not show it).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path

import numpy as np

from rollsim.engine.materials import ContactParams, HertzMindlin, Material, Rolling, damping_from_restitution
from rollsim.engine.builder import ModelBuilder
from rollsim.engine.solver import Solver

R, RHO, KN, E_REST, MU, MU_R, ETA_R, DT = 0.002, 2500.0, 1e4, 0.5, 0.5, 0.1, 0.3, 1e-5
TILE, TILE_N = 0.05, 1000
SKIN = 0.0004
E_HZ, NU_HZ = 1e7, 0.3  # the Hertz pack's Young's modulus [Pa] and Poisson's ratio
LAWS = ("linear", "hertz")


def _contact(rolling: bool):
    m = RHO * 4 / 3 * math.pi * R**3
    ro = Rolling("epsd", mu_r=MU_R, eta_r=ETA_R) if rolling else Rolling()
    pair = ContactParams(kn=KN, kt=2 / 7 * KN, cn=damping_from_restitution(E_REST, KN, m / 2), mu=MU, rolling=ro)
    wall = ContactParams(kn=KN, kt=2 / 7 * KN, cn=damping_from_restitution(E_REST, KN, m), mu=MU, rolling=ro)
    return pair, wall


UNUSED_MODELS = ("cdt", "viscous", "epsd", "paper")


def _unused_rolling(model: str):
    return {"cdt": Rolling("cdt", mu_r=MU_R), "viscous": Rolling("viscous", mu_r=MU_R, c_r=1e-6),
            "epsd": Rolling("epsd", mu_r=MU_R, eta_r=ETA_R), "paper": Rolling("paper", gamma=MU_R, c_r=1e-6)}[model]


def tiles(n: int) -> tuple[int, int]:
    """(kx, ky) tiles for n particles: kx ky = n / 1000, as square as possible (kx >= ky)."""
    m = n // TILE_N
    ky = max(d for d in range(1, math.isqrt(m) + 1) if m % d == 0)
    return m // ky, ky


def tile_grid(k):
    """(kx, ky) from k tiles per side, or from a (kx, ky) pair."""
    return (k, k) if isinstance(k, int) else tuple(k)


def build(x, k_tiles, rolling=True, precision="float64", all_models_compiled=False, device=None, cell_table="auto",
          law="linear", sort=True):
    """The pack as a model (``cell_table``: ``ModelBuilder.set_domain``'s; ``law``: one of ``LAWS``; ``sort``
    False: the particles stored in the order of ``x``, not in cell order).  ``all_models_compiled``: rolling off for every particle, but the law is
    built with all four rolling models behind the runtime switch (one extra material per model, each
    given one particle, then every particle set back to the rolling-free material): what a scene would
    pay if the kernels were not specialised to the models its pairs use."""
    # as LIGGGHTS: no quaternion, particles stored in spatial order (LIGGGHTS sorts its atoms by default)
    b = ModelBuilder(precision=precision, device=device, orientation=False, sort=sort)
    if law == "hertz":
        g = b.add_material(Material("grain", RHO, youngs_modulus=E_HZ, poisson_ratio=NU_HZ))
        f = b.add_material(Material("floor", RHO, youngs_modulus=E_HZ, poisson_ratio=NU_HZ))
        ro = Rolling("epsd", mu_r=MU_R, eta_r=ETA_R) if rolling else Rolling()
        pair = wall = HertzMindlin(restitution=E_REST, mu=MU, rolling=ro)  # m* per contact, the wall's m* = m
    elif law == "linear":
        g = b.add_material(Material("grain", RHO))
        f = b.add_material(Material("floor", RHO))
        pair, wall = _contact(rolling)
    else:
        raise ValueError(f"law = {law!r}: one of {LAWS}")
    b.set_contact(g, g, pair)
    b.set_contact(g, f, wall)
    b.add_plane((0, 0, 0), (0, 0, 1), f)
    kx, ky = tile_grid(k_tiles)
    b.set_domain((0, 0, -0.01), (TILE * kx, TILE * ky, float(x[:, 2].max()) + 0.02), periodic=(True, True, False),
                 cell_table=cell_table)
    if not all_models_compiled:
        b.add_spheres(x, R, g)
        return b.finalize()
    assert law == "linear", "the unused-terms pack is the linear one"
    extra = [b.add_material(Material(f"grain-{m}", RHO)) for m in UNUSED_MODELS]
    mats = [g, *extra]
    models = ["none", *UNUSED_MODELS]
    for i, a in enumerate(mats):
        for j, c in enumerate(mats[i:], start=i):
            b.set_contact(a, c, dataclasses.replace(pair, rolling=_unused_rolling(models[j])) if j else pair)
        b.set_contact(a, f, dataclasses.replace(wall, rolling=_unused_rolling(models[i])) if i else wall)
    b.add_spheres(x[: len(x) - len(extra)], R, g)
    for k, m in enumerate(extra):
        b.add_spheres(x[len(x) - len(extra) + k: len(x) - len(extra) + k + 1], R, m)
    model, state = b.finalize()
    assert model.law.rolling == tuple(sorted(UNUSED_MODELS)), model.law.rolling
    model.particle_material.assign(np.zeros(len(x), dtype=np.int32))  # every particle: the rolling-free grain
    return model, state


def _cache_dir() -> Path:
    return Path(os.environ.get("ROLLSIM_CACHE", Path.home() / ".cache" / "rollsim"))


def settled_tile(log=print) -> np.ndarray:
    """Positions of the settled 1000-particle periodic tile (computed once, then read from the cache)."""
    path = _cache_dir() / "speed-pack-v1.npz"
    if path.exists():
        return np.load(path)["x"]
    rng = np.random.default_rng(1)
    pitch = 2.1 * R
    g = np.arange(0.5 * pitch, TILE - 0.5 * pitch + 1e-12, pitch)
    layers = int(math.ceil(TILE_N / len(g) ** 2))
    gz = R * 1.05 + np.arange(layers) * pitch
    sites = np.stack(np.meshgrid(g, g, gz, indexing="ij"), -1).reshape(-1, 3)
    sites = sites[np.lexsort((sites[:, 0], sites[:, 1], sites[:, 2]))][:TILE_N]
    x = sites + rng.uniform(-0.02, 0.02, sites.shape) * R
    model, state = build(x, 1)
    solver = Solver(model, state, dt=DT)
    t0 = time.perf_counter()
    ke = math.inf
    while solver.time < 0.4 and not (solver.time > 0.1 and ke < 1e-9 * TILE_N):
        solver.run(steps=2000)
        v = state.particle_v.numpy()
        ke = 0.5 * float(np.sum(model.mass_np * np.einsum("ij,ij->i", v, v)))
    log(f"settled the {TILE_N}-particle tile: {solver.time:.2f} s simulated in {time.perf_counter() - t0:.0f} s, "
        f"kinetic energy {ke:.2e} J")
    x = state.particle_x.numpy().astype(float)
    x[:, :2] %= TILE
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, x=x)
    tmp.replace(path)
    return x


def tiled(x, k):
    kx, ky = tile_grid(k)
    off = np.array([(i * TILE, j * TILE, 0.0) for i in range(kx) for j in range(ky)])
    return (x[None, :, :] + off[:, None, :]).reshape(-1, 3)


