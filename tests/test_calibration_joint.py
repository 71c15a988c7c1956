"""Two parameters from two measurements (``rollsim/measure/calibration_joint.py``) on synthetic responses of known
truth and correlated noise (NumPy only): the joint 95 % region holds the truth 93-99 % of the time; two
quantities that move the parameters in different proportions identify both, two that depend on one
combination of them do not (the region is a ridge to the edge); the cubic where the design carries it, the
lack of fit beside the pure error, and on a response that saturates, as the pile's angle does in mu, the
sequential design's region holds the known pair that a quadratic on the start grid left out; on responses
without scatter (1/x, a kink, a tanh step) the held-out discrepancy keeps every known pair in."""

import numpy as np
import pytest

from rollsim.measure import calibration_joint as cj

MU = np.repeat(np.tile([0.3, 0.5, 0.7], 3), 2)  # a 3 x 3 design, two seeds each
MUR = np.repeat(np.repeat([0.05, 0.15, 0.3], 3), 2)
SD = np.array([0.6, 0.5])  # the scatter of the two quantities
RHO = 0.6  # their correlation within a run


def angle(mu, mur):  # both quantities grow with both parameters, in different proportions
    return 15.0 + 12.0 * mu + 30.0 * mur - 20.0 * mur**2


def flatness(mu, mur):
    return 18.0 + 2.0 * mu + 25.0 * mur


def draw(rng, f1, f2):
    cov = np.array([[SD[0] ** 2, RHO * SD[0] * SD[1]], [RHO * SD[0] * SD[1], SD[1] ** 2]])
    e = rng.multivariate_normal([0, 0], cov, len(MU))
    return np.stack([f1(MU, MUR), f2(MU, MUR)], axis=1) + e


def test_the_closed_form_f_quantile():
    # F(2, m) quantiles (tables: F_0.95(2, 10) = 4.103, F_0.95(2, 30) = 3.316)
    assert cj.f_quantile_2(0.95, 10) == pytest.approx(4.1028, abs=1e-3)
    assert cj.f_quantile_2(0.95, 30) == pytest.approx(3.3158, abs=1e-3)


@pytest.mark.slow
def test_the_joint_region_holds_the_truth_95_percent_of_the_time():
    rng = np.random.default_rng(3)
    truth, u95 = (0.55, 0.12), np.array([0.4, 0.4])
    hits = 0
    trials = 600
    for _ in range(trials):
        y = draw(rng, angle, flatness)
        t = np.array([angle(*truth), flatness(*truth)]) + rng.normal(0, u95 / cj.Z95)
        reg = cj.region(cj.fit_surfaces(MU, MUR, y), t, u95)
        i, j = np.argmin(np.abs(reg.g1 - truth[0])), np.argmin(np.abs(reg.g2 - truth[1]))
        hits += bool(reg.inside[j, i])
    # conservative where the targets' part is large, and as the discrepancy, estimated >= 0, adds to V even
    # where the truth is the quadratic (598/600 would say the region is no longer a 95 % one)
    assert 0.93 <= hits / trials <= 0.99, hits / trials


def test_two_different_measurements_identify_both_parameters():
    rng = np.random.default_rng(5)
    y = draw(rng, angle, flatness)
    truth = (0.55, 0.12)
    reg = cj.region(cj.fit_surfaces(MU, MUR, y), [angle(*truth), flatness(*truth)], [0.3, 0.3])
    assert reg.identifiable
    assert reg.interval1[0] < truth[0] < reg.interval1[1] and reg.interval2[0] < truth[1] < reg.interval2[1]


def test_two_measurements_of_one_combination_do_not():
    """The second quantity a function of the same combination 12 mu + 30 mu_r as the first: a ridge."""
    def same(mu, mur):
        return 5.0 + 0.5 * (12.0 * mu + 30.0 * mur)

    def first(mu, mur):
        return 15.0 + 12.0 * mu + 30.0 * mur

    rng = np.random.default_rng(6)
    y = draw(rng, first, same)
    reg = cj.region(cj.fit_surfaces(MU, MUR, y), [first(0.55, 0.12), same(0.55, 0.12)], [0.3, 0.3])
    assert not reg.identifiable


