"""Two revisions of rollsim side by side: a git revision against the working tree, on whole piles or on
the list rebuild and the step of a pile at rest.

    python bench/revision_ab.py --baseline REV [--case compare-4000] [--set KEY=VALUE ...] [--seeds 1 2]
                                [--rounds 3]
    python bench/revision_ab.py --baseline REV --rebuild out/pile-large/n4000-sort1000 [--rounds 7]
                                [--moved 0.05]

A change meant to make the step or the list upkeep faster and leave every bit as it was is measured
here.  This machine's speed drifts by 10 % and more within minutes (docs/bench/pile-curves.md's noise
note), so the two sides run alternately: the baseline (``git archive REV``: its ``rollsim/``,
``kernels/``, ``scenes/`` and ``bench/``, laid out as the package's ``package-dir`` maps them) and the
working tree each in a Python process of its own, started once, and each unit of work runs on one side
and then on the other (the baseline first in odd rounds).

- Piles (the default): each process first pours the case at the first seed (every kernel loaded), then
  each seed of each round is poured once per side.  Per pile: the wall time (summary.json's: the
  simulation alone), the steps and the angle; a change that keeps the bits keeps the steps and angles.
- ``--rebuild DIR``: a pile's grains at rest (``DIR/final.vtu``, a ``bench/pile_large.py`` run, built by
  each side's own ``bench/pile_order.py`` ``pile_model`` in cell order, with partial rebuilds at 0.25
  of the skin as the pile has them), 100 steps, then per round: 20 full rebuilds (every row), 20
  partial ones (the moving grains listed by ``--moved``, a fixed random share, have their reference positions
  shifted by half the skin, so that they and the rows around them are rebuilt) and 200 steps, each
  timed; per side the rows and springs after the last rebuild are compared with the other side's, bit
  for bit.

Per unit the ratio baseline / working tree (> 1: the working tree is faster); over all of them the
mean ratio with its 95 % Student t interval.  It prints its table and writes no page: a revision is
history, which the docs do not carry (a closing note quotes the command with its revision).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the package's folders (pyproject.toml's package-dir): rollsim/, with kernels/ and scenes/ inside it;
# bench/ beside it for the rebuild runner's pile loader
LAYOUT = (("rollsim", "rollsim"), ("kernels", "rollsim/kernels"), ("scenes", "rollsim/scenes"), ("bench", "bench"))

PILES = """
import json, sys
import rollsim
from rollsim.params import resolve
from rollsim.scenes import poured_pile as pp
case, sets, first = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3])
off = ['output.render=false', 'output.frame_interval=0']
pp.simulate(resolve(pp.PARAMS, pp.CASES, case, sets=sets + off + [f'seed={first}']))
print(json.dumps({'ready': rollsim.__file__}), flush=True)
for line in sys.stdin:
    seed = int(line)
    s, _, _ = pp.simulate(resolve(pp.PARAMS, pp.CASES, case, sets=sets + off + [f'seed={seed}']))
    print(json.dumps({'seed': seed, 'wall_s': s['wall_time_s'], 'steps': s['steps'],
                      'angle_deg': s['angle_of_repose_deg']}), flush=True)
"""

REBUILD = """
import hashlib, json, sys, time
from pathlib import Path
import numpy as np
import warp as wp
sys.path.insert(0, 'bench')
import rollsim
from pile_order import pile_model
from rollsim.kernels import neighbours as nb
pile, moved = Path(sys.argv[1]), float(sys.argv[2])
s0, cfg = pile_model(pile, True)
s = rollsim.Solver(s0.model, s0.state, dt=cfg['time.dt'], partial_rebuild=0.25)
s.run(steps=100)
st, m, law = s.state, s.model, s.law
saved = st.rebuild.numpy().copy()
def flag(mode):
    a = np.zeros_like(saved)
    a[nb.REBUILD_NOW] = mode
    return wp.array(a, dtype=wp.int32, device=m.device)
full, part = flag(nb.REBUILD_FULL), flag(nb.REBUILD_MOVED)
# moving grains only: a fixed one never moves, so the solver never changes its reference
pick = (np.random.default_rng(1).random(m.particle_count) < moved) & ((st.particle_flags.numpy() & 3) == 1)
def rebuilds(f, k=20):
    if f is part:  # the references the rows were built from, the picked ones shifted (the others' rows stay valid)
        xr = st.x_ref.numpy().copy()
        xr[pick, 2] += 0.5 * m.skin
        shifted = wp.array(xr, dtype=st.x_ref.dtype, device=m.device)
    t = time.perf_counter()
    for _ in range(k):
        if f is part:
            wp.copy(st.x_ref, shifted)
        wp.copy(st.rebuild, f, count=1)
        nb.launch_rebuild(law, m, st, owned_only=True, partial=s.partial_rebuild)
    wp.synchronize()
    return (time.perf_counter() - t) / k
