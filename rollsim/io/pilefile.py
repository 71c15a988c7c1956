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
    with p.open("rb") as fh:
        head = fh.read(200)
    if head.lstrip().startswith(b"ITEM:"):
        return _read_dump(p, skip_partial)
    raise ConfigError("FILE", str(p), "a .vtu, .pvd or .csv file, or a LIGGGHTS dump (its first line 'ITEM: ...')")


def _refuse(p: Path, rule: str, where: str | None = None, what: str | None = None):
    """The one error of a bad file: the file, the rule it breaks and where (row or point) with the value."""
    at = f" ({where}: {what})" if where and what else f" ({where})" if where else ""
    raise ConfigError("FILE", str(p), rule + at)


def _text(p: Path) -> str:
    """The file as text: UTF-8 (a byte-order mark allowed), else refused naming the first bad byte."""
    data = p.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        _refuse(p, "a UTF-8 text file", f"line {line}", f"byte {exc.start} is 0x{data[exc.start]:02x}")
    if "\x00" in text:
        _refuse(p, "a text file without NUL bytes", f"line {text[:text.index(chr(0))].count(chr(10)) + 1}")
    return text


def _validated(p: Path, cols: dict, where, *, source: str | None = None, skipped: str | None = None) -> PileFile:
    """The validation step every reader ends in.  ``cols``: column name -> float array (x, y, z, radius;
    type, id, fixed where the file has them), all of one length; ``where(i)``: how a person finds entry i
    in the file ("line 17", "point 16")."""
    n = len(cols["x"])
    if n < MIN_PARTICLES:
        _refuse(p, f"a pile of at least {MIN_PARTICLES} particles (it holds {n})")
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


def read_vtu_frame(p: Path, source: str | None = None):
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
    return _validated(p, cols, lambda i: f"point {i}", source=source), mesh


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


def _read_dump(p: Path, skip_partial: bool = False) -> PileFile:
    """The last snapshot of a LAMMPS/LIGGGHTS text dump: 'ITEM: TIMESTEP', 'ITEM: NUMBER OF ATOMS', 'ITEM: BOX
    BOUNDS', 'ITEM: ATOMS <columns>' then one line per atom.  The last snapshot must hold the atoms its
    NUMBER OF ATOMS says (``skip_partial``: else the one before it is read)."""
    lines = _text(p).splitlines()
    starts = [k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")]
    if not starts:
        _refuse(p, "a LIGGGHTS dump with an 'ITEM: ATOMS ...' section")

    def snapshot(k: int):
        """(columns, atom lines as cells, their file line numbers, expected count, timestep) of the ATOMS
        section starting at line k."""
        cols = lines[k].split()[2:]
        count = step = None
        for j in range(k - 1, -1, -1):
            if lines[j].startswith("ITEM: NUMBER OF ATOMS") and count is None:
                text = lines[j + 1].strip() if j + 1 < len(lines) else ""
                if not text.isdigit():
                    _refuse(p, "an integer after 'ITEM: NUMBER OF ATOMS'", f"line {j + 2}", repr(text))
                count = int(text)
            if lines[j].startswith("ITEM: TIMESTEP"):
                step = lines[j + 1].strip() if j + 1 < len(lines) else "?"
                break
        if count is None:
            _refuse(p, "an 'ITEM: NUMBER OF ATOMS' line before each 'ITEM: ATOMS' section", f"line {k + 1}")
        end = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("ITEM:")), len(lines))
        body = [(j + 1, lines[j].split()) for j in range(k + 1, end) if lines[j].strip()]
        return cols, body, count, step

    k = starts[-1]
    cols, body, count, step = snapshot(k)
    skipped = None
    if len(body) < count:
        what = f"the last snapshot (timestep {step}) holds {len(body)} of its {count} atoms"
        if not skip_partial or len(starts) < 2:
            _refuse(p, "complete snapshots (--skip-partial reads the last complete one instead)"
                    if not skip_partial else "a complete snapshot to read (the only one is cut short)",
                    f"line {len(lines)}", what)
        skipped = what + ": skipped, the snapshot before it read"
        cols, body, count, step = snapshot(starts[-2])
    if len(body) > count:
        _refuse(p, f"at most NUMBER OF ATOMS = {count} atom lines in a snapshot", f"line {body[count][0]}",
                f"{len(body)} atom lines")
    if len(body) < count:
        _refuse(p, "complete snapshots", f"timestep {step}", f"{len(body)} of its {count} atoms")
    need = [c for c in ("x", "y", "z", "radius") if c not in cols]
    if need:
        _refuse(p, f"a dump with columns x y z radius (missing: {' '.join(need)}; write it with "
                "'dump ... custom ... id type x y z radius')")
    if len(set(cols)) != len(cols):
        _refuse(p, "each column named once in 'ITEM: ATOMS'", f"line {k + 1}")
    for line_no, cells in body:
        if len(cells) != len(cols):
            _refuse(p, f"{len(cols)} numbers on every atom line (the columns of 'ITEM: ATOMS')", f"line {line_no}",
                    f"{len(cells)} fields")
    index = {c: i for i, c in enumerate(cols)}
    names = [c for c in ("x", "y", "z", "radius", "type", "id") if c in index]
    line_of = [n for n, _ in body]
    nums = _numbers(p, [c for _, c in body], line_of, names, index)
    return _validated(p, nums, lambda i: f"line {line_of[i]}", skipped=skipped)


def _read_csv(p: Path) -> PileFile:
    reader = csv.reader(io.StringIO(_text(p), newline=""))
    try:
        header = [h.strip().lower() for h in next(reader)]
    except StopIteration:
        _refuse(p, "a CSV file with a header line (x, y, z, r)")
    except csv.Error as exc:
        _refuse(p, f"a readable CSV file ({exc})", "line 1")
    rname = "r" if "r" in header else "radius" if "radius" in header else None
    need = [c for c in ("x", "y", "z") if c not in header] + ([] if rname else ["r"])
    if need:
        _refuse(p, f"a CSV file with columns x, y, z and r or radius (missing: {', '.join(need)})", "line 1")
    dup = sorted({h for h in header if h and header.count(h) > 1})
    if dup:
        _refuse(p, "each column named once in the header", "line 1", f"{dup[0]!r} twice")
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
