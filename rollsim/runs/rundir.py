"""What a run directory holds, read back: its stored configuration (config.toml) and its summary
(summary.json)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError


def run_dir_config(d: Path) -> dict:
    """The stored configuration of a run directory (config.toml), or a ConfigError."""
    from ..params import read_toml

    if not (d.is_dir() and (d / "config.toml").is_file()):
        raise ConfigError("DIR", str(d), "a run directory of 'rollsim run' (one with config.toml)")
    return read_toml(str(d / "config.toml"))


def read_summary(d: Path) -> dict:
    """A run directory's summary.json, {} when it is missing or unreadable."""
    try:
        s = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        return {}
    return s if isinstance(s, dict) else {}
