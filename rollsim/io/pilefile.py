"""Particle files of a pile, whichever code wrote them: rollsim's VTK frames (``.vtu``, or a frame of a
``.pvd`` series), a LIGGGHTS/LAMMPS ``dump custom`` text file (columns in any order, as its ``ITEM: ATOMS``
line names them; the last snapshot), or a CSV file with x, y, z and r (or radius) columns.  ``read_pile``
returns the centres, radii and whatever identifies base particles (rollsim's ``fixed`` flag, a type, an
id), for ``rollsim angle``.

Every file goes through one validation step before anything is measured (``_validated``), whatever its
format: it is text where it must be (UTF-8), its header names the columns needed, every row has the
header's column count and a number in each column read, the coordinates are finite, the radii finite and
> 0, types and ids integers, ``fixed`` 0 or 1, and it holds at least ``MIN_PARTICLES``.  A file that breaks
a rule is refused with one ``ConfigError`` naming the file, the row (a line of a text file, a point of a VTK
file) and the rule; nothing is dropped or clamped.  The one lenient reading is explicit: a dump whose last
snapshot was cut short (a run still writing it, or killed) is refused unless ``skip_partial`` is given,
and then the last complete snapshot is read and ``PileFile.skipped`` says what was left out."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError

MIN_PARTICLES = 10  # the fewest a pile file may hold (``rollsim angle`` needs 10 above the base)
READ = ("x", "y", "z", "radius", "type", "id", "fixed")  # the columns read (others may hold anything)
NL = b"\n"
PLAIN = b"0123456789+-.eE \n"  # what NumPy's reader is given (anything else: the row-by-row reader, exactly)


def _plain(data: bytes, start: int = 0, end: int | None = None, extra: bytes = b"") -> bool:
    """Whether data[start:end] holds plain numbers only (``PLAIN`` and ``extra``): no case for the C reader
    and the row-by-row one to read differently."""
    return not data[start:end].translate(None, PLAIN + extra)


@dataclasses.dataclass
class PileFile:
    x: np.ndarray  # (N, 3) [m]
    radius: np.ndarray  # (N,) [m]
    fixed: np.ndarray | None = None  # (N,) bool, where the file says (rollsim's point data ``fixed``)
    type: np.ndarray | None = None  # (N,) int (LIGGGHTS atom type, a CSV ``type`` column)
    id: np.ndarray | None = None  # (N,) int
    source: str = ""
    skipped: str | None = None  # what a lenient reading left out (``skip_partial``), None when nothing


def read_pile(path, frame: int | None = None, *, skip_partial: bool = False) -> PileFile:
    """Read and validate a pile from ``path`` (``frame``: the index of a ``.pvd`` series' frame, default
    the last; ``skip_partial``: a dump's cut-short last snapshot is skipped, not refused)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("FILE", str(p), "an existing pile file (.vtu, .pvd, a LIGGGHTS dump or .csv)")
    suffix = p.suffix.lower()
    if frame is not None and suffix != ".pvd":
        raise ConfigError("--frame", frame, "only with a .pvd series")
    if suffix == ".pvd":
        return _read_pvd(p, frame)
    if suffix == ".vtu":
        return read_vtu_frame(p)[0]
    if suffix == ".csv":
        return _read_csv(p)
    try:
        with p.open("rb") as fh:
            head = fh.read(200)
    except OSError as exc:
        _refuse(p, f"a readable file ({exc.strerror or type(exc).__name__})")
    if head.lstrip().startswith(b"ITEM:"):
        return _read_dump(p, skip_partial)
    raise ConfigError("FILE", str(p), "a .vtu, .pvd or .csv file, or a LIGGGHTS dump (its first line 'ITEM: ...')")


def _refuse(p: Path, rule: str, where: str | None = None, what: str | None = None):
    """The one error of a bad file: the file, the rule it breaks and where (row or point) with the value."""
    at = f" ({where}: {what})" if where and what else f" ({where})" if where else ""
    raise ConfigError("FILE", str(p), rule + at)


def _read_bytes(p: Path) -> bytes:
    """The file's bytes, or one refusal naming why it cannot be read (permissions, a folder, an I/O error)."""
    try:
        return p.read_bytes()
    except OSError as exc:
        _refuse(p, f"a readable file ({exc.strerror or type(exc).__name__})")


def _check_text(p: Path, data: bytes) -> None:
    """Refuse a file that is not UTF-8 text, or holds NUL bytes (an ASCII file is checked without decoding)."""
    if data.isascii() and b"\x00" not in data:
        return
    _text(p, data)


def _text(p: Path, data: bytes | None = None) -> str:
    """The file as text: UTF-8 (a byte-order mark allowed), else refused naming the first bad byte."""
    data = _read_bytes(p) if data is None else data
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        _refuse(p, "a UTF-8 text file", f"line {line}", f"byte {exc.start} is 0x{data[exc.start]:02x}")
    if "\x00" in text:
        _refuse(p, "a text file without NUL bytes", f"line {text[:text.index(chr(0))].count(chr(10)) + 1}")
    return text


def _validated(p: Path, cols: dict, where, *, source: str | None = None, skipped: str | None = None,
               min_particles: int = MIN_PARTICLES) -> PileFile:
    """The validation step every reader ends in.  ``cols``: column name -> float array (x, y, z, radius;
    type, id, fixed where the file has them), all of one length; ``where(i)``: how a person finds entry i
    in the file ("line 17", "point 16"); ``min_particles``: the fewest it may hold (a render draws one)."""
    n = len(cols["x"])
    if n < min_particles:
        _refuse(p, f"a pile of at least {min_particles} particles (it holds {n})")
    x = np.column_stack([cols["x"], cols["y"], cols["z"]]).astype(float)
    for k, name in enumerate("xyz"):
        bad = np.flatnonzero(~np.isfinite(x[:, k]))
        if len(bad):
            _refuse(p, "finite coordinates", where(int(bad[0])), f"{name} = {float(x[bad[0], k])!r}")
    r = np.asarray(cols["radius"], dtype=float)
    bad = np.flatnonzero(~(np.isfinite(r) & (r > 0)))
    if len(bad):
        _refuse(p, "a finite radius > 0 for every particle", where(int(bad[0])), f"radius = {float(r[bad[0]])!r}")
    ints = {}
    for name in ("type", "id", "fixed"):
        if name not in cols:
            continue
        v = np.asarray(cols[name], dtype=float)
        ok = np.isfinite(v) & (np.abs(v) < 2.0**62) & (v == np.round(v))
        if name == "fixed":
            ok &= (v == 0) | (v == 1)
        bad = np.flatnonzero(~ok)
        if len(bad):
            rule = "fixed 0 or 1 for every particle" if name == "fixed" else f"an integer {name} for every particle"
            _refuse(p, rule, where(int(bad[0])), f"{name} = {float(v[bad[0]])!r}")
        ints[name] = v.astype(np.int64)
    return PileFile(x, r, fixed=ints["fixed"].astype(bool) if "fixed" in ints else None, type=ints.get("type"),
                    id=ints.get("id"), source=source or str(p), skipped=skipped)


def read_vtu_frame(p: Path, source: str | None = None, min_particles: int = MIN_PARTICLES):
    """A VTK frame (``.vtu``) read once: (the validated pile, ``_validated``; the meshio mesh, for what else
    its point data hold, e.g. the render's velocities)."""
    import warnings

    import meshio

    try:  # meshio prints its own "Error: Couldn't read file" lines and warns; the one line is ours
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()), \
                warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = meshio.read(p, file_format="vtu")
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - meshio (and the XML, base64 and zlib under it) raise
        # many kinds; on some broken files meshio prints "Error: Couldn't read file" and calls exit()
        reason = " ".join(str(exc).split())[:120] if not isinstance(exc, SystemExit) else "not a VTK XML file"
        reason = reason or type(exc).__name__
        _refuse(p, f"a readable VTK file (meshio: {reason})")
    pts = np.asarray(mesh.points)
    if pts.ndim != 2 or pts.shape[1] != 3 or not np.issubdtype(pts.dtype, np.number):
        _refuse(p, f"a VTK file of 3-D points (its points have shape {pts.shape})")
    pd = mesh.point_data
    if "radius" not in pd:
        _refuse(p, "a VTK file with a 'radius' point array (rollsim's frames have one)")
    cols = {"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2]}
    for name, key in (("radius", "radius"), ("fixed", "fixed"), ("id", "id"), ("type", "type")):
        if key not in pd:
            continue
        a = np.asarray(pd[key])
        if a.shape != (len(pts),) or not np.issubdtype(a.dtype, np.number):
            _refuse(p, f"a point array '{key}' of one number per point (it has shape {a.shape}, {len(pts)} points)")
        cols[name] = a.astype(float)
    return _validated(p, cols, lambda i: f"point {i}", source=source, min_particles=min_particles), mesh


def pvd_frames(p: Path) -> list[tuple[float, Path]]:
    """The frames of a ``.pvd`` series, (time, path), each DataSet with a finite timestep and a file, or
    the series is refused naming the DataSet (the files themselves are checked when read)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(_text(p))
    except ET.ParseError as exc:
        _refuse(p, f"a readable .pvd series (XML: {exc})")
    entries = []
    for k, e in enumerate(root.iter("DataSet")):
        try:
            t = float(e.get("timestep", "0"))
        except ValueError:
            _refuse(p, "a numeric timestep for every frame", f"DataSet {k}", f"timestep = {e.get('timestep')!r}")
        if not math.isfinite(t) or not e.get("file"):
            _refuse(p, "a finite timestep and a file for every frame", f"DataSet {k}")
        entries.append((t, p.parent / e.get("file")))
    if not entries:
        _refuse(p, "a .pvd series with at least one frame (a DataSet element)")
    return entries


def pvd_member(p: Path, frame: int | None) -> tuple[int, float, Path]:
    """(index, time, path) of frame ``frame`` (default the last) of a ``.pvd`` series, which must exist."""
    entries = pvd_frames(p)
    if frame is None:
        frame = len(entries) - 1
    if not 0 <= frame < len(entries):
        raise ConfigError("--frame", frame, f"0 ... {len(entries) - 1} (the frames of {p.name})")
    t, member = entries[frame]
    if not member.is_file():
        _refuse(p, "a .pvd series whose frames exist", f"frame {frame}",
                f"{member.relative_to(p.parent)} is missing")
    return frame, t, member


def _read_pvd(p: Path, frame: int | None) -> PileFile:
    frame, _, member = pvd_member(p, frame)
    return read_vtu_frame(member, source=f"{p} (frame {frame}: {member.relative_to(p.parent)})")[0]


def _numbers(p: Path, rows: list[list[str]], lines: list[int], names: list[str], index: dict) -> dict:
    """Column name -> float array of the named columns of ``rows`` (each a list of cells, from file line
    ``lines[k]``), every cell a number, or the file is refused naming the line and the column."""
    out = {}
    for name in names:
        i = index[name]
        vals = np.empty(len(rows))
        for k, row in enumerate(rows):
            try:
                vals[k] = float(row[i])
            except ValueError:
                _refuse(p, f"a number in column {name} of every row", f"line {lines[k]}", f"{row[i].strip()!r}")
        out[name] = vals
    return out


def _loadtxt(source, delimiter=None, skiprows: int = 0, max_rows: int | None = None) -> np.ndarray | None:
    """Every row of ``source`` (bytes, or a file's path: streamed, rows ``skiprows`` on, ``max_rows`` of them) as
    numbers, by NumPy's C reader (rows of one length, numbers only), or None where it cannot: the line-by-line
    reader then finds the first bad line for the message."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.loadtxt(io.BytesIO(source) if isinstance(source, bytes) else source, delimiter=delimiter,
                              comments=None, ndmin=2, dtype=float, skiprows=skiprows, max_rows=max_rows,
                              encoding="utf-8-sig")
    except ValueError:
        return None


def _read_dump(p: Path, skip_partial: bool = False) -> PileFile:
    """The last snapshot of a LAMMPS/LIGGGHTS text dump: 'ITEM: TIMESTEP', 'ITEM: NUMBER OF ATOMS', 'ITEM: BOX
    BOUNDS', 'ITEM: ATOMS <columns>' then one line per atom.  A snapshot is complete when it holds the atoms its
    NUMBER OF ATOMS says, each line with every column, and its last line ends with a newline; the last one
    cut short (a run still writing it, or killed, wherever it was cut) is refused, or with ``skip_partial``
    the one before it is read.  Parsed by NumPy's reader from the file; a snapshot it cannot read is read
    line by line to name the line that breaks a rule."""
    data = _read_bytes(p)
    _check_text(p, data)
    snaps = _dump_snapshots(p, data)
    i = len(snaps) - 1
    cut = _dump_cut(p, data, snaps[i], True)
    skipped = None
    if cut is not None:
        what = f"the last snapshot (timestep {snaps[i]['step']}) is cut short: {cut}"
        if not skip_partial:
            _refuse(p, f"complete snapshots: {what} (--skip-partial reads the last complete one instead)")
        if i == 0:
            _refuse(p, f"a complete snapshot to read: {what}, and it is the only one")
        skipped = what + ": skipped; the snapshot before it was read"
        i -= 1
    snap = snaps[i]
    cols = snap["cols"]
    need = [c for c in ("x", "y", "z", "radius") if c not in cols]
    if need:
        _refuse(p, f"a dump with columns x y z radius (missing: {' '.join(need)}; write it with "
                "'dump ... custom ... id type x y z radius')")
    if len(set(cols)) != len(cols):
        _refuse(p, "each column named once in 'ITEM: ATOMS'", f"line {snap['line'] - 1}")
    a = None
    if data.count(b"\n", snap["start"], snap["end"]) == snap["count"] and _plain(data, snap["start"], snap["end"]):
        # no blank line, plain numbers: the C reader, streamed
        del data
        a = _loadtxt(p, skiprows=snap["line"] - 1, max_rows=snap["count"]) if snap["count"] else None
        lines = snap["line"] + np.arange(snap["count"])
    if a is None or a.shape != (snap["count"], len(cols)):
        a, lines = _dump_rows(p, _read_bytes(p) if "data" not in locals() else data, snap, i == len(snaps) - 1)
    index = {c: k for k, c in enumerate(cols)}
    nums = {c: a[:, index[c]] for c in ("x", "y", "z", "radius", "type", "id") if c in index}
    return _validated(p, nums, lambda j: f"line {int(lines[j])}", skipped=skipped)


def _dump_snapshots(p: Path, data: bytes) -> list[dict]:
    """Each ATOMS section of a dump: its columns, atom count, timestep, body offsets and first body line."""
    import re

    starts = [m.start() for m in re.finditer(rb"(?m)^ITEM: ATOMS", data)]
    if not starts:
        _refuse(p, "a LIGGGHTS dump with an 'ITEM: ATOMS ...' section")
    out = []
    for n, k in enumerate(starts):
        prev = starts[n - 1] if n else 0
        j = data.rfind(b"ITEM: NUMBER OF ATOMS", prev, k)
        if j < 0:
            _refuse(p, "an 'ITEM: NUMBER OF ATOMS' line before each 'ITEM: ATOMS' section",
                    f"line {data.count(NL, 0, k) + 1}")
        nxt = data.find(b"\n", j) + 1
        text = data[nxt:nxt + 40].split(b"\n", 1)[0].decode().strip()
        if not text.isdigit():
            _refuse(p, "an integer after 'ITEM: NUMBER OF ATOMS'", f"line {data.count(NL, 0, nxt) + 1}", repr(text))
        t = data.rfind(b"ITEM: TIMESTEP", prev, k)
        step = data[data.find(b"\n", t) + 1:].split(b"\n", 1)[0].decode().strip() if t >= 0 else "?"
        eol = data.find(b"\n", k)
        start = len(data) if eol < 0 else eol + 1
        end = data.find(b"\nITEM:", start - 1)
        end = len(data) if end < 0 else end + 1
        out.append({"cols": data[k:start].decode().split()[2:], "count": int(text), "step": step, "start": start,
                    "end": end, "line": data.count(b"\n", 0, start) + 1, "header_cut": eol < 0})
    return out


def _dump_cut(p: Path, data: bytes, snap: dict, last: bool) -> str | None:
    """Why the file's last snapshot is cut short (None when it is whole): its ATOMS line or last line without
    a newline, its last line short of columns, or fewer atom lines than its count (read in place: no copy)."""
    if not last or snap["end"] != len(data):
        return None
    if snap["header_cut"]:
        return "its 'ITEM: ATOMS' line ends without a newline"
    start, newlines = snap["start"], data.count(NL, snap["start"])
    if len(data) > start and not data.endswith(NL):
        return f"line {snap['line'] + newlines} ends without a newline"
    if newlines == 0:
        return f"it holds 0 of its {snap['count']} atoms" if snap["count"] else None
    tail = data.rfind(NL, start, len(data) - 1)
    last_line = data[max(tail + 1, start):len(data) - 1]
    n = newlines if newlines == snap["count"] else sum(1 for ln in data[start:].split(NL) if ln.strip())
    if len(last_line.split()) < len(snap["cols"]) and n <= snap["count"]:
        return (f"line {snap['line'] + newlines - 1} holds {len(last_line.split())} of its {len(snap['cols'])} "
                f"columns")
    if n < snap["count"]:
        return f"it holds {n} of its {snap['count']} atoms"
    return None


def _dump_rows(p: Path, data: bytes, snap: dict, last: bool):
    """The snapshot line by line: (numbers (count, columns), their file lines), or the first line that breaks
    a rule refused (every column read a number, each line every column, NUMBER OF ATOMS lines)."""
    cols = snap["cols"]
    # lines end at \n; fields are separated by ASCII white space (space, tab, CR, VT, FF)
    rows = [(snap["line"] + j, ln.split()) for j, ln in enumerate(data[snap["start"]:snap["end"]].split(b"\n"))
            if ln.strip()]
    for no, cells in rows:
        if len(cells) != len(cols):
            _refuse(p, f"{len(cols)} numbers on every atom line (the columns of 'ITEM: ATOMS')", f"line {no}",
                    f"{len(cells)} fields")
        for c, cell in zip(cols, cells):
            if c in READ:
                try:
                    float(cell)
                except ValueError:
                    _refuse(p, f"a number in column {c} of every atom line", f"line {no}", repr(cell.decode()))
    if len(rows) != snap["count"]:
        what = f"{len(rows)} atom lines" if len(rows) > snap["count"] else f"{len(rows)} of its {snap['count']} atoms"
        _refuse(p, f"NUMBER OF ATOMS = {snap['count']} atom lines in a snapshot", f"timestep {snap['step']}", what)
    a = np.array([[float(c) if name in READ else math.nan for name, c in zip(cols, cells)] for _, cells in rows])
    return a.reshape(-1, len(cols)), np.array([no for no, _ in rows])


def _read_csv(p: Path) -> PileFile:
    """A CSV pile: a header naming x, y, z and r (or radius), then one row per particle.  Read by NumPy's
    reader where every row is numbers without quotes or blank lines, else row by row (``csv``), which names
    the first row that breaks a rule."""
    fast = _read_csv_fast(p)
    if fast is not None:
        return fast
    reader = csv.reader(io.StringIO(_text(p), newline=""))
    try:
        header = [h.strip().lower() for h in next(reader)]
    except StopIteration:
        _refuse(p, "a CSV file with a header line (x, y, z, r)")
    except csv.Error as exc:
        _refuse(p, f"a readable CSV file ({exc})", "line 1")
    rname = _check_header(p, header)
    rows, lines = [], []
    try:
        for row in reader:
            if not any(c.strip() for c in row):
                continue  # a blank line
            if len(row) != len(header):
                _refuse(p, f"{len(header)} columns in every row (the header's)", f"line {reader.line_num}",
                        f"{len(row)} columns")
            rows.append(row)
            lines.append(reader.line_num)
    except csv.Error as exc:
        _refuse(p, f"a readable CSV file ({exc})", f"line {reader.line_num}")
    index = {h: i for i, h in enumerate(header)}
    names = [c for c in ("x", "y", "z", rname, "type", "id", "fixed") if c in index]
    nums = _numbers(p, rows, lines, names, index)
    if rname != "radius":
        nums["radius"] = nums.pop(rname)
    return _validated(p, nums, lambda i: f"line {lines[i]}")


def _csv_header(p: Path, line: str) -> tuple[list[str], str]:
    """The header's column names (lower case) and the radius column's name, or the file refused."""
    try:
        header = [h.strip().lower() for h in next(csv.reader([line]))]
    except (StopIteration, csv.Error) as exc:
        _refuse(p, f"a readable CSV header ({exc or 'none'})", "line 1")
    return header, _check_header(p, header)


def _check_header(p: Path, header: list[str]) -> str:
    """The radius column's name ("r" or "radius"), or the file refused: x, y, z and a radius, each once."""
    rname = "r" if "r" in header else "radius" if "radius" in header else None
    need = [c for c in ("x", "y", "z") if c not in header] + ([] if rname else ["r"])
    if need:
        _refuse(p, f"a CSV file with columns x, y, z and r or radius (missing: {', '.join(need)})", "line 1")
    dup = sorted({h for h in header if h and header.count(h) > 1})
    if dup:
        _refuse(p, "each column named once in the header", "line 1", f"{dup[0]!r} twice")
    return rname


def _read_csv_fast(p: Path) -> PileFile | None:
    """The CSV through NumPy's C reader, or None where the file has what only the row-by-row reader takes
    (quotes, blank lines, text in a column, rows of other lengths: it then also finds the bad row)."""
    data = _read_bytes(p)
    _check_text(p, data)
    eol = data.find(b"\n")
    if eol < 0 or not data[eol + 1:].strip() or not _plain(data, eol + 1, extra=b",") or \
            b"\n\n" in data.rstrip(b"\n"):
        return None
    header, rname = _csv_header(p, data[:eol].decode("utf-8-sig"))
    del data  # the reader streams the file itself
    a = _loadtxt(p, delimiter=",", skiprows=1)
    if a is None or a.shape[1] != len(header):
        return None
    index = {h: i for i, h in enumerate(header)}
    nums = {c: a[:, index[c]] for c in ("x", "y", "z", rname, "type", "id", "fixed") if c in index}
    if rname != "radius":
        nums["radius"] = nums.pop(rname)
    return _validated(p, nums, lambda i: f"line {i + 2}")


def parse_id_list(text: str, what: str) -> set[int]:
    """'1,2,5-9' -> {1, 2, 5, 6, 7, 8, 9} (``what``: the option, for the message)."""
    out = set()
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = part.split("-", 1)
                out.update(range(int(a), int(b) + 1))
            elif part:
                out.add(int(part))
    except ValueError:
        raise ConfigError(what, text, "integers and ranges, e.g. 2 or 1,3 or 1-500") from None
    if not out:
        raise ConfigError(what, text, "at least one integer, e.g. 2 or 1-500")
    return out


def select_base(pile: PileFile, *, base_z: float | None = None, base_types: str | None = None,
                base_ids: str | None = None, lowest_layer: bool = False) -> tuple[np.ndarray, float, str]:
    """(mask of the pile's particles, base top z0, how the base was found).  One of: the base top given;
    the base particles by type or id; the lowest layer (centres within half a mean radius of the lowest
    one); else the file's own ``fixed`` particles, or with none a floor under the lowest particle."""
    given = [name for name, v in (("--base-z", base_z), ("--base-types", base_types), ("--base-ids", base_ids),
                                  ("--lowest-layer", lowest_layer or None)) if v is not None]
    if len(given) > 1:
        raise ConfigError("the base", " and ".join(given), "one of --base-z, --base-types, --base-ids, --lowest-layer")
    n = len(pile.radius)
    if base_z is not None:
        return np.ones(n, dtype=bool), float(base_z), f"base top z = {base_z:g} m (given)"
    if base_types is not None or base_ids is not None:
        key, col, text = (("--base-types", pile.type, base_types) if base_types is not None
                          else ("--base-ids", pile.id, base_ids))
        if col is None:
            raise ConfigError(key, text, f"a file with a {'type' if key == '--base-types' else 'id'} column")
        base = np.isin(col, sorted(parse_id_list(text, key)))
        if not base.any() or base.all():
            raise ConfigError(key, text, "some particles of the file, not none or all")
        return ~base, float((pile.x[base, 2] + pile.radius[base]).max()), f"{int(base.sum())} base particles ({key} {text})"
    if lowest_layer:
        zl = float(pile.x[:, 2].min())
        base = pile.x[:, 2] < zl + 0.5 * float(pile.radius.mean())
        return ~base, float((pile.x[base, 2] + pile.radius[base]).max()), f"{int(base.sum())} base particles (the lowest layer)"
    if pile.fixed is not None and pile.fixed.any():
        base = pile.fixed
        return ~base, float((pile.x[base, 2] + pile.radius[base]).max()), f"{int(base.sum())} fixed base particles"
    z0 = float((pile.x[:, 2] - pile.radius).min())
    return np.ones(n, dtype=bool), z0, f"a floor under the lowest particle, z = {z0:.6g} m"
