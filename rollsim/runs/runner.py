"""The runner: run a scene into a directory, or resume an interrupted run there, with checkpoints and
provenance.  The command line (``rollsim run``) and sweeps (``studies/sweep.py``: each point a run)
both go through here, so a sweep point is an ordinary run
that ``rollsim status`` and ``rollsim run --resume`` understand.

A run holds its directory's lock (``io/lock.py``) from before the directory is checked or cleared until
it ends, so a second ``run``, ``--overwrite`` or ``--resume`` into it is refused while it writes.  From
the command line (the main thread) SIGINT and SIGTERM ask it to stop at its next resumable point with a
checkpoint (``Checkpointer.stop``); a second signal stops it at once.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import ConfigError
from .registry import check_scene_version, get_scene, scene_ref
from .rundir import run_dir_config

OUTPUT_KEYS = "output."  # the only settings a resumed run may change
SOLVER_TO_SETTING = {"dt": "time.dt", "dt_fraction": "time.dt_fraction"}  # Solver argument -> scene setting


def start(mod, cfg, case, out_dir: Path, interval, resume=None, resumed=None, progress=True, *, threads: int = 1,
          command_line: list[str] | None = None) -> int:
    """Run a resolved configuration into out_dir (config.toml already there, its lock held), with
    checkpoints."""
    from ..io.checkpoint import Checkpointer, latest_meta
    from ..errors import OutputError, is_disk_full
    from ..io.provenance import provenance

    prov = provenance(cfg, os.environ.get("ROLLSIM_DEVICE", "cpu"), command_line, threads)
    if getattr(mod, "SCENE_FILE", None):  # the user's scene: which file, and which version of it
        prov |= {"scene_file": mod.SCENE_FILE, "scene_sha256": mod.SCENE_SHA256}
    meta = {"scene": scene_ref(mod), "case": case, "config": cfg, "provenance": prov, "resumed": resumed or []}
    ckpt = Checkpointer(out_dir, interval, meta)
    extra = {"provenance": (resume[1]["provenance"] if resume else prov), "resumed": resumed or []}
    try:
        with stop_on_signals(ckpt, out_dir):
            summary = mod.run(cfg, out_dir, case, progress=progress, checkpoint=ckpt, resume=resume, extra=extra,
                              threads=threads)
    except OSError as exc:
        last = latest_meta(out_dir)
        kept = (f"the last complete checkpoint is {last[0].name} (step {last[1]['step']}): free space and run "
                f"'rollsim run --resume {out_dir}'" if last else "no checkpoint was written yet: free space and run "
                f"'rollsim run --resume {out_dir}' (it starts again)")
        what = "the disk is full" if is_disk_full(exc) else "an output could not be written"
        raise OutputError(f"{what} ({exc.strerror or exc}: {exc.filename or out_dir}); the run stopped and "
                          f"summary.json was not written; {kept}",
                          disk_full=f"{exc.strerror}: {exc.filename or out_dir}" if is_disk_full(exc) else None) from None
    import shutil

    shutil.rmtree(out_dir / "checkpoints", ignore_errors=True)  # complete (summary.json): no longer needed
    if hasattr(mod, "report"):
        print(mod.report(summary))
    print(f"outputs in {out_dir.resolve()}")
    return 0


class stop_on_signals:
    """While a run lasts (main thread only: signal handlers cannot be set elsewhere, and a sweep's points
    run in worker threads): the first SIGINT or SIGTERM sets ``ckpt.stop`` (the run checkpoints at its
    next resumable point and raises ``Interrupted``); a second one raises ``Interrupted`` at once."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self, ckpt, out_dir: Path):
        self.ckpt, self.out_dir, self.old = ckpt, out_dir, {}

    def _handler(self, signum, frame):
        import signal

        from ..errors import Interrupted

        if self.ckpt.stop is not None:
            raise Interrupted(signum, checkpoint=None, out_dir=self.out_dir)
        self.ckpt.stop = signum
        print(f"rollsim: {signal.Signals(signum).name}: finishing the current chunk and writing a checkpoint "
              f"(send it again to stop at once)", file=sys.stderr, flush=True)

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                sig = getattr(signal, name)
                if signal.getsignal(sig) is signal.SIG_IGN:  # ignored by whoever started us (nohup, '&'): stays so
                    continue
                self.old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        import signal

        for sig, old in self.old.items():
            signal.signal(sig, old)
        return False


def check_resources(mod, cfg, out):
    from ..engine.resources import check_disk, check_memory

    if not hasattr(mod, "resources"):
        return
    need = mod.resources(cfg)
    if need["memory_bytes"]:
        check_memory(need["memory_bytes"], need["what"], need.get("drivers", "memory"))
    check_disk(need["disk_bytes"], Path(out), need["what"], need.get("disk_drivers"))


