"""The poured pile's set-up: the base (a plane, or a hexagonal layer of fixed spheres on a disc), the
grains' contact law from the scene's settings, the domain that holds the pour, and the model with its
particles reserved for the pour (``build``)."""

from __future__ import annotations

import math

import numpy as np

import rollsim as rs
from rollsim.engine.materials import damping_from_restitution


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


def contact_params(cfg: dict, mstar: float):
    """The grains' contact law from the scene's settings: the linear spring-dashpot (c_n from the
    restitution at the reduced mass ``mstar``, ``materials.damping_from_restitution``) or Hertz-Mindlin,
    with the rolling model (``none`` when rolling.mu_r = 0, except the paper's model, whose spring needs no
    mu_r)."""
    kn = cfg["contact.kn"]
    mode = cfg.get("contact.restitution_mode", "tsuji")
    cn = damping_from_restitution(cfg["contact.restitution"], kn, mstar, mode) if cfg["contact.model"] == "linear" else 0.0
    model = cfg["rolling.model"] if cfg["rolling.mu_r"] > 0 or cfg["rolling.model"] == "paper" else "none"
    rolling = rs.Rolling(model=model, mu_r=cfg["rolling.mu_r"], eta_r=cfg["rolling.eta_r"], c_r=cfg["rolling.c_r"],
                         gamma=cfg["rolling.gamma"], zeta_r=cfg["rolling.zeta_r"])
    if cfg["contact.model"] == "hertz":  # E*, G* from the materials; m* per contact (kernels/contact_law.py)
        return rs.HertzMindlin(restitution=cfg["contact.restitution"], mu=cfg["contact.mu"], rolling=rolling,
                               restitution_mode=mode)
    return rs.ContactParams(kn=kn, kt=cfg["contact.kt_over_kn"] * kn, cn=cn, ct=cfg["contact.ct_over_cn"] * cn,
                            mu=cfg["contact.mu"], rolling=rolling,
                            restitution=rs.Restitution(cfg["contact.restitution"], mode, mstar))


def _elastic(cfg: dict) -> dict:
    return ({"youngs_modulus": cfg["material.youngs_modulus"], "poisson_ratio": cfg["material.poisson_ratio"]}
            if cfg["contact.model"] == "hertz" else {})


def grain_material(b, cfg: dict, m0: float) -> int:
    """The grains' material (particles.density; the elastic constants where contact.model is hertz) and the
    grain-grain contact (effective mass m0 / 2)."""
    grain = b.add_material(rs.Material("grain", cfg["particles.density"], **_elastic(cfg)))
    b.set_contact(grain, grain, contact_params(cfg, m0 / 2.0))
    return grain


def wall_material(b, cfg: dict, grain: int, m0: float, name: str) -> int:
    """A wall's material (the grains' density and elastic constants) and its grain-wall contact (effective
    mass m0: the wall does not move under a grain)."""
    wall = b.add_material(rs.Material(name, cfg["particles.density"], **_elastic(cfg)))
    b.set_contact(grain, wall, contact_params(cfg, m0))
    return wall


def domain_top(cfg: dict, mean_r3: float | None = None) -> float:
    """Top of the domain: the insertion cylinder at its highest (see build)."""
    r0, n, rb = cfg["particles.radius"], cfg["pour.count"], cfg["base.radius"]
    if mean_r3 is None:  # radii uniform in r0 (1 +- w): E[r^3] = r0^3 (1 + w^2)
        mean_r3 = r0**3 * (1.0 + cfg["particles.radius_spread"] ** 2)
    volume = n * 4.0 / 3.0 * math.pi * mean_r3 / 0.6
    cone = (3.0 * volume * 3.0 / math.pi) ** (1.0 / 3.0)
    if cfg.get("protocol") == "lifting-cylinder":
        # the fill stands in the tube: the cone where the tube is wider than its base, else a column (packing 0.5
        # or more) heaped at 60 degrees at most (taller than the free cone in a narrow tube)
        inner = cfg["cylinder.diameter"] / 2
        if cone / math.sqrt(3.0) > inner:
            cone = volume * 0.6 / 0.5 / (math.pi * inner**2) + inner * math.sqrt(3.0)
    if cfg["pour.follow"]:
        h_max = (min(cone, rb * math.sqrt(3.0)) if cfg["base.kind"] == "rough" else cone) + 2 * r0 + cfg["pour.gap"]
    else:
        h_max = cfg["pour.z"]
    return h_max + cfg["pour.height"] + 4 * r0


