"""The poured pile's measurement report: the particles of a frame as VTK point data, the surface
profile behind the angle (profile.csv, profile.png) and the one-line report of a finished pile."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rollsim.engine.flags import is_active, is_fixed
from rollsim.engine.reorder import built_index
from rollsim.progress import duration


def particle_point_data(model, state):
    flags = state.particle_flags.numpy()
    sel = is_active(flags)
    pd = {
        "radius": model.radius_np[sel],
        "velocity": state.particle_v.numpy()[sel].astype(float),
        "angular_velocity": (state.particle_omega.numpy()[sel].astype(float) if state.particle_omega is not None
                             else np.zeros((int(sel.sum()), 3))),
        "id": built_index(state)[sel].astype(np.int32),  # the index as built, wherever a sort moved it
        "contact_count": state.contact_count.numpy()[sel].astype(np.int32),
        "fixed": is_fixed(flags[sel]).astype(np.int32),
    }
    return state.particle_x.numpy()[sel].astype(float), pd


def run_with_wall_frames(out: Path, prefix: str, cfg: dict, name: str, case, simulate, wall_mesh, render, *,
                         progress, checkpoint, resume, extra, threads) -> dict:
    """A scene with moving walls, run and written: a VTK frame of the grains (``frames/PREFIX_NNNNN.vtu``)
    and of the walls (``frames/walls_NNNNN.vtu``) at each of ``simulate``'s frame calls, ``final.vtu`` and
    ``walls.vtu``, ``PREFIX.pvd`` listing them, the scene's picture (``render(solver, summary, title)``, with
    output.render) and summary.json last.  ``wall_mesh(solver)``: the walls' (points, triangles) now."""
    from rollsim.io.output import write_json, write_pvd, write_vtu, write_wall_frame

    def walls(solver, fname, entries):
        write_wall_frame(out, fname, *wall_mesh(solver), solver.time, entries, f"{prefix}_")

    def frame(solver, entries):
        pts, pd = particle_point_data(solver.model, solver.state)
        fname = f"frames/{prefix}_{len(entries):05d}.vtu"
        write_vtu(out / fname, pts, pd)
        write_pvd(out / f"{prefix}.pvd", [*entries, (solver.time, fname)])
        walls(solver, f"frames/walls_{len(entries):05d}.vtu", entries)
        return solver.time, fname

    summary, solver, entries = simulate(cfg, progress=progress, frame_cb=frame, checkpoint=checkpoint,
                                        resume=resume, threads=threads)
    pts, pd = particle_point_data(solver.model, solver.state)
    write_vtu(out / "final.vtu", pts, pd)
    write_pvd(out / f"{prefix}.pvd", [*entries, (solver.time, "final.vtu")])
    walls(solver, "walls.vtu", entries)
    if cfg["output.render"]:
        render(solver, summary, f"{name} {case or ''}".strip())
    if checkpoint is not None:
        extra = (extra or {}) | {"checkpoints": checkpoint.report(summary["wall_time_s"])}
    write_json(out / "summary.json", summary | {"scene": name, "case": case, "config": cfg} | (extra or {}))
    return summary | {"case": case}


def write_profile(out: Path, rep, title: str):
    """``profile.csv`` (each sector's surface profile: sector, r [m], h [m], whether the fit used it) and
    ``profile.png`` (``io.plots.plot_pile_profile``)."""
    from rollsim.io.output import write_csv
    from rollsim.io.plots import plot_pile_profile

    cols = {"sector": [], "r": [], "h": [], "fitted": []}
    for k, ((pu, ph), line) in enumerate(zip(rep.sector_profiles or [], rep.sector_lines or [])):
        cols["sector"] += [k] * len(pu)
        cols["r"] += list(pu)
        cols["h"] += list(ph)
        cols["fitted"] += list(((pu >= line[2]) & (pu <= line[3])).astype(float) if line else np.zeros(len(pu)))
    write_csv(out / "profile.csv", {k: np.asarray(v, dtype=float) for k, v in cols.items()})
    plot_pile_profile(out / "profile.png", rep, title)


def report(summary: dict) -> str:
    """What ``rollsim run`` prints of a finished pile: its angle by each method with the sectors' spread,
    its size and cost, and, since one pile is one realisation, how to get the ensemble's 95 % interval."""
    case = f" --case {summary['case']}" if summary.get("case") else ""
    return (f"angle of repose {summary['angle_of_repose_deg']:.1f} deg (sectors +- "
            f"{summary['sector_std_deg']:.1f}; 2H/D {summary['height_diameter_angle_deg']:.1f}, silhouette "
            f"{summary['silhouette_angle_deg']:.1f} +- {summary['silhouette_std_deg']:.1f}), height "
            f"{summary['pile_height'] * 1e3:.1f} mm, base radius "
            f"{summary['pile_base_radius'] * 1e3:.1f} mm; {summary['n_in_pile']} in the pile, "
            f"{summary['n_removed']} removed; {summary['steps']} steps in {duration(summary['wall_time_s'])}"
            + (f", the pour {duration(summary['pour_wall_s'])} of it" if summary.get("pour_wall_s") is not None else "")
            + f" ({summary['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s)"
            + ("" if summary["settled"] else "; NOT settled within settle.max_time")
            + (f"; a TRUNCATED cone: a flat top {summary['top_radius'] * 1e3:.1f} mm in radius (more than a quarter "
               f"of the base radius), so its height and 2H/D read a plateau" if summary.get("truncated_cone") else "")
            + f"\none pile is one realisation: for the angle's 95 % interval run an ensemble, e.g. "
              f"'rollsim sweep poured-pile{case} --seeds 6 --out DIR'")