def test_the_joint_command_design_runs_to_an_identified_pair(tmp_path):
    """``calibrate_joint.calibrate_runs`` on the synthetic pair: the 3 x 3 start grid, then runs where the
    region shrinks most, until both half-widths are within the tolerance; the truth inside."""
    from rollsim.studies import calibrate_joint as cjs

    truth = (0.55, 0.12)
    defn = cjs.define("poured-pile", "small", [], [("angle_of_repose_deg", angle(*truth), 0.3),
                                                   ("height_diameter_angle_deg", flatness(*truth), 0.3)],
                      [("contact.mu", 0.3, 0.7), ("rolling.mu_r", 0.05, 0.3)], 0.12, "60") | {"seed0": 0}

    def evaluate(batch):
        out = []
        for r in batch:
            e = np.random.default_rng([9, r["seed"]]).normal(0.0, SD)
            out.append([angle(*r["x"]) + e[0], flatness(*r["x"]) + e[1]])
        return out

    res = cjs.calibrate_runs(defn, tmp_path, evaluate, 2, log=lambda m: None)
    assert res["runs"] >= 18 and res["stopping"].startswith(("tolerance", "budget"))
    if res["identifiable"]:
        (a, b), (c, d) = res["intervals"]
        assert a < truth[0] < b and c < truth[1] < d
    cjs.write_outputs(tmp_path, defn, res)
    assert (tmp_path / "calibration.png").stat().st_size > 0 and "Joint calibration" in (tmp_path / "report.md").read_text()


# A response that saturates in mu, as the poured pile's angle does (docs/identification.md: 22.0, 30.0 and
# 30.2 deg at mu 0.2, 0.45 and 0.7 with mu_r 0.4), and a second that saturates more slowly, in nearly the
# same proportion of mu to mu_r: the pile with the closed drum's wall view, where the quadratic through
# three levels of mu misses the value between them by more than the region's band is wide.
def pile_like(mu, mur):
    return 21.9 + 21.0 * mur - (3.8 + 11.3 * mur) / 0.24 * np.exp(-(mu - 0.1) / 0.07)


def drum_like(mu, mur):
    return 42.0 + 24.6 * mur - (9.0 + 5.0 * mur) * np.exp(-(mu - 0.2) / 0.155)


def test_the_cubic_is_fitted_where_the_design_carries_it_and_not_on_the_start_grid():
    def cubic(mu, mur):
        return 3.0 + 2.0 * mu - mur + 5.0 * mu**3 - 4.0 * mu * mu * mur + 7.0 * mur**3

    assert not cj.cubic_supported(MU, MUR)
    g = np.linspace(0.3, 0.7, 4)
    m1, m2 = (np.repeat(v.ravel(), 2) for v in np.meshgrid(g, np.linspace(0.05, 0.3, 4)))
    assert cj.cubic_supported(m1, m2)
    fit = cj.fit_surfaces(m1, m2, np.stack([cubic(m1, m2), cubic(m1, m2) + 1.0], axis=1))
    assert fit.degree == 3
    assert fit.value(0.41, 0.27) == pytest.approx([cubic(0.41, 0.27), cubic(0.41, 0.27) + 1.0], abs=1e-9)
    assert cj.fit_surfaces(MU, MUR, np.stack([cubic(MU, MUR)] * 2, axis=1)).degree == 2