def build(cfg: dict, threads: int = 1):
    """The model of a pour before anything is poured: the base (a plane, or the hexagonal layer of fixed
    spheres), the lifting cylinder's tube (``protocol = lifting-cylinder``: a cylinder wall standing on the
    base, its motion set when it is lifted: the last wall), the ``pour.count`` particles reserved
    inactive (insertion activates them in order) and the solver.  Returns (solver, index of the first
    poured particle, base spheres, radii, random generator)."""
    rng = np.random.default_rng(cfg["seed"])
    r0 = cfg["particles.radius"]
    w = cfg["particles.radius_spread"]
    n = cfg["pour.count"]
    radii = r0 * (1.0 + w * rng.uniform(-1.0, 1.0, n))
    rho = cfg["particles.density"]
    m0 = rho * 4.0 / 3.0 * math.pi * r0**3
    sleep = (cfg["sleep.speed"], cfg["sleep.time"]) if cfg.get("sleep.speed", 0.0) > 0 else None
    skin = cfg.get("neighbours.skin", rs.engine.model.SKIN_FRACTION) * float(radii.min(initial=r0))
    b = rs.ModelBuilder(precision=cfg["precision"], orientation=False,  # nothing here reads orientations
                        sleep=sleep, skin=skin)
    grain = grain_material(b, cfg, m0)
    rb = cfg["base.radius"]
    # domain top: the insertion cylinder at its highest.  A following cylinder rises with the pile, whose
    # height is bounded by a 60-degree cone holding every particle at a packing fraction of 0.6 (and, on
    # a rough base, by the base radius x tan 60); the cell list covers the domain, so a tight box is a
    # fast one.  (H of a cone of volume V and angle a: (3 V tan^2 a / pi)^(1/3).)
    z_hi = domain_top(cfg, float(np.mean(radii**3)))
    if cfg["base.kind"] == "flat":
        floor = wall_material(b, cfg, grain, m0, "floor")
        b.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), floor)
        b.set_domain((-rb, -rb, -4 * r0), (rb, rb, z_hi))
        n_base = 0
    else:
        base = hex_layer(rb, r0)
        b.add_spheres(base, r0, grain, fixed=True)
        n_base = len(base)
        b.set_domain((-rb - 4 * r0, -rb - 4 * r0, -0.02), (rb + 4 * r0, rb + 4 * r0, z_hi))
    if cfg.get("protocol") == "lifting-cylinder":
        tube = wall_material(b, cfg, grain, m0, "tube")
        # from z = 0, the base spheres' bottom: its lower rim stands among them, so no grain leaks out under it
        b.add_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), cfg["cylinder.diameter"] / 2, tube,
                       length=cfg["cylinder.height"], moving=True)
    if cfg.get("protocol") == "funnel":  # a fixed cone frustum, its outlet funnel.height above the base's top
        funnel = wall_material(b, cfg, grain, m0, "funnel")
        z_out = cfg["funnel.height"] + (2.0 * r0 if cfg["base.kind"] == "rough" else 0.0)
        r_out = cfg["funnel.outlet"] / 2
        length = cfg["funnel.length"]
        b.add_cone((0.0, 0.0, z_out), (0.0, 0.0, 1.0), r_out, r_out + length * math.tan(math.radians(cfg["funnel.angle"])),
                   length, funnel)
    # the poured particles, reserved inactive; insertion activates them in order
    park = np.zeros((n, 3))
    first = int(b.add_spheres(park, radii, grain, active=False)[0])
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=cfg["time.dt"], dt_fraction=cfg["time.dt_fraction"],
                       gravity=(0.0, 0.0, -9.81), force_dt=cfg["time.force_dt"], threads=threads,
                       sort_every=cfg.get("neighbours.sort_every", 0),
                       partial_rebuild=cfg.get("neighbours.partial", 0.0))
    return solver, first, n_base, radii, rng


def rolling_unused(cfg: dict, mu_r_switches: bool = True) -> dict:
    """The rolling.* keys the rolling model in effect does not read (``kernels/contact_law.py``: cdt mu_r;
    viscous c_r capped by mu_r; epsd mu_r and eta_r; paper gamma, c_r, zeta_r and the width), key -> why.
    ``mu_r_switches``: mu_r = 0 switches rolling resistance off (the grains' scenes; the paper's model aside)."""
    model = cfg["rolling.model"]
    if mu_r_switches and cfg["rolling.mu_r"] == 0 and model != "paper":
        model = "none"
        why = "rolling.mu_r = 0 switches rolling resistance off (set rolling.mu_r > 0)"
        out = {"rolling.model": why}
    else:
        why = f"rolling.model = {model} does not read it"
        out = {}
    reads = {"none": (), "cdt": ("rolling.mu_r",), "viscous": ("rolling.mu_r", "rolling.c_r"),
             "epsd": ("rolling.mu_r", "rolling.eta_r"),
             "paper": ("rolling.gamma", "rolling.c_r", "rolling.zeta_r", "rolling.width")}[model]
    for key in ("rolling.mu_r", "rolling.eta_r", "rolling.c_r", "rolling.gamma", "rolling.zeta_r", "rolling.width"):
        if key in cfg and key not in reads and not (key == "rolling.mu_r" and mu_r_switches):
            out[key] = why
    return out


def grains_unused(cfg: dict) -> dict:
    """The grains' law keys a configuration does not read (the poured pile's, the drum's, the silo's): the
    other normal law's, the rolling model's (``rolling_unused``), an automatic step's fraction with a step
    given, the sleep time without sleep."""
    out = {}
    if cfg["contact.model"] == "linear":
        for k in ("material.youngs_modulus", "material.poisson_ratio"):
            out[k] = "contact.model = linear takes contact.kn (set contact.model=hertz for E and nu)"
    else:
        for k in ("contact.kn", "contact.kt_over_kn", "contact.ct_over_cn"):
            out[k] = "contact.model = hertz takes its stiffness from E and nu and its damping from contact.restitution"
    out |= rolling_unused(cfg)
    if cfg.get("time.dt") is not None and "time.dt_fraction" in cfg:
        out["time.dt_fraction"] = "time.dt is given (set time.dt=auto, or leave it out, for a fraction of the limit)"
    if "sleep.time" in cfg and not cfg.get("sleep.speed"):
        out["sleep.time"] = "sleep.speed = 0: nothing sleeps (set sleep.speed > 0)"
    if "pour.follow" in cfg:
        if cfg["pour.follow"]:
            out["pour.z"] = "pour.follow = true keeps the cylinder pour.gap above the pile (set pour.follow=false)"
        else:
            out["pour.gap"] = "pour.follow = false pours from pour.z (set pour.follow=true)"
    return out
