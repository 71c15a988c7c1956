"""Stability limit of the explicit time step, from the stiffest mode of the configured pairs.

For a linear oscillator of stiffness k, damping c and mass m the symplectic Euler
scheme is stable for

    dt < (2 / w0) (sqrt(1 + z^2) - z),   w0 = sqrt(k / m),  z = c / (2 sqrt(k m))

(and dt < 2 m / c for a pure damper, the k -> 0 limit); see
``shared/reference/verification.md`` 1.1 and 2.6.  Modes checked for every material
pair that can touch, using the smallest particle of each material:

* normal:      k_n, c_n on the reduced mass m* = (1/m_i + 1/m_j)^-1;
* tangential:  k_t, c_t on the tangential stick mass (1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j)^-1
               (solid sphere on a wall: 2m/7, i.e. w_t = sqrt(3.5 k_t / m), stiffer than the
               normal mode when k_t = k_n);
* rolling:     k_r, c_r on the rotational inertia (1/I_i + 1/I_j)^-1, the conservative
               single-DOF bound 2 sqrt(I/k_r) (spin about the centre).  epsd: k_r = kr_coef k_n R*^2
               (2.25 mu_r^2 by default), c_r = eta_r 2 sqrt(I_r k_r); paper: k_r = gamma k_n d R* evaluated at
               d = 0.1 R* (an upper bound for overlaps a linear DEM run accepts), c_r absolute;
               viscous: the pure damper c_r.

A Hertz-Mindlin pair (``materials.HertzMindlin``) stiffens as it loads: its modes are evaluated at the
largest overlap the run can reach, that of an elastic impact at ``impact_speed``,
d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), with the tangent stiffnesses there, S_n = 2 E* sqrt(R* d_max)
and S_t = 8 G* sqrt(R* d_max), and Tsuji's damping c = -2 sqrt(5/6) beta sqrt(S m*) (the rolling springs
from the secant k_n = (4/3) E* sqrt(R* d_max)).  ``impact_speed`` defaults to the larger of the fastest
initial particle and a fall through the domain's height, sqrt(2 g H).  For comparison the limit also
gives each such material's Rayleigh time T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (smallest
particle; ``Material.rayleigh_time``), the step EDEM users size as 20-40 % of T_R.
"""

from __future__ import annotations

import dataclasses
import math

from .materials import HertzMindlin, RollingModel

PAPER_OVERLAP_BOUND = 0.1  # d / R* used to bound the paper model's overlap-dependent rolling stiffness


def damped_limit(k: float, c: float, m: float) -> float:
    """Largest stable symplectic-Euler step of m x'' + c x' + k x = 0."""
    if m <= 0 or not math.isfinite(m):
        return math.inf
    if k > 0:
        w0 = math.sqrt(k / m)
        z = c / (2.0 * math.sqrt(k * m))
        return (2.0 / w0) * (math.sqrt(1.0 + z * z) - z)
    if c > 0:
        return 2.0 * m / c
    return math.inf


@dataclasses.dataclass
class StabilityLimit:
    dt: float  # the limit [s]
    mode: str  # which mode sets it
    modes: dict  # "pair/mode" -> limit [s]
    rayleigh: dict = dataclasses.field(default_factory=dict)  # material -> Rayleigh time [s] (E and nu given)
    hertz_overlap: dict = dataclasses.field(default_factory=dict)  # Hertz pair -> (d_max [m], impact speed [m/s])


def _inv(x):
    return 0.0 if not math.isfinite(x) else 1.0 / x


