"""The calibration's coverage on synthetic responses of known root (NumPy, no DEM): for each shape, noise
level and position of the root in the bracket, ``reps`` sequential calibrations (``calibration.step``, as
``rollsim calibrate`` runs it) of a target measured with its U (the laboratory's error drawn each time),
and how often the 95 % interval holds the root, how wide it is and how many runs it took
(``bench/calibrate_coverage.py`` writes docs/bench/calibrate-coverage.md; ``tests/test_calibration.py``
checks every cell at a reduced count).

The bracket is [0.04, 0.4] (the cdt ball's mu_r is calibrated over [0.04, 0.2]); the root lies at a tenth of
it from the lower end ("end") or in its middle ("mid"); U is 2 % of the response's range over the bracket,
the noise sigma 0, 0.1 or 1 times U; the tolerance 0.5 % of the bracket, the budget 60 runs, two workers
(a batch of up to two runs)."""

from __future__ import annotations

import math

import numpy as np

from ..measure import calibration as cb

LO, HI = 0.04, 0.4
SHAPES = {  # name -> (f, what it is)
    "linear": (lambda x: 10.0 + 50.0 * x, "10 + 50 x"),
    "quadratic": (lambda x: 18.5 + 62.0 * x - 80.0 * x**2, "18.5 + 62 x - 80 x^2 (an angle that flattens)"),
    "inverse": (lambda x: 1.0 / x, "1 / x (the cdt ball's stopping distance)"),
    "exponential": (lambda x: 20.0 + 10.0 * np.exp(5.0 * x), "20 + 10 exp(5 x)"),
    "tanh": (lambda x: 20.0 + 10.0 * np.tanh(8.0 * (x - 0.2)), "20 + 10 tanh(8 (x - 0.2)) (saturating)"),
    "kink": (lambda x: 20.0 + 20.0 * x + 80.0 * np.maximum(x - 0.2, 0.0), "20 + 20 x + 80 max(x - 0.2, 0) (a kink)"),
}
POSITIONS = {"end": 0.1, "mid": 0.5}
NOISE = (0.0, 0.1, 1.0)  # sigma / U


def calibrate(f, target: float, u95: float, sigma: float, rng, tolerance: float, budget: int = 60, workers: int = 2):
    """One sequential calibration of f (plus normal noise of ``sigma``; deterministic when 0): (Calibrated, runs,
    the x of every run)."""
    det = True if sigma == 0 else None
    xs, ys = [], []

    def run(levels):
        for v in levels:
            xs.append(float(v))
            ys.append(float(f(v)) + (float(rng.normal(0.0, sigma)) if sigma else 0.0))

    run(cb.start_levels(LO, HI, bool(det)))
    while True:
        cal, reason, nxt = cb.step(xs, ys, target, u95, LO, HI, tolerance, deterministic=det)
        if reason or len(xs) >= budget:
            return cal, len(xs), xs
        out = []
        for x, k in nxt:
            if out and len(out) + k > workers:
                break
            out += [x] * k
        run(out[:budget - len(xs)])


def cell(shape: str, position: str, noise: float, reps: int, seed: int = 0) -> dict:
    """One cell of the table: coverage, the share of intervals bounded by runs at both ends, the mean and median
    half-width (a fraction of the bracket), the mean runs, zero-width intervals and whether each of those was
    exact (the root within the tolerance of it)."""
    f = SHAPES[shape][0]
    x_true = LO + POSITIONS[position] * (HI - LO)
    u95 = 0.02 * abs(float(f(HI)) - float(f(LO)))
    tol = 0.005 * (HI - LO)
    rng = np.random.default_rng([seed, list(SHAPES).index(shape), list(POSITIONS).index(position), int(noise * 10)])
    hits = bounded = zero = zero_exact = 0
    widths, runs = [], []
    for _ in range(reps):
        target = float(f(x_true)) + float(rng.normal(0.0, u95 / cb.Z95))
        cal, n, _ = calibrate(f, target, u95, noise * u95, rng, tol)
        hits += cal.lo <= x_true <= cal.hi
        bounded += cal.bounded
        widths.append(cal.half_width / (HI - LO))
        runs.append(n)
        if cal.half_width == 0:
            zero += 1
            zero_exact += abs(cal.x - x_true) <= tol
    return {"coverage": hits / reps, "bounded": bounded / reps, "mean_half_width": float(np.mean(widths)),
            "median_half_width": float(np.median(widths)), "runs": float(np.mean(runs)), "zero": zero,
            "zero_exact": zero_exact, "reps": reps}


def binomial_bounds(reps: int, p: float = 0.95, level: float = 0.99) -> tuple[float, float]:
    """The ``level`` central range of the share of hits in ``reps`` trials of probability p (exact binomial)."""
    from math import comb

    pmf = [comb(reps, k) * p**k * (1 - p) ** (reps - k) for k in range(reps + 1)]
    tail = (1 - level) / 2
    lo = next(k for k in range(reps + 1) if sum(pmf[:k + 1]) > tail)
    hi = next(k for k in range(reps, -1, -1) if sum(pmf[k:]) > tail)
    return lo / reps, hi / reps


def table(reps: int, seed: int = 0, log=None) -> list[dict]:
    rows = []
    for shape in SHAPES:
        for position in POSITIONS:
            for noise in NOISE:
                c = cell(shape, position, noise, reps, seed) | {"shape": shape, "position": position, "noise": noise}
                rows.append(c)
                if log:
                    log(f"{shape} {position} {noise}: coverage {c['coverage']:.3f}")
    return rows


def expected_misses_ok(c: dict) -> bool:
    """A cell is consistent with 95 % when its coverage is not below the lower 99 % binomial bound."""
    return c["coverage"] >= binomial_bounds(c["reps"])[0] - 1e-12 and not math.isnan(c["coverage"])
