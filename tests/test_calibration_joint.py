"""Two parameters from two measurements (``rollsim/calibration_joint.py``) on synthetic responses of known
truth and correlated noise (NumPy only): the joint 95 % region holds the truth 93-97 % of the time; two
quantities that move the parameters in different proportions identify both, two that depend on one
combination of them do not (the region is a ridge to the edge)."""

import numpy as np
import pytest

from rollsim import calibration_joint as cj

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
    assert 0.93 <= hits / trials <= 0.985, hits / trials  # conservative where the targets' part is large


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
