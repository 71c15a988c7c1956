"""The pile protocols beyond the pour (``poured-pile``'s ``protocol``): the rules between the lifting
cylinder's and the funnel's settings, the funnel's geometry, and the cone's top under the funnel (the
feed's stop)."""

from __future__ import annotations

import math

import numpy as np

from rollsim.engine.flags import is_moving
from rollsim.params import exact

from .setup import domain_top


def check_protocol(cfg: dict, rmax: float):
    """The protocol's rules between parameters (``poured_pile.check``): the pour inside the tube or the
    funnel, a tube that holds it and stands on the base, a funnel outlet that passes two grains."""
    from rollsim.errors import ConfigError

    if cfg["protocol"] == "lifting-cylinder":
        inner = cfg["cylinder.diameter"] / 2
        if cfg["pour.radius"] + rmax > inner:
            raise ConfigError("pour.radius", cfg["pour.radius"], f"<= cylinder.diameter / 2 - r_max = "
                              f"{exact(inner - rmax)} m (the pour must fall inside the tube)")
        need = domain_top(cfg)
        if cfg["cylinder.height"] < need:
            raise ConfigError("cylinder.height", cfg["cylinder.height"], f">= {exact(need)} m (the tube must reach "
                              f"above the insertion cylinder at its highest)")
        if cfg["base.kind"] == "rough" and cfg["base.radius"] < inner + 2 * rmax:
            raise ConfigError("base.radius", cfg["base.radius"], f">= cylinder.diameter / 2 + 2 r_max = "
                              f"{exact(inner + 2 * rmax)} m (the tube stands on the base)")
    if cfg["protocol"] == "funnel":
        z_out = funnel_outlet_z(cfg)
        if cfg["funnel.outlet"] < 4 * rmax:
            raise ConfigError("funnel.outlet", cfg["funnel.outlet"], f">= 4 r_max = {exact(4 * rmax)} m (two grains)")
        if cfg["pour.follow"]:
            raise ConfigError("pour.follow", True, "false with the funnel (the feed enters at pour.z)")
        inner = funnel_radius(cfg, cfg["pour.z"])
        if not (z_out < cfg["pour.z"] and cfg["pour.z"] + cfg["pour.height"] <= z_out + cfg["funnel.length"]):
            raise ConfigError("pour.z", cfg["pour.z"], f"between the outlet ({exact(z_out)} m) and "
                              f"{exact(z_out + cfg['funnel.length'] - cfg['pour.height'])} m (the feed inside the funnel)")
        if cfg["pour.radius"] + rmax > inner:
            raise ConfigError("pour.radius", cfg["pour.radius"], f"<= {exact(inner - rmax)} m (the funnel's radius "
                              f"at pour.z less r_max: the feed falls inside it)")


def funnel_outlet_z(cfg: dict) -> float:
    """The funnel's outlet height: funnel.height above the base's top (the rough base's spheres reach 2 r)."""
    return cfg["funnel.height"] + (2.0 * cfg["particles.radius"] if cfg["base.kind"] == "rough" else 0.0)


def funnel_radius(cfg: dict, z: float) -> float:
    """The funnel's inner radius at height z (its outlet's below the outlet)."""
    return cfg["funnel.outlet"] / 2 + max(0.0, z - funnel_outlet_z(cfg)) * math.tan(math.radians(cfg["funnel.angle"]))


def cone_top(cfg: dict, state, model, z_outlet: float) -> float:
    """The top of the settled grains (|v| < 0.05 m/s) below the funnel's outlet and within its radius."""
    x_now = state.particle_x.numpy().astype(float)
    v_now = state.particle_v.numpy().astype(float)
    sel = is_moving(state.particle_flags.numpy()) & (x_now[:, 2] < z_outlet) & \
        (np.hypot(x_now[:, 0], x_now[:, 1]) < cfg["funnel.outlet"] / 2) & (np.linalg.norm(v_now, axis=1) < 0.05)
    return float(np.max(x_now[sel, 2] + model.radius_np[sel])) if sel.any() else 0.0


def lift_plan(cfg: dict, solver, loop: dict, z_base: float) -> tuple[dict, dict]:
    """At the end of the fill's settling: (the fill: its settling time, whether it settled, its top, its
    height above the base's top (the mean of its height map within 0.9 of the tube's radius), its kinetic
    energy per grain; the lift: start and end times, for cylinder.lift or, when 0, until the tube's rim is
    2 r_max above the fill's top, at cylinder.speed)."""
    from rollsim.measure.repose import height_map

    state, model = solver.state, solver.model
    x_now = state.particle_x.numpy().astype(float)
    mov = is_moving(state.particle_flags.numpy())
    top = float(np.max(x_now[mov, 2] + model.radius_np[mov])) if mov.any() else 0.0
    height = 0.0
    if mov.any():
        gx, gy, gh = height_map(x_now[mov], model.radius_np[mov], 0.5 * float(model.radius_np[mov].mean()))
        inside = (np.hypot(gx, gy) < 0.45 * cfg["cylinder.diameter"]) & np.isfinite(gh)
        height = float(np.mean(np.maximum(gh[inside] - z_base, 0.0))) if inside.any() else 0.0
    fill = {"time": solver.time - loop["pour_end"], "settled": loop["settled"], "top": top, "height": height,
            "ke_per": loop["ke_per"]}
    lift = cfg["cylinder.lift"] or top + 2 * float(model.radius_np.max())
    return fill, {"start": solver.time, "end": solver.time + lift / cfg["cylinder.speed"]}


LUBE = "Lube, Huppert, Sparks & Hallworth 2004, J. Fluid Mech. 508, 175-199"


def lube_scalings(a: float) -> tuple[float, float]:
    """The axisymmetric column collapse's deposit against the column's aspect ratio a = h_i / r_i (``LUBE``,
    their fits over sand, salt, rice, couscous and sugar): the runout (r_inf - r_i) / r_i = 1.24 a for
    a < 1.7, 1.6 a^(1/2) beyond; the final height h_inf / r_i = a for a < 0.74 (the column's top stays),
    0.88 a^(1/6) beyond."""
    runout = 1.24 * a if a < 1.7 else 1.6 * math.sqrt(a)
    height = a if a < 0.74 else 0.88 * a ** (1.0 / 6.0)
    return runout, height


def lifting_summary(cfg: dict, loop: dict, summary: dict) -> dict:
    """The lifting cylinder's lines of summary.json: the fill (its settling, top, height h_i), the lift, and
    the deposit against the tube's radius r_i: the aspect ratio a = h_i / r_i, the runout (r_inf - r_i) / r_i
    (r_inf the footprint radius) and the final height h_inf / r_i, each beside ``lube_scalings``."""
    r_i = cfg["cylinder.diameter"] / 2
    a = loop["fill"].get("height", math.nan) / r_i  # (nan for a fill measured before the height was)
    lube_runout, lube_height = lube_scalings(a)
    return {"fill_settle_time": loop["fill"]["time"], "fill_settled": loop["fill"]["settled"],
            "fill_top": loop["fill"]["top"], "fill_height": a * r_i, "lift_start": loop["lift"]["start"],
            "lift_time": loop["lift"]["end"] - loop["lift"]["start"], "aspect_ratio": a,
            "runout_ratio": (summary["footprint_radius"] - r_i) / r_i, "final_height_ratio": summary["pile_height"] / r_i,
            "lube_runout_ratio": lube_runout, "lube_height_ratio": lube_height}
