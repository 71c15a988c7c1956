"""Every input checked before any work: pile files from other codes (CSV, LIGGGHTS dump, VTU, PVD) and
sweep grid strings, fuzzed with hypothesis.

The oracle for a pile file is two-sided.  An independent reading in this file (the standard library's
csv and plain string splitting for the text formats, meshio for VTK, each followed by the rules written out
here: header, column count, numbers, finite coordinates, radii > 0, integer types and ids, at least 10
particles) decides whether the bytes are a valid pile.  ``rollsim angle`` must then either measure it
(exit 0) with exactly the angle that ``repose.angle_of_repose`` gives on the independent reading, or, when
the independent reading refuses it, print one ``rollsim: error:`` line naming the file and exit 2.
Never a traceback, never a silently dropped or clamped value."""

import contextlib
import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rollsim.app.cli import main
from rollsim.errors import ConfigError
from rollsim.io.output import write_pvd, write_vtu
from rollsim.measure.repose import angle_of_repose
from rollsim.runs.registry import get_scene
from rollsim.studies.sweep_design import check_points, define, parse_lists
from rollsim.studies.synthetic_pile import cone_pile

PILE = cone_pile(30.0, 120, seed=3)
KEEP = ~PILE.fixed
X, R = PILE.x[KEEP], PILE.radius[KEEP]
Z0 = float(PILE.z0)
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                       HealthCheck.function_scoped_fixture])
BAD_VALUES = ["nan", "inf", "-inf", "0", "-0.002", "1e400", "abc", "", "1.5", "-1"]


def valid_csv() -> bytes:
    rows = ["x,y,z,r,type"] + [",".join([*(repr(float(v)) for v in (*c, r)), "1"]) for c, r in zip(X, R)]
    return ("\n".join(rows) + "\n").encode()


def valid_dump() -> bytes:
    """Two snapshots (only the last is read); columns in LIGGGHTS' usual order."""
    out = []
    for step, shift in ((0, 0.5), (1000, 0.0)):
        out += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(len(R)), "ITEM: BOX BOUNDS ff ff ff",
                "-0.2 0.2", "-0.2 0.2", "0 0.2", "ITEM: ATOMS id type x y z radius"]
        out += [f"{i + 1} 1 {c[0]!r} {c[1]!r} {c[2] + shift!r} {r!r}" for i, (c, r) in enumerate(zip(X.tolist(), R.tolist()))]
    return ("\n".join(out) + "\n").encode()


# ---- the independent reading: the rules as the issue states them -----------------------------------

def _rules(x, r, extra) -> tuple | None:
    if len(r) < 10 or not np.all(np.isfinite(x)) or not np.all(np.isfinite(r) & (r > 0)):
        return None
    for name, v in extra.items():
        if not np.all(np.isfinite(v) & (v == np.round(v)) & (np.abs(v) < 2.0**62)):
            return None
        if name == "fixed" and not np.all((v == 0) | (v == 1)):
            return None
    return x, r


def reference_csv(data: bytes):
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return None
    if "\x00" in text:
        return None
    try:
        rows = [row for row in csv.reader(io.StringIO(text, newline="")) if any(c.strip() for c in row)]
    except csv.Error:
        return None
    if not rows or not text.strip():
        return None
    head = [h.strip().lower() for h in rows[0]]
    rname = "r" if "r" in head else "radius" if "radius" in head else None
    if rname is None or not {"x", "y", "z"} <= set(head) or len(set(h for h in head if h)) != len([h for h in head if h]):
        return None
    body = rows[1:]
    if any(len(row) != len(head) for row in body):
        return None
    try:
        cols = {h: np.array([float(row[i]) for row in body]) for i, h in enumerate(head)
                if h in ("x", "y", "z", rname, "type", "id", "fixed")}
    except ValueError:
        return None
    x = np.column_stack([cols["x"], cols["y"], cols["z"]]) if body else np.zeros((0, 3))
    return _rules(x, cols[rname], {k: v for k, v in cols.items() if k in ("type", "id", "fixed")})


