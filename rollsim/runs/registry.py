"""Scene registry: the built-in scenes (every module in ``rollsim.scenes`` that defines NAME, PARAMS, CASES
and run()) and scene files: any Python file, anywhere, named by its path (``rollsim run ./my_scene.py``).

A scene file declares what a built-in scene declares, or the shorter stage form (``docs/scenes.md``):

    PARAMS = [Param(...), ...]                 # required: every setting, with its unit and range
    def run(cfg, out, case, **kw) -> dict      # either the full form: writes its own outputs ...
    def build(cfg, threads=1) -> rs.Solver     # ... or the stage form (rollsim.scenes.blocks.run_stages
    def measure(cfg, solver, loop) -> dict     #     runs it: checkpoints, frames, progress, render)
    def control(cfg, solver, loop) -> bool     # optional: set walls from ``loop``, True when done
    NAME, DESCRIPTION, CASES, RESULTS          # optional: the file's stem, its docstring's first line, {}, []

A scene file is identified by its absolute path: that is what config.toml, checkpoints and sweep points
record, so that a resume, a sweep's worker or a calibration's run imports the same file.  Its SHA-256 goes
with it (``scene_sha256``); a resume or a sweep whose file has changed since is refused, as an edited
config.toml is.  A file inside the package's own ``scenes/`` folder is the built-in scene of that name
(``python scenes/poured_pile.py`` runs ``poured-pile``).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path

from ..errors import ConfigError

REQUIRED = ("PARAMS",)
FULL, STAGES = ("run",), ("build", "measure")
_LOADED: dict[tuple[str, str], object] = {}  # (path, sha256) -> module: one import per version of a file


def _declares(mod) -> bool:
    """Whether a module of ``rollsim.scenes`` is a built-in scene (not one of its parts or blocks)."""
    return all(hasattr(mod, a) for a in ("NAME", "PARAMS", "CASES", "run"))


def all_scenes() -> dict:
    from .. import scenes as pkg  # rollsim/scenes -> scenes/ (package-dir mapping)

    found = {}
    for info in pkgutil.iter_modules(pkg.__path__):
        mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
        if _declares(mod):
            found[mod.NAME] = mod
    return found


def is_scene_file(ref) -> bool:
    """Whether a scene reference names a file (it ends in .py) rather than a built-in scene."""
    return isinstance(ref, (str, Path)) and str(ref).endswith(".py")


def scene_ref(mod) -> str:
    """What identifies a scene in config.toml, checkpoints and sweeps: a built-in's NAME, a file's path."""
    return getattr(mod, "SCENE_FILE", None) or mod.NAME


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _builtin_of(path: Path):
    """The built-in scene a file in the package's scenes folder is, else None."""
    from .. import scenes as pkg

    for folder in pkg.__path__:
        if path.parent == Path(folder).resolve() and path.stem != "__init__":
            mod = importlib.import_module(f"{pkg.__name__}.{path.stem}")
            if _declares(mod):
                return mod
    return None


def load_scene_file(ref) -> object:
    """Import the scene file at ``ref`` (each version of a file once) and complete its declaration;
    a file that is missing, fails to import or lacks a declaration is refused with one line naming it."""
    path = Path(ref).expanduser()
    if not path.is_file():
        raise ConfigError("SCENE", str(ref), "an existing Python scene file (or a built-in scene: see 'rollsim list')")
    path = path.resolve()
    builtin = _builtin_of(path)
    if builtin is not None:
        return builtin
    sha = file_sha256(path)
    if (str(path), sha) in _LOADED:
        return _LOADED[(str(path), sha)]
    name = f"rollsim_scene_file_{path.stem}_{sha[:12]}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # (dataclasses and pickling look a module up by name)
    try:
        spec.loader.exec_module(mod)
    except SystemExit as exc:
        del sys.modules[name]
        raise ConfigError("SCENE", str(path), f"a scene file that imports without exiting (it called exit({exc.code}) "
                          "at import: put the command-line call under 'if __name__ == \"__main__\":')") from None
    except BaseException as exc:  # noqa: BLE001 - whatever the user's file raises is reported as one line
        del sys.modules[name]
        if isinstance(exc, KeyboardInterrupt):
            raise
        tb = exc.__traceback__
        line = None
        while tb is not None:
            if Path(tb.tb_frame.f_code.co_filename).resolve() == path:
                line = tb.tb_lineno
            tb = tb.tb_next
        if isinstance(exc, SyntaxError) and exc.lineno:
            line = exc.lineno
        where = f" (line {line})" if line else ""
        raise ConfigError("SCENE", str(path), f"a scene file that imports: it raised {type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''}{where}") from None
    _complete(mod, path, sha)
    _LOADED[(str(path), sha)] = mod
    return mod