def stability_limit(model, impact_speed: float | None = None, state=None) -> StabilityLimit:
    """The limit of the model's stiffest mode (module docstring); ``impact_speed`` [m/s]: the fastest
    approach a Hertz-Mindlin contact must stay stable at (the default: see the module docstring)."""
    modes = {}
    rayleigh, hertz_overlap = {}, {}
    mats = model.materials
    smallest = {}
    for m in sorted(set(model.material_np.tolist())):
        sel = model.material_np == m
        k = int(model.radius_np[sel].argmin())
        r = float(model.radius_np[sel][k])
        mass = float(model.mass_np[sel][k])
        smallest[m] = (r, mass, 0.4 * mass * r * r)
    pairs = []
    if model.law.pairs:
        pairs += [(a, b, False) for a in smallest for b in smallest if a <= b]
    pairs += [(a, int(wm), True) for a in smallest for wm in sorted(set(model.wall_material_np.tolist()))]
    law = model.law
    for a, b, wall in pairs:
        ri, mi, ii = smallest[a]
        if wall:
            rj, mj, ij = 0.0, math.inf, math.inf
        else:
            rj, mj, ij = smallest[b]
        c = model.contacts[(a, b)]
        name = f"{mats[a].name}-{mats[b].name}"
        mstar = 1.0 / (_inv(mi) + _inv(mj))
        rstar = ri if wall else ri * rj / (ri + rj)
        if isinstance(c, HertzMindlin):
            e_star, g_star = c.moduli(mats[a], mats[b])
            v = impact_speed if impact_speed is not None else default_impact_speed(model, state)
            d_max = c.max_overlap(e_star, rstar, mstar, max(v, 1e-6))
            hertz_overlap[name] = (d_max, v)
            kn, kt, k_sec = c.stiffness_at(e_star, g_star, rstar, d_max)
            damp = -2.0 * math.sqrt(5.0 / 6.0) * c.beta
            cn, ct = damp * math.sqrt(kn * mstar), damp * math.sqrt(kt * mstar)
            kr = _hertz_rolling_stiffness(c, e_star, g_star, k_sec, rstar, d_max)
            for m, r in ((mats[a], ri), (mats[b], rj)):
                if r > 0 and m.youngs_modulus is not None and m.poisson_ratio is not None and m.name not in rayleigh:
                    rayleigh[m.name] = m.rayleigh_time(r)
        else:
            kn, kt, cn, ct = c.kn, c.kt, c.cn, c.ct
            kr = c.rolling_stiffness(rstar, PAPER_OVERLAP_BOUND)
        modes[f"{name}/normal"] = damped_limit(kn, cn, mstar)
        if law.tangential and c.tangential:
            inv_t = _inv(mi) + _inv(mj) + ri * ri * _inv(ii) + (0.0 if wall else rj * rj * _inv(ij))
            modes[f"{name}/tangential"] = damped_limit(kt, ct, 1.0 / inv_t)
        ro = c.rolling
        i_eff = 1.0 / (_inv(ii) + _inv(ij))
        if ro.model == RollingModel.EPSD:
            i_r = 1.0 / (1.0 / (ii + mi * ri * ri) + (0.0 if wall else 1.0 / (ij + mj * rj * rj)))
            modes[f"{name}/rolling"] = damped_limit(kr, ro.eta_r * 2.0 * math.sqrt(i_r * kr), i_eff)
        elif ro.model == RollingModel.PAPER:
            modes[f"{name}/rolling"] = damped_limit(kr, ro.c_r, i_eff)
        elif ro.model == RollingModel.VISCOUS:
            modes[f"{name}/rolling"] = damped_limit(0.0, ro.c_r, i_eff)
    mode = min(modes, key=modes.get)
    return StabilityLimit(dt=modes[mode], mode=mode, modes=modes, rayleigh=rayleigh, hertz_overlap=hertz_overlap)


def _hertz_rolling_stiffness(c: HertzMindlin, e_star, g_star, k_sec, rstar, d) -> float:
    """The host twin of the kernels' rolling stiffness on a Hertz pair, at the overlap d."""
    ro = c.rolling
    if ro.model == RollingModel.EPSD:
        return c.kr_coef(e_star, g_star) * k_sec * rstar**2
    if ro.model == RollingModel.PAPER:
        return ro.gamma * k_sec * d * rstar
    return 0.0


def default_impact_speed(model, state=None) -> float:
    """The fastest initial particle (of ``state``) or a fall through the domain's height, sqrt(2 g H) with
    g = 9.81 m/s^2, whichever is larger (a fall of 1 m/s where the domain is unbounded), plus the fastest
    wall surface a particle can meet (``walls.py``: |V| + |Omega| times the wall's largest radius, a
    plane's within the domain), which a grain at rest meets at that speed."""
    import numpy as np

    h = float(model.grid.hi_np[2] - model.grid.lo_np[2])
    fall = math.sqrt(2.0 * 9.81 * h) if math.isfinite(h) and h < 1e3 else 1.0
    fastest = 0.0
    if state is not None:
        v = state.particle_v.numpy().astype(float)
        if len(v):
            fastest = float(np.nanmax(np.linalg.norm(v, axis=1)))
    return max(fall, fastest) + wall_speed(model)


