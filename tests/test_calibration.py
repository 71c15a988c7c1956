"""The statistics of a calibration (``rollsim/calibration.py``) on synthetic responses of known truth and
noise (NumPy only, no DEM): the 95 % intervals hold the truth 93-97 % of the time over 1000 trials, with
and without the laboratory's uncertainty, on a straight response and, fitted locally, on a curved one;
the sequential design reaches a given width in fewer runs than a uniform grid; an insignificant slope
gives an unbounded interval, never a false one."""

import math

import numpy as np
import pytest

from rollsim import calibration as cb

A, B, SIGMA = 20.0, 25.0, 0.8  # an angle-like response: 20 deg at x = 0, 25 deg per unit x, 0.8 deg scatter
DESIGN = np.repeat(np.linspace(0.0, 0.4, 5), 3)  # 5 levels x 3 seeds


def coverage(truth, x_true, u95, bandwidth=None, trials=1000, seed=0):
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(trials):
        y = truth(DESIGN) + rng.normal(0.0, SIGMA, len(DESIGN))
        target = truth(x_true) + (rng.normal(0.0, u95 / cb.Z95) if u95 else 0.0)  # the laboratory's measurement
        _, cal = cb.estimate(DESIGN, y, target, u95, bandwidth)
        hits += cal.bounded and cal.lo <= x_true <= cal.hi
    return hits / trials


def line(x):
    return A + B * x


def curved(x):
    """The angle flattens as mu_r grows (about 18.5, 24.4, 26.9, 28.3, 30.3 deg at mu_r = 0 ... 0.4 in the
    paper study): a parabola of that shape."""
    return 18.5 + 62.0 * x - 80.0 * x**2


@pytest.mark.parametrize("truth,x_true,u95", [(line, 0.27, 0.0), (line, 0.27, 0.5), (line, 0.15, 1.5),
                                              (curved, 0.15, 0.5), (curved, 0.27, 0.0)],
                         ids=["line-exact-lab", "line-lab-0.5", "line-lab-1.5", "curved-lab-0.5", "curved-exact-lab"])
def test_the_interval_holds_the_truth_95_percent_of_the_time(truth, x_true, u95):
    """1000 trials of 5 levels x 3 seeds: the laboratory exact or not (1.5 deg: its part dominates), the
    response straight or curved (fitted by the local parabola)."""
    cov = coverage(truth, x_true, u95, seed=int(100 * x_true + 10 * u95))
    assert 0.93 <= cov <= 0.97, cov


def test_a_line_through_a_curved_response_misses_the_truth():
    """Why the parabola: a line through the same runs of the curved response covers far less than 95 %."""
    rng = np.random.default_rng(9)
    hits = 0
    for _ in range(300):
        y = curved(DESIGN) + rng.normal(0.0, SIGMA, len(DESIGN))
        cal = cb.calibrate(cb.fit_line(DESIGN, y), curved(0.27))
        hits += cal.bounded and cal.lo <= 0.27 <= cal.hi
    assert hits / 300 < 0.8


def test_the_estimate_and_interval_on_exact_data():
    """No scatter, an exact target: the line's own crossing, an interval of zero width."""
    x = np.array([0.0, 0.1, 0.2, 0.3])
    fit = cb.fit_line(x, A + B * x)
    cal = cb.calibrate(fit, A + B * 0.123)
    assert cal.x == pytest.approx(0.123, abs=1e-12) and cal.half_width == pytest.approx(0.0, abs=1e-9)
    # the laboratory's U alone: +-U / b, whatever the runs (to the grid's resolution)
    cal = cb.calibrate(fit, A + B * 0.123, 0.5)
    assert cal.half_width == pytest.approx(0.5 / B, rel=1e-4) and cal.lab_floor == pytest.approx(0.5 / B)


def test_an_insignificant_slope_gives_no_interval_and_widens_the_design():
    rng = np.random.default_rng(3)
    x = np.array([0.19, 0.19, 0.2, 0.2, 0.21, 0.21])
    fit = cb.fit_line(x, A + rng.normal(0.0, SIGMA, len(x)))
    cal = cb.calibrate(fit, A + 1.0, 0.5)
    assert not cal.bounded and math.isinf(cal.half_width)
    assert cb.next_run(fit, cal, A + 1.0, 0.5, 0.0, 0.4) in (0.0, 0.4)


def test_the_next_run_goes_where_the_interval_shrinks_most():
    """Every candidate's predicted width is computed; the chosen one is the narrowest."""
    rng = np.random.default_rng(4)
    x = np.repeat([0.0, 0.2, 0.4], 2)
    fit = cb.fit_line(x, A + B * x + rng.normal(0.0, SIGMA, len(x)))
    cal = cb.calibrate(fit, A + B * 0.3, 0.25)
    pick = cb.next_run(fit, cal, A + B * 0.3, 0.25, 0.0, 0.4)
    widths = {v: cb.predicted_half_width(fit, A + B * 0.3, 0.25, v)
              for v in cb.candidates(fit, cal, 0.0, 0.4, 0.02)}
    assert widths[pick] == min(widths.values())
    assert widths[pick] < cal.half_width


def runs_to_width(design, width, u95, trials, seed, x_true=0.3, lo=0.0, hi=0.4, budget=300):
    """Runs each design needs until the half-width is <= width (the mean over trials)."""
    rng = np.random.default_rng(seed)
    target = A + B * x_true
    out = []
    for _ in range(trials):
        levels = np.linspace(lo, hi, 5)
        xs = [lo, lo, (lo + hi) / 2, (lo + hi) / 2, hi, hi] if design == "sequential" else [*levels, *levels]
        ys = [A + B * v + rng.normal(0.0, SIGMA) for v in xs]
        while True:
            fit, cal = cb.estimate(xs, ys, target, u95)
            if cal.half_width <= width or len(xs) >= budget:
                break
            new = [cb.next_run(fit, cal, target, u95, lo, hi)] if design == "sequential" \
                else list(levels)
            xs += new
            ys += [A + B * v + rng.normal(0.0, SIGMA) for v in new]
        out.append(len(xs))
    return float(np.mean(out))


@pytest.mark.slow
def test_the_sequential_design_needs_fewer_runs_than_a_uniform_grid():
    """To +-0.03 with U = 0.5 deg, starting from 2 seeds at the bracket's ends and middle (measured over 20
    trials: 12.1 runs on average against 18.0 for a 5-level grid that adds a seed at every level per
    round)."""
    seq = runs_to_width("sequential", 0.03, 0.5, trials=20, seed=5)
    grid = runs_to_width("grid", 0.03, 0.5, trials=20, seed=5)
    assert seq < 0.8 * grid, (seq, grid)
