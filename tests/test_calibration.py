"""The statistics of a calibration (``rollsim/measure/calibration.py``) on synthetic responses of known root (NumPy
only, no DEM): each level's call against the target, the interval they bound by monotonicity alone, a
deterministic response calibrated by its root-finders without a repeated run, and the coverage of the
sequential calibration on six shapes, three noise levels and two positions of the root (every cell of
docs/bench/calibrate-coverage.md, at 40 calibrations a cell here; the page's 200 are a benchmark)."""

import math

import numpy as np
import pytest

from rollsim.measure import calibration as cb
from rollsim.studies import calibrate_coverage as cc


def test_each_level_is_called_below_above_or_not_against_its_threshold():
    """c(n) = q sqrt(sigma_T^2 + s_p^2 / n): with the laboratory exact and no scatter every level is called
    on its side; with U, the levels within U of T are not called."""
    xs = [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]
    b = cb.Bracket(xs, [10.0 * x for x in xs], 6.0, 0.0, 0.0, 1.0)
    assert b.deterministic and b.sides() == {0.0: -1, 0.5: -1, 1.0: 1}
    assert b.ends() == (0.5, 1.0)
    b = cb.Bracket(xs, [10.0 * x for x in xs], 6.0, 2.0, 0.0, 1.0)  # U = 2: 4 <= f <= 8 is not called
    assert b.sides() == {0.0: -1, 0.5: 0, 1.0: 1}
    # with scatter: the pooled pure error of each level's runs about its own mean, t with its degrees of freedom
    ys = [0.0, 1.0, 5.0, 6.0, 10.0, 11.0]
    b = cb.Bracket(xs, ys, 5.5, 0.0, 0.0, 1.0)
    assert b.s2 == pytest.approx(0.5) and b.dof == 3 and not b.deterministic
    from rollsim.measure.stats import t_quantile

    assert b.c(2) == pytest.approx(t_quantile(0.975, 3) * math.sqrt(0.25))
    assert b.sides() == {0.0: -1, 0.5: 0, 1.0: 1}


def test_a_falling_response_and_an_exact_hit():
    xs = [0.0, 0.5, 1.0]
    b = cb.Bracket(xs, [10.0 - 10.0 * x for x in xs], 5.0, 0.0, 0.0, 1.0, deterministic=True)
    assert b.direction == -1.0 and b.sides() == {0.0: -1, 0.5: 2, 1.0: 1}
    cal = b.result()
    assert cal.lo == cal.hi == cal.x == 0.5 and cal.half_width == 0  # exact: the only zero width


def test_an_end_not_called_leaves_the_interval_open_there_and_gets_more_runs():
    xs = [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]
    ys = [4.9, 5.3, 7.0, 7.2, 10.0, 10.2]  # T = 5 within the scatter of the lower end
    b = cb.Bracket(xs, ys, 5.0, 0.0, 0.0, 1.0)
    cal = b.result()
    assert not cal.bounded_lo and cal.lo == 0.0 and cal.bounded_hi
    assert cb.next_levels(b, 0.01, 2) == [(0.0, 2)]  # the open end doubles its runs


@pytest.mark.parametrize("shape", list(cc.SHAPES))
def test_a_deterministic_response_is_calibrated_by_root_finders_without_a_repeated_run(shape):
    """No scatter, an exact target: the root's bracket to the tolerance, holding it; with U the interval is
    f^-1(T -+ U) to the tolerance from outside.  No level is run twice."""
    f = cc.SHAPES[shape][0]
    x_true = 0.13
    tol = 1e-4
    for u95 in (0.0, 0.02 * abs(float(f(cc.HI)) - float(f(cc.LO)))):
        cal, n, xs = cc.calibrate(f, float(f(x_true)), u95, 0.0, np.random.default_rng(0), tol, budget=200)
        assert len(set(xs)) == len(xs) == n and n <= 40, (shape, n)
        assert cal.lo <= x_true <= cal.hi
        assert cal.half_width > 0 or abs(f(cal.x) - f(x_true)) == u95  # zero width: a level hit the threshold
        assert cal.x == pytest.approx(x_true, abs=tol)
        if u95 == 0:
            assert cal.half_width <= tol
        else:  # the analytic interval {x : |f(x) - T| <= U}, each end within the tolerance, from outside
            grid = np.linspace(cc.LO, cc.HI, 200001)
            inside = grid[np.abs(f(grid) - f(x_true)) <= u95]
            eps = 1e-12  # the grid's rounding
            assert cal.lo - eps <= inside.min() <= cal.lo + 2 * tol and cal.hi - 2 * tol <= inside.max() <= cal.hi + eps


def test_a_zero_width_interval_comes_only_from_an_exact_answer():
    """On noisy runs no interval has zero width, however few runs."""
    f = cc.SHAPES["linear"][0]
    rng = np.random.default_rng(1)
    for _ in range(50):
        cal, n, _ = cc.calibrate(f, float(f(0.2)), 0.0, 0.05, rng, 1e-3, budget=14)
        assert cal.half_width > 0


CELLS = [(s, p, nz) for s in cc.SHAPES for p in cc.POSITIONS for nz in cc.NOISE]


@pytest.mark.parametrize("shape,position,noise", CELLS, ids=[f"{s}-{p}-{nz:g}" for s, p, nz in CELLS])
def test_the_interval_holds_the_root_95_percent_of_the_time(shape, position, noise):
    """40 sequential calibrations per cell, each against a target drawn with the laboratory's error: the
    coverage is not below the lower 99 % binomial bound of 95 % over 40 (34 of 40); zero-width intervals
    only where exact."""
    c = cc.cell(shape, position, noise, reps=40, seed=11)
    assert cc.expected_misses_ok(c), c
    assert c["zero"] == c["zero_exact"], c
    assert c["mean_half_width"] < 0.5  # the interval is more than the bracket


def test_binomial_bounds():
    lo, hi = cc.binomial_bounds(200)
    assert lo == pytest.approx(0.91, abs=0.006) and hi == pytest.approx(0.985, abs=0.006)


@pytest.mark.benchmark
def test_the_full_coverage_table():
    """Every cell of docs/bench/calibrate-coverage.md at its 200 calibrations (3 min)."""
    for c in cc.table(200):
        assert cc.expected_misses_ok(c), c
