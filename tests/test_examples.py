"""The gallery (examples/): every example runs as a script from a fresh checkout, checks its number
against its reference with the tolerance stated here, and renders its PNG off-screen."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p.name for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_"))


def run(tmp_path, file, *sets) -> dict:
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / Path(file).stem
    p = subprocess.run([sys.executable, str(ROOT / "examples" / file), *sets, "--quiet", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    png = list(out.glob("*.png"))
    assert png and png[0].stat().st_size > 10_000, "the example's picture"
    return json.loads((out / "summary.json").read_text())


def test_every_example_is_checked_here_and_short():
    checked = {"incline.py", "ball_rolling_law.py", "column_collapse.py", "closed_drum.py", "silo_beverloo.py",
               "chute_bagnold.py"}
    assert set(EXAMPLES) == checked
    for name in EXAMPLES:
        text = (ROOT / "examples" / name).read_text()
        assert len(text.splitlines()) <= 125, name
        assert text.lstrip().startswith('"""') and "What it shows" in text, name  # the comment block


def test_incline_rolls_with_the_analytic_acceleration_and_holds_below_the_critical_tilt(tmp_path):
    s = run(tmp_path, "incline.py")
    assert s["acceleration"] == pytest.approx(s["acceleration_analytic"], rel=0.01)  # 1 %: the fit over 0.15 s
    held = run(tmp_path / "held", "incline.py", "--set", "incline.tilt_ratio=0.9")
    assert held["distance"] < 1e-4  # 0.1 mm in 0.3 s: the cdt torque's chatter only (it rolls 7.9 mm at 1.25)


def test_ball_rolling_law_reproduces_the_papers_fig14(tmp_path):
    s = run(tmp_path, "ball_rolling_law.py", "--set", "time.t_end=3")
    assert s["max_displacement"] == pytest.approx(0.016, rel=0.05)  # the paper's 0.016 m, read off its figure


def test_column_collapse_runs_out_as_its_ensemble_does(tmp_path):
    s = run(tmp_path, "column_collapse.py")
    assert s["collapsed"] and 1.4 < s["aspect_ratio"] < 1.9
    # the gallery's 6-seed ensemble: runout 0.67 of Lube et al.'s fit (std 0.02-0.03); 0.55-0.80 is that
    # band widened to five standard deviations; the height within 35 % of theirs
    assert 0.55 < s["runout_vs_lube"] < 0.80, s["runout_vs_lube"]
    assert 0.65 < s["height_vs_lube"] < 1.0 and math.isfinite(s["runout_ratio"])


def test_closed_drum_stands_steeper_at_its_glass_than_in_its_bulk(tmp_path):
    s = run(tmp_path, "closed_drum.py", "--set", "drum.warmup=0.5", "--set", "time.t_end=3")
    assert s["samples"] >= 25 and 38 < s["bulk_angle_deg"] < 50
    # the gallery's 6-seed ensemble: wall - bulk +2.5 +- 1.0 deg (std 0.95): 0 to 5.5 is about three
    # standard deviations either side; end walls that did not hold the grains back would read 0
    assert 0.0 < s["wall_minus_bulk_deg"] < 5.5, s["wall_minus_bulk_deg"]


def test_silo_discharges_near_beverloos_rate(tmp_path):
    s = run(tmp_path, "silo_beverloo.py", "--set", "silo.fill_height=0.04")
    assert s["n_passed"] > 0.5 * s["n_grains"]
    # 4 seeds at this fill: W / W_B = 0.80 +- 0.07 (std 0.046); 0.6-1.0 is that band widened to four standard
    # deviations (Beverloo's C = 0.58 is itself a fit, 0.55-0.65 over the materials Nedderman cites)
    assert 0.6 < s["beverloo_ratio"] < 1.0, s["beverloo_ratio"]


def test_chute_flows_steadily_with_bagnolds_profile(tmp_path):
    s = run(tmp_path, "chute_bagnold.py")
    assert s["steady"] and 0.3 < s["surface_speed"] < 1.5
    # 3 seeds at the defaults: RMS misfit 3.5 % of u_s (std 0.7 %), best exponent 1.25 (std 0.07); the bounds
    # are those widened to five standard deviations (and below 1: a linear, Couette-like profile)
    assert s["bagnold_misfit"] < 0.07, s["bagnold_misfit"]
    assert 1.0 < s["bagnold_exponent"] < 1.6, s["bagnold_exponent"]
