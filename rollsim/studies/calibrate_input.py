"""``rollsim calibrate``'s input: the targets (QTY=VALUE+-U, with the scene and case of another laboratory
test, SCENE[/CASE]:QTY=VALUE+-U), the brackets (KEY=LO,HI), the stopping rules (--tolerance, --budget) and
each measurement's share of the settings, each checked against the scenes' own rules: bad input is one
ConfigError naming the option and what it allows, before anything runs."""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..errors import ConfigError

NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def parse_target(text: str, quantities: list[str]) -> tuple[str, float, float]:
    """QTY=VALUE+-U (or VALUE±U, or VALUE alone: U = 0) -> (QTY, VALUE, U)."""
    rule = "QTY=VALUE+-U, e.g. angle_of_repose_deg=26.5+-0.5 (U: the laboratory's 95 % half-width, 0 allowed)"
    if "=" not in text:
        raise ConfigError("--target", text, rule)
    qty, rest = (s.strip() for s in text.split("=", 1))
    if qty not in quantities:
        raise ConfigError("--target", qty, "a quantity the scene reports: one of " + ", ".join(quantities))
    m = re.fullmatch(rf"({NUMBER})\s*(?:(?:\+-|±|\+/-)\s*({NUMBER}))?", rest)
    if not m:
        raise ConfigError("--target", text, rule)
    value, u = float(m.group(1)), float(m.group(2) or 0.0)
    if not math.isfinite(value):
        raise ConfigError(f"--target {qty}", rest, "a finite value")
    if not (math.isfinite(u) and u >= 0):
        raise ConfigError(f"--target {qty} U", m.group(2), "a finite laboratory half-width U >= 0")
    return qty, value, u


def split_measure(text: str) -> tuple[str | None, str | None, str]:
    """'SCENE[/CASE]:QTY=VALUE+-U' (a quantity another scene or case measures, for a joint calibration over
    two laboratory tests; SCENE a built-in's name or a scene file's path, FILE.py[/CASE]) -> (SCENE, CASE,
    'QTY=VALUE+-U'); without the prefix (None, None, text)."""
    head = text.split("=", 1)[0]
    if ":" not in head:
        return None, None, text
    where, rest = text.split(":", 1)
    if ".py" in where:  # a scene file's path (it may hold slashes): FILE.py[/CASE]
        k = where.index(".py") + 3
        scene, case = where[:k].strip(), where[k:].lstrip("/").strip()
    else:
        scene, _, case = (s.strip() for s in where.partition("/"))
    if not scene or ("/" in where and ".py" not in where and not case):
        raise ConfigError("--target", text, "[SCENE[/CASE]:]QTY=VALUE+-U, e.g. drum/drum:dynamic_angle_deg=38+-0.5")
    return scene, case or None, rest


def parse_targets(texts: list[str], mod, case) -> tuple[list, list]:
    """The --target list -> (targets (QTY, VALUE, U), measures (scene module, case) of each): the command's
    scene and case, or the SCENE[/CASE] a target names (``split_measure``); one target must be the
    command's own scene and case's."""
    from ..runs.registry import get_scene

    targets, measures = [], []
    for text in texts:
        scene, own_case, rest = split_measure(text)
        try:
            m = mod if scene is None else get_scene(scene)
        except ConfigError as exc:
            raise ConfigError("--target SCENE", scene, exc.allowed) from None
        if own_case is not None and own_case not in m.CASES:
            raise ConfigError("--target CASE", own_case, f"a case of {m.NAME}: one of " + ", ".join(m.CASES))
        quantities = [q for q in getattr(m, "RESULTS", ([],))[0] if q not in ("settled", "steps")]
        targets.append(parse_target(rest, quantities))
        measures.append((m, case if scene is None else own_case))
    if len(targets) == 1 and measures[0] != (mod, case):
        raise ConfigError("--target", texts[0], f"a quantity of {mod.NAME}" + (f" --case {case}" if case else "")
                          + " itself (one target: make its scene and case the command's)")
    return targets, measures


