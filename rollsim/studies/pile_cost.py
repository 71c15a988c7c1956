"""The levers of a pile's cost and the ensembles that measure them (``bench/pile_cost.py``, ``rollsim bench
accuracy --pile-ensembles``): an ensemble is the finished runs of sweeps of one pile that share their lever
settings (time step, precision, settling, skin, sleep)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from ..runs.rundir import read_summary

LEVERS = ("time.dt", "precision", "settle.ke", "settle.hold", "settle.max_time", "neighbours.skin", "sleep.speed",
          "sleep.time")
# the reference: nothing cheapened, the scene's own settling (kinetic energy per particle below 1e-10 J
# for 0.05 s, at most 2 s after the pour), the builder's own skin (0.2 r), nothing asleep
REFERENCE = {"time.dt": 1e-5, "precision": "float64", "settle.ke": 1e-10, "settle.hold": 0.05,
             "settle.max_time": 2.0, "neighbours.skin": 0.2, "sleep.speed": 0.0, "sleep.time": None}
# a run whose configuration does not name a lever ran without it (the builder's skin, no sleep)
WITHOUT = {"neighbours.skin": 0.2, "sleep.speed": 0.0, "sleep.time": None}


def key_of(cfg: dict) -> tuple:
    """The lever settings of a run's configuration (sleep.time only where something sleeps)."""
    c = {k: cfg.get(k, WITHOUT.get(k)) for k in LEVERS}
    if not c["sleep.speed"]:
        c["sleep.time"] = None
    return tuple(c[k] for k in LEVERS)


def pile_of(cfg: dict) -> dict:
    """A configuration without its levers and seed: the pile itself."""
    return {k: v for k, v in cfg.items() if k not in LEVERS and k != "seed"}


def ensembles(sweeps: list[Path], base: dict | None = None) -> dict:
    """levers -> the finished runs' summaries: an ensemble keyed by the tuple of its lever settings
    (``key_of``); every run's other settings must be the first's (or ``base``'s): the same pile."""
    out = {}
    base = pile_of(base) if base is not None else None
    for d in sweeps:
        state = json.loads((Path(d) / "sweep.json").read_text())
        for p in state["points"]:
            s = read_summary(Path(d) / "points" / p["id"])
            if not s:
                continue
            cfg = s["config"]
            rest = pile_of(cfg)
            if base is None:
                base = rest
            elif rest != base:
                diff = sorted(k for k in rest if rest[k] != base.get(k))
                raise ConfigError("sweep", str(Path(d) / "points" / p["id"]), "a run of the same pile as the "
                                  f"others (it differs in {', '.join(diff)})")
            out.setdefault(key_of(cfg), []).append(s)
    return out
