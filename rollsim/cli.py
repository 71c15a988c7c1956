"""Command line: ``rollsim list | show | run | render | bench | compare-paper``.

Bad input (unknown key, value out of range, a non-empty --out) prints one line
``rollsim: error: ...`` naming the parameter and exits with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import ConfigError, SimulationError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _fmt(v) -> str:
    if v is None:
        return "auto"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:g}"
    return str(v)


def cmd_list(args) -> int:
    from .registry import all_scenes

    for name, mod in all_scenes().items():
        print(f"{name:16s} {mod.DESCRIPTION}")
        for case, c in mod.CASES.items():
            print(f"  --case {case:12s} {c.description}")
    return 0


def cmd_show(args) -> int:
    from .params import resolve
    from .registry import get_scene

    mod = get_scene(args.scene)
    cfg = resolve(mod.PARAMS, mod.CASES, args.case)
    print(f"{mod.NAME}" + (f" --case {args.case}: {mod.CASES[args.case].description}" if args.case else ""))
    print(f"{'key (--set KEY=VALUE)':24s} {'value':>14s}  {'unit':10s} {'allowed':34s} meaning")
    for p in mod.PARAMS:
        print(f"{p.key:24s} {_fmt(cfg[p.key]):>14s}  {p.unit:10s} {p.allowed():34s} {p.help}")
    return 0


def _run_scene(mod, case, config_path, sets, out, overwrite, progress=True) -> int:
    from .output import prepare_out_dir, write_text
    from .params import read_toml, resolve, to_toml

    config = read_toml(config_path) if config_path else None
    if config and config.get("scene") not in (None, mod.NAME):
        raise ConfigError("scene", config.get("scene"), f"'{mod.NAME}' (the scene being run)")
    cfg = resolve(mod.PARAMS, mod.CASES, case, config, sets)
    if config and case is None:
        case = config.get("case")
    out_dir = prepare_out_dir(out, overwrite)
    write_text(out_dir / "config.toml", to_toml(cfg, mod.NAME, case))
    summary = mod.run(cfg, out_dir, case, progress=progress and sys.stderr.isatty())
    if hasattr(mod, "report"):
        print(mod.report(summary))
    print(f"outputs in {out_dir.resolve()}")
    return 0


def cmd_run(args) -> int:
    from .registry import get_scene

    return _run_scene(get_scene(args.scene), args.case, args.config, args.set, args.out, args.overwrite)


def cmd_render(args) -> int:
    from .render import render_output_dir

    for path in render_output_dir(Path(args.dir), out=args.out, frame=args.frame, all_frames=args.all,
                                  color_by=args.color_by):
        print(f"wrote {path}")
    return 0


def cmd_compare(args) -> int:
    from .compare import paper_comparison

    path = paper_comparison(Path(args.out), progress=sys.stderr.isatty())
    print(f"wrote {path}")
    return 0


def cmd_bench(args) -> int:
    import shlex

    from .output import prepare_out_dir

    if args.what == "speed":
        from .bench_speed import check_sizes

        check_sizes(args.sizes, args.quick)
    out = prepare_out_dir(args.out, args.overwrite)
    command = "rollsim " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "rollsim bench"

    def log(msg):
        print(msg, flush=True)

    if args.what == "stability":
        from .stability import run_cases, write_report

        outcomes = run_cases(args.case or None, quick=args.quick, log=log)
        write_report(outcomes, out, command)
        failed = [o.name for o in outcomes if o.passed is False]
        print(f"wrote {out / 'stability.md'}" + (f"; FAILED: {', '.join(failed)}" if failed else "; all passed"))
        return 1 if failed else 0
    if args.case:
        raise ConfigError("--case", args.case, "only with 'rollsim bench stability'")
    if args.what == "accuracy":
        from .bench_accuracy import run

        run(out, quick=args.quick, log=log)
        print(f"wrote {out / 'accuracy.md'}, accuracy.csv, accuracy.png")
        return 0
    from .bench_speed import run

    run(out, quick=args.quick, log=log, sizes=args.sizes, liggghts=not args.no_liggghts)
    print(f"wrote {out / 'speed.md'}, speed.json, speed.png")
    return 0


def _add_run_args(p):
    p.add_argument("--case", help="a named case (see 'rollsim list')")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter")
    p.add_argument("--config", metavar="FILE.toml", help="parameters from a TOML file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="clear a non-empty --out first")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="rollsim", description="DEM with rolling resistance on NVIDIA Warp")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    sub.add_parser("list", help="scenes and their cases").set_defaults(func=cmd_list)
    p = sub.add_parser("show", help="every parameter of a scene: key, value, unit, allowed range, meaning")
    p.add_argument("scene")
    p.add_argument("--case")
    p.set_defaults(func=cmd_show)
    p = sub.add_parser("run", help="run a scene")
    p.add_argument("scene")
    _add_run_args(p)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("render", help="render a pile output directory off-screen to PNG")
    p.add_argument("dir", help="an output directory of 'rollsim run poured-pile'")
    p.add_argument("--out", metavar="FILE.png", help="output file (default DIR/pile.png, or DIR/renders/ with --all)")
    p.add_argument("--frame", type=int, metavar="N", help="render frame N of DIR/pile.pvd instead of final.vtu")
    p.add_argument("--all", action="store_true", help="render every frame (and an animated GIF when imageio exists)")
    p.add_argument("--color-by", choices=("speed", "height"), default="height")
    p.set_defaults(func=cmd_render)
    p = sub.add_parser("bench", help="benchmarks: accuracy (speed against error), speed, stability (hard cases)")
    p.add_argument("what", choices=("accuracy", "speed", "stability"))
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="clear a non-empty --out first")
    p.add_argument("--quick", action="store_true", help="a short version (under 2 minutes; the tests run it)")
    p.add_argument("--case", action="append", metavar="NAME", help="stability: run only this case (repeatable)")
    p.add_argument("--sizes", type=int, nargs="+", metavar="N", help="speed: particle counts (default 1k 4k 16k 64k)")
    p.add_argument("--no-liggghts", action="store_true", help="speed: skip the LIGGGHTS side-by-side runs")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("compare-paper", help="run every paper case and write the comparison table")
    p.add_argument("--out", default="docs/paper-comparison.md", metavar="FILE.md")
    p.set_defaults(func=cmd_compare)
    return ap


def _guard(fn, *a) -> int:
    try:
        return fn(*a)
    except ConfigError as exc:
        print(f"rollsim: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"rollsim: simulation stopped: {exc}", file=sys.stderr)
        return 3
    except BrokenPipeError:  # e.g. 'rollsim show ... | head'
        return 0
    except KeyboardInterrupt:
        print("rollsim: interrupted", file=sys.stderr)
        return 130


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return _guard(args.func, args)


def scene_main(mod, argv=None) -> int:
    """``python scenes/<scene>.py --case NAME --out DIR``: the same as ``rollsim run NAME ...``."""
    ap = _Parser(prog=Path(mod.__file__).name, description=mod.DESCRIPTION)
    _add_run_args(ap)
    args = ap.parse_args(argv)
    return _guard(_run_scene, mod, args.case, args.config, args.set, args.out, args.overwrite)


if __name__ == "__main__":
    sys.exit(main())