def run_scene(mod, case, config_path, sets, out, overwrite, progress=True, checkpoint_every=None, *, threads: int = 1,
              command_line: list[str] | None = None, used: bool = True) -> int:
    """Run scene ``mod`` into ``out`` (new, empty, or cleared with ``overwrite``); a refusal while setting
    up leaves nothing behind.  ``used``: refuse a chosen setting the run does not use (False: a sweep's
    point or a calibration's run, whose settings their command checked over all its runs)."""
    from ..io.checkpoint import DEFAULT_INTERVAL, parse_interval
    from ..io.output import write_text
    from ..params import configure, read_toml, to_toml

    interval = parse_interval(checkpoint_every or DEFAULT_INTERVAL)
    config = read_toml(config_path) if config_path else None
    if config and config.get("scene") not in (None, mod.NAME, scene_ref(mod)):
        raise ConfigError("scene", config.get("scene"), f"'{scene_ref(mod)}' (the scene being run)")
    cfg = configure(mod, case, config, sets, used=used)
    if config and case is None:
        case = config.get("case")
    check_resources(mod, cfg, out)
    from ..io.output import claim_out_dir

    created = not Path(out).exists()
    out_dir, lock = claim_out_dir(out, overwrite)
    try:
        write_text(out_dir / "config.toml", to_toml(cfg, scene_ref(mod), case, getattr(mod, "SCENE_SHA256", None)))
        return start(mod, cfg, case, out_dir, interval, progress=progress, threads=threads, command_line=command_line)
    except ConfigError as exc:  # refused while setting up (e.g. dt above the limit): leave nothing behind
        import shutil

        if created:
            shutil.rmtree(out_dir, ignore_errors=True)
        else:
            (out_dir / "config.toml").unlink(missing_ok=True)
        if exc.param in SOLVER_TO_SETTING and SOLVER_TO_SETTING[exc.param] in cfg:  # the setting the user wrote
            raise ConfigError(SOLVER_TO_SETTING[exc.param], exc.value, exc.allowed) from None
        raise
    finally:
        lock.release()


def resume(d: Path, sets, checkpoint_every, *, threads: int = 1, command_line: list[str] | None = None,
           progress: bool = True) -> int:
    """Continue the run in ``d`` from its newest valid checkpoint (from the start when it has none), at the
    checkpoint interval it was started with unless ``checkpoint_every`` gives another."""
    from ..io.lock import RunLock

    if not (d.is_dir() and (d / "config.toml").is_file()):
        run_dir_config(d)  # refused, saying what the directory lacks (and nothing is written into it)
    lock = RunLock(d).acquire("--resume")  # before anything in d is read: the run may still be writing
    try:
        stored = run_dir_config(d)
        return _resume(d, stored, sets, checkpoint_every, threads, command_line, progress)
    finally:
        lock.release()


def _resume(d: Path, stored: dict, sets, checkpoint_every, threads, command_line, progress) -> int:
    from ..io.checkpoint import DEFAULT_INTERVAL, parse_interval, scan
    from ..io.output import remove_partial_writes, write_text
    from ..params import configure, to_toml
    if (d / "summary.json").is_file():
        print(f"the run in {d} is complete (summary.json): nothing to resume")
        return 0
    partial = remove_partial_writes(d)  # files the killed run was writing (frames, checkpoints)
    if partial:
        print(f"rollsim: removed {partial} partly written file(s) the interrupted run left", file=sys.stderr)
    mod = get_scene(stored.get("scene"))
    check_scene_version(stored.get("scene"), stored.get("scene_sha256"), f"the run in {d}")
    case = stored.get("case")
    base = configure(mod, None, stored, used=False)  # a run once accepted (its settings were checked then)
    cfg = configure(mod, None, stored, sets, used=False)
    changed = sorted(k for k in cfg if cfg[k] != base[k] and not k.startswith(OUTPUT_KEYS))
    if changed:
        raise ConfigError("--set " + changed[0], cfg[changed[0]], f"{base[changed[0]]!r} as stored in "
                          f"{d / 'config.toml'}: a resumed run may change only output.* settings")
    found, bad = scan(d)
    if found is None and bad:
        raise ConfigError("--resume", str(d), f"a run directory with a valid checkpoint (all {len(bad)} are "
                          f"corrupt: {'; '.join(str(b) for b in bad)}); start it again with 'rollsim run ... "
                          f"--overwrite --out {d}'")
    for b in bad:
        print(f"rollsim: checkpoint {b}; resuming from {found[0].name}, the one before it", file=sys.stderr)
    resume, resumed = None, []
    stored_interval = None
    if found is None:
        print(f"rollsim: no checkpoint in {d}: starting the run from the beginning", file=sys.stderr)
    else:
        path, arrays, meta = found
        ck = {k: v for k, v in meta["config"].items() if not k.startswith(OUTPUT_KEYS)}
        now = {k: v for k, v in cfg.items() if not k.startswith(OUTPUT_KEYS)}
        diff = sorted(k for k in now if ck.get(k) != now[k])
        if diff:
            raise ConfigError("checkpoint", path.name, f"a checkpoint of the configuration in config.toml (it "
                              f"differs in {', '.join(diff[:5])}): the directory was changed by hand")
        resume = (arrays, meta)
        stored_interval = meta.get("interval")
        resumed = list(meta.get("resumed", [])) + [{"from_step": int(meta["step"]), "checkpoint": path.name,
                                                    "command_line": list(command_line or sys.argv)}]
        print(f"rollsim: resuming {mod.NAME} from {path.name} ({meta.get('progress', '')})", file=sys.stderr)
    interval = parse_interval(checkpoint_every or stored_interval or DEFAULT_INTERVAL)
    write_text(d / "config.toml", to_toml(cfg, scene_ref(mod), case, getattr(mod, "SCENE_SHA256", None)))
    return start(mod, cfg, case, d, interval, resume=resume, resumed=resumed, progress=progress, threads=threads,
                 command_line=command_line)
