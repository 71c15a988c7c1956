"""The confidence arithmetic of rollsim.measure.stats on known numbers and by its coverage."""

import math

import numpy as np
import pytest

from rollsim.measure.stats import mean_ci, slope_ci, t_cdf, t_quantile


@pytest.mark.parametrize("df,q", [(1, 12.706204736), (2, 4.302652730), (3, 3.182446305), (4, 2.776445105),
                                  (9, 2.262157163), (29, 2.045229642), (120, 1.979930405)])
def test_t_quantiles_match_the_tables(df, q):
    assert t_quantile(0.975, df) == pytest.approx(q, abs=1e-8)
    assert t_cdf(q, df) == pytest.approx(0.975, abs=1e-10)
    assert t_quantile(0.025, df) == pytest.approx(-q, abs=1e-8)


def test_the_mean_and_its_half_width_on_known_numbers():
    m, s, hw, n = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    assert (m, n) == (3.0, 5) and s == pytest.approx(math.sqrt(2.5))
    assert hw == pytest.approx(2.776445105 * math.sqrt(2.5) / math.sqrt(5), rel=1e-9)
    m, s, hw, n = mean_ci([7.0, float("nan"), None])
    assert (m, n) == (7.0, 1) and math.isnan(s) and math.isnan(hw)


def test_intervals_cover_the_truth_95_percent_of_the_time():
    rng = np.random.default_rng(0)
    hits_mean = hits_slope = 0
    trials = 2000
    x = np.linspace(0.0, 0.4, 5)
    for _ in range(trials):
        m, _, hw, _ = mean_ci(rng.normal(10.0, 2.0, 4))
        hits_mean += abs(m - 10.0) <= hw
        b, bhw, _ = slope_ci(x, 20.0 + 15.0 * x + rng.normal(0.0, 1.0, len(x)))
        hits_slope += abs(b - 15.0) <= bhw
    # binomial(2000, 0.95): 95 % of runs fall within 0.95 +- 0.0096
    assert abs(hits_mean / trials - 0.95) < 0.015
    assert abs(hits_slope / trials - 0.95) < 0.015


def test_multiple_regression_recovers_known_coefficients_and_agrees_with_the_line():
    from rollsim.measure.stats import ols

    x = np.linspace(0.0, 1.0, 12)
    y = 3.0 + 2.0 * x + np.array([0.1, -0.1] * 6)
    beta, hw, dof = ols(np.column_stack([np.ones_like(x), x]), y)
    b, bhw, a = slope_ci(x, y)
    assert dof == 10 and beta[1] == pytest.approx(b) and hw[1] == pytest.approx(bhw) and beta[0] == pytest.approx(a)
    rng = np.random.default_rng(1)
    u, v = rng.random(200), rng.random(200)
    beta, hw, _ = ols(np.column_stack([np.ones(200), u, v]), 1.0 + 0.5 * u - 0.25 * v + rng.normal(0, 0.01, 200))
    assert all(abs(bb - t) < h for bb, t, h in zip(beta, (1.0, 0.5, -0.25), hw))


def test_welch_interval_reduces_to_the_pooled_t_interval_for_equal_variances_and_sizes():
    from rollsim.measure.stats import t_quantile
    from rollsim.studies.pile_size import welch

    d, hw = welch([3.0, 4.0, 5.0], [0.0, 1.0, 2.0])  # s^2 = 1 each: se^2 = 2/3, Welch dof = 2n - 2 = 4
    assert d == 3.0
    assert abs(hw - t_quantile(0.975, 4) * (2 / 3) ** 0.5) < 1e-12
    assert abs(t_quantile(0.975, 4) - 2.7764451052) < 1e-8  # the tables' value