def wall_speed(model) -> float:
    """The fastest surface speed of the model's walls, |V| + |Omega| rho_max (0 for fixed walls; a plane's
    rho_max: the domain's half diagonal)."""
    import numpy as np

    from .walls import KIND_PLANE, OPEN

    fastest = 0.0
    span = model.grid.hi_np - model.grid.lo_np
    half_diag = 0.5 * float(np.linalg.norm(span)) if np.all(np.isfinite(span)) else 1.0
    for w in model.walls:
        if w.kind == KIND_PLANE:
            rho = half_diag
        else:
            ends = [lam for lam in w.extent if abs(lam) < OPEN]
            rho = max([w.r0 + lam * w.sin_a for lam in ends] + [w.r0])
        fastest = max(fastest, float(np.linalg.norm(w.velocity)) + abs(w.spin) * rho)
    return fastest


def at_step(model, dt: float, limit) -> tuple[dict, dict] | None:
    """The model's contacts with the ``exact`` pairs' damping set for time step ``dt``: (the particle pairs'
    table, the walls' table), keyed as ``Model.contacts``; None when no pair asks.  A linear pair's c_n from
    ``discrete_damping`` at h = sqrt(k_n / m*) dt (m* the one its ``Restitution`` names; c_t in proportion); a
    Hertz pair's |beta| at h = dt / T, T = (m* / K)^(2/5) V^(-1/5), K = (4/3) E* sqrt(R*), for the smallest
    particles of its materials (a wall: infinite mass and radius) and the stability limit's impact speed V
    (``limit.hertz_overlap``; the tables: ``restitution.discrete_damping``): the Hertz response depends on the impact speed, through h ~ V^(1/5)."""
    import dataclasses

    from .materials import ContactParams
    from .restitution import discrete_damping

    smallest = {}
    for m in sorted(set(model.material_np.tolist())):
        sel = model.material_np == m
        k = int(model.radius_np[sel].argmin())
        smallest[m] = (float(model.radius_np[sel][k]), float(model.mass_np[sel][k]))
    asked = False
    tables = ({}, {})
    for key, c in model.contacts.items():
        for t, wall in ((tables[0], False), (tables[1], True)):
            out = c
            if isinstance(c, ContactParams) and c.restitution is not None and c.restitution.mode == "exact":
                r = c.restitution
                z = discrete_damping("linear", r.e, math.sqrt(c.kn / r.mstar) * dt)
                cn = 2.0 * z * math.sqrt(r.mstar * c.kn)
                out = dataclasses.replace(c, cn=cn, ct=c.ct * cn / c.cn if c.cn > 0 else c.ct)
                asked = True
            elif isinstance(c, HertzMindlin) and c.restitution_mode == "exact":
                # a wall row (wall material, particle material); a particle row (particle, particle)
                a, b = (key[1], key[0]) if wall else key
                if a in smallest and (wall or b in smallest):
                    ri, mi = smallest[a]
                    rj, mj = (0.0, math.inf) if wall else smallest[b]
                    mstar = 1.0 / (1.0 / mi + (0.0 if wall else 1.0 / mj))
                    rstar = ri if wall else ri * rj / (ri + rj)
                    e_star, _ = c.moduli(model.materials[a], model.materials[b])
                    name = f"{model.materials[min(a, b)].name}-{model.materials[max(a, b)].name}"
                    v = limit.hertz_overlap.get(name, limit.hertz_overlap.get(
                        f"{model.materials[a].name}-{model.materials[b].name}", (0.0, 1.0)))[1]
                    t_unit = (mstar / (4.0 / 3.0 * e_star * math.sqrt(rstar))) ** 0.4 * max(v, 1e-6) ** -0.2
                    out = dataclasses.replace(c, beta_at_step=discrete_damping("hertz", c.restitution, dt / t_unit))
                    asked = True
            t[key] = out
    return tables if asked else None