def reference_dump(data: bytes):
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return None
    if "\x00" in text or not text.lstrip().startswith("ITEM:"):
        return None
    lines = text.split("\n")  # lines end at \n only; fields split at ASCII white space (bytes.split)
    atoms = [k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")]
    if not atoms:
        return None
    k = atoms[-1]
    cols = [c.decode() for c in lines[k].encode().split()[2:]]
    counts = [j for j in range(k) if lines[j].startswith("ITEM: NUMBER OF ATOMS")]
    if not counts or counts[-1] + 1 >= len(lines) or not lines[counts[-1] + 1].strip().isdigit():
        return None
    count = int(lines[counts[-1] + 1].strip())
    end = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("ITEM:")), len(lines))
    if end == len(lines) and not text.endswith("\n"):
        return None  # the last snapshot's last line is cut (no newline): not complete
    body = [lines[j].encode().split() for j in range(k + 1, end) if lines[j].encode().strip()]
    if len(body) != count or not {"x", "y", "z", "radius"} <= set(cols) or len(set(cols)) != len(cols):
        return None
    if any(len(b) != len(cols) for b in body):
        return None
    try:
        num = {c: np.array([float(b[i]) for b in body]) for i, c in enumerate(cols)
               if c in ("x", "y", "z", "radius", "type", "id")}
    except ValueError:
        return None
    x = np.column_stack([num["x"], num["y"], num["z"]]) if body else np.zeros((0, 3))
    return _rules(x, num["radius"], {c: num[c] for c in ("type", "id") if c in num})


def reference_vtu(path: Path):
    import warnings

    import meshio

    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()), \
                warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = meshio.read(path, file_format="vtu")
    except (Exception, SystemExit):  # noqa: BLE001 - whatever meshio raises: not a readable file
        return None
    pts, pd = np.asarray(m.points), m.point_data
    if pts.ndim != 2 or pts.shape[1] != 3 or "radius" not in pd or not np.issubdtype(pts.dtype, np.number):
        return None
    arrays = {k: np.asarray(pd[k]) for k in ("radius", "fixed", "id", "type") if k in pd}
    if any(a.shape != (len(pts),) or not np.issubdtype(a.dtype, np.number) for a in arrays.values()):
        return None
    return _rules(pts.astype(float), arrays["radius"].astype(float),
                  {k: v.astype(float) for k, v in arrays.items() if k != "radius"})


# ---- the check ------------------------------------------------------------------------------------

def angle_cli(path: Path, *extra) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["angle", str(path), "--json", "--no-png", "--base-z", repr(Z0), "--center", "0,0", *extra])
    return rc, out.getvalue(), err.getvalue()


def check(path: Path, reference):
    """Either the independent reading's angle, exactly, or one error line naming the file and exit 2."""
    rc, out, err = angle_cli(path)
    if reference is None:
        assert rc == 2, (rc, out, err)
        assert err.startswith("rollsim: error: ") and len(err.strip().splitlines()) == 1, err
        assert str(path) in err, err
        return "refused"
    x, r = reference
    want = angle_of_repose(x, r, z0=Z0, center=(0.0, 0.0))
    if np.isnan(want.angle_deg) or int(np.count_nonzero(x[:, 2] + r > Z0)) < 10:  # nothing to measure: refused
        assert rc == 2 and err.startswith("rollsim: error: ") and len(err.strip().splitlines()) == 1, err
        return "refused"
    assert rc == 0, err
    got = json.loads(out)
    assert got["n_particles"] == len(r)
    assert got["angle_of_repose_deg"] == want.angle_deg
    return "read"


def mutations(data_len: int):
    """A truncation, a few byte replacements, or both."""
    return st.tuples(st.integers(0, data_len), st.lists(st.tuples(st.integers(0, data_len - 1), st.integers(0, 255)),
                                                        max_size=4))


