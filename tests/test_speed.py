"""bench speed --quick: the settled pack, the rows of speed.json, the plot, the ball scene's path."""

import json

import pytest


@pytest.mark.slow
def test_quick_speed_bench(tmp_path, monkeypatch):
    from rollsim.app.cli import main
    from rollsim.engine.solver import Solver

    from rollsim.studies import bench_speed

    monkeypatch.setattr(Solver, "MIN_PARTICLES_PER_THREAD", 1)  # 1000 particles on two threads all the same
    order = []
    timed_run = bench_speed.timed_run

    def recorded(prep):
        order.append(id(prep))
        return timed_run(prep)

    monkeypatch.setattr(bench_speed, "timed_run", recorded)
    out = tmp_path / "speed"
    assert main(["bench", "speed", "--quick", "--sizes", "1000", "--threads", "2", "--repeats", "2", "--no-liggghts",
                 "--out", str(out)]) == 0
    rows = json.loads((out / "speed.json").read_text())
    # the rows are timed in interleaved rounds: every row once, then every row again, in the same order
    assert len(order) == 2 * len(rows) and len(set(order)) == len(rows) and order[:len(rows)] == order[len(rows):]
    assert all(len(r["wall_s_repeats"]) == 2 for r in rows)
    assert {r["rolling"] for r in rows} == {"epsd", "none"}
    assert sorted(r["threads"] for r in rows) == [1, 1, 1, 2]  # --threads 2: epsd on two threads too
    assert [r["law"] for r in rows].count("hertz") == 1  # the Hertz-Mindlin row: one thread, epsd
    hz = next(r for r in rows if r["law"] == "hertz")
    assert hz["rolling"] == "epsd" and hz["threads"] == 1
    for r in rows:
        assert r["n_particles"] == 1000 and r["precision"] == "float64"
        assert r["particle_steps_per_s"] > 0 and 2.0 < r["contacts_per_particle"] < 8.0  # a settled pack
        assert r["liggghts_particle_steps_per_s"] is None and r["ratio_vs_liggghts"] is None
        if r["threads"] == 1:
            assert abs(sum(r["kernel_shares"].values()) - 1.0) < 1e-6
    # the threaded row ran the same pack: the same contacts
    one, two = (next(r for r in rows if r["rolling"] == "epsd" and r["threads"] == t and r["law"] == "linear")
                for t in (1, 2))
    assert one["contacts_per_particle"] == two["contacts_per_particle"]
    # rolling resistance costs memory (the rolling spring per contact slot)
    by = {r["rolling"]: r for r in rows if r["threads"] == 1 and r["law"] == "linear"}
    assert by["epsd"]["bytes_per_particle"] > by["none"]["bytes_per_particle"]
    ball = json.loads((out / "ball.json").read_text())
    assert ball["builds_hash_grid"] is False and ball["cells"] == 1
    # the unused-terms check: same pack, specialised law vs all four rolling models compiled in
    un = json.loads((out / "unused_terms.json").read_text())
    assert "rolling=()" in un["law_specialised"] and "'epsd', 'paper', 'viscous'" in un["law_all_models"]
    assert un["same_positions"] is True  # the runtime switch on "none" changes no bit of the result
    assert un["specialised_s_per_step"] > 0 and un["all_models_compiled_s_per_step"] > 0
    assert "Unused terms" in (out / "speed.md").read_text()
    assert "Hertz-Mindlin (E = 1e+07 Pa" in (out / "speed.md").read_text()
    assert "`rollsim bench speed --quick --sizes 1000 --threads 2 --repeats 2`" in (out / "speed.md").read_text()
    assert (out / "speed.png").stat().st_size > 10_000 and "ratio ours/LIGGGHTS" in (out / "speed.md").read_text()


def test_bench_cli_rejects_bad_sizes(capsys):
    from rollsim.app.cli import main

    assert main(["bench", "speed", "--sizes", "1500", "--out", "/tmp/never-written-rollsim"]) == 2
    assert "--sizes" in capsys.readouterr().err


def test_paired_ratio_is_the_median_of_the_rounds():
    """Row b's speed over row a's, round by round: wall_a / wall_b per round, their median and range."""
    from rollsim.studies.bench_speed import paired

    a = {"wall_s_repeats": [1.0, 2.0, 3.0]}
    b = {"wall_s_repeats": [0.5, 1.0, 2.0]}  # b twice as fast in rounds 1 and 2, 1.5x in round 3
    assert paired(a, b) == {"median": 2.0, "lo": 1.5, "hi": 2.0, "rounds": 3}
    # where the load moves between rounds the best runs of each row mislead: min(a) / min(b) = 1 here,
    # while b was twice as fast as a in two rounds of three
    slow_b = {"wall_s_repeats": [2.0, 1.0, 1.5]}
    assert min(a["wall_s_repeats"]) / min(slow_b["wall_s_repeats"]) == 1.0
    assert paired(a, slow_b) == {"median": 2.0, "lo": 0.5, "hi": 2.0, "rounds": 3}
