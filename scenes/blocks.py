"""Building blocks of a scene, for scene files (``docs/scenes.md``) and the built-in scenes alike.

The stage form of a scene file declares PARAMS, ``build(cfg, threads)`` (an ``rs.Solver`` with its grains
and walls), ``measure(cfg, solver, loop)`` (the summary: a dict of numbers) and, optionally,
``control(cfg, solver, loop)``; ``run_stages`` does the rest:

    repeat: control(cfg, solver, loop) -> True ends the run   (sets wall motions from ``loop``, the
            solver.run(steps of output.check_interval)         scene's own JSON-able variables)
            a VTK frame every output.frame_interval (grains and walls), progress, a checkpoint when due
    until time.t_end; then summary = measure(cfg, solver, loop), final.vtu, walls.vtu, NAME.png, summary.json

A checkpoint holds the state arrays, the step count and ``loop``; a resumed run builds the solver again,
restores them, replays the wall motions set so far (``move_wall`` records each in ``loop``) and calls
``control`` before its next chunk, as the uninterrupted run did at that step: the resumed run gives the
same bits.  So a scene changes a wall's motion with ``move_wall``, not ``Solver.set_wall_motion``, and
keeps whatever else it must remember in ``loop``.  The default ``control`` runs to ``time.t_end``.

Other blocks (each with units in SI):

- ``lattice_fill(lo, hi, radius, ...)``: sphere centres on a cubic lattice in a box, jittered;
- ``restore_run``, ``frame_if_due``, ``steps_of``: a hand-written loop's resume, frames and step counts
  (the built-in scenes' loops use them);
- ``move_wall(solver, loop, index, ...)``: a wall's motion schedule from now on (a lift, a spin-up, a door);
- ``kinetic_energy_per_grain(solver)``: what a settling check compares with its bound;
- ``settle`` (``rollsim.measure.settling``): run until the kinetic energy per grain stays below a bound;
- ``Pour`` (``scenes/pile/insertion.py``): a cylinder above the heap that inserts grains at a rate;
- ``rollsim.measure.repose.angle_of_repose``: the pile's sectors, 2H/D and silhouette angles;
  ``rollsim.measure.drum_surface``: a drum's free surface and angle;
- ``render_scene``: the off-screen picture of grains and walls.
"""

from __future__ import annotations

import functools
import inspect
import math
import time
from pathlib import Path

import numpy as np

from rollsim.params import Param

STAGE_PARAMS = [
    Param("time.t_end", 1.0, "s", "simulated time at most (control() may end the run before)", lo=0, lo_open=True,
          hi=1e5),
    Param("output.check_interval", 0.01, "s", "simulated time between control() calls (and the earliest checkpoints)",
          lo=0, lo_open=True, hi=1e3),
    Param("output.frame_interval", 0.0, "s", "simulated time between VTK frames of grains and walls (0: the final "
          "frame only)", lo=0, hi=1e4),
    Param("output.render", True, "-", "render NAME.png off-screen (grains and walls)", kind=bool),
]


def complete_stage_scene(mod) -> None:
    """A stage-form scene file's parameters completed with ``STAGE_PARAMS`` it does not declare itself, and
    its ``run`` (``run_stages``)."""
    have = {p.key for p in mod.PARAMS}
    mod.PARAMS = [*mod.PARAMS, *[p for p in STAGE_PARAMS if p.key not in have]]
    mod.run = functools.partial(run_stages, mod)
    mod.simulate_run = functools.partial(simulate_stages, mod)