def test_the_lack_of_fit_is_measured_beside_the_pure_error():
    """On a design that looks between the grid's levels (cell centres beside the 3 x 3 grid, two seeds each),
    the quadratic's discrepancy is near zero where the truth is quadratic and large where it saturates; the
    scatter is the repeats' own either way."""
    mid1, mid2 = np.meshgrid([0.35, 0.45, 0.55, 0.65], [0.0875, 0.1625, 0.2375])
    m1 = np.concatenate([MU, np.repeat(mid1.ravel(), 2)])
    m2 = np.concatenate([MUR, np.repeat(mid2.ravel(), 2)])
    rng = np.random.default_rng(8)
    small, large = [], []
    for _ in range(40):
        e = rng.normal(0.0, SD, (len(m1), 2))
        quad = cj.fit_surfaces(m1, m2, np.stack([angle(m1, m2), flatness(m1, m2)], axis=1) + e, degree=2)
        sat = cj.fit_surfaces(m1, m2, np.stack([pile_like(m1 - 0.1, m2), drum_like(m1 - 0.1, m2)], axis=1) + e,
                              degree=2)
        assert quad.nu == sat.nu == len(m1) - 21  # the repeats' degrees of freedom
        small.append(np.sqrt(quad.delta))
        large.append(np.sqrt(sat.delta))
    assert np.mean(small, axis=0).max() < 0.15 and np.mean(large, axis=0)[0] > 0.4


@pytest.mark.parametrize("truth", [(0.3, 0.3), (0.5, 0.15)])
def test_the_sequential_region_holds_the_truth_on_a_saturating_response(tmp_path, truth, monkeypatch):
    """The identification's failure, reproduced: the pile-like and drum-like responses with the real scatter
    and targets' U, the closed drum's box and budget.  A quadratic fitted to the start grid and its
    centre left the known pair outside the region; the probes, the cubic they carry and the discrepancy must
    hold it in at least 8 of 10 calibrations (the region's 95 % with the discrepancy's own uncertainty)."""
    from rollsim.studies import calibrate_joint as cjs

    monkeypatch.setattr(cj, "GRID", 81)
    sd, u95 = np.array([0.6, 1.6]), np.array([0.3, 1.0])
    hits = 0
    for trial in range(10):
        rng = np.random.default_rng([trial, 17])
        t = np.array([pile_like(*truth), drum_like(*truth)]) + rng.normal(0, u95 / cj.Z95)
        defn = cjs.define("poured-pile", "rough", [], [("a", t[0], u95[0]), ("b", t[1], u95[1])],
                          [("contact.mu", 0.2, 0.7), ("rolling.mu_r", 0.05, 0.4)], 0.03, "32") | {"seed0": 0}

        def evaluate(batch):
            out = []
            for r in batch:
                e = np.random.default_rng([trial, 9, r["seed"]]).normal(0.0, sd)
                out.append([pile_like(*r["x"]) + e[0], drum_like(*r["x"]) + e[1]])
            return out

        res = cjs.calibrate_runs(defn, tmp_path / str(trial), evaluate, 2, log=lambda m: None)
        x = np.array([r["x"] for r in res["each_run"]])
        reg = cj.region(cj.fit_surfaces(x[:, 0], x[:, 1], [r["y"] for r in res["each_run"]]), t, u95)
        i, j = np.argmin(np.abs(reg.g1 - truth[0])), np.argmin(np.abs(reg.g2 - truth[1]))
        hits += bool(reg.inside[j, i])
    assert hits >= 8, hits


# Responses without scatter, curved in ways a polynomial through three levels does not follow: 1/x in mu (its
# parts separable, so the 3 x 3 grid sees an exact quadratic), a kink, the saturating pair above and a tanh
# step; the targets' U is small (0.1), so the surfaces' bias is all that can put the truth outside.
DETERMINISTIC = {
    "one-over-x": (lambda m, r: 30.0 - 2.0 / (m + 0.05) + 20.0 * r, lambda m, r: 40.0 - 1.0 / (m + 0.05) + 60.0 * r),
    "kink": (lambda m, r: 20.0 + 20.0 * np.minimum(m, 0.4) + 20.0 * r,
             lambda m, r: 35.0 + 10.0 * np.minimum(m, 0.45) + 50.0 * r),
    "saturating": (pile_like, drum_like),
    "tanh": (lambda m, r: 25.0 + 8.0 * np.tanh((m - 0.35) / 0.08) + 30.0 * r - 20.0 * r * r,
             lambda m, r: 30.0 + 3.0 * np.tanh((m - 0.4) / 0.1) + 40.0 * r * np.sqrt(m)),
}


