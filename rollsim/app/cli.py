"""Command line: ``rollsim list | show | run | sweep | calibrate | status | angle | render | bench | compare-paper``.

Bad input (unknown key, value out of range, a non-empty --out) prints one line
``rollsim: error: ...`` naming the parameter and exits with code 2, without a traceback; the exit
codes are in ``entry.py``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..errors import ConfigError
from .entry import Parser, add_run_args, guard, threads_option
from ..runs.runner import resume, run_scene


def _fmt(v) -> str:
    if v is None:
        return "auto"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:g}"
    return str(v)


def cmd_list(args) -> int:
    from ..runs.registry import all_scenes, scene_files

    if args.folder is not None:
        if not Path(args.folder).is_dir():
            raise ConfigError("FOLDER", args.folder, "a folder of scene files (*.py)")
        found = scene_files(Path(args.folder))
        if not found:
            raise ConfigError("FOLDER", args.folder, "a folder holding at least one scene file (*.py)")
        for path, mod in found:
            if isinstance(mod, ConfigError):
                print(f"{str(path):32s} not a scene: {mod.allowed}")
                continue
            print(f"{str(path):32s} {mod.NAME}: {mod.DESCRIPTION}")
            for case, c in mod.CASES.items():
                print(f"  --case {case:12s} {c.description}")
        return 0
    for name, mod in all_scenes().items():
        print(f"{name:16s} {mod.DESCRIPTION}")
        for case, c in mod.CASES.items():
            print(f"  --case {case:12s} {c.description}")
    return 0


def cmd_show(args) -> int:
    from ..params import resolve
    from ..runs.registry import get_scene

    mod = get_scene(args.scene)
    cfg = resolve(mod.PARAMS, mod.CASES, args.case)
    print(f"{mod.NAME}" + (f" ({mod.SCENE_FILE})" if getattr(mod, "SCENE_FILE", None) else "")
          + (f" --case {args.case}: {mod.CASES[args.case].description}" if args.case else ""))
    print(f"{'key (--set KEY=VALUE)':24s} {'value':>14s}  {'unit':10s} {'allowed':34s} meaning")
    for p in mod.PARAMS:
        print(f"{p.key:24s} {_fmt(cfg[p.key]):>14s}  {p.unit:10s} {p.allowed():34s} {p.help}")
    return 0


def cmd_run(args) -> int:
    from ..runs.registry import get_scene

    threads = threads_option(args.threads)

    if args.resume:
        if args.scene or args.case or args.config or args.out or args.overwrite:
            raise ConfigError("--resume", args.resume, "alone: the scene, case and configuration come from "
                              "DIR/config.toml (only --set output.*=... and --checkpoint-every may be given)")
        return resume(Path(args.resume), args.set, args.checkpoint_every, threads=threads,
                      command_line=args.command_line, progress=not args.quiet)
    if not args.scene and not args.out:
        args.parser.print_usage(sys.stderr)
        print("rollsim run: give a scene and --out DIR (see 'rollsim list'), or --resume DIR", file=sys.stderr)
        return 2
    if not args.scene:
        raise ConfigError("SCENE", "(none given)", "a scene name (see 'rollsim list'), or --resume DIR")
    if not args.out:
        raise ConfigError("--out", "(none given)", "an output directory (new or empty)")
    return run_scene(get_scene(args.scene), args.case, args.config, args.set, args.out, args.overwrite,
                     not args.quiet, args.checkpoint_every, threads=threads, command_line=args.command_line)


def cmd_status(args) -> int:
    """``rollsim status DIR`` (``rollsim/app/status.py``)."""
    from .status import status

    return status(Path(args.dir))


def cmd_angle(args) -> int:
    """The angle of repose of any pile file, by every method of ``rollsim.measure.repose``."""
    import numpy as np

    from ..io.output import json_text
    from ..io.pilefile import read_pile, select_base
    from ..io.plots import plot_pile_profile
    from ..measure.repose import MIN_LAYERS, angle_of_repose

    if args.sectors < 3:
        raise ConfigError("--sectors", args.sectors, "an integer >= 3")
    if args.views < 1:
        raise ConfigError("--views", args.views, "an integer >= 1")
    if args.base_z is not None and not math.isfinite(args.base_z):
        raise ConfigError("--base-z", args.base_z, "a finite height in metres")
    pile = read_pile(args.file, args.frame, skip_partial=args.skip_partial)
    keep, z0, how = select_base(pile, base_z=args.base_z, base_types=args.base_types, base_ids=args.base_ids,
                                lowest_layer=args.lowest_layer)
    x, r = pile.x[keep], pile.radius[keep]
    if len(x) < 10:
        raise ConfigError("FILE", args.file, "a pile of at least 10 particles above its base")
    if args.center == "auto":
        center = (float(x[:, 0].mean()), float(x[:, 1].mean()))
    else:
        try:
            center = tuple(float(v) for v in args.center.split(","))
        except ValueError:
            center = ()
        if len(center) != 2 or not all(math.isfinite(v) for v in center):
            raise ConfigError("--center", args.center, "X,Y in metres (finite), or auto (the particles' centroid)")
    above = int(np.count_nonzero(x[:, 2] + r > z0))
    if above < 10:
        raise ConfigError("the base", how, f"a base below the pile: {above} of the file's {len(x)} particles reach above "
                          f"its top z = {z0:.6g} m, at least 10 must (a lower --base-z, other --base-types or --base-ids)")
    rep = angle_of_repose(x, r, z0=z0, center=center, sectors=args.sectors, views=args.views)
    if not math.isfinite(rep.angle_deg):
        raise ConfigError("FILE", args.file, f"a heap whose flanks can be fitted: no sector of the {above} particles "
                          f"above the base ({how}) has a slope to fit (a heap lower than "
                          f"{MIN_LAYERS:g} diameters, or too few particles per sector)")
    png = None if args.no_png else Path(args.png or Path(args.file).with_name(Path(args.file).stem + "-angle.png"))
    if png is not None:
        plot_pile_profile(png, rep, f"{Path(args.file).name}: {len(x)} particles")
    out = rep.as_dict() | {"n_particles": int(len(x)), "base_z": z0, "base": how, "center": list(center),
                           "file": str(args.file), "skipped": pile.skipped, "profile_png": str(png) if png else None}
    if args.json:
        print(json_text(out))  # NaN as null: strict JSON
        return 0
    print(f"{args.file}: {len(x)} particles above the base ({how}), axis at ({center[0]:.4g}, {center[1]:.4g}) m")
    if pile.skipped:
        print(f"  read leniently (--skip-partial): {pile.skipped}")
    print(f"  angle of repose (sector fits of the free surface) {rep.angle_deg:.2f} deg, scatter of "
          f"{len(rep.sector_angles_deg)} sectors {rep.sector_std_deg:.2f} deg")
    def deg(v):
        return f"{v:.2f}" if math.isfinite(v) else "n/a"

    print(f"  height and base diameter, atan(2H/D)              {deg(rep.height_diameter_angle_deg)} deg "
          f"(H = {rep.height * 1e3:.2f} mm, D = {2 * rep.footprint_radius * 1e3:.2f} mm)")
    print(f"  side-view silhouette ({2 * args.views} flanks)             {deg(rep.silhouette_angle_deg)} deg, "
          f"scatter {deg(rep.silhouette_std_deg)} deg")
    if png is not None:
        print(f"wrote {png}")
    return 0


def cmd_render(args) -> int:
    from ..io.render import render_output_dir

    for path in render_output_dir(Path(args.dir), out=args.out, frame=args.frame, all_frames=args.all,
                                  color_by=args.color_by, log=print):
        print(f"wrote {path}")
    return 0


def cmd_compare(args) -> int:
    from ..studies.compare import paper_comparison

    path = paper_comparison(Path(args.out), progress=sys.stderr.isatty())
    print(f"wrote {path}")
    return 0


def cmd_bench(args) -> int:
    import shlex

    from ..io.output import prepare_out_dir

    if args.what == "speed":
        from ..studies.bench_speed import check_sizes

        check_sizes(args.sizes, args.quick)
        if args.threads is not None and args.threads < 1:
            raise ConfigError("--threads", args.threads, "an integer >= 1")
        if args.repeats is not None and not 1 <= args.repeats <= 20:
            raise ConfigError("--repeats", args.repeats, "an integer from 1 to 20")
    out = prepare_out_dir(args.out, args.overwrite)
    command = "rollsim " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "rollsim bench"

    def log(msg):
        print(msg, flush=True)

    if args.what == "stability":
        from ..studies.stability import run_cases, write_report

        outcomes = run_cases(args.case or None, quick=args.quick, log=log)
        write_report(outcomes, out, command)
        failed = [o.name for o in outcomes if o.passed is False]
        print(f"wrote {out / 'stability.md'}" + (f"; FAILED: {', '.join(failed)}" if failed else "; all passed"))
        return 1 if failed else 0
    if args.case:
        raise ConfigError("--case", args.case, "only with 'rollsim bench stability'")
    if args.pile_ensembles and args.what != "accuracy":
        raise ConfigError("--pile-ensembles", " ".join(args.pile_ensembles), "only with 'rollsim bench accuracy'")
    if args.what == "accuracy":
        from ..studies.bench_accuracy import run

        run(out, quick=args.quick, log=log, pile_ensembles=[Path(d) for d in args.pile_ensembles] or None)
        print(f"wrote {out / 'accuracy.md'}, accuracy.csv, accuracy.png")
        return 0
    from ..studies.bench_speed import run

    run(out, quick=args.quick, log=log, sizes=args.sizes, liggghts=not args.no_liggghts, threads=args.threads,
        repeats=args.repeats)
    print(f"wrote {out / 'speed.md'}, speed.json, speed.png")
    return 0


def cmd_sweep(args) -> int:
    """A parameter sweep on Dask (rollsim/sweep.py); exit 1 if a point failed, 130 if interrupted."""
    from ..params import specs_of
    from ..runs.registry import get_scene, scene_ref, scene_versions
    from ..studies.sweep import run
    from ..studies.sweep_design import PRESETS, SCENE_AGGREGATES, define, parse_lists

    if args.preset:
        if args.preset not in PRESETS:
            raise ConfigError("--preset", args.preset, "one of " + ", ".join(PRESETS))
        pr = PRESETS[args.preset]
        if args.grid or args.zip or args.case:
            raise ConfigError("--preset", args.preset, "without --grid, --zip or --case (the preset defines them; "
                              "--set adds common settings)")
        if args.scene not in (None, pr["scene"]):
            raise ConfigError("SCENE", args.scene, f"'{pr['scene']}' (the scene of preset {args.preset})")
        mod = get_scene(pr["scene"])
        defn = define(pr["scene"], pr["case"], pr["grid"], pr["zip"], [*pr["sets"], *args.set], args.preset,
                      args.seeds or pr.get("seeds", 1))
    else:
        if not args.scene:
            raise ConfigError("SCENE", "(none given)", "a scene name (see 'rollsim list'), or --preset NAME")
        mod = get_scene(args.scene)
        specs = specs_of(mod)
        grid = parse_lists(args.grid, "--grid", specs)
        zipped = parse_lists(args.zip, "--zip", specs)
        both = set(grid) & set(zipped)
        if both:
            raise ConfigError("--zip", sorted(both)[0], "a key not also in --grid")
        if not grid and not zipped and not (args.seeds or 1) > 1:
            raise ConfigError("--grid", "(none given)", "at least one --grid KEY=V1,V2,... (or --zip; or "
                              "--seeds K > 1 alone: K replicates of one configuration)")
        defn = define(scene_ref(mod), args.case, grid, zipped, args.set, seeds=args.seeds or 1)
        files = scene_versions([scene_ref(mod)])
        if files:
            defn["scene_files"] = files
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "an integer >= 1")
    if args.seeds is not None and not 1 <= args.seeds <= 1000:
        raise ConfigError("--seeds", args.seeds, "an integer from 1 to 1000")
    if args.checkpoint_every:
        from ..io.checkpoint import parse_interval

        parse_interval(args.checkpoint_every)

    def log(msg):
        print(msg, flush=True)

    if args.report_only and not (Path(args.out) / "sweep.json").is_file():
        raise ConfigError("--report-only", args.out, "a sweep directory (one with sweep.json)")
    res = run(defn, Path(args.out), workers=args.workers, scheduler=args.scheduler, overwrite=args.overwrite,
              checkpoint_every=args.checkpoint_every, calibrate=args.calibrate, over=args.over, log=log,
              report_only=args.report_only)
    rows = res["rows"]
    failed = [r for r in rows if r["status"] == "failed"]
    done = [r for r in rows if r["status"] == "done"]
    print(f"sweep: {len(done)} of {len(rows)} runs done, {len(failed)} failed, in {res['wall_time_s']:.0f} s "
          f"(wall); tables {Path(args.out) / 'sweep.csv'}, points.csv" + "".join(f", {p.name}" for p in res["plots"]))
    for r in failed:
        print(f"  {r['id']} failed: {r['error']}")
    if defn.get("seeds", 1) > 1 and len(res["points"]) == 1:  # an ensemble of one configuration: its statistics
        for line in _ensemble_lines(res["points"][0], SCENE_AGGREGATES.get(defn["scene"], [])):
            print(line)
    cal = res.get("calibration")
    if cal:
        for c in cal["results"]:
            where = ", ".join(f"{k} = {v}" for k, v in c.items() if k not in (cal["over"], "interval", "reached",
                                                                               "swept_range", "values"))
            if c["reached"]:
                lo, hi = c["interval"]
                print(f"calibration{(' (' + where + ')') if where else ''}: {cal['quantity']} = {cal['target']:g} at "
                      f"{cal['over']} = {c[cal['over']]:.4g} (interval {_fmt_opt(lo)} … {_fmt_opt(hi)})")
            else:
                print(f"calibration{(' (' + where + ')') if where else ''}: {cal['quantity']} = {cal['target']:g} is "
                      f"not reached over {cal['over']} in {c['swept_range']}")
    if res["interrupted"]:
        print("rollsim: sweep interrupted; rerun the same command to continue (finished points are kept)",
              file=sys.stderr)
        return 130
    return 1 if failed else 0


def cmd_calibrate(args) -> int:
    """The value of one parameter that reproduces a measured quantity (rollsim/studies/calibrate.py); exit
    2 on bad input (an unreachable target included), 130 if interrupted (rerun to continue)."""
    from ..runs.registry import get_scene, scene_ref, scene_versions
    from ..studies import calibrate as cal
    from ..studies import calibrate_input as ci

    mod = get_scene(args.scene)
    if not ((len(args.target), len(args.over)) in ((1, 1), (2, 2))):
        raise ConfigError("--target" if len(args.target) not in (1, 2) else "--over",
                          f"{len(args.target)} --target and {len(args.over)} --over",
                          "one --target QTY=VALUE+-U and one --over KEY=LO,HI, or two of each (both parameters "
                          "from two measurements)")
    targets, measures = ci.parse_targets(args.target, mod, args.case)
    overs = ci.parse_overs(args.over, measures, args.set)
    design = None
    if len(targets) == 2:
        from ..studies import calibrate_joint as cjs

        defn = cjs.define(scene_ref(mod), args.case, args.set, targets, overs, args.tolerance, args.budget,
                          measures=[(scene_ref(m), c) for m, c in measures])
        design = (cjs.calibrate_runs, cjs.write_outputs)
    else:
        defn = cal.define(scene_ref(mod), args.case, args.set, targets[0], overs[0], args.tolerance, args.budget)
    files = scene_versions([scene_ref(mod), *[scene_ref(m) for m, _ in measures]])
    if files:
        defn["scene_files"] = files
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "an integer >= 1")
    if args.checkpoint_every:
        from ..io.checkpoint import parse_interval

        parse_interval(args.checkpoint_every)
    res = cal.run(defn, Path(args.out), workers=args.workers, scheduler=args.scheduler, overwrite=args.overwrite,
                  checkpoint_every=args.checkpoint_every, log=lambda m: print(m, flush=True), design=design)
    if "keys" in defn:
        ivs = ", ".join(f"{k} {'unbounded' if v is None else f'[{v[0]:.4g}, {v[1]:.4g}]'}"
                        for k, v in zip(res["keys"], res["intervals"]))
        print(f"calibration: ({', '.join(res['keys'])}) = ({res['estimate'][0]:.4g}, {res['estimate'][1]:.4g}); "
              f"simultaneous 95 %: {ivs}; " + ("identifiable" if res["identifiable"] else "NOT identifiable from "
              "these measurements") + f"; {res['runs']} runs, stopped on {res['stopping']}; "
              f"{Path(args.out) / 'report.md'}")
        return 0
    lo, hi = res["interval"]
    ends = [f"{lo:.4g}" + ("" if res["bounded_lo"] else " (the bracket's end)"),
            f"{hi:.4g}" + ("" if res["bounded_hi"] else " (the bracket's end)")]
    print(f"calibration: {res['key']} = {res['value']:.4g}, 95 % interval [{ends[0]}, {ends[1]}] "
          f"(+-{res['half_width']:.3g}, set by {res['width_by']}) for {res['quantity']} = {res['target']:g} +- "
          f"{res['u95']:g}; {res['runs']} runs, stopped on {res['stopping']}; {Path(args.out) / 'report.md'}")
    return 0


def _ensemble_lines(point: dict, aggregates) -> list[str]:
    """The mean, sample standard deviation and 95 % half-width (Student t) of each averaged quantity of an
    ensemble of one configuration (its row of points.csv)."""
    import math

    lines = [f"ensemble of {point['n']} seeds ({point['seeds'].replace(';', ', ')}): mean +- 95 % half-width "
             "(Student t), standard deviation"]
    for key, prefix in aggregates:
        m, sd, hw = (point[f"{prefix}_{s}"] for s in ("mean", "std", "ci95"))
        if math.isfinite(m):
            lines.append(f"  {key} = {m:.4g} +- {hw:.2g} (std {sd:.2g})" if math.isfinite(hw)
                         else f"  {key} = {m:.4g} (one seed: no interval)")
    return lines


def _fmt_opt(v):
    return "?" if v is None else f"{v:.4g}"


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    ap = Parser(prog="rollsim", description="DEM with rolling resistance on NVIDIA Warp")
    ap.add_argument("--version", action="version", version=f"rollsim {__version__}")
    sub = ap.add_subparsers(dest="cmd", metavar="COMMAND", parser_class=Parser)
    p = sub.add_parser("list", help="scenes and their cases (or the scene files in FOLDER)")
    p.add_argument("folder", nargs="?", help="a folder of scene files")
    p.set_defaults(func=cmd_list)
    p = sub.add_parser("show", help="every parameter of a scene: key, value, unit, allowed range, meaning")
    p.add_argument("scene")
    p.add_argument("--case")
    p.set_defaults(func=cmd_show)
    p = sub.add_parser("run", help="run a scene (or --resume DIR)")
    p.add_argument("scene", nargs="?")
    add_run_args(p, resume=True)
    p.set_defaults(func=cmd_run, parser=p)
    p = sub.add_parser("sweep", help="a parameter sweep, each point a run, in parallel on Dask")
    p.add_argument("scene", nargs="?")
    p.add_argument("--case", help="a named case every point starts from")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a swept key (repeatable: the points are the Cartesian product)")
    p.add_argument("--zip", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="keys swept together (equal-length lists, one point per position)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting common to every point")
    p.add_argument("--seeds", type=int, metavar="K", help="K realisations of every point (seeds S, S+1, ...; S the "
                   "common seed): points.csv gives each point's mean and 95 %% confidence half-width; without "
                   "--grid, an ensemble of one configuration")
    p.add_argument("--preset", help="a documented sweep: paper-pile-study, pile-size")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep directory (rerun the command to resume)")
    p.add_argument("--overwrite", action="store_true", help="clear DIR and start again")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--calibrate", metavar="QTY=TARGET", help="interpolate to the swept value giving QTY = TARGET")
    p.add_argument("--over", metavar="KEY", help="the swept key to calibrate (with --calibrate)")
    p.add_argument("--checkpoint-every", metavar="T", help="checkpoint interval of each point (default 1min)")
    p.add_argument("--report-only", action="store_true", help="run nothing: the tables, plots and report of the "
                   "points finished so far (a sweep cut short)")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("calibrate", help="the value of a parameter that reproduces a measured quantity, with its "
                       "95 %% interval, by a sequential design of runs on Dask")
    p.add_argument("scene")
    p.add_argument("--case", help="the case every run starts from")
    p.add_argument("--target", action="append", default=[], metavar="[SCENE[/CASE]:]QTY=VALUE+-U",
                   help="the measured quantity and its 95 %% half-width U (0 allowed), e.g. "
                        "angle_of_repose_deg=26.5+-0.5; with two, the second may be another test's, e.g. "
                        "drum/drum:dynamic_angle_deg=39+-0.5")
    p.add_argument("--over", action="append", default=[], metavar="KEY=LO,HI", help="the parameter and its bracket")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting common to every run")
    p.add_argument("--tolerance", type=float, metavar="W", help="stop once the interval's half-width is <= W")
    p.add_argument("--budget", metavar="RUNS|TIME", help="stop after this many runs (e.g. 40) or this much wall "
                   "time (e.g. 10min); default 200 runs")
    p.add_argument("--out", required=True, metavar="DIR", help="calibration directory (rerun the command to resume)")
    p.add_argument("--overwrite", action="store_true", help="clear DIR and start again")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--checkpoint-every", metavar="T", help="checkpoint interval of each run (default 1min)")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("status", help="is a run (or sweep) directory complete, or where can it resume")
    p.add_argument("dir")
    p.set_defaults(func=cmd_status)
    p = sub.add_parser("angle", help="the angle of repose of a pile file (.vtu, .pvd, LIGGGHTS dump, CSV) by "
                       "every method")
    p.add_argument("file", help="rollsim .vtu/.pvd, a LIGGGHTS 'dump custom' (id type x y z radius, any order) or "
                   "a CSV with x, y, z, r columns")
    p.add_argument("--frame", type=int, metavar="N", help=".pvd: frame N (default the last)")
    p.add_argument("--skip-partial", action="store_true", help="a dump whose last snapshot is cut short: read the "
                   "snapshot before it (and say so) instead of refusing the file")
    p.add_argument("--base-z", type=float, metavar="Z", help="the base's top height [m]")
    p.add_argument("--base-types", metavar="T[,T...]", help="particle types that are the base (e.g. 2)")
    p.add_argument("--base-ids", metavar="A-B[,...]", help="particle ids that are the base (e.g. 1-1200)")
    p.add_argument("--lowest-layer", action="store_true", help="the lowest layer of particles is the base")
    p.add_argument("--center", default="auto", metavar="X,Y", help="the pile's axis [m] (default auto: the "
                   "centroid of the particles above the base)")
    p.add_argument("--sectors", type=int, default=8, help="sectors of the free-surface fit (default 8)")
    p.add_argument("--views", type=int, default=4, help="silhouette view directions (default 4)")
    p.add_argument("--png", metavar="FILE.png", help="the profile plot (default FILE-angle.png beside FILE)")
    p.add_argument("--no-png", action="store_true", help="write no plot")
    p.add_argument("--json", action="store_true", help="print one JSON object (angle_of_repose_deg: the primary)")
    p.set_defaults(func=cmd_angle)
    p = sub.add_parser("render", help="render a pile output directory off-screen to PNG")
    p.add_argument("dir", help="an output directory of 'rollsim run poured-pile'")
    p.add_argument("--out", metavar="FILE.png", help="output file (default DIR/pile.png, or DIR/renders/ with --all)")
    p.add_argument("--frame", type=int, metavar="N", help="render frame N of DIR/pile.pvd instead of final.vtu")
    p.add_argument("--all", action="store_true", help="render every frame, on one colour range, and an animated pour.gif")
    p.add_argument("--color-by", choices=("speed", "height"), default="height")
    p.set_defaults(func=cmd_render)
    p = sub.add_parser("bench", help="benchmarks: accuracy (speed against error), speed, stability (hard cases)")
    p.add_argument("what", choices=("accuracy", "speed", "stability"))
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="clear a non-empty --out first")
    p.add_argument("--quick", action="store_true", help="a short version (under 2 minutes; the tests run it)")
    p.add_argument("--case", action="append", metavar="NAME", help="stability: run only this case (repeatable)")
    p.add_argument("--sizes", type=int, nargs="+", metavar="N", help="speed: particle counts (default 1k 4k 32k 64k)")
    p.add_argument("--no-liggghts", action="store_true", help="speed: skip the LIGGGHTS side-by-side runs")
    p.add_argument("--threads", type=int, metavar="T", help="speed: threads of the parallel row (default: the "
                   "machine's cores; 1: none)")
    p.add_argument("--repeats", type=int, metavar="R", help="speed: timed runs per row, ours and LIGGGHTS "
                   "alternating, best of each (default 3; --quick 1)")
    p.add_argument("--pile-ensembles", nargs="+", default=[], metavar="DIR", help="accuracy: the pile rows from "
                   "these sweeps of the converged pile (bench/pile_cost.py's) instead of small piles run here")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("compare-paper", help="run every paper case and write the comparison table")
    p.add_argument("--out", default="docs/paper-comparison.md", metavar="FILE.md")
    p.set_defaults(func=cmd_compare)
    return ap


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:  # bare 'rollsim': what it can do
        parser.print_help(sys.stderr)
        return 2
    args.command_line = ["rollsim", *argv] if argv is not None else list(sys.argv)  # provenance
    return guard(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