def test_the_converged_pile_size_is_the_smallest_within_one_degree_of_the_largest():
    from rollsim.studies.pile_size import converged_size, pile_size_report

    means = {600: 20.0, 2000: 24.4, 4000: 25.3, 10000: 24.8, 20000: 25.0}
    rows = [{"rolling.mu_r": mu, "pour.count": str(n), "base.radius": "0.05", "status": "done",
             "angle_of_repose_deg": means[n] + (5 if mu == "0.4" else 0) + e, "height_diameter_angle_deg": 20.0,
             "n_in_pile": 0.97 * n, "settled": True, "wall_time_s": 1.0}
            for mu in ("0.1", "0.4") for n in means for e in (-0.3, 0.0, 0.3)]
    n, diffs, top = converged_size(rows)
    assert n == 2000 and top == 20000 and abs(diffs[("0.1", 2000)][0] - (-0.6)) < 1e-12
    rows_bad = [r if not (r["rolling.mu_r"] == "0.4" and r["pour.count"] == "2000") else
                r | {"angle_of_repose_deg": r["angle_of_repose_deg"] - 2} for r in rows]
    assert converged_size(rows_bad)[0] == 4000  # 2000 is off by more than 1 degree at mu_r = 0.4
    assert "**Converged size: N = 2000**" in pile_size_report(rows, {"seeds": 3}, 1.0)
    no_top = [r for r in rows if not (r["rolling.mu_r"] == "0.4" and r["pour.count"] == "20000")]
    n, _, top = converged_size(no_top)  # the reference: the largest pile measured at every mu_r
    assert top == 10000 and n == 2000
    assert "20000 is measured at some mu_r only" in pile_size_report(no_top, {"seeds": 3}, 1.0)
    assert converged_size([r for r in rows if r["rolling.mu_r"] == "0.1"])[2] == 20000  # one mu_r: all complete
    # the sweep's wall time: every invocation's, or, where runs were resumed, only what the ended ones recorded
    assert "sweep wall time 100 s over every invocation" in pile_size_report(rows, {"seeds": 3}, 100.0)
    resumed = [r | {"resumed": 1 if k < 2 else 0} for k, r in enumerate(rows)]
    assert ("sweep wall time 100 s recorded by the invocations that ran to their end; 2 runs were resumed"
            in pile_size_report(resumed, {"seeds": 3}, 100.0))
    assert ("sweep wall time 100 s over every invocation, 1 of them killed"
            in pile_size_report(resumed, {"seeds": 3, "stopped_invocations": 1}, 100.0))


def test_more_seeds_tell_a_firm_converged_size_from_a_loose_one_and_a_failed_one():
    from rollsim.measure.stats import t_quantile
    from rollsim.studies.pile_size import more_seeds_check, welch

    ref = {"0.1": [24.0, 24.2, 24.1], "0.4": [30.8, 30.9, 30.7]}
    firm = {"0.1": [24.0 + e for e in (-0.1, 0.0, 0.1) * 3], "0.4": [30.5 + e for e in (-0.1, 0.0, 0.1) * 3]}
    text = more_seeds_check({2000: firm}, ref, 20000)
    assert "N = 2000 is within 1° of the 20000-sphere pile at every mu_r, with the whole 95 % interval" in text
    d, hw = welch(firm["0.4"], ref["0.4"])
    assert "| 2000 | 0.4 | 30.50 ± " in text and f"{d:+.2f} ± {hw:.2f}" in text
    # the same gap as the Welch formula by hand (equal n and variance: t with the Welch dof)
    va, vb = 0.1**2 * 6 / 8 / 9, 0.01 / 3
    dof = (va + vb) ** 2 / (va**2 / 8 + vb**2 / 2)
    assert abs(hw - t_quantile(0.975, dof) * (va + vb) ** 0.5) < 1e-12
    loose = firm | {"0.4": [29.9 + e for e in (-1.0, 0.0, 1.0) * 3]}
    assert "the interval reaches past 1°" in more_seeds_check({2000: loose}, ref, 20000)
    failed = firm | {"0.4": [29.6 + e for e in (-0.1, 0.0, 0.1) * 3]}
    both = more_seeds_check({2000: failed, 4000: firm}, ref, 20000)
    assert "N = 2000 is **not** within 1°" in both and "N = 4000 is within 1° of the 20000" in both


def test_the_pour_rate_check_compares_the_shift_with_the_chosen_rates_half_width():
    from rollsim.studies.pile_size import rate_check

    calm = rate_check([24.0, 24.5, 23.5], [24.2, 24.6, 23.9], 4000, "0.1", 7084.0)
    assert "does not set the angle" in calm and "7084 (the preset's)" in calm and "| 3542 |" in calm
    moved = rate_check([24.0, 24.5, 23.5], [27.0, 27.5, 26.5], 4000, "0.1", 7084.0)
    assert "the pour rate matters" in moved and "+3.00" in moved


@pytest.mark.parametrize("df", [0.3, 1.0, 2.7, 7.3, 15.5, 1e3])
@pytest.mark.parametrize("p", [0.5000001, 0.9, 0.975, 0.9995, 0.999999])
def test_the_t_quantile_inverts_the_cdf_at_fractional_degrees_of_freedom(df, p):
    """Newton's method from the Cornish-Fisher start, held in its bracket: t_cdf(t_quantile(p)) = p, for
    heavy tails (df 0.3) and near-normal ones alike, and the normal quantile z as df grows (1e6: t - z =
    (z^3 + z) / (4 df) to 1e-8, A&S 26.7.5)."""
    from statistics import NormalDist

    t = t_quantile(p, df)
    assert abs(t_cdf(t, df) - p) <= 1e-12
    assert t_quantile(1.0 - p, df) == -t
    z = NormalDist().inv_cdf(p)
    assert abs(t_quantile(p, 1e6) - z - (z**3 + z) / 4e6) < 1e-8