def parse_overs(texts: list[str], measures: list, sets) -> list[tuple[str, float, float]]:
    """The --over list, each key a parameter of every measured scene (the material's: contact.mu,
    rolling.mu_r) and each end an allowed value in each of them."""
    from ..params import specs_of

    jobs = list(dict.fromkeys(measures))
    mods = list(dict.fromkeys(m for m, _ in jobs))
    sets_of = dict(zip(mods, route_sets(sets, mods) if len(mods) > 1 else [list(sets)]))
    out = []
    for text in texts:
        key = text.split("=", 1)[0].strip()
        lack = [m.NAME for m in mods if key in specs_of(mods[0]) and key not in specs_of(m)]
        if lack:
            raise ConfigError("--over", key, f"a parameter of every measured scene ({lack[0]} has none)")
        out.append([parse_over(text, m, c, sets_of[m]) for m, c in jobs][0])
    return out


def route_sets(sets, mods) -> list[list[str]]:
    """Each measurement's share of the --set list: a setting goes to every scene that has its key (the
    material's parameters to all of them, a scene's own to it alone); a key none of them has is refused."""
    from ..params import specs_of, unknown_key

    specs = [specs_of(m) for m in mods]
    out = [[] for _ in mods]
    for kv in sets:
        key = kv.split("=", 1)[0].strip()
        hits = [i for i, sp in enumerate(specs) if key in sp]
        if not hits:
            raise unknown_key(key, {k: None for sp in specs for k in sp})
        for i in hits:
            out[i].append(kv)
    return out


def measure_label(scene: str, case: str | None) -> str:
    """A measurement's name in a joint calibration's run directories and tables: SCENE or SCENE-CASE (a
    scene file by its stem)."""
    if str(scene).endswith(".py"):
        scene = Path(scene).stem
    return scene if case is None else f"{scene}-{case}"


def parse_over(text: str, mod, case, sets) -> tuple[str, float, float]:
    """KEY=LO,HI -> (KEY, LO, HI): KEY a numeric parameter of the scene, LO < HI, both allowed values of it."""
    from ..params import configure, specs_of, unknown_key

    if "=" not in text or text.count(",") != 1:
        raise ConfigError("--over", text, "KEY=LO,HI, e.g. rolling.mu_r=0.05,0.4")
    key, rng = (s.strip() for s in text.split("=", 1))
    specs = specs_of(mod)
    if key not in specs:
        raise unknown_key(key, specs)
    if specs[key].kind is not float:
        raise ConfigError("--over", key, "a parameter that takes a number (e.g. rolling.mu_r, contact.mu)")
    if key == "seed":
        raise ConfigError("--over", key, "a physical parameter (the seeds are the calibration's own)")
    lo_s, hi_s = (s.strip() for s in rng.split(","))
    for s in (lo_s, hi_s):  # each end as a run would take it (its range, with the scene's own checks)
        configure(mod, case, None, [*sets, f"{key}={s}"])
    lo, hi = float(lo_s), float(hi_s)
    if not lo < hi:
        raise ConfigError(f"--over {key}", rng, "LO < HI")
    return key, lo, hi


def parse_budget(text: str | None) -> tuple[int | None, float | None]:
    """'40' (runs) or '10min' / '600s' / '1h' (wall time) -> (runs, seconds)."""
    if text is None:
        return None, None
    m = re.fullmatch(r"\s*(\d+)\s*", text)
    if m and int(m.group(1)) >= 1:
        return int(m.group(1)), None
    m = re.fullmatch(rf"\s*({NUMBER})\s*(s|min|h)\s*", text)
    if m and float(m.group(1)) > 0:
        return None, float(m.group(1)) * {"s": 1, "min": 60, "h": 3600}[m.group(2)]
    raise ConfigError("--budget", text, "a number of runs >= 1 (e.g. 40) or a wall time (e.g. 10min, 600s, 1h)")


def stopping(tolerance: float | None, budget: str | None, default_s: float | None = None) -> tuple[int | None, float | None]:
    """The stopping rules checked: a tolerance > 0 and/or a budget (runs, seconds); with neither, a budget of
    ``default_s`` seconds of wall time (refused where there is no default)."""
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
        raise ConfigError("--tolerance", tolerance, "a half-width > 0 in the units of the --over key(s)")
    runs, seconds = parse_budget(budget)
    if tolerance is None and runs is None and seconds is None:
        if default_s is None:
            raise ConfigError("--tolerance", "(none given)", "a --tolerance W (the interval's half-width to reach), "
                              "a --budget, or both")
        seconds = default_s
    return runs, seconds
