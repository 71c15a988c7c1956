"""The row pass's two copies of an owned entry against one copy, side by side (``kernels/rows.py``,
``make_row_pass``: an entry that touched at the last step goes to one copy of ``pair_entry``, a gap to the
other, so that each copy's distance test is a branch that almost always goes one way).

    python bench/entry_split.py [--sizes 1000 4000 32000] [--blocks 9] [--steps 200] [--doc docs/bench/entry-split.md]

Per N and precision, ``rollsim bench speed``'s settled pack is built twice in one process: once with the row
pass as the solver builds it (two copies) and once with ``rows.SPLIT_BY_TOUCH`` off (one copy), each after
200 steps (its lists and slots grown) with the one-kernel step's launch recorded without outputs (the
roofline's step alone, ``bench/roofline.py``).  The two are timed in ``--blocks`` alternating blocks of
``--steps`` steps, so that both meet the same machine load; printed: each one's best block in ns per
particle-step, and the ratio one copy / two copies as the median of the blocks' ratios with their range.
Both packs then have run the same steps, and their positions, velocities and springs must be bitwise the same
(the copies do the same arithmetic); the script stops if they are not.  Then the two-copy pack runs
``--steps`` single steps, and the share of listed entries whose touch flag changed from one step to the next
is printed: how often the copy an entry goes to is the wrong guess for its distance test.
"""

import argparse
import contextlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import roofline  # noqa: E402 (the pack's recorded step and its timer)

FIELDS = ("particle_x", "particle_v", "particle_omega", "contact_shear", "contact_roll", "contact_touch")


@contextlib.contextmanager
def row_pass(split: bool):
    """Kernels built inside get the row pass with two copies of an entry (``split``) or one; the factories
    that hold row functions are cleared on the way in and out, so each side builds its own."""
    from rollsim.kernels import rows, step_one_kernel, step_threads, step_two_pass

    factories = (rows.make_row_functions, step_one_kernel.make_one_kernel_step, step_threads.make_threaded_step,
                 step_two_pass.make_two_pass_step)
    saved = rows.SPLIT_BY_TOUCH
    for f in factories:
        f.cache_clear()
    rows.SPLIT_BY_TOUCH = split
    try:
        yield
    finally:
        rows.SPLIT_BY_TOUCH = saved
        for f in factories:
            f.cache_clear()


def measure(n: int, precision: str, blocks: int, steps: int) -> dict:
    """One N and precision: both row passes built and timed in alternating blocks; the bits compared."""
    from rollsim.scenes.speed_pack import build, settled_tile, tiled, tiles

    x1 = settled_tile(lambda m: None)
    runs = {}
    for split in (True, False):
        with row_pass(split):
            model, state = build(tiled(x1, tiles(n)), tiles(n), True, precision)
            solver, launches = roofline.recorded_step(model, state)
        runs[split] = (model, state, launches, [], solver)
    for _ in range(blocks):
        for model, state, launches, t, _ in runs.values():
            t.append(roofline.time_launches(launches, steps))
    (m2, s2, _, t2, solver), (m1, s1, _, t1, _) = runs[True], runs[False]
    a, b = s2.numpy(), s1.numpy()
    for f in FIELDS:
        if not np.array_equal(a[f], b[f]):
            raise SystemExit(f"N {n} {precision}: {f} differs between the two row passes")
    ratios = sorted(x / y for x, y in zip(t1, t2))
    changed = flag_changes(solver, steps)
    count = m2.particle_count
    return {"n": count, "precision": precision, "two_copies_ns": min(t2) * 1e9 / count,
            "one_copy_ns": min(t1) * 1e9 / count, "ratio_median": ratios[len(ratios) // 2],
            "ratio_lo": ratios[0], "ratio_hi": ratios[-1], "blocks": blocks, "steps": steps,
            "flag_changes": changed}


def flag_changes(solver, steps: int) -> float:
    """The share of listed entries whose touch flag (touching or not) differs from the step before, over
    ``steps`` single steps (the rows compared only across steps that kept them)."""
    st = solver.state
    changed = listed = 0
    ids, touch = st.contact_id.numpy(), st.contact_touch.numpy() != 0
    for _ in range(steps):
        solver.run(steps=1)
        ids1, touch1 = st.contact_id.numpy(), st.contact_touch.numpy() != 0
        if np.array_equal(ids, ids1):
            live = ids1 != -1
            changed += int(np.count_nonzero(live & (touch != touch1)))
            listed += int(np.count_nonzero(live))
        ids, touch = ids1, touch1
    return changed / listed if listed else float("nan")


def page(rows: list, command: str) -> str:
    md = [f"# Two copies of a row entry against one (`{command}`)", "",
          "The one-kernel step alone on `rollsim bench speed`'s settled pack, its row pass built with the two "
          "copies of an owned entry that the solver uses (`kernels/rows.py`, `make_row_pass`) and with one "
          "(`rows.SPLIT_BY_TOUCH` off), both in one process, timed in alternating blocks (the method: "
          "`bench/entry_split.py`). Both end bitwise the same (positions, velocities, springs, touch flags).", "",
          "| N | precision | two copies [ns per particle-step] | one copy [ns per particle-step] | "
          "one copy / two copies (median of the blocks, range) | listed entries whose touch flag changes in a "
          "step |", "|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['n']} | {r['precision']} | {r['two_copies_ns']:.1f} | {r['one_copy_ns']:.1f} | "
                  f"x{r['ratio_median']:.3f} ({r['ratio_lo']:.3f}-{r['ratio_hi']:.3f}) | "
                  f"{100 * r['flag_changes']:.3f} % |")
    return "\n".join(md) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 32000])
    ap.add_argument("--blocks", type=int, default=9)
    ap.add_argument("--steps", type=int, default=200, help="steps per timed block")
    ap.add_argument("--doc", help="write the page (docs/bench/entry-split.md)")
    a = ap.parse_args(argv)
    for n in a.sizes:
        if n < 1000 or n % 1000:
            sys.exit(f"--sizes {n}: a multiple of 1000 (the pack's tile), at least 1000")
    if not 1 <= a.blocks <= 100:
        sys.exit(f"--blocks {a.blocks}: 1 to 100")
    if not 1 <= a.steps <= 100000:
        sys.exit(f"--steps {a.steps}: 1 to 100000")
    rows = [measure(n, p, a.blocks, a.steps) for n in a.sizes for p in ("float64", "float32")]
    command = "python bench/entry_split.py " + " ".join(argv if argv is not None else sys.argv[1:])
    md = page(rows, command.strip())
    print(md)
    if a.doc:
        Path(a.doc).write_text(md)


if __name__ == "__main__":
    main()
