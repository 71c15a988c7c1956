"""``rollsim status DIR``: where a run directory, or every point of a sweep directory, stands (complete,
resumable, corrupt, edited, running), each with its own exit code (documented in docs/running.md)."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..progress import duration
from ..runs.rundir import read_summary, run_dir_config, run_summary
from ..studies.sweep_design import sweep_command

# ``rollsim status`` exit codes (documented in docs/running.md)
STATUS_COMPLETE, STATUS_RESUMABLE, STATUS_NOT_A_RUN, STATUS_CORRUPT, STATUS_EDITED, STATUS_RUNNING = 0, 1, 2, 5, 6, 7


def status(d: Path) -> int:
    """Where a run directory stands, each with its own exit code: complete (0), incomplete and resumable
    (1), not a run directory (2), every checkpoint corrupt (5), config.toml edited since the run wrote its
    checkpoint (6), still running: another process holds its lock (7).  Checkpoints are verified whole
    (their checksum), not only listed.  A sweep directory (one with sweep.json) gets one line per point
    that is not complete, a count of each state, and the most urgent point's code (7, 6, 5, then 1)."""
    if (d / "sweep.json").is_file() and not (d / "config.toml").is_file():
        return _sweep_status(d)
    if not ((d / "config.toml").is_file() or (d / "summary.json").is_file()):
        from ..io.output import listing

        raise ConfigError("DIR", str(d), "a run directory of 'rollsim run' (one with config.toml) or of "
                          f"'rollsim sweep' (one with sweep.json); {listing(d)}")
    code, text = _run_status(d)
    print(text)
    return code


def _run_status(d: Path, resume_hint: bool = True) -> tuple[int, str]:
    """(exit code, one line) of a run directory (``status``)."""
    code, head, body = _run_state(d, resume_hint)
    return code, f"{head}: {body}"


def _run_state(d: Path, resume_hint: bool = True) -> tuple[int, str, str]:
    """(exit code, the directory and its scene, its state) of a run directory; ``resume_hint`` False leaves
    out what to type next (a sweep point continues with its sweep's command, not ``rollsim run --resume``)."""
    import time as _time

    from ..io.checkpoint import scan
    from ..io.lock import holder
    from ..params import configure, read_toml
    from ..runs.registry import check_scene_version, get_scene

    # a finished run is read from its summary (config.toml may be of an older version, with fewer
    # settings; or cleared away); only an unfinished one must have a complete config.toml to go on from
    finished = (d / "summary.json").is_file() and (not (d / "config.toml").is_file() or bool(read_summary(d)))
    stored = run_summary(d) if finished else run_dir_config(d)
    head = f"{d}: {stored.get('scene')}" + (f" --case {stored['case']}" if stored.get("case") else "")
    pid = holder(d)
    if pid is not None:
        found, _ = scan(d)  # (written atomically: a checkpoint being written is not seen half-way)
        where = "" if found is None else (f"; last checkpoint {duration(_time.time() - found[2].get('written_unix', 0), 2)} "
                                          f"ago: {found[2].get('progress', '')}")
        return STATUS_RUNNING, head, (f"RUNNING (PID {pid or '?'} holds {d}/.rollsim.lock){where}" +
                                (f"; 'rollsim status {d}' again later" if resume_hint else ""))
    if finished:
        s = stored
        prov = s.get("provenance", {})
        return STATUS_COMPLETE, head, (f"complete; {s.get('steps')} steps, {duration(s.get('sim_time'))} simulated "
                                 f"in {duration(s.get('wall_time_s'))} wall; rollsim {prov.get('rollsim_version')} "
                                 f"({prov.get('git_commit') or 'no git commit'})" +
                                 (f"; resumed {len(s['resumed'])}x" if s.get("resumed") else ""))
    try:  # a scene file changed (or gone) since the run started: it cannot resume
        check_scene_version(stored.get("scene"), stored.get("scene_sha256"), f"the run in {d}")
    except ConfigError as exc:
        return STATUS_EDITED, head, f"EDITED: {exc}"
    found, bad = scan(d)
    notes = "".join(f"; checkpoint {b}" for b in bad)
    if found is None and bad:
        return STATUS_CORRUPT, head, (f"CORRUPT: no valid checkpoint{notes}" +
                                (f"; 'rollsim run ... --overwrite --out {d}' starts it again" if resume_hint else ""))
    if found is None:
        try:  # (with no checkpoint to compare with, a config.toml that is not valid cannot be resumed)
            configure(get_scene(stored.get("scene")), None, stored, used=False)
        except ConfigError as exc:
            return STATUS_EDITED, head, (f"EDITED: config.toml is not a valid configuration ({exc}); restore it "
                                         f"or start again with --overwrite")
        return STATUS_RESUMABLE, head, ("INCOMPLETE, no checkpoint yet (killed before the first one)" +
                                  (f"; 'rollsim run --resume {d}' starts it again" if resume_hint else ""))
    path, _, meta = found
    try:
        now = configure(get_scene(stored.get("scene")), None, read_toml(str(d / "config.toml")), used=False)
    except ConfigError as exc:
        return STATUS_EDITED, head, f"EDITED: config.toml is no longer valid ({exc}); restore it or start again"
    diff = sorted(k for k in now if not k.startswith("output.") and meta["config"].get(k) != now[k])
    if diff:
        return STATUS_EDITED, head, (f"EDITED: config.toml differs from the configuration of {path.name} in "
                               f"{', '.join(diff[:5])}; restore it, or start again with --overwrite")
    age = _time.time() - meta.get("written_unix", _time.time())
    return STATUS_RESUMABLE, head, (f"INCOMPLETE; last valid checkpoint {path.name} written {duration(age, 2)} ago: "
                              f"{meta.get('progress', '')}{notes}" +
                              (f"; 'rollsim run --resume {d}' continues from it" if resume_hint else ""))


