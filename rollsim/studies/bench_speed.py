"""Speed: ``rollsim bench speed --out DIR [--quick] [--sizes N ...] [--no-liggghts]``.

The workload (the one issue 6 states for LIGGGHTS): a dense, settled pack of
monodisperse spheres (r = 2 mm, 2500 kg/m^3) on a floor z = 0 in a box periodic
in x and y; linear spring-dashpot (k_n = 1e4 N/m, restitution 0.5), tangential
history (k_t = 2/7 k_n, mu = 0.5) and ``epsd`` rolling resistance (mu_r = 0.1,
eta_r = 0.3); dt = 1e-5 s.  A 1000-particle tile (0.05 m x 0.05 m) is settled once
(cached in ``$ROLLSIM_CACHE`` or ~/.cache/rollsim, and copied to DIR/pack.npz) and
tiled kx x ky (periodic, so the copies join seamlessly): N = 1k, 4k, 32k, 64k by default (any multiple of 1000).

For each N: particle-steps per second over a timed run (after a warm-up), contacts
per particle, bytes per particle (device arrays), and the time share of each kernel
(neighbour search, contact forces, integration, host overhead = the rest of a step),
measured by timing each launcher alone; the same pack with rolling resistance off; the
same pack with Hertz-Mindlin contacts (E = 1e7 Pa, nu = 0.3, e = 0.5; beside LIGGGHTS ``model
hertz``); and, when ``liggghts`` is on PATH, LIGGGHTS 3.8 (one serial process) on the same
particles, law, dt and floor, with skin 0.4 mm, timed from its own "Loop time" of the
same number of steps, printed as the ratio ours / LIGGGHTS, with its peak RSS.
Also the per-step cost at N = 1 (the ball scene, graph replay), and what a scene without
rolling resistance pays for unused rolling terms (``unused_terms``: the specialised law vs
one with every rolling model compiled in, interleaved).
"""

from __future__ import annotations

import math
import os
import re
import resource
import shutil
import time
from pathlib import Path

import numpy as np
import warp as wp

from .liggghts import hertz_fixes, material_fixes, pair_table, run_deck

from ..scenes.speed_pack import (DT, E_HZ, E_REST, ETA_R, KN, NU_HZ, MU, MU_R, R, RHO, SKIN, TILE, TILE_N, build, settled_tile,
                                 tile_grid, tiled, tiles)

def _time(fn, steps, device):
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / steps


