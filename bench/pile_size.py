"""The pile-size convergence study (``rollsim sweep poured-pile --preset pile-size``) and its page.

Runs (or resumes) the preset's sweep into ``--out`` on ``--workers`` local processes, then writes
``--doc`` (``docs/pile-size.md``: the sweep's report headed by this command) and its figure beside it
(``docs/images/pile-size.png``).  ``--report-only`` runs nothing and writes the page from the points
finished so far (a study cut short says so in its run counts).

    python bench/pile_size.py --out out/pile-size [--workers 2] [--report-only] [--doc docs/pile-size.md]
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

from rollsim.studies import sweep


def rate_section(out: Path, half_dir: Path) -> str:
    """The pour-rate check: the preset's 4000-sphere mu_r = 0.1 runs against a sweep of the same point at
    half the rate (``rollsim sweep poured-pile --case rough --grid pour.rate=<half> --set pour.count=4000
    --set base.radius=... --set pour.radius=... --set rolling.mu_r=0.1 --seeds 3``)."""
    from rollsim.studies.pile_size import rate_check

    def runs(d):
        return [json.loads(p.read_text()) for p in sorted(d.glob("points/*/summary.json"))]

    chosen = [s for s in runs(out) if s["config"]["pour.count"] == 4000 and s["config"]["rolling.mu_r"] == 0.1]
    half = runs(half_dir)
    if not chosen or not half:
        return ""
    rate = chosen[0]["config"]["pour.rate"]
    c = chosen[0]["config"]
    cmd = (f"rollsim sweep poured-pile --case rough --grid pour.rate={rate / 2:g} --set pour.count=4000 --set "
           f"base.radius={c['base.radius']:g} --set pour.radius={c['pour.radius']:g} --set rolling.mu_r=0.1 --set "
           f"output.frame_interval=0 --set output.render=false --seeds 3 --out {half_dir}")
    return rate_check([s["angle_of_repose_deg"] for s in chosen], [s["angle_of_repose_deg"] for s in half], 4000,
                      "0.1", rate) + f"\nThe half-rate runs: `{cmd}`.\n"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True, help="the sweep directory (rerun to resume)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--doc", default="docs/pile-size.md")
    ap.add_argument("--rate-check", metavar="DIR", help="a sweep of the 4000-sphere, mu_r = 0.1 point at half the "
                    "rate (same seeds): its section is added to the page")
    a = ap.parse_args()
    pr = sweep.PRESETS["pile-size"]
    defn = sweep.define(pr["scene"], pr["case"], pr["grid"], pr["zip"], pr["sets"], "pile-size", pr["seeds"])
    out = Path(a.out)
    sweep.run(defn, out, workers=a.workers, report_only=a.report_only)
    from rollsim.io.output import write_text

    doc = Path(a.doc)
    image = doc.parent / "images" / "pile-size.png"
    image.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "pile-size.png", image)
    text = (out / "report.md").read_text().replace("(pile-size.png)", f"({image.relative_to(doc.parent)})")
    head, rest = text.split("\n", 1)
    if a.rate_check:
        rest += "\n" + rate_section(out, Path(a.rate_check))
    cmd = "python bench/pile_size.py " + " ".join(sys.argv[1:])
    write_text(doc, f"{head} (`{cmd}`)\n{rest}")
    print(f"wrote {doc} and {image}")


if __name__ == "__main__":
    main()