def _sweep_status(d: Path) -> int:
    """``rollsim status SWEEPDIR``: each point's state from its own directory (``_run_state``; a point with
    no directory has not started; a failed one carries the error sweep.json recorded)."""
    import json

    try:
        state = json.loads((d / "sweep.json").read_text())
        points = state["points"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("DIR", str(d), "a run directory or a sweep directory with a readable sweep.json") from None
    names = {STATUS_COMPLETE: "complete", STATUS_RESUMABLE: "incomplete", STATUS_CORRUPT: "corrupt",
             STATUS_EDITED: "edited", STATUS_RUNNING: "running"}
    counts, lines, codes = {}, [], set()
    for p in points:
        pd = d / "points" / p["id"]
        values = ", ".join(f"{k}={v}" for k, v in p.get("values", {}).items())
        if (pd / "config.toml").is_file() or (pd / "summary.json").is_file():
            try:
                code, _, text = _run_state(pd, resume_hint=False)
                name = names[code]
            except ConfigError as exc:  # its directory was changed by hand into something that is not a run
                code, name, text = STATUS_EDITED, "edited", f"NOT A RUN: {exc.allowed}"
        else:
            code, name, text = STATUS_RESUMABLE, "not started", "not started"
        if code != STATUS_COMPLETE and p.get("status") == "failed":
            name, text = "failed", f"FAILED: {p.get('error')}" + (f" ({text})" if text != "not started" else "")
        counts[name] = counts.get(name, 0) + 1
        codes.add(code)
        if code != STATUS_COMPLETE:
            lines.append(f"  {p['id']} ({values}): {text}")
    order = ["complete", "running", "incomplete", "not started", "failed", "edited", "corrupt"]
    what = f"sweep {state.get('scene')}" + (f" --preset {state['preset']}" if state.get("preset") else "")
    print(f"{d}: {what}, {len(points)} points: " + ", ".join(f"{counts[k]} {k}" for k in order if k in counts))
    for line in lines:
        print(line)
    code = next((c for c in (STATUS_RUNNING, STATUS_EDITED, STATUS_CORRUPT, STATUS_RESUMABLE) if c in codes),
                STATUS_COMPLETE)
    if code == STATUS_RUNNING:
        print("a sweep is computing it: 'rollsim status' again later")
    elif code != STATUS_COMPLETE:
        print(f"continue with: {sweep_command(d, state)}")
    return code
