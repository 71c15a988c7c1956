"""What a run directory holds, read back and checked: its stored configuration (config.toml) and its summary
(summary.json).  ``status``, ``--resume`` and sweeps read a run directory only through here, so a directory
that is not a run (stray files, a config.toml cut short or written by hand, a summary.json that no rollsim
run wrote) is refused in one line saying what it lacks, before anything is touched."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from ..io.output import listing

SUMMARY_KEYS = ("scene", "steps", "sim_time")  # what every run's summary.json holds


def missing_settings(stored: dict, scene_module) -> list[str]:
    """The scene's settings (not 'auto') that a stored configuration lacks: a directory written before a
    setting existed (or cut short)."""
    return [p.key for p in scene_module.PARAMS if p.key not in stored and not p.nullable]


def run_dir_config(d: Path) -> dict:
    """The stored configuration of a run directory (config.toml): valid TOML naming a known scene and
    holding every one of that scene's settings (``to_toml`` writes them all but the 'auto' ones), or a
    ConfigError naming what the directory lacks.  (Whether the values are valid is the caller's to check:
    ``status`` calls an invalid one edited.)"""
    from ..params import read_toml
    from .registry import all_scenes, get_scene, is_scene_file

    d = Path(d)
    if not (d.is_dir() and (d / "config.toml").is_file()):
        raise ConfigError("DIR", str(d), f"a run directory of 'rollsim run' (one with config.toml; {listing(d)})")
    try:
        stored = read_toml(str(d / "config.toml"))
    except ConfigError as exc:
        raise ConfigError("DIR", str(d), f"a run directory whose config.toml is readable TOML ({exc.allowed})") from None
    scene = stored.get("scene")
    if is_scene_file(scene):  # a scene file: it must still import (what it lacks is said in one line)
        try:
            mod = get_scene(scene)
        except ConfigError as exc:
            raise ConfigError("DIR", str(d), f"a run directory whose scene file still imports ({exc})") from None
    else:
        scenes = all_scenes()
        if scene not in scenes:
            what = "names no scene" if scene is None else f"names scene {scene!r}"
            raise ConfigError("DIR", str(d), f"a run directory whose config.toml names its scene, one of "
                              f"{', '.join(scenes)}, or a scene file (it {what})")
        mod = scenes[scene]
    missing = missing_settings(stored, mod)
    if missing:
        raise ConfigError("DIR", str(d), f"a run directory whose config.toml holds every setting of {scene} (it lacks "
                          f"{len(missing)}: {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}; cut short "
                          f"or not written by 'rollsim run')")
    return stored


def read_summary(d: Path) -> dict:
    """A run directory's summary.json, {} when it is missing or unreadable."""
    try:
        s = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        return {}
    return s if isinstance(s, dict) else {}


def run_summary(d: Path) -> dict:
    """The summary.json of a finished run, checked: a JSON object with the keys every run's summary has
    (``SUMMARY_KEYS``) and a known scene, or a ConfigError naming what it lacks."""
    from .registry import all_scenes, is_scene_file

    s = read_summary(d)
    if not s:
        raise ConfigError("DIR", str(d), "a run directory whose summary.json is a JSON object (it is not readable "
                          "as one)")
    missing = [k for k in SUMMARY_KEYS if k not in s]
    if missing:
        raise ConfigError("DIR", str(d), f"a run directory whose summary.json a rollsim run wrote (it lacks "
                          f"{', '.join(missing)}: another program's file, or another version's)")
    scenes = all_scenes()
    if s["scene"] not in scenes and not is_scene_file(s["scene"]):
        raise ConfigError("DIR", str(d), f"a run directory of a known scene, one of {', '.join(scenes)} "
                          f"(its summary.json names {s['scene']!r})")
    return s
