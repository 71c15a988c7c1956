"""Scene registry: every module in ``rollsim.scenes`` that defines NAME, PARAMS, CASES and run()."""

from __future__ import annotations

import importlib
import pkgutil

from ..errors import ConfigError


def all_scenes() -> dict:
    from .. import scenes as pkg  # rollsim/scenes -> scenes/ (package-dir mapping)

    found = {}
    for info in pkgutil.iter_modules(pkg.__path__):
        mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
        if all(hasattr(mod, a) for a in ("NAME", "PARAMS", "CASES", "run")):
            found[mod.NAME] = mod
    return found


def get_scene(name: str):
    scenes = all_scenes()
    if name not in scenes:
        import difflib

        close = difflib.get_close_matches(name, list(scenes), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ConfigError("SCENE", name, "one of " + ", ".join(scenes) + hint)
    return scenes[name]