@pytest.mark.parametrize("name", sorted(DETERMINISTIC))
def test_the_region_holds_the_truth_of_deterministic_curved_responses(tmp_path, monkeypatch, name):
    """At five known pairs each, the sequential region holds the truth at every one, and never stops on its
    tolerance beside it (with the mean discrepancy alone, and the design without the held-out errors, every one
    of the four fails; on 1/x it stopped on its tolerance beside the truth); the 95 % region's miss rate is
    for scatter, and here there is none."""
    from rollsim.studies import calibrate_joint as cjs

    monkeypatch.setattr(cj, "GRID", 121)
    f1, f2 = DETERMINISTIC[name]
    for k, truth in enumerate([(0.3, 0.3), (0.5, 0.15), (0.25, 0.1), (0.6, 0.35), (0.4, 0.2)]):
        t = [float(f1(*truth)), float(f2(*truth))]
        defn = cjs.define("poured-pile", "rough", [], [("a", t[0], 0.1), ("b", t[1], 0.1)],
                          [("contact.mu", 0.2, 0.7), ("rolling.mu_r", 0.05, 0.4)], 0.03, "32") | {"seed0": 0}
        res = cjs.calibrate_runs(defn, tmp_path / str(k), lambda batch: [[float(f1(*r["x"])), float(f2(*r["x"]))]
                                                                          for r in batch], 2, log=lambda m: None)
        x = np.array([r["x"] for r in res["each_run"]])
        reg = cj.region(cj.fit_surfaces(x[:, 0], x[:, 1], [r["y"] for r in res["each_run"]]), t, [0.1, 0.1])
        i, j = np.argmin(np.abs(reg.g1 - truth[0])), np.argmin(np.abs(reg.g2 - truth[1]))
        assert reg.inside[j, i], (name, truth, res["stopping"], reg.estimate)


def test_the_held_out_discrepancy_is_the_bias_where_the_surface_has_not_looked():
    """Brute force beside the closed form: each point's held-out error by refitting without it; on a 1/x
    response the discrepancy near a point between the grid's levels is its held-out error squared, and zero
    on an exact quadratic."""
    f1, f2 = DETERMINISTIC["one-over-x"]
    m1, m2 = np.append(MU, [0.35, 0.35]), np.append(MUR, [0.15, 0.15])
    y = np.stack([f1(m1, m2), f2(m1, m2)], axis=1)
    fit = cj.fit_surfaces(m1, m2, y, degree=2)
    X = cj._phi((m1 - fit.c[0]) / fit.h[0], (m2 - fit.c[1]) / fit.h[1], 2)
    out = (np.abs(m1 - 0.35) < 1e-9)
    b = np.linalg.lstsq(X[~out], y[~out], rcond=None)[0]
    e = y[out][0] - X[out][0] @ b
    k = [i for i, p in enumerate(fit.points) if np.allclose(p, (0.35, 0.15))][0]
    assert fit.held_out[k] == pytest.approx(e * e, rel=1e-9)  # no scatter: h = e^2
    assert np.all(np.abs(e) > 0.04)
    d = fit.discrepancy(0.35, 0.15)
    assert 0.5 * e[0] ** 2 < d[0] <= e[0] ** 2
    quad = cj.fit_surfaces(m1, m2, np.stack([angle(m1, m2), flatness(m1, m2)], axis=1), degree=2)
    assert np.abs(quad.discrepancy(0.35, 0.15)).max() < 1e-12