def _complete(mod, path: Path, sha: str) -> None:
    """Check a scene file's declaration and fill in what the stage form leaves to rollsim."""
    from ..params import Param

    lacks = [a for a in REQUIRED if not hasattr(mod, a)]
    if not any(all(callable(getattr(mod, f, None)) for f in form) for form in (FULL, STAGES)):
        lacks.append("run(cfg, out, case, **kw), or build(cfg) and measure(cfg, solver, loop)")
    if lacks:
        raise ConfigError("SCENE", str(path), "a scene file declaring PARAMS (a list of rollsim.params.Param) and "
                          "run(), or build() and measure(): it lacks " + " and ".join(lacks) + " (docs/scenes.md)")
    if not isinstance(mod.PARAMS, (list, tuple)) or not all(isinstance(p, Param) for p in mod.PARAMS):
        raise ConfigError("SCENE", str(path), "a scene file whose PARAMS is a list of rollsim.params.Param")
    keys = [p.key for p in mod.PARAMS]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ConfigError("SCENE", str(path), f"a scene file declaring each parameter once ({twice[0]} twice)")
    mod.NAME = getattr(mod, "NAME", path.stem.replace("_", "-"))
    para = " ".join((mod.__doc__ or "").strip().split("\n\n")[0].split())  # the docstring's first sentence
    first = para.split(". ")[0].split(": ")[0].rstrip(".")
    mod.DESCRIPTION = getattr(mod, "DESCRIPTION", first or f"scene file {path.name}")
    mod.CASES = getattr(mod, "CASES", {})
    mod.SCENE_FILE, mod.SCENE_SHA256 = str(path), sha
    results = getattr(mod, "RESULTS", None)
    if isinstance(results, (list, tuple)) and results and isinstance(results[0], str):
        # the short form, a list of quantities: the first is the sweep's plotted one
        mod.RESULTS = (list(results), (results[0], None, results[0]))
    if hasattr(mod, "RESULTS") and not hasattr(mod, "AGGREGATES"):
        mod.AGGREGATES = [(q, q) for q in mod.RESULTS[0]]
    if not callable(getattr(mod, "run", None)):
        from ..scenes import blocks

        blocks.complete_stage_scene(mod)


def get_scene(name):
    """A built-in scene by name, or a scene file by path (anything ending in .py)."""
    if is_scene_file(name):
        return load_scene_file(name)
    scenes = all_scenes()
    if name not in scenes:
        import difflib

        close = difflib.get_close_matches(str(name), list(scenes), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError("SCENE", name, "one of " + ", ".join(scenes) + hint + ", or a scene file PATH.py")
    return scenes[name]


def check_scene_version(ref, stored_sha: str | None, what: str) -> None:
    """Refuse going on with ``what`` (a resume, a sweep) when the scene file it started from has changed."""
    if not is_scene_file(ref):
        return
    mod = get_scene(ref)
    now = getattr(mod, "SCENE_SHA256", None)
    if now is not None and stored_sha is not None and now != stored_sha:
        raise ConfigError("SCENE", str(ref), f"the scene file as it was when {what} started (SHA-256 "
                          f"{stored_sha[:12]}..., now {now[:12]}...): an edited scene file cannot continue it; "
                          "restore the file, or start again with --overwrite")


def scene_versions(refs) -> dict:
    """{path: SHA-256} of the scene files among ``refs`` (a sweep's or calibration's definition keeps it)."""
    return {str(r): get_scene(r).SCENE_SHA256 for r in dict.fromkeys(refs) if is_scene_file(r)}


def refuse_edited(stored: dict, defn: dict, out, what: str) -> None:
    """A sweep or calibration directory started from scene files that have changed since: refused, naming
    the file (before the generic 'another definition' refusal)."""
    old = stored.get("scene_files") or {}
    for ref in defn.get("scene_files") or {}:
        check_scene_version(ref, old.get(ref), f"the {what} in {out}")


def scene_files(folder: Path) -> list[tuple[Path, object]]:
    """``rollsim list DIR``: each .py file in DIR, as its module or the ConfigError that refuses it."""
    out = []
    for path in sorted(Path(folder).glob("*.py")):
        if path.name.startswith("_"):
            continue
        try:
            out.append((path, load_scene_file(path)))
        except ConfigError as exc:
            out.append((path, exc))
    return out