def digest():
    h = hashlib.sha256()
    for a in (st.contact_id, st.contact_touch, st.contact_shear, st.contact_roll):
        h.update(a.numpy().tobytes())
    return h.hexdigest()
rebuilds(full, 2), rebuilds(part, 2)
print(json.dumps({'ready': rollsim.__file__, 'n': m.particle_count}), flush=True)
for line in sys.stdin:
    row = {'full_s': rebuilds(full), 'partial_s': rebuilds(part), 'rows': digest()}
    st.rebuild.assign(saved)
    t = time.perf_counter()
    s.run(steps=200)
    row['step_s'] = (time.perf_counter() - t) / 200
    print(json.dumps(row), flush=True)
"""


def package_tree(dest: Path, rev: str | None) -> Path:
    """The package of ``rev`` (None: the working tree as it is on disk) laid out under ``dest``."""
    for src, dst in LAYOUT:
        target = dest / dst
        if rev is None:
            shutil.copytree(ROOT / src, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            continue
        try:
            data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, src], check=True,
                                  capture_output=True).stdout
        except subprocess.CalledProcessError as e:
            raise SystemExit(f"--baseline {rev}: git archive failed ({e.stderr.decode().strip()})") from None
        with tempfile.TemporaryDirectory() as tmp, tarfile.open(fileobj=BytesIO(data)) as tar:
            try:
                tar.extractall(tmp, filter="data")  # (the filter argument: Python 3.11.4 and later)
            except TypeError:
                tar.extractall(tmp)  # git archive of this repository: no links out of the tree
            shutil.move(str(Path(tmp) / src), str(target))
    return dest


class Side:
    """A Python process running ``code`` on ``tree``'s package (first on sys.path; cwd ``tree``, outside
    the checkout); ``ask(line)`` sends one unit of work and returns its row."""

    def __init__(self, tree: Path, code: str, args: list[str]):
        self.tree = tree
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(tree)}
        self.proc = subprocess.Popen([sys.executable, "-c", code, *args], cwd=tree, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        self.ready = self._read()
        if not Path(self.ready["ready"]).resolve().is_relative_to(tree.resolve()):
            raise SystemExit(f"the process meant for {tree} imported another rollsim ({self.ready['ready']})")

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        while line and not line.startswith("{"):
            line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"the process on {self.tree} stopped (exit code {self.proc.wait()})")
        return json.loads(line)

    def ask(self, line: str) -> dict:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def ratio_ci(base: list[float], new: list[float]) -> tuple[list[float], float, float]:
    """Per-pair ratios baseline / working tree, their mean and 95 % Student t half-width."""
    from rollsim.measure.stats import mean_ci

    ratios = [b / n for b, n in zip(base, new)]
    mean, _, half, _ = mean_ci(ratios)
    return ratios, mean, half


def summary(runs: list[dict]) -> dict:
    """Piles, alternating baseline, working tree: the ratios and whether every pile kept its bits."""
    base, new = runs[0::2], runs[1::2]
    ratios, mean, half = ratio_ci([b["wall_s"] for b in base], [n["wall_s"] for n in new])
    same = [(b["steps"], b["angle_deg"]) == (n["steps"], n["angle_deg"]) for b, n in zip(base, new)]
    return {"ratios": ratios, "mean": mean, "half": half, "same": same, "same_bits": all(same)}


def piles_page(rows: list[dict], a, command: str) -> str:
    s = summary(rows)
    base, new = rows[0::2], rows[1::2]
    md = [f"# `{a.baseline}` against the working tree on whole piles (`{command}`)", "",
          f"Case `{a.case}`" + (f" with {', '.join(f'`{x}`' for x in a.set)}" if a.set else "") +
          f"; seeds {', '.join(map(str, a.seeds))}; {a.rounds} rounds.", "",
          "| round | seed | baseline wall [s] | working tree wall [s] | baseline / working tree | steps | angle [deg] | "
          "same steps and angle |", "|---|---|---|---|---|---|---|---|"]
    for b, n, ratio, kept in zip(base, new, s["ratios"], s["same"]):
        same = "yes" if kept else f"no ({b['steps']} / {n['steps']} steps, {b['angle_deg']:.6f} / {n['angle_deg']:.6f})"
        md.append(f"| {b['round']} | {b['seed']} | {b['wall_s']:.2f} | {n['wall_s']:.2f} | {ratio:.3f} | {n['steps']} | "
                  f"{n['angle_deg']:.6f} | {same} |")
    mb = sum(r["wall_s"] for r in base) / len(base)
    mn = sum(r["wall_s"] for r in new) / len(new)
    md += ["", f"Mean wall per pile: baseline {mb:.2f} s, working tree {mn:.2f} s. Baseline / working tree over the "
           f"{len(s['ratios'])} pairs: **{s['mean']:.3f} ± {s['half']:.3f}** (95 %, Student t); every pile's steps "
           f"and angle the same on both sides: {'yes' if s['same_bits'] else 'no'}.", ""]
    return "\n".join(md)


def rebuild_page(rows: list[dict], a, n: int, command: str) -> str:
    base, new = rows[0::2], rows[1::2]
    md = [f"# `{a.baseline}` against the working tree: the list rebuild and the step of a pile at rest (`{command}`)",
          "", f"`{a.rebuild}/final.vtu`: {n} particles; partial rebuilds with {a.moved:g} of them moved; "
          f"{a.rounds} rounds, in microseconds (the step: ns per particle-step).", "",
          "| round | full rebuild: baseline / working tree [us] | ratio | partial: baseline / working tree [us] | ratio | "
          "step: baseline / working tree [ns] | ratio | rows and springs the same |", "|---|---|---|---|---|---|---|---|"]
    for k, (b, w) in enumerate(zip(base, new), 1):
        md.append(f"| {k} | {b['full_s'] * 1e6:.0f} / {w['full_s'] * 1e6:.0f} | {b['full_s'] / w['full_s']:.3f} | "
                  f"{b['partial_s'] * 1e6:.0f} / {w['partial_s'] * 1e6:.0f} | {b['partial_s'] / w['partial_s']:.3f} | "
                  f"{b['step_s'] / n * 1e9:.1f} / {w['step_s'] / n * 1e9:.1f} | {b['step_s'] / w['step_s']:.3f} | "
                  f"{'yes' if b['rows'] == w['rows'] else 'no'} |")
    md.append("")
    for key, label in (("full_s", "full rebuild"), ("partial_s", "partial rebuild"), ("step_s", "step")):
        _, mean, half = ratio_ci([b[key] for b in base], [w[key] for w in new])
        md.append(f"- {label}: baseline / working tree **{mean:.3f} ± {half:.3f}** (95 %, Student t, {len(base)} rounds); "
                  f"best of each {min(b[key] for b in base) / min(w[key] for w in new):.3f}")
    same = all(b["rows"] == w["rows"] for b, w in zip(base, new))
    md += [f"- the rows and springs after each round's last rebuild the same on both sides: {'yes' if same else 'no'}", ""]
    return "\n".join(md)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", required=True, metavar="REV", help="the git revision to compare with (e.g. HEAD)")
    ap.add_argument("--case", default="compare-4000", help="a poured-pile case (default compare-4000)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting of the case (repeatable)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--rebuild", metavar="DIR", help="time the list rebuild and the step on DIR/final.vtu instead "
                    "(a bench/pile_large.py run)")
    ap.add_argument("--moved", type=float, default=0.05, help="the share of grains a partial rebuild finds moved "
                    "(with --rebuild; default 0.05)")
    a = ap.parse_args(argv)
    if a.rounds < 1 or not a.seeds or min(a.seeds) < 1:
        sys.exit("--rounds >= 1 and --seeds >= 1")
    if not 0.0 < a.moved < 1.0:
        sys.exit(f"--moved {a.moved:g}: a share of the grains, > 0 and < 1")
    if a.rebuild:
        pile = Path(a.rebuild).resolve()
        if not (pile / "final.vtu").exists() or not (pile / "config.toml").exists():
            sys.exit(f"--rebuild {a.rebuild}: no final.vtu and config.toml there (make it with python "
                     "bench/pile_large.py --counts 4000 --sort-every 1000)")
        code, args = REBUILD, [str(pile), repr(a.moved)]
    else:
        from rollsim.params import resolve
        from rollsim.scenes import poured_pile as pp

        resolve(pp.PARAMS, pp.CASES, a.case, sets=a.set)  # a bad case or setting stops here, before any run
        code, args = PILES, [a.case, json.dumps(a.set), str(a.seeds[0])]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sides = [Side(package_tree(Path(tmp) / "baseline", a.baseline), code, args),
                 Side(package_tree(Path(tmp) / "working", None), code, args)]
        try:
            for rnd in range(1, a.rounds + 1):
                for unit in ([0] if a.rebuild else a.seeds):
                    order = sides if rnd % 2 else sides[::-1]  # each side first in every other round
                    got = {id(s): s.ask(str(unit)) for s in order}
                    b, n = got[id(sides[0])], got[id(sides[1])]
                    rows += [{**b, "round": rnd}, {**n, "round": rnd}]
                    key = "full_s" if a.rebuild else "wall_s"
                    print(f"round {rnd} {key} {unit}: baseline {b[key]:.4g} s, working tree {n[key]:.4g} s "
                          f"({b[key] / n[key]:.3f})", flush=True)
        finally:
            for s in sides:
                s.close()
    command = " ".join(["python bench/revision_ab.py"] + sys.argv[1:])
    print(rebuild_page(rows, a, sides[0].ready["n"], command) if a.rebuild else piles_page(rows, a, command))


if __name__ == "__main__":
    main()