def mutate(data: bytes, m) -> bytes:
    cut, flips = m
    b = bytearray(data)
    for pos, val in flips:
        b[pos] = val
    return bytes(b[:cut]) if cut < len(b) else bytes(b)


def test_the_valid_files_read_as_the_pile_itself(tmp_path):
    for name, data, ref in (("p.csv", valid_csv(), reference_csv), ("p.dump", valid_dump(), reference_dump)):
        path = tmp_path / name
        path.write_bytes(data)
        assert check(path, ref(data)) == "read"
        assert np.array_equal(ref(data)[0], X) and np.array_equal(ref(data)[1], R)
    write_vtu(tmp_path / "p.vtu", X, {"radius": R, "id": np.arange(len(R), dtype=np.int32),
                                      "fixed": np.zeros(len(R), dtype=np.int32)})
    assert check(tmp_path / "p.vtu", reference_vtu(tmp_path / "p.vtu")) == "read"


@FUZZ
@given(data=st.binary(max_size=3000), suffix=st.sampled_from([".csv", ".vtu", ".dump", ".pvd", ".txt"]))
def test_random_bytes_are_refused_in_one_line(tmp_path_factory, data, suffix):
    path = Path(tmp_path_factory.mktemp("bytes")) / f"pile{suffix}"
    path.write_bytes(data)
    ref = reference_csv(data) if suffix == ".csv" else reference_dump(data) if suffix in (".dump", ".txt") else None
    check(path, ref)


@FUZZ
@given(fmt=st.sampled_from(["csv", "dump"]), m=mutations(len(valid_dump())))
def test_truncated_and_mutated_text_files(tmp_path_factory, fmt, m):
    valid, name, reference = {"csv": (valid_csv(), "pile.csv", reference_csv),
                              "dump": (valid_dump(), "final.dump", reference_dump)}[fmt]
    cut, flips = m
    data = mutate(valid, (min(cut, len(valid)), [(q % len(valid), v) for q, v in flips]))
    path = Path(tmp_path_factory.mktemp(fmt)) / name
    path.write_bytes(data)
    check(path, reference(data))


@pytest.fixture(scope="module")
def vtu_bytes(tmp_path_factory):
    path = Path(tmp_path_factory.mktemp("vtu")) / "p.vtu"
    write_vtu(path, X, {"radius": R, "id": np.arange(len(R), dtype=np.int32), "fixed": np.zeros(len(R), dtype=np.int32)})
    return path.read_bytes()


@FUZZ
@given(m=st.tuples(st.integers(0, 10**6), st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=4)))
def test_truncated_and_mutated_vtu_files(tmp_path_factory, vtu_bytes, m):
    cut, flips = m
    data = mutate(vtu_bytes, (cut % (len(vtu_bytes) + 1), [(p % len(vtu_bytes), v) for p, v in flips]))
    path = Path(tmp_path_factory.mktemp("vtu")) / "pile.vtu"
    path.write_bytes(data)
    check(path, reference_vtu(path))


@FUZZ
@given(column=st.sampled_from(["x", "y", "z", "r", "type"]), row=st.integers(0, len(R) - 1),
       value=st.sampled_from(BAD_VALUES))
def test_each_column_refuses_non_finite_and_non_positive_values(tmp_path_factory, column, row, value):
    """A value put into one cell of the CSV: read exactly (a coordinate 0, a type 1.0 that is an integer)
    or refused naming its line; never dropped, clamped or measured wrong."""
    lines = valid_csv().decode().splitlines()
    head = lines[0].split(",")
    cells = lines[row + 1].split(",")
    cells[head.index(column)] = value
    lines[row + 1] = ",".join(cells)
    data = ("\n".join(lines) + "\n").encode()
    path = Path(tmp_path_factory.mktemp("cell")) / "pile.csv"
    path.write_bytes(data)
    outcome = check(path, reference_csv(data))
    if outcome == "refused":
        assert f"line {row + 2}" in angle_cli(path)[2]


