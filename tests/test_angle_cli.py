"""``rollsim angle FILE`` measures any pile file as rollsim measures its own: a LIGGGHTS dump, a CSV and
rollsim's VTK frames, with the base given in each of the ways a user can give it."""

import json
import subprocess
import sys

import numpy as np
import pytest

from rollsim.measure.repose import angle_of_repose
from rollsim.studies.synthetic_pile import cone_pile


def rollsim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "rollsim", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def pile():
    return cone_pile(30.0, 2000, seed=11)


def write_dump(path, p, order=("x", "radius", "id", "z", "type", "y")):
    """A LIGGGHTS 'dump custom' of two snapshots (only the last counts), columns in an unusual order;
    the base particles are type 2."""
    n = len(p.radius)
    cols = {"id": np.arange(1, n + 1), "type": np.where(p.fixed, 2, 1), "x": p.x[:, 0], "y": p.x[:, 1],
            "z": p.x[:, 2], "radius": p.radius}
    lines = []
    for step, shift in ((0, 0.5), (1000, 0.0)):  # the first snapshot is shifted: reading it would be wrong
        lines += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS ff ff ff",
                  "-0.2 0.2", "-0.2 0.2", "0 0.2", "ITEM: ATOMS " + " ".join(order)]
        for i in range(n):
            lines.append(" ".join(repr(float(cols[c][i] + (shift if c == "z" else 0.0))) if c not in ("id", "type")
                                  else str(int(cols[c][i])) for c in order))
    path.write_text("\n".join(lines) + "\n")


def test_a_liggghts_dump_is_measured_like_the_pile_itself(tmp_path, pile):
    dump = tmp_path / "final.dump"
    write_dump(dump, pile)
    p = rollsim("angle", dump, "--base-types", "2", "--center", "0,0", "--json", "--no-png")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    direct = angle_of_repose(pile.x[~pile.fixed], pile.radius[~pile.fixed], z0=pile.z0)
    assert out["angle_of_repose_deg"] == pytest.approx(direct.angle_deg, abs=1e-9)
    assert abs(out["angle_of_repose_deg"] - 30.0) < 0.5
    assert out["n_particles"] == 2000 and out["base_z"] == pytest.approx(pile.z0)
    for key in ("sector_angles_deg", "sector_std_deg", "height_diameter_angle_deg", "silhouette_angle_deg"):
        assert key in out
    # the same base found by ids, and by its being the lowest layer; a plot by default
    ids = f"{2001}-{len(pile.radius)}"
    p = rollsim("angle", dump, "--base-ids", ids, "--center", "0,0", "--png", tmp_path / "a.png")
    assert p.returncode == 0, p.stderr
    assert "sector fits" in p.stdout and "2H/D" in p.stdout and "silhouette" in p.stdout
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
    p = rollsim("angle", dump, "--lowest-layer", "--center", "0,0", "--json", "--no-png")
    assert json.loads(p.stdout)["angle_of_repose_deg"] == pytest.approx(direct.angle_deg, abs=1e-9)


