"""Where two ensembles of piles differ: the mean height of the free surface in rings about the pour axis.

    python bench/dev/pile_profiles.py --mu-r 0.1 A=out/pile-liggghts-4000:rollsim B=out/pile-liggghts-4000:liggghts

Each argument LABEL=DIR:CODE names the final piles of a comparison folder of bench/liggghts_pile.py
(CODE ``rollsim``: DIR/mu_r=X-seed=K/rollsim/final.csv; ``liggghts``: .../liggghts/final.dump, the grains
only).  Per pile the height map of rollsim.repose is averaged over each ring of width --ring; the table
gives, per ring, each ensemble's mean ± 95 % half-width over its seeds and the difference of the first
two (Welch), so that a difference in angle can be placed: the apex, the flank under the pour stream, or
the toe.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from rollsim.io.pilefile import read_pile
from rollsim.repose import angle_of_repose
from rollsim.stats import mean_ci
from rollsim.studies.pile_size import welch


def ring_heights(x, r, z0: float, edges: np.ndarray) -> np.ndarray:
    """The mean free-surface height in each ring [edges[k], edges[k+1]) about the axis (nan where empty)."""
    rep = angle_of_repose(x, r, z0=z0)
    k = np.digitize(rep.grid_r, edges) - 1
    return np.array([rep.grid_h[k == i].mean() if np.any(k == i) else math.nan for i in range(len(edges) - 1)])


def final_pile(point: Path, code: str):
    if code == "rollsim":
        p = read_pile(point / "rollsim" / "final.csv")
        return p.x, p.radius
    p = read_pile(point / "liggghts" / "final.dump")
    grains = p.type == 1
    return p.x[grains], p.radius[grains]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ensembles", nargs="+", metavar="LABEL=DIR:CODE")
    ap.add_argument("--mu-r", required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--ring", type=float, default=0.004, help="ring width [m]")
    ap.add_argument("--z0", type=float, default=0.004, help="base top [m] (the rough base: 2 r)")
    a = ap.parse_args(argv)
    heights = {}
    edges = None
    for spec in a.ensembles:
        label, rest = spec.split("=", 1)
        folder, code = rest.rsplit(":", 1)
        if code not in ("rollsim", "liggghts"):
            raise SystemExit(f"{spec}: CODE must be rollsim or liggghts")
        piles = [final_pile(Path(folder) / f"mu_r={a.mu_r}-seed={k}", code) for k in a.seeds
                 if (Path(folder) / f"mu_r={a.mu_r}-seed={k}" / "result.json").exists()]
        if not piles:
            raise SystemExit(f"{spec}: no finished point at mu_r = {a.mu_r}")
        if edges is None:
            reach = max(float(np.hypot(x[:, 0], x[:, 1]).max()) for x, _ in piles)
            edges = np.arange(0.0, reach + a.ring, a.ring)
        heights[label] = np.array([ring_heights(x, r, a.z0, edges) for x, r in piles])
    labels = list(heights)
    print(f"# mean surface height [mm] per ring, mu_r = {a.mu_r}; n = "
          + ", ".join(f"{k} {len(v)}" for k, v in heights.items()))
    head = "| ring [mm] | " + " | ".join(labels) + (f" | {labels[0]} - {labels[1]} (Welch 95 %) |" if len(labels) > 1 else " |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for i in range(len(edges) - 1):
        cells = []
        for lab in labels:
            v = [h for h in heights[lab][:, i] if math.isfinite(h)]
            m, _, hw, _ = mean_ci(v) if v else (math.nan, 0, math.nan, 0)
            cells.append(f"{m * 1e3:.2f} ± {hw * 1e3:.2f}")
        if len(labels) > 1:
            x0 = [h for h in heights[labels[0]][:, i] if math.isfinite(h)]
            x1 = [h for h in heights[labels[1]][:, i] if math.isfinite(h)]
            d, dh = welch(x0, x1) if len(x0) > 1 and len(x1) > 1 else (math.nan, math.nan)
            cells.append(f"{d * 1e3:+.2f} ± {dh * 1e3:.2f}")
        print(f"| {edges[i] * 1e3:.0f}–{edges[i + 1] * 1e3:.0f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