@pytest.mark.parametrize("column,value,says", [
    ("r", "-0.002", "a finite radius > 0 for every particle (line 5: radius = -0.002)"),
    ("r", "0", "a finite radius > 0 for every particle (line 5: radius = 0.0)"),
    ("x", "nan", "finite coordinates (line 5: x = nan)"),
    ("z", "inf", "finite coordinates (line 5: z = inf)"),
    ("type", "1.5", "an integer type for every particle (line 5: type = 1.5)"),
    ("y", "abc", "a number in column y of every row (line 5: 'abc')"),
])
def test_a_bad_value_is_named_with_its_line_and_rule(tmp_path, column, value, says):
    lines = valid_csv().decode().splitlines()
    head = lines[0].split(",")
    cells = lines[4].split(",")
    cells[head.index(column)] = value
    lines[4] = ",".join(cells)
    path = tmp_path / "pile.csv"
    path.write_text("\n".join(lines) + "\n")
    rc, _, err = angle_cli(path)
    assert rc == 2 and says in err, err


def test_a_dump_cut_short_is_refused_unless_skip_partial_is_given(tmp_path):
    data = valid_dump().decode().splitlines()
    path = tmp_path / "final.dump"
    path.write_text("\n".join(data[:-30]) + "\n")  # a run killed while it wrote its last snapshot
    rc, _, err = angle_cli(path)
    assert rc == 2 and f"holds {len(R) - 30} of its {len(R)} atoms" in err and "--skip-partial" in err, err
    rc, out, err = angle_cli(path, "--skip-partial")
    assert rc == 0, err
    got = json.loads(out)
    assert "timestep 1000" in got["skipped"] and "skipped" in got["skipped"]
    shifted = X + np.array([0.0, 0.0, 0.5])  # the first snapshot, 0.5 m higher
    assert got["angle_of_repose_deg"] == angle_of_repose(shifted, R, z0=Z0, center=(0.0, 0.0)).angle_deg


def test_a_pvd_series_names_a_missing_or_broken_frame(tmp_path):
    write_vtu(tmp_path / "f0.vtu", X, {"radius": R})
    (tmp_path / "f1.vtu").write_bytes(os.urandom(500))
    write_pvd(tmp_path / "s.pvd", [(0.0, "f0.vtu"), (0.1, "f1.vtu"), (0.2, "f2.vtu")])
    rc, _, err = angle_cli(tmp_path / "s.pvd")
    assert rc == 2 and "frame 2: f2.vtu is missing" in err, err
    rc, _, err = angle_cli(tmp_path / "s.pvd", "--frame", "1")
    assert rc == 2 and "f1.vtu" in err and "a readable VTK file" in err, err
    assert angle_cli(tmp_path / "s.pvd", "--frame", "0")[0] == 0


# ---- sweep grids ------------------------------------------------------------------------------------

GRID_TEXT = st.text(alphabet=st.sampled_from(list("0123456789.,-+eEinfatruxabc _")), max_size=24)


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(["rolling.mu_r", "pour.count", "pour.follow", "rolling.model", "particles.radius",
                            "pour.radius", "time.dt"]), text=GRID_TEXT)
def test_fuzzed_grid_strings_are_checked_before_anything_runs(tmp_path_factory, key, text):
    """A --grid list is either all valid points (each configured as its run would be) or refused up
    front: from the command line with one line and exit 2, no sweep directory made."""
    mod = get_scene("poured-pile")
    try:
        grid = parse_lists([f"{key}={text}"], "--grid", {p.key: p for p in mod.PARAMS})
        cfgs = check_points(mod, define("poured-pile", "rough", grid, {}, []))
    except ConfigError as exc:
        out = Path(tmp_path_factory.mktemp("sweep")) / "s"
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["sweep", "poured-pile", "--case", "rough", "--grid", f"{key}={text}", "--out", str(out)])
        assert rc == 2 and err.getvalue() == f"rollsim: error: {exc}\n" and not out.exists()
        return
    assert len(cfgs) == len(text.split(","))
    for cfg, v in zip(cfgs, text.split(",")):
        assert cfg[key] == get_scene("poured-pile").PARAMS[[p.key for p in mod.PARAMS].index(key)].parse(v)