@pytest.mark.slow
def test_a_csv_file_gives_the_same_angle(tmp_path, pile):
    csv = tmp_path / "pile.csv"
    keep = ~pile.fixed
    rows = ["X,Y,Z,R"] + [",".join(repr(float(v)) for v in (*c, r)) for c, r in zip(pile.x[keep], pile.radius[keep])]
    csv.write_text("\n".join(rows) + "\n")
    p = rollsim("angle", csv, "--base-z", pile.z0, "--center", "0,0", "--json", "--no-png")
    assert p.returncode == 0, p.stderr
    direct = angle_of_repose(pile.x[keep], pile.radius[keep], z0=pile.z0)
    assert json.loads(p.stdout)["angle_of_repose_deg"] == pytest.approx(direct.angle_deg, abs=1e-9)
    # centre found automatically: the centroid of a symmetric pile is near its axis
    p = rollsim("angle", csv, "--base-z", pile.z0, "--json", "--no-png")
    assert abs(json.loads(p.stdout)["angle_of_repose_deg"] - direct.angle_deg) < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("args,says", [
    (["missing.vtu"], "FILE"),
    (["bad.csv"], "missing: z"),
    (["pile.dump", "--base-types", "7"], "--base-types"),
    (["pile.dump", "--base-z", "0", "--lowest-layer"], "one of"),
    (["pile.dump", "--center", "1"], "--center"),
    (["pile.dump", "--frame", "2"], "--frame"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, pile, args, says):
    (tmp_path / "bad.csv").write_text("x,y,r\n0,0,1\n")
    write_dump(tmp_path / "pile.dump", pile)
    p = rollsim("angle", *args, cwd=tmp_path)
    assert p.returncode == 2, p.stdout + p.stderr
    assert says in p.stderr and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


def _strict_json(text):
    """json.loads that refuses NaN and Infinity (not JSON)."""
    def bad(c):
        raise ValueError(f"not JSON: {c}")
    return json.loads(text, parse_constant=bad)


@pytest.mark.parametrize("cut", ["inside the last line", "inside the last number", "between lines"])
def test_a_dump_cut_anywhere_is_refused_naming_skip_partial_and_skipped_with_it(tmp_path, pile, cut):
    """A run killed while it wrote its last snapshot: wherever the file ends, that snapshot is refused in one
    line that names --skip-partial; with it, the snapshot before is read and the output says so.  (Cut inside
    the last number, with no final newline, the file once read as complete: a silently wrong angle.)"""
    dump = tmp_path / "final.dump"
    write_dump(dump, pile)
    text = dump.read_text().rstrip("\n")
    last = text.rsplit("\n", 1)[1]
    if cut == "inside the last line":
        text = text[:len(text) - len(last) + len(last) // 2].rstrip()  # the last line's first fields only
    elif cut == "inside the last number":
        text = text[:-3]  # its last number shortened, no newline
    else:
        text = "\n".join(text.split("\n")[:-40]) + "\n"
    dump.write_text(text)
    p = rollsim("angle", dump, "--base-types", "2", "--no-png", "--json")
    assert p.returncode == 2 and p.stderr.startswith("rollsim: error:") and "--skip-partial" in p.stderr, p.stderr
    assert p.stderr.count("\n") == 1 and "cut short" in p.stderr
    p = rollsim("angle", dump, "--base-types", "2", "--no-png", "--json", "--skip-partial")
    assert p.returncode == 0, p.stderr
    out = _strict_json(p.stdout)
    assert out["skipped"] and "timestep 1000" in out["skipped"] and "skipped" in out["skipped"]
    assert out["base_z"] > 0.4  # the first snapshot (shifted up by 0.5 m) was read


@pytest.mark.parametrize("kind", ["csv", "dump", "pvd"])
def test_a_file_that_cannot_be_read_is_refused_in_one_line(tmp_path, pile, kind, monkeypatch):
    """Permission denied on a CSV, a dump or a PVD: one line and exit 2 (as for a VTU), not a traceback.  As
    root every file is readable, so the read itself is made to fail."""
    from pathlib import Path

    from rollsim.app.cli import main

    path = tmp_path / {"csv": "p.csv", "dump": "p.dump", "pvd": "p.pvd"}[kind]
    if kind == "dump":
        write_dump(path, pile)
    else:
        path.write_text("x,y,z,r\n" + "\n".join("0,0,0,0.001" for _ in range(20)) + "\n" if kind == "csv" else
                        '<VTKFile type="Collection"><Collection><DataSet timestep="0" file="a.vtu"/></Collection></VTKFile>')
    real_read, real_open = Path.read_bytes, Path.open

    def denied(self, *a, **k):
        if self == path:
            raise PermissionError(13, "Permission denied")
        return (real_read if not a and not k else real_open)(self, *a, **k)

    monkeypatch.setattr(Path, "read_bytes", lambda self: denied(self))
    monkeypatch.setattr(Path, "open", lambda self, *a, **k: denied(self, *a, **k) if self == path else real_open(self, *a, **k))
    import io
    import contextlib

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["angle", str(path), "--no-png"])
    assert rc == 2 and err.getvalue().startswith("rollsim: error:") and "readable" in err.getvalue()
    assert "Permission denied" in err.getvalue() and err.getvalue().count("\n") == 1, err.getvalue()


def test_a_measurement_that_would_be_nan_is_refused_and_json_is_strict(tmp_path, pile):
    """A base above every grain, or a base named by a grain of the pile, leaves no heap to measure: refused
    with the reason, not NaN angles; and --json never prints NaN or Infinity."""
    csv = tmp_path / "p.csv"
    ids = np.arange(1, len(pile.radius) + 1)
    data = np.column_stack([pile.x, pile.radius, ids])
    np.savetxt(csv, data, delimiter=",", header="x,y,z,r,id", comments="", fmt="%.10g")
    top = float((pile.x[:, 2] + pile.radius).max())
    p = rollsim("angle", csv, "--base-z", top + 0.001, "--no-png", "--json")
    assert p.returncode == 2 and "--base-z" not in p.stdout and "a base below the pile" in p.stderr, p.stderr
    apex = int(ids[np.argmax(pile.x[:, 2])])
    p = rollsim("angle", csv, "--base-ids", apex, "--no-png", "--json")
    assert p.returncode == 2 and "a base below the pile" in p.stderr and p.stderr.count("\n") == 1, p.stderr
    p = rollsim("angle", csv, "--lowest-layer", "--no-png", "--json")
    assert p.returncode == 0, p.stderr
    _strict_json(p.stdout)  # no NaN in it


def test_a_large_csv_and_dump_read_and_validate_as_the_row_by_row_reader_does(tmp_path):
    """10^5 rows through NumPy's reader: the same numbers as the row-by-row path, and a bad row anywhere still
    named by its line (the reader then goes row by row).  Timings are docs/bench/pile-files.md's."""
    from rollsim.io import pilefile

    rng = np.random.default_rng(5)
    n = 100_000
    x = rng.uniform(-0.1, 0.1, (n, 3))
    csv = tmp_path / "big.csv"
    np.savetxt(csv, np.column_stack([x, np.full(n, 0.002)]), delimiter=",", header="x,y,z,r", comments="",
               fmt="%.9g")
    fast = pilefile.read_pile(csv)
    lines = csv.read_text().split("\n")
    by_row = np.array([[float(c) for c in line.split(",")] for line in lines[1:] if line])
    np.testing.assert_array_equal(fast.x, by_row[:, :3])
    np.testing.assert_array_equal(fast.radius, by_row[:, 3])
    lines[77_777] = "0.1,nope,0.1,0.002"
    csv.write_text("\n".join(lines))
    with pytest.raises(pilefile.ConfigError, match="line 77778"):
        pilefile.read_pile(csv)
    lines[77_777] = "0.1,0.1,0.1,0.002,9"  # a row of five columns
    csv.write_text("\n".join(lines))
    with pytest.raises(pilefile.ConfigError, match="line 77778.*5 columns"):
        pilefile.read_pile(csv)
    dump = tmp_path / "big.dump"
    body = "\n".join(f"{i + 1} 1 {a!r} {b!r} {c!r} 0.002" for i, (a, b, c) in enumerate(x.tolist()))
    dump.write_text(f"ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n-1 1\n-1 1\n-1 1\n"
                    f"ITEM: ATOMS id type x y z radius\n{body}\n")
    got = pilefile.read_pile(dump)
    np.testing.assert_array_equal(got.x, x)
    text = dump.read_text().split("\n")
    text[9 + 54_321] = "54322 1 0.1 0.1"  # a line of four fields in the middle: malformed, not cut short
    dump.write_text("\n".join(text))
    with pytest.raises(pilefile.ConfigError, match=f"line {10 + 54_321}.*4 fields"):
        pilefile.read_pile(dump, skip_partial=True)