def kernel_profile(solver, reps: int = 100) -> dict:
    """Seconds per call of each launch of a step, each timed alone ``reps`` times on the solver's state
    (the force launches advance it, as steps do): ``rebuild``
    (cells + rows + links on a flagged step), ``rebuild_check`` (an unflagged step: on the CPU the
    conditional, launched from Python, elsewhere the launches that return at once), with particle pairs
    ``pair_step`` (one CPU thread: the whole step) or ``pair_forces`` (pass 1) and ``assemble_advance``
    (pass 2 + integration + domain), ``wall_step`` without, ``end_step`` (not with ``pair_step``); plus
    ``rebuild_rate`` (rebuilds per step so far) and ``search`` (check + rebuild x rate: the neighbour
    search per step, amortised)."""
    from ..kernels import neighbours as nb
    from ..kernels.step import Way, launch_step

    law, model, state, dev = solver.law, solver.model, solver.state, solver.model.device
    out = {}
    one_kernel = solver.way.owner_rows
    forces = launch_step(law, model, state, solver.gravity, solver.dt, record=True,
                         way=Way.ONE_KERNEL if one_kernel else solver.way, outputs=False)
    names = {Way.WALLS: ["wall_step"], Way.TWO_PASS: ["pair_forces", "assemble_advance"]}.get(solver.way, ["pair_step"])
    for name, c in zip(names, forces):
        out[name] = _time(c.launch, reps, dev)
    if not one_kernel:  # the one-kernel pair step ends the step in its last particle
        out["end_step"] = _time(lambda: solver._end_step(), reps, dev)
    if law.pairs:
        rebuilds, steps = solver.rebuilds, max(1, int(state.step.numpy()[0]))
        launches = nb.launch_rebuild(law, model, state, record=True, owned_only=one_kernel)
        flags = state.rebuild.numpy().copy()

        def check():  # an unflagged step: the conditional (CPU) or the launches that return at once
            if solver._gate_rebuild:
                wp.capture_if(state.rebuild, on_true=lambda: [c.launch() for c in launches])
            else:
                for c in launches:
                    c.launch()

        try:
            state.rebuild.assign(np.array([0, 0, flags[2]], dtype=np.int32))
            out["rebuild_check"] = _time(check, reps, dev)
            state.rebuild.assign(np.array([1, 0, flags[2]], dtype=np.int32))
            out["rebuild"] = _time(lambda: [c.launch() for c in launches], max(5, reps // 10), dev)
        finally:
            state.rebuild.assign(np.array([0, 0, flags[2]], dtype=np.int32))
        out["rebuild_rate"] = rebuilds / steps
        out["search"] = out["rebuild_check"] + out["rebuild"] * out["rebuild_rate"]
    return out


def capture_chunks(solver, steps: int, chunk: int = 250):
    """Untimed: run the chunk lengths a timed ``solver.run(steps=steps)`` will replay (``chunk`` and the
    rest), so that their graphs are captured before the clock starts (a capture costs about as much as
    a hundred steps at N = 4000)."""
    solver.run(steps=steps if steps <= chunk else chunk + steps % chunk)


def prepare(x, k, rolling, steps, warm=200, precision="float64", device=None, threads=1, law="linear") -> dict:
    """One row's solver on the pack, warmed up (``warm`` steps) and with the graphs of a timed run captured:
    ready for ``timed_run``; its runs' walls go to ``walls``."""
    from ..engine.solver import Solver

    model, state = build(x, k, rolling, precision, device=device, law=law)
    solver = Solver(model, state, dt=DT, threads=threads)
    solver.run(steps=warm)
    capture_chunks(solver, steps)
    return {"model": model, "state": state, "solver": solver, "steps": steps, "rolling": rolling,
            "precision": precision, "law": law, "walls": []}


def timed_run(prep: dict) -> float:
    """One timed run of the row's ``steps`` steps (its wall added to the row's)."""
    prep["walls"].append(prep["solver"].run(steps=prep["steps"]))
    return prep["walls"][-1]


def row_of(prep: dict) -> dict:
    """The row of a prepared solver after its timed runs: the best run's figure (all are kept), then the
    kernel profile (one thread)."""
    model, state, solver, steps, walls = prep["model"], prep["state"], prep["solver"], prep["steps"], prep["walls"]
    wall = min(walls)
    n = model.particle_count
    per_step = wall / steps
    base = {"n_particles": n, "law": prep["law"], "threads": solver.threads, "precision": prep["precision"],
            "rolling": "epsd" if prep["rolling"] else "none", "steps": steps, "wall_s": wall, "wall_s_repeats": walls,
            "particle_steps_per_s": n * steps / wall, "contacts_per_particle": float(state.contact_count.numpy().mean()),
            "rebuilds_per_1000_steps": 1000 * solver.rebuilds / int(state.step.numpy()[0]),
            "bytes_per_particle": model.bytes_per_particle(state, cells=True)}
    if solver.threads > 1:
        return base | {"kernel_shares": None}  # the shares are measured on the one-thread rows
    prof = kernel_profile(solver, max(20, min(200, steps // 5)))
    t_nb = prof["search"]
    t_f = prof.get("pair_step", 0.0) + prof.get("pair_forces", 0.0) + prof.get("assemble_advance", 0.0)  # with the integration
    t_i = prof.get("end_step", 0.0)
    t_sum = t_nb + t_f + t_i
    shares = {"neighbour_search": t_nb / t_sum, "contact_forces": t_f / t_sum, "integration": t_i / t_sum}
    # host overhead: what a replayed step costs beyond the kernels launched one by one (can be < 0: the
    # launches from Python cost more than the graph replay)
    shares = {k_: v * min(1.0, t_sum / per_step) for k_, v in shares.items()}
    shares["host_overhead"] = max(0.0, 1.0 - t_sum / per_step)
    return base | {"kernel_shares": shares, "kernel_ns_per_particle": {k_: v * 1e9 / n for k_, v in prof.items()
                                                                       if k_ != "rebuild_rate"}}


def paired(a: dict, b: dict) -> dict:
    """Row b's speed over row a's from the rounds in which both ran (the rows of one N are timed in
    interleaved rounds, so round r of each met the same machine load): the median of the per-round
    ratios wall_a / wall_b, and their range."""
    ratios = sorted(wa / wb for wa, wb in zip(a["wall_s_repeats"], b["wall_s_repeats"]))
    return {"median": float(np.median(ratios)), "lo": ratios[0], "hi": ratios[-1], "rounds": len(ratios)}


def unused_terms(x1, k=2, steps=200, repeats=7, log=print) -> dict:
    """Does a scene without rolling resistance pay for the rolling terms it does not use?

    The same pack (rolling off for every contact) timed with two laws, interleaved in ``repeats``
    rounds (the machine is shared and noisy): the specialised law, whose kernels contain no rolling
    code at all (``wp.static`` removes it: the kernel a developer would write without the feature),
    and the law with all four rolling models compiled in behind the runtime switch on the pair's
    model code.  Reported: median time per step of each, the median over the rounds of the ratio
    within a round (a paired comparison: slow drifts of a shared machine cancel), its range, and the
    noise (max/min of the specialised law's own repeats).
    """
    import statistics

    from ..engine.solver import Solver

    x = tiled(x1, k)
    runs = {}
    for name, allc in (("specialised", False), ("all_models_compiled", True)):
        model, state = build(x, k, rolling=False, all_models_compiled=allc)
        solver = Solver(model, state, dt=DT)
        solver.run(steps=200)  # warm-up: compile, capture, contacts formed
        runs[name] = (solver, [])
    for _ in range(repeats):
        for solver, times in runs.values():
            times.append(solver.run(steps=steps) / steps)
    spec, allc = (statistics.median(runs[n][1]) for n in ("specialised", "all_models_compiled"))
    t_spec = runs["specialised"][1]
    ratios = [b / a for a, b in zip(t_spec, runs["all_models_compiled"][1])]
    out = {"n_particles": len(x), "steps": steps, "repeats": repeats,
           "specialised_s_per_step": spec, "all_models_compiled_s_per_step": allc,
           "ratio_all_models_compiled_vs_specialised": statistics.median(ratios),
           "ratio_range": [min(ratios), max(ratios)],
           "noise_max_over_min_specialised": max(t_spec) / min(t_spec),
           # both ran the same steps: the runtime switch must not change a bit of the result
           "same_positions": bool(np.array_equal(runs["specialised"][0].state.particle_x.numpy(),
                                                 runs["all_models_compiled"][0].state.particle_x.numpy())),
           "law_specialised": repr(runs["specialised"][0].law), "law_all_models": repr(runs["all_models_compiled"][0].law)}
    log(f"unused terms (N={len(x)}, rolling off): specialised {spec * 1e3:.3f} ms/step, all four models compiled in "
        f"{allc * 1e3:.3f} ms/step (x{out['ratio_all_models_compiled_vs_specialised']:.3f} paired median); noise of repeats "
        f"x{out['noise_max_over_min_specialised']:.3f}")
    return out


def liggghts_deck(x, k, steps, warm, workdir: Path, rolling=True, law="linear") -> Path:
    """An input deck for LIGGGHTS 3.8 with the same particles, law, dt and floor (skin 0.4 mm): ``model
    hooke/stiffness`` with absolute damping, or ``model hertz`` (``limitForce on``: no tension, as ours)
    for law = "hertz"; rolling ``epsd`` (k_r = 2.25 k_n mu_r^2 R*^2 with its dashpot, as ours; LIGGGHTS'
    ``epsd2`` would be k_t R*^2 without a dashpot)."""
    from ..engine.materials import damping_from_restitution

    workdir.mkdir(parents=True, exist_ok=True)
    kx, ky = tile_grid(k)
    m = RHO * 4 / 3 * math.pi * R**3
    cn_pp, cn_w = damping_from_restitution(E_REST, KN, m / 2), damping_from_restitution(E_REST, KN, m)
    zhi = float(x[:, 2].max()) + 0.02
    data = ["LIGGGHTS data file: settled pack (rollsim bench speed)", "", f"{len(x)} atoms", "2 atom types", "",
            f"0 {TILE * kx:.10g} xlo xhi", f"0 {TILE * ky:.10g} ylo yhi", f"-0.01 {zhi:.10g} zlo zhi", "", "Atoms", ""]
    data += [f"{i + 1} 1 {2 * R:.10g} {RHO:.10g} {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}" for i, p in enumerate(x)]
    (workdir / "pack.data").write_text("\n".join(data) + "\n")
    kt = 2 / 7 * KN
    rf = "rolling_friction epsd" if rolling else "rolling_friction off"
    if law == "hertz":
        props = hertz_fixes(E_HZ, NU_HZ, E_REST, MU, MU_R, ETA_R)
        pair = f"pair_style gran model hertz tangential history {rf} limitForce on"
        floor = f"fix floor all wall/gran model hertz tangential history {rf} primitive type 2 zplane 0.0 limitForce on"
    else:
        props = [*material_fixes(KN, kt, (cn_pp, cn_w, cn_w), (0, 0, 0), MU, MU_R, ETA_R),
                 # the wall/gran parser of 3.8 takes no absolute_damping keyword: its damping is gamman x m_eff,
                 # and m_eff = m for a sphere on a wall, so gamman = c_n,wall / m gives the same c_n
                 f"fix m3w all property/global gamman peratomtypepair {pair_table(cn_w / m, cn_w / m, cn_w / m)}",
                 f"fix m4w all property/global gammat peratomtypepair {pair_table(0, 0, 0)}"]
        pair = f"pair_style gran model hooke/stiffness tangential history {rf} absolute_damping on"
        floor = f"fix floor all wall/gran model hooke/stiffness tangential history {rf} primitive type 2 zplane 0.0"

    lines = [
        "# generated by rollsim bench speed", "atom_style granular", "atom_modify map array", "boundary p p f",
        "newton off", "communicate single vel yes", "units si", "read_data pack.data",
        f"neighbor {SKIN:.10g} bin", "neigh_modify delay 0", *props, pair, "pair_coeff * *",
        f"timestep {DT:.10g}", "fix gravi all gravity 9.81 vector 0.0 0.0 -1.0", floor,
        "fix integr all nve/sphere", "thermo 100000", f"run {warm}", f"run {steps}",
    ]
    path = workdir / "in.speed"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_liggghts(workdir: Path, procs: int = 1) -> dict:
    run_deck(workdir, "in.speed", procs)
    text = (workdir / "log.liggghts").read_text()
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    t, p, steps, atoms = loops[-1]
    rss_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {"loop_s": float(t), "steps": int(steps), "atoms": int(atoms),
            "particle_steps_per_s": int(atoms) * int(steps) / float(t), "peak_rss_kb_children": rss_kb}


def ball_steps_per_s() -> dict:
    from ..params import resolve
    from ..scenes import ball_on_plate as bp

    cfg = resolve(bp.PARAMS, bp.CASES, "fig14", sets=["output.render=false"])
    summary, _, solver = bp.simulate(cfg)
    return {"case": "ball-on-plate fig14", "steps": summary["steps"], "wall_s": summary["wall_time_s"],
            "steps_per_s": summary["steps_per_s"], "builds_hash_grid": bool(solver.law.pairs),
            "cells": solver.model.grid.cell_total}


def check_sizes(sizes, quick=False) -> list[int]:
    from ..errors import ConfigError

    sizes = sizes or ([1000, 4000] if quick else [1000, 4000, 32000, 64000])
    for n in sizes:
        if n <= 0 or n % TILE_N:
            raise ConfigError("--sizes", n, f"a multiple of {TILE_N} (kx x ky tiles of the settled pack): 1000, 4000, "
                              "32000, ...")
    return sizes


def run(out: Path, quick=False, log=print, sizes=None, liggghts=True, threads=None, repeats=None) -> list[dict]:
    """The rows: per N, epsd and none on one thread, and epsd on ``threads`` threads (default: every core
    of the machine) beside LIGGGHTS with ``mpirun -np threads``.  The rows of one N are prepared first and
    then timed in ``repeats`` interleaved rounds (default 3, quick 1): each round runs every row once, a
    float64 row with its LIGGGHTS run right after.  A row's figure is the best of its runs (on a shared
    machine the load changes from minute to minute, and the best run is the least disturbed one); a ratio
    of two rows is the median of the rounds' ratios (``paired``)."""
    from ..io.output import write_json
    from ..engine.solver import Solver

    sizes_given, threads_given, repeats_given = sizes, threads, repeats
    sizes = check_sizes(sizes, quick)
    cores = os.cpu_count() or 1
    threads = cores if threads is None else threads
    steps = 300 if quick else 1000
    repeats = (1 if quick else 3) if repeats is None else int(repeats)
    x1 = settled_tile(log)
    np.savez(out / "pack.npz", x=x1)
    have_l = liggghts and shutil.which("liggghts") is not None
    rows = []
    for n in sizes:
        k = tiles(n)
        x = tiled(x1, k)
        serial = {}
        threaded = threads > 1 and n >= threads * Solver.MIN_PARTICLES_PER_THREAD
        if threads > 1 and not threaded:
            log(f"N={n:6d}: no {threads}-thread row (below {Solver.MIN_PARTICLES_PER_THREAD} particles per thread "
                f"the solver runs fewer threads)")
        configs = [(True, 1, "float64", "linear"), (False, 1, "float64", "linear"), (True, 1, "float64", "hertz")] + (
            [(True, threads, "float64", "linear")] if threaded else []) + (
            [] if quick else [(True, 1, "float32", "linear")])
        # every row of this N is prepared first, then timed in interleaved rounds: round r runs each row
        # once (a float64 row with its LIGGGHTS run right after), so that the ratio of two rows is taken
        # round by round, under the same machine load (``paired``)
        timed = []
        for rolling, nt, prec, law in configs:
            lg_runs = []
            between = None
            # LIGGGHTS beside ours: serial for the one-thread float64 rows, mpirun -np nt for the threaded
            # row (the honest many-core comparison); the float32 row reuses the serial double-precision runs
            if have_l and prec == "float64":
                name = f"n{n}-{law}-{'epsd' if rolling else 'norolling'}" + (f"-np{nt}" if nt > 1 else "")
                wd = out / "liggghts" / name
                liggghts_deck(x, k, steps, 200, wd, rolling, law=law)

                def between(r, wd=wd, nt=nt, lg_runs=lg_runs):
                    lg_runs.append(run_liggghts(wd, procs=nt))

            timed.append((prepare(x, k, rolling, steps, threads=nt, precision=prec, law=law), between, lg_runs, nt))
        for r in range(max(1, repeats)):
            for prep, between, *_ in timed:
                timed_run(prep)
                if between is not None:
                    between(r)
        for prep, between, lg_runs, nt in timed:
            row = row_of(prep)
            rolling, prec, law = prep["rolling"], prep["precision"], prep["law"]
            row["liggghts_particle_steps_per_s"] = None
            row["ratio_vs_liggghts"] = None
            if have_l:
                if lg_runs:
                    lg = max(lg_runs, key=lambda r: r["particle_steps_per_s"])
                    lg["particle_steps_per_s_repeats"] = [r["particle_steps_per_s"] for r in lg_runs]
                if prec != "float64":  # an extra row beside the same serial LIGGGHTS run (double precision)
                    pass
                elif nt == 1:
                    serial[(rolling, law)] = lg
                    row["liggghts_particle_steps_per_s_repeats"] = lg["particle_steps_per_s_repeats"]
                    row["liggghts_peak_rss_bytes_per_particle"] = lg["peak_rss_kb_children"] * 1024 / n
                else:
                    row["liggghts_np_particle_steps_per_s"] = lg["particle_steps_per_s"]
                    row["liggghts_np_particle_steps_per_s_repeats"] = lg["particle_steps_per_s_repeats"]
                    row["ratio_vs_liggghts_np"] = row["particle_steps_per_s"] / lg["particle_steps_per_s"]
                row["liggghts_particle_steps_per_s"] = serial[(rolling, law)]["particle_steps_per_s"]
                row["ratio_vs_liggghts"] = row["particle_steps_per_s"] / serial[(rolling, law)]["particle_steps_per_s"]
            rows.append(row)
            log(f"N={n:6d} {law:6s} rolling={row['rolling']:5s} threads={row['threads']} {prec}: "
                f"{row['particle_steps_per_s'] / 1e6:.3f} M particle-steps/s, "
                f"{row['contacts_per_particle']:.2f} contacts/particle, {row['bytes_per_particle']:.0f} B/particle"
                + (f", LIGGGHTS {row['liggghts_particle_steps_per_s'] / 1e6:.3f} M, ratio "
                   f"{row['ratio_vs_liggghts']:.2f}" if row["ratio_vs_liggghts"] else "")
                + (f"; LIGGGHTS -np {row['threads']} {row['liggghts_np_particle_steps_per_s'] / 1e6:.3f} M, ratio "
                   f"{row['ratio_vs_liggghts_np']:.2f}" if row.get("ratio_vs_liggghts_np") else ""))
    unused = unused_terms(x1, k=1 if quick else 2, steps=100 if quick else 200, repeats=3 if quick else 7, log=log)
    ball = ball_steps_per_s()
    log(f"N=1 (ball, {ball['case']}): {ball['steps_per_s']:.0f} steps/s; hash grid built: {ball['builds_hash_grid']}")
    write_json(out / "speed.json", rows)
    write_json(out / "ball.json", ball)
    write_json(out / "unused_terms.json", unused)
    _plot(out, rows)
    _markdown(out, rows, ball, unused, quick, have_l, command=_command(quick, sizes_given, threads_given, repeats_given))
    return rows


def _plot(out, rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for law, roll, style in (("linear", "epsd", "-o"), ("linear", "none", "--s"), ("hertz", "epsd", "-.d")):
        sel = [r for r in rows if r["rolling"] == roll and r["threads"] == 1 and r["precision"] == "float64"
               and r.get("law", "linear") == law]
        if not sel:
            continue
        ns = [r["n_particles"] for r in sel]
        ax.loglog(ns, [r["wall_s"] / r["steps"] for r in sel], style, label=f"rollsim, {law}, rolling {roll}")
        lg = [(r["n_particles"], r["n_particles"] / r["liggghts_particle_steps_per_s"]) for r in sel
              if r["liggghts_particle_steps_per_s"]]
        if lg:
            ax.loglog(*zip(*lg), style, color="grey", label=f"LIGGGHTS 3.8, {law}, rolling {'epsd' if roll == 'epsd' else 'off'}")
    par = [r for r in rows if r["threads"] > 1]
    if par:
        ax.loglog([r["n_particles"] for r in par], [r["wall_s"] / r["steps"] for r in par], "-^", color="C2",
                  label=f"rollsim, epsd, {par[0]['threads']} threads")
        lg = [(r["n_particles"], r["n_particles"] / r["liggghts_np_particle_steps_per_s"]) for r in par
              if r.get("liggghts_np_particle_steps_per_s")]
        if lg:
            ax.loglog(*zip(*lg), "-^", color="dimgrey", label=f"LIGGGHTS 3.8, epsd, mpirun -np {par[0]['threads']}")
    ns = np.array(sorted({r["n_particles"] for r in rows}), dtype=float)
    ref = [r for r in rows if r["rolling"] == "epsd"][0]
    ax.loglog(ns, ref["wall_s"] / ref["steps"] * ns / ns[0], ":", color="k", lw=0.8, label="linear in N")
    ax.set_xlabel("particles N")
    ax.set_ylabel("wall time per step [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("settled pack, dt = 1e-5 s")
    fig.tight_layout()
    tmp = out / "speed.tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out / "speed.png")


def _command(quick, sizes, threads, repeats) -> str:
    """The command line that reproduces the page (``--out`` aside)."""
    return "rollsim bench speed" + (" --quick" if quick else "") + (
        " --sizes " + " ".join(str(n) for n in sizes) if sizes else "") + (
        f" --threads {threads}" if threads is not None else "") + (f" --repeats {repeats}" if repeats is not None else "")


def _paired_text(a: dict, b: dict) -> str:
    """``paired(a, b)`` as the page writes it: x median (lo-hi)."""
    return "x{median:.2f} ({lo:.2f}-{hi:.2f})".format(**paired(a, b))


def _markdown(out, rows, ball, unused, quick, have_l, command="rollsim bench speed"):
    from ..io.output import write_text

    md = ["# Speed", "", f"`{command}` (LIGGGHTS 3.8 side by side in the same "
          "run" + ("" if have_l else ": not on PATH, skipped") + "; 'LIGGGHTS [M]' is one serial process, the "
          "ratio is ours / LIGGGHTS serial; a threads > 1 row is also compared with LIGGGHTS under mpirun with "
          "as many processes)", "",
          "| N | law | rolling | threads | precision | rollsim [M particle-steps/s] | LIGGGHTS [M] | ratio ours/LIGGGHTS | "
          "LIGGGHTS -np T [M] | ratio vs -np T | contacts/particle | rebuilds/1000 steps | bytes/particle (ours) | "
          "LIGGGHTS peak RSS/particle | shares: search / forces / step counter / host |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["kernel_shares"]
        shares = "-" if s is None else (f"{s['neighbour_search']:.0%} / {s['contact_forces']:.0%} / "
                                        f"{s['integration']:.0%} / {s['host_overhead']:.0%}")
        lnp = r.get("liggghts_np_particle_steps_per_s")
        lnp_txt = "-" if lnp is None else f"{lnp / 1e6:.3f}"
        rnp = "-" if r.get("ratio_vs_liggghts_np") is None else f"{r['ratio_vs_liggghts_np']:.2f}"
        lg = r["liggghts_particle_steps_per_s"]
        lg_txt = "-" if lg is None else f"{lg / 1e6:.3f}"
        ratio = "-" if r["ratio_vs_liggghts"] is None else f"{r['ratio_vs_liggghts']:.2f}"
        rss = r.get("liggghts_peak_rss_bytes_per_particle")
        rss_txt = "-" if rss is None else f"{rss:.0f}"
        md.append(f"| {r['n_particles']} | {r.get('law', 'linear')} | {r['rolling']} | {r['threads']} | {r['precision']} | "
                  f"{r['particle_steps_per_s'] / 1e6:.3f} | {lg_txt} | {ratio} | {lnp_txt} | {rnp} | "
                  f"{r['contacts_per_particle']:.2f} | {r['rebuilds_per_1000_steps']:.1f} | "
                  f"{r['bytes_per_particle']:.0f} | {rss_txt} | {shares} |")
    reps = len(rows[0]["wall_s_repeats"]) if rows else 0
    md += ["", f"Each figure is the best of {reps} timed run(s) of {rows[0]['steps'] if rows else 0} steps. The rows "
           "of one N are timed in interleaved rounds: each round runs every row once, a float64 row with its "
           "LIGGGHTS run right after it (every run in speed.json: `wall_s_repeats`, `liggghts_*_repeats`). A "
           "ratio of two of our rows below is the median of the rounds' ratios (their range in brackets): two "
           "rows of one round met the same machine load. The spread "
           "of our runs (slowest / fastest) per row: " + ", ".join(
               f"{max(r['wall_s_repeats']) / min(r['wall_s_repeats']):.2f}" for r in rows) + ".",
           "", "Hertz-Mindlin (E = " + f"{E_HZ:g} Pa, nu = {NU_HZ:g}, e = {E_REST:g}, the same friction and epsd; "
           "LIGGGHTS `model hertz ... limitForce on`) against the linear law on the same pack, one thread, time per "
           "step: " + ", ".join(
        f"N = {n}: rollsim {_paired_text(a, b)}" + (
            f", LIGGGHTS x{b['liggghts_particle_steps_per_s'] / a['liggghts_particle_steps_per_s']:.2f}"
            if a.get("liggghts_particle_steps_per_s") and b.get("liggghts_particle_steps_per_s") else "")
        for n in sorted({r['n_particles'] for r in rows})
        for a in rows if a["n_particles"] == n and a.get("law") == "hertz"
        for b in rows if b["n_particles"] == n and b.get("law", "linear") == "linear" and b["rolling"] == "epsd"
        and b["threads"] == 1 and b["precision"] == "float64") + ".",
           "", "Cost of rolling resistance (epsd vs none, same pack): " + ", ".join(
        f"N = {n}: {100 * (paired(a, b)['median'] - 1):+.1f} %" for n in sorted({r['n_particles'] for r in rows})
        for a in rows if a["n_particles"] == n and a["rolling"] == "epsd" and a["threads"] == 1
        and a["precision"] == "float64" and a.get("law", "linear") == "linear"
        for b in rows if b["n_particles"] == n and b["rolling"] == "none") + ".", "",
        "Threads (epsd): " + (", ".join(
            f"N = {n}: {b['threads']} threads {_paired_text(a, b)} over one"
            for n in sorted({r['n_particles'] for r in rows})
            for a in rows if a["n_particles"] == n and a["rolling"] == "epsd" and a["threads"] == 1
            and a["precision"] == "float64" and a.get("law", "linear") == "linear"
            for b in rows if b["n_particles"] == n and b["threads"] > 1) or "one core only") + ".", "",
        "float32 (epsd, one thread): " + (", ".join(
            f"N = {n}: {_paired_text(a, b)} over float64"
            for n in sorted({r['n_particles'] for r in rows})
            for a in rows if a["n_particles"] == n and a["rolling"] == "epsd" and a["threads"] == 1
            and a["precision"] == "float64" and a.get("law", "linear") == "linear"
            for b in rows if b["n_particles"] == n and b["precision"] == "float32") or "not measured (--quick)")
        + "; its errors against the references are in `rollsim bench accuracy` (float32 rows).", "",
        f"Unused terms (N = {unused['n_particles']}, rolling off for every contact, {unused['repeats']} interleaved "
        f"rounds of {unused['steps']} steps, medians): the specialised law (no rolling code compiled: the kernel "
        f"one would write without the feature) {unused['specialised_s_per_step'] * 1e3:.3f} ms/step; the same pack "
        f"with all four rolling models compiled in behind a runtime switch {unused['all_models_compiled_s_per_step'] * 1e3:.3f}"
        f" ms/step (x{unused['ratio_all_models_compiled_vs_specialised']:.3f} median of the paired rounds, range "
        f"{unused['ratio_range'][0]:.3f}-{unused['ratio_range'][1]:.3f}); noise (max/min of the specialised "
        f"repeats) x{unused['noise_max_over_min_specialised']:.3f}; final positions bitwise equal: "
        f"{'yes' if unused['same_positions'] else 'NO'}. A scene pays only for the models its pairs use.", "",
        f"N = 1 ({ball['case']}): {ball['steps_per_s']:.0f} steps/s ({ball['steps']} steps in {ball['wall_s']:.2f} s); "
        f"hash grid built: {'yes' if ball['builds_hash_grid'] else 'no'} ({ball['cells']} cell).", "",
        "LIGGGHTS peak RSS is the process's whole resident set (binary, MPI and libraries included), so it "
        "overstates the per-particle cost at small N; ours counts the device arrays only."]
    write_text(out / "speed.md", "\n".join(md) + "\n")
