"""The pile-size convergence study (``rollsim sweep poured-pile --preset pile-size``) and its page.

Runs (or resumes) the preset's sweep into ``--out`` on ``--workers`` local processes, then writes
``--doc`` (``docs/pile-size.md``: the sweep's report headed by this command) and its figure beside it
(``docs/images/pile-size.png``).  ``--report-only`` runs nothing and writes the page from the points
finished so far (a study cut short says so in its run counts).

    python bench/pile_size.py --out out/pile-size [--workers 2] [--report-only] [--doc docs/pile-size.md]
                              [--more-seeds DIR] [--rate-check DIR]
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

from rollsim.studies import sweep, sweep_design


def runs(d: Path) -> list[dict]:
    """The summaries of a sweep directory's finished runs."""
    return [json.loads(p.read_text()) for p in sorted(d.glob("points/*/summary.json"))]


def rate_section(out: Path, half_dir: Path) -> str:
    """The pour-rate check: the preset's 4000-sphere mu_r = 0.1 runs against a sweep of the same point at
    half the rate (``rollsim sweep poured-pile --case small --grid pour.rate=<half> --set pour.count=4000
    --set base.radius=... --set pour.radius=... --set rolling.mu_r=0.1 --seeds 3``)."""
    from rollsim.studies.pile_size import rate_check

    chosen = [s for s in runs(out) if s["config"]["pour.count"] == 4000 and s["config"]["rolling.mu_r"] == 0.1]
    half = runs(half_dir)
    if not chosen or not half:
        return ""
    rate = chosen[0]["config"]["pour.rate"]
    c = chosen[0]["config"]
    cmd = (f"rollsim sweep poured-pile --case small --grid pour.rate={rate / 2:g} --set pour.count=4000 --set "
           f"base.radius={c['base.radius']:g} --set pour.radius={c['pour.radius']:g} --set rolling.mu_r=0.1 --set "
           f"output.frame_interval=0 --set output.render=false --seeds 3 --out {half_dir}")
    return rate_check([s["angle_of_repose_deg"] for s in chosen], [s["angle_of_repose_deg"] for s in half], 4000,
                      "0.1", rate) + f"\nThe half-rate runs: `{cmd}`.\n"