# ---- run directories --------------------------------------------------------------------------------

def _config_text() -> str:
    from rollsim.params import configure, to_toml

    return to_toml(configure(get_scene("poured-pile"), "rough"), "poured-pile", "rough")


RUN_DIRS = {
    # name: (files it holds, what the message must say)
    "empty": ({}, "it has no files"),
    "stray files": ({"notes.txt": "x", "data.csv": "1,2"}, "it has data.csv, notes.txt"),
    "a stray summary": ({"summary.json": '{"angle": 30}'}, "it lacks scene, steps, sim_time"),
    "a broken summary": ({"summary.json": '{"scene": "poured-'}, "is a JSON object"),
    "a summary of an unknown scene": ({"summary.json": '{"scene": "hopper", "steps": 1, "sim_time": 1.0}'},
                                      "its summary.json names 'hopper'"),
    "a half-written config": ({"config.toml": "\n".join(_config_text().splitlines()[:6]) + "\n"}, "it lacks"),
    "a config cut mid-line": ({"config.toml": _config_text()[:200]}, "readable TOML"),
    "a config with no scene": ({"config.toml": '"pour.count" = 5\n'}, "it names no scene"),
    "a binary config": ({"config.toml": b"\x00\xff\x89PNG"}, "readable TOML"),
}


@pytest.mark.parametrize("name", sorted(RUN_DIRS))
@pytest.mark.parametrize("verb", ["status", "resume", "render"])
def test_a_directory_that_is_not_a_run_is_refused_saying_what_it_lacks(tmp_path, name, verb):
    files, says = RUN_DIRS[name]
    d = tmp_path / "d"
    d.mkdir()
    for f, text in files.items():
        (d / f).write_bytes(text if isinstance(text, bytes) else text.encode())
    before = sorted((p.name, p.read_bytes()) for p in d.iterdir())
    args = {"status": ["status", str(d)], "resume": ["run", "--resume", str(d)], "render": ["render", str(d)]}[verb]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(args)
    assert rc == 2, (rc, out.getvalue(), err.getvalue())
    text = err.getvalue()
    assert text.startswith("rollsim: error: DIR = ") and len(text.strip().splitlines()) == 1, text
    if verb == "render" and ("summary" in name or "config" in name):
        says = "one with final.vtu"  # render needs a frame, whatever else the directory holds
    elif verb == "resume" and "summary" in name:
        says = "one with config.toml; it has summary.json"  # a resume needs the configuration
    assert says in text, text
    assert sorted((p.name, p.read_bytes()) for p in d.iterdir()) == before  # nothing touched


def test_a_finished_run_of_an_older_version_still_reads_complete(tmp_path):
    """A finished run whose config.toml lacks a setting added since (an older version's) is complete by
    its summary; the same config.toml without a summary (nothing to show for it) is refused."""
    d = tmp_path / "old"
    d.mkdir()
    (d / "config.toml").write_text("\n".join(ln for ln in _config_text().splitlines() if "pour.sites" not in ln) + "\n")
    (d / "summary.json").write_text('{"scene": "poured-pile", "steps": 100, "sim_time": 1.0, "wall_time_s": 2.0}')
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(["status", str(d)]) == 0
    assert "complete; 100 steps, 1 s simulated" in out.getvalue()
    (d / "summary.json").unlink()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        assert main(["status", str(d)]) == 2
    assert "it lacks 1: pour.sites" in err.getvalue()