def lattice_fill(lo, hi, radius: float, *, pitch: float = 2.1, jitter: float = 0.02, rng=None,
                 count: int | None = None) -> np.ndarray:
    """Centres [m] of spheres of radius ``radius`` [m] on a cubic lattice of pitch ``pitch`` x radius inside the
    box ``lo``..``hi`` [m] (each sphere wholly inside), each moved by up to ``jitter`` x radius along each
    axis (``rng``, a numpy Generator, else none), lowest first; the first ``count`` of them if given (a
    ConfigError-free ValueError when the box holds fewer)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    step = pitch * radius
    axes = [np.arange(a + radius * (1 + jitter), b - radius * (1 + jitter) + 1e-12, step) for a, b in zip(lo, hi)]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0], pts[:, 2]))]
    if count is not None:
        if count > len(pts):
            raise ValueError(f"the box holds {len(pts)} spheres of radius {radius:g} m on this lattice, not {count}")
        pts = pts[:count]
    if rng is not None and jitter > 0:
        pts = pts + rng.uniform(-jitter * radius, jitter * radius, size=pts.shape)
    return pts


def move_wall(solver, loop: dict, index: int, velocity=(0.0, 0.0, 0.0), spin: float = 0.0,
              window=None) -> None:
    """Wall ``index`` moves from now on with translation ``velocity`` [m/s] and ``spin`` [rad/s] about its
    axis during ``window`` (t_on, t_off) [s] (default: from now on, for ever); its point moves from where it
    was built by V clamp(t - t_on, 0, t_off - t_on) (``rollsim/engine/walls.py``).  The wall must have been built
    with ``moving=True``.  The call is kept in ``loop["wall_motions"]`` so a resumed run sets it again."""
    window = (solver.time, math.inf) if window is None else (float(window[0]), float(window[1]))
    solver.set_wall_motion(index, velocity=tuple(map(float, velocity)), spin=float(spin), window=window)
    loop.setdefault("wall_motions", []).append([int(index), list(map(float, velocity)), float(spin),
                                                [window[0], "inf" if math.isinf(window[1]) else window[1]]])


def replay_wall_motions(solver, loop: dict) -> None:
    """Set again every wall motion that ``move_wall`` recorded in ``loop``, in order (a resumed run)."""
    for index, velocity, spin, (t_on, t_off) in loop.get("wall_motions", []):
        solver.set_wall_motion(index, velocity=tuple(velocity), spin=spin,
                               window=(t_on, math.inf if t_off == "inf" else t_off))


def steps_of(interval: float, dt: float) -> int:
    """Steps between two events ``interval`` [s] apart at the step ``dt`` [s] (frames, checks): the nearest
    whole number, 0 where ``interval`` <= 0 (the event never recurs)."""
    return int(round(interval / dt)) if interval > 0 else 0


def restore_run(solver, resume, loop: dict, key: str = "loop") -> dict | None:
    """Resume a run: the checkpoint's state arrays into ``solver`` (positions, velocities, spins, contact
    histories, flags), its step count, and its ``meta[key]`` (the loop's variables) into ``loop``, with the
    frame entries as tuples again (JSON made them lists).  Returns the checkpoint's meta (None without
    ``resume``) for what else the scene saved beside the loop."""
    if resume is None:
        return None
    from rollsim.io.checkpoint import restore_state

    arrays, meta = resume
    restore_state(solver.state, arrays, solver.model)
    solver.steps_done = int(meta["steps_done"])
    loop.update(meta[key])
    if "entries" in loop:
        loop["entries"] = [tuple(e) for e in loop["entries"]]
    return meta


def frame_if_due(solver, loop: dict, frame_cb, every: int) -> None:
    """Write the next VTK frame when ``loop["next_frame"]`` (a step) is reached: ``frame_cb(solver, entries)``
    returns the frame's (time [s], file) entry, appended to ``loop["entries"]``; the next is ``every``
    steps on.  Nothing without a callback or with ``every`` = 0."""
    if frame_cb is not None and every and solver.steps_done >= loop["next_frame"]:
        loop["entries"].append(frame_cb(solver, loop["entries"]))
        loop["next_frame"] = solver.steps_done + every


def kinetic_energy_per_grain(solver, rotation: bool = True) -> float:
    """The grains' mean kinetic energy [J] (moving grains only), with their rotation's unless ``rotation``
    is False (a grain spinning about the vertical on a floor keeps its spin: the law has no twisting
    resistance, so a heap at rest may hold rotational energy)."""
    from rollsim.engine.flags import is_moving

    st, m = solver.state, solver.model
    mov = is_moving(st.particle_flags.numpy())
    if not mov.any():
        return 0.0
    v = st.particle_v.numpy()[mov].astype(float)
    e = 0.5 * m.mass_np[mov] * np.einsum("ij,ij->i", v, v)
    if rotation and st.particle_omega is not None:
        w = st.particle_omega.numpy()[mov].astype(float)
        e = e + 0.5 * 0.4 * m.mass_np[mov] * m.radius_np[mov] ** 2 * np.einsum("ij,ij->i", w, w)
    return float(e.mean())


def walls_extent(solver) -> float:
    """A drawing size [m] for the walls' infinite planes: twice the grains' spread about the origin."""
    x = solver.state.particle_x.numpy()
    return 2.0 * float(np.max(np.abs(x - np.asarray(solver.model.origin, float)))) + 1e-3 if len(x) else 1.0


def render_scene(path: Path, vtu: Path, walls_vtu: Path | None, title: str, color_by: str = "speed"):
    """NAME.png: the grains of ``vtu`` (glyphs at their radii, coloured by speed or height) and, where a
    ``walls_vtu`` exists with triangles, the walls as a translucent grey surface (``io.render.render_pile``)."""
    from rollsim.io.render import render_pile

    render_pile(vtu, path, title=title, color_by=color_by, walls=walls_vtu)


def _call(fn, *args, threads: int):
    return fn(*args, threads=threads) if "threads" in inspect.signature(fn).parameters else fn(*args)


def default_control(cfg: dict, solver, loop: dict) -> bool:
    return False


def simulate_stages(mod, cfg: dict, *, progress: bool = False, frame_cb=None, checkpoint=None, resume=None,
                    threads: int = 1):
    """The stage loop (module docstring): (summary, solver, frame entries)."""
    from rollsim.engine.flags import is_active
    from rollsim.io.checkpoint import state_arrays
    from rollsim.progress import Progress

    solver = _call(mod.build, cfg, threads=threads)
    model, state = solver.model, solver.state
    dt = solver.dt
    chunk = max(1, int(round(cfg["output.check_interval"] / dt)))
    n_end = int(round(cfg["time.t_end"] / dt))
    frame_every = steps_of(cfg["output.frame_interval"], dt)
    control = getattr(mod, "control", default_control)
    run = {"next_frame": 0, "entries": [], "wall_time_s": 0.0, "particle_steps": 0, "ended_by": "time.t_end"}
    loop: dict = {}
    meta = restore_run(solver, resume, run, key="run")
    if meta is not None:
        loop = meta["loop"]
        replay_wall_motions(solver, loop)
    bar = Progress(enabled=bool(progress))
    bar.phase("run", n_end * dt, "s simulated", solver.time, bound=hasattr(mod, "control"))
    t0 = time.perf_counter()

    def wall():
        return run["wall_time_s"] + time.perf_counter() - t0

    if checkpoint is not None:
        checkpoint.start(solver.steps_done)
    while solver.steps_done < n_end:
        if control(cfg, solver, loop):
            run["ended_by"] = "control"
            break
        steps = min(chunk, n_end - solver.steps_done)
        active = int(np.count_nonzero(is_active(state.particle_flags.numpy())))
        solver.run(steps=steps)
        run["particle_steps"] += active * steps
        frame_if_due(solver, run, frame_cb, frame_every)
        bar.update(solver.time, f"{run['particle_steps'] / max(wall(), 1e-9) / 1e6:.2f} M particle-steps/s")
        if checkpoint is not None and checkpoint.due(solver.steps_done, dt):
            checkpoint.write(solver.steps_done, state_arrays(state), {
                "steps_done": solver.steps_done, "dt": dt, "run": run | {"wall_time_s": wall()}, "loop": loop,
                "progress": f"t = {solver.time:.4g} of {cfg['time.t_end']:g} s simulated"})
    bar.close()
    wall_s = wall()
    summary = dict(mod.measure(cfg, solver, loop))
    summary |= {"sim_time": solver.time, "steps": solver.steps_done, "dt": dt, "ended_by": run["ended_by"],
                "n_particles": int(model.particle_count), "wall_time_s": wall_s,
                "particle_steps_per_s": run["particle_steps"] / wall_s if wall_s > 0 else None}
    return summary, solver, run["entries"]


def run_stages(mod, cfg: dict, out: Path, case: str | None = None, *, progress: bool = True, checkpoint=None,
               resume=None, extra=None, threads: int = 1) -> dict:
    """Simulate a stage-form scene and write its outputs: frames/NAME_NNNNN.vtu and walls_NNNNN.vtu at each
    frame, final.vtu, walls.vtu, NAME.pvd, NAME.png (``render_scene``, with output.render) and summary.json
    last (``scenes/pile/report.run_with_wall_frames``)."""
    from rollsim.engine.walls import mesh

    from rollsim.scenes.pile.report import run_with_wall_frames

    out = Path(out)
    prefix = mod.NAME.replace("/", "-")
    size = {}

    def wall_mesh(solver):  # one drawing size for the run's planes (the grains' spread when it first draws them)
        size.setdefault("s", walls_extent(solver))
        return mesh(solver.model.walls, solver.time, size["s"], solver.model.origin)

    def render(solver, summary, title):
        render_scene(out / f"{prefix}.png", out / "final.vtu", out / "walls.vtu", f"{mod.NAME} {case or ''}".strip())

    # summary.json names the scene as config.toml does: a scene file by its path
    return run_with_wall_frames(out, prefix, cfg, getattr(mod, "SCENE_FILE", mod.NAME), case, functools.partial(simulate_stages, mod), wall_mesh,
                                render, progress=progress, checkpoint=checkpoint, resume=resume, extra=extra,
                                threads=threads)


def script_main(file: str, argv: list[str] | None = None) -> None:
    """``python my_scene.py [--case C] [--set K=V] --out DIR``: the same as ``rollsim run my_scene.py ...``.
    The scene hands its arguments to the command line in a fresh interpreter (``python -m rollsim run FILE``),
    so that scene files import nothing from the command-line layer; the exit code is the command's."""
    import os
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    cmd = [sys.executable, "-m", "rollsim", "run", str(Path(file).resolve()), *args]
    sys.stdout.flush()
    sys.stderr.flush()
    if os.name == "posix":
        os.execv(sys.executable, cmd)
    import subprocess

    sys.exit(subprocess.call(cmd))