def extra_rows(out: Path, more_dirs: list[Path], rows) -> tuple[list[dict], str]:
    """The runs of further-seed sweeps of the preset's sizes (``rollsim sweep poured-pile --case small --grid
    rolling.mu_r=0.1,0.4 --set pour.count=N --set base.radius=... --set pour.radius=... --set pour.rate=...
    --set seed=4 --seeds K``) as rows of the preset's table, and the page's section on them.  Each run's
    configuration must be the preset's for its N and mu_r but for its seed."""
    from rollsim.params import configure
    from rollsim.scenes import poured_pile
    from rollsim.studies.pile_size import KEY_MU, KEY_N, converged_size, groups, more_seeds_check

    def same(c):  # (with today's defaults for keys a run's configuration predates)
        c = configure(poured_pile, None, c)
        return {k: v for k, v in c.items() if k != "seed" and not k.startswith("output.")}

    preset = {(s["config"]["pour.count"], s["config"]["rolling.mu_r"]): same(s["config"]) for s in runs(out)}
    mu_text = {float(r[KEY_MU]): r[KEY_MU] for r in rows}
    n_text = {int(float(r[KEY_N])): r[KEY_N] for r in rows}
    extra, commands = [], []
    for d in more_dirs:
        seeds = set()
        for s in runs(d):
            c = s["config"]
            if preset.get((c["pour.count"], c["rolling.mu_r"])) != same(c):
                sys.exit(f"{d}: a run that is not a pile of the preset but for its seed: {c}")
            extra.append({"id": f"{d.name}/{c['seed']}", KEY_MU: mu_text[c["rolling.mu_r"]], KEY_N: n_text[c["pour.count"]],
                          "base.radius": repr(c["base.radius"]), "status": "done", "seed": c["seed"],
                          **{k: s.get(k) for k in ("angle_of_repose_deg", "height_diameter_angle_deg", "n_in_pile",
                                                   "settled", "wall_time_s")},
                          "resumed": len(s.get("resumed") or [])})
            seeds.add(c["seed"])
        if seeds:
            c = s["config"]
            mus = sorted({r[KEY_MU] for r in extra if r["id"].startswith(d.name + "/")}, key=float)
            commands.append(f"`rollsim sweep poured-pile --case small --grid rolling.mu_r={','.join(mus)} --set "
                            f"pour.count={c['pour.count']} --set base.radius={c['base.radius']:g} --set "
                            f"pour.radius={c['pour.radius']:g} --set pour.rate={c['pour.rate']:g} --set "
                            f"seed={min(seeds)} --seeds {max(seeds) - min(seeds) + 1} --set output.frame_interval=0 "
                            f"--set output.render=false --out {d}`")
    if not extra:
        return [], ""
    _, _, top = converged_size(rows + extra)
    g = groups(rows + extra)
    sizes = sorted({int(float(r[KEY_N])) for r in extra})
    pooled = {n: {mu: a for (mu, m), a in g.items() if m == n} for n in sizes if n != top}
    ref = {mu: a for (mu, m), a in g.items() if m == top}
    section = more_seeds_check(pooled, ref, top) + "\nThe further seeds: " + "; ".join(commands) + ".\n"
    return extra, section


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True, help="the sweep directory (rerun to resume)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--doc", default="docs/pile-size.md")
    ap.add_argument("--more-seeds", metavar="DIR", nargs="+", default=[], help="sweeps of further seeds of some of "
                    "the preset's sizes: pooled with the preset's runs in the page's table, criterion and figure")
    ap.add_argument("--rate-check", metavar="DIR", help="a sweep of the 4000-sphere, mu_r = 0.1 point at half the "
                    "rate (same seeds): its section is added to the page")
    a = ap.parse_args()
    pr = sweep_design.PRESETS["pile-size"]
    defn = sweep_design.define(pr["scene"], pr["case"], pr["grid"], pr["zip"], pr["sets"], "pile-size", pr["seeds"])
    out = Path(a.out)
    res = sweep.run(defn, out, workers=a.workers, report_only=a.report_only)
    from rollsim.io.output import write_text
    from rollsim.studies.pile_size import pile_size_report, plot_pile_size

    doc = Path(a.doc)
    image = doc.parent / "images" / "pile-size.png"
    image.parent.mkdir(parents=True, exist_ok=True)
    extra, section = extra_rows(out, [Path(d) for d in a.more_seeds], res["rows"])
    if extra:  # the table, the criterion and the figure on every seed
        state = json.loads((out / "sweep.json").read_text())
        text = pile_size_report(res["rows"] + extra, state, state.get("wall_time_total_s", 0.0))
        text = text.replace("\n\nAngle of repose [deg]", f"\n\nThe table pools the preset's {len(res['rows'])} "
                            f"runs with {len(extra)} runs of further seeds (the section below the figure names their "
                            "sweeps): the run counts and the runs' wall times above include them; the sweep wall "
                            "time is the preset's.\n\n"
                            "Angle of repose [deg]", 1)
        text = text.replace("(pile-size.png)", f"({image.relative_to(doc.parent)})")
        plot_pile_size(image, res["rows"] + extra)
    else:
        shutil.copyfile(out / "pile-size.png", image)
        text = (out / "report.md").read_text().replace("(pile-size.png)", f"({image.relative_to(doc.parent)})")
    head, rest = text.split("\n", 1)
    if section:
        rest += "\n" + section
    if a.rate_check:
        rest += "\n" + rate_section(out, Path(a.rate_check))
    cmd = "python bench/pile_size.py " + " ".join(sys.argv[1:])
    write_text(doc, f"{head} (`{cmd}`)\n{rest}")
    print(f"wrote {doc} and {image}")


if __name__ == "__main__":
    main()
