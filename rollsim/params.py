"""Scene parameters: declared once (key, default, unit, range, meaning), validated in one place.

A scene declares a list of :class:`Param`; a configuration is resolved from the
defaults, then a named case's overrides, then a TOML file, then ``--set KEY=VALUE``
pairs.  Every value is checked against its declaration before any kernel runs;
a bad value raises :class:`ConfigError` naming the key, the value and the allowed range.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from typing import Any

from .errors import ConfigError


def exact(x) -> str:
    """A bound as written, never rounded: its ``%g`` text where that reads back as the same number, else
    the shortest text that does (``repr``)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    if isinstance(x, int):
        return str(x)
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


@dataclasses.dataclass(frozen=True)
class Param:
    key: str
    default: Any
    unit: str
    help: str
    kind: type = float  # float | int | bool | str
    lo: float | None = None  # inclusive lower bound
    hi: float | None = None  # inclusive upper bound
    lo_open: bool = False  # lower bound exclusive
    choices: tuple | None = None  # allowed strings (kind str)
    allow_inf: bool = False
    nullable: bool = False  # None allowed ("auto")
    also: tuple = ()  # extra accepted string values for a float (e.g. "chord")

    def allowed(self) -> str:
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "one of " + ", ".join(repr(c) for c in self.choices) if self.choices else "a string"
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {exact(self.lo)}")
        if self.hi is not None:
            parts.append(f"<= {exact(self.hi)}")
        text = (" and ".join(parts) if parts else "finite") + (f" {self.unit}" if self.unit not in ("-", "") else "")
        text = ("an integer " if self.kind is int else "a number ") + text
        if self.allow_inf:
            text += " (or inf)"
        if self.also:
            text += " or one of " + ", ".join(repr(a) for a in self.also)
        if self.nullable:
            text += " (or auto)"
        return text

    def parse(self, text: str):
        """Parse a ``--set`` string into a value of this parameter's kind."""
        t = text.strip()
        if self.nullable and t.lower() in ("auto", "none", "null"):
            return None
        if self.kind is bool:
            if t.lower() in ("true", "1", "yes", "on"):
                return True
            if t.lower() in ("false", "0", "no", "off"):
                return False
            raise ConfigError(self.key, text, self.allowed())
        if self.kind is str or t in self.also:
            return t
        try:
            return int(t) if self.kind is int else float(t)
        except ValueError:
            raise ConfigError(self.key, text, self.allowed()) from None

    def check(self, value):
        """Validate (and normalise) a value; returns the value."""
        if value is None:
            if self.nullable:
                return None
            raise ConfigError(self.key, value, self.allowed())
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(self.key, value, self.allowed())
            return value
        if self.kind is str:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise ConfigError(self.key, value, self.allowed())
            return value
        if isinstance(value, str):
            if value in self.also:
                return value
            raise ConfigError(self.key, value, self.allowed())
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(self.key, value, self.allowed())
        if self.kind is int:
            if isinstance(value, float) and not value.is_integer():
                raise ConfigError(self.key, value, self.allowed())
            value = int(value)
        else:
            value = float(value)
        if math.isnan(value) or (math.isinf(value) and not self.allow_inf):
            raise ConfigError(self.key, value, self.allowed())
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            raise ConfigError(self.key, value, self.allowed())
        if self.hi is not None and value > self.hi:
            raise ConfigError(self.key, value, self.allowed())
        return value


@dataclasses.dataclass(frozen=True)
class Case:
    description: str
    overrides: dict


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def unknown_key(key: str, known) -> ConfigError:
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f"a known key (did you mean '{close[0]}'?)" if close else "a known key (see 'rollsim show SCENE')"
    return ConfigError(key, "unknown parameter", hint)


def read_toml(path: str) -> dict:
    try:
        with open(path, "rb") as fh:
            return _flatten(tomllib.load(fh))
    except FileNotFoundError:
        raise ConfigError("--config", path, "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", path, f"valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("--config", path, f"a readable TOML file ({exc})") from None


def resolve(params: list[Param], cases: dict[str, Case], case: str | None = None,
            config: dict | None = None, sets: list[str] | None = None) -> dict:
    """Resolve a configuration: defaults < case < config file < --set.  Returns key -> value."""
    specs = {p.key: p for p in params}
    cfg = {p.key: p.default for p in params}
    layers = []
    if case is not None:
        if not isinstance(case, str) or case not in cases:
            close = difflib.get_close_matches(case, list(cases), n=1) if isinstance(case, str) else []
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError("--case", case, "one of " + ", ".join(cases) + hint)
        layers.append(cases[case].overrides)
    if config:
        cfg_case = config.get("case")
        if cfg_case is not None and case is None:
            return resolve(params, cases, cfg_case, {k: v for k, v in config.items() if k != "case"}, sets)
        layers.append({k: v for k, v in config.items() if k not in ("case", "scene", "scene_sha256")})
    for layer in layers:
        for k, v in layer.items():
            if k not in specs:
                raise unknown_key(k, specs)
            cfg[k] = v
    for item in sets or []:
        if "=" not in item:
            raise ConfigError("--set", item, "KEY=VALUE")
        k, text = item.split("=", 1)
        k = k.strip()
        if not k:
            raise ConfigError("--set", item, "KEY=VALUE with a KEY (see 'rollsim show SCENE')")
        if k not in specs:
            raise unknown_key(k, specs)
        cfg[k] = specs[k].parse(text)
    return {k: specs[k].check(v) for k, v in cfg.items()}


def to_toml(cfg: dict, scene: str, case: str | None, scene_sha256: str | None = None) -> str:
    """Write a resolved configuration as TOML (``rollsim run --config`` reads it back); a scene file's
    SHA-256 beside its path."""
    lines = [f'scene = "{scene}"'] + ([f'scene_sha256 = "{scene_sha256}"'] if scene_sha256 else [])
    if case:
        lines.append(f'case = "{case}"')
    for k, v in cfg.items():
        if v is None:
            continue  # "auto": the default
        if isinstance(v, bool):
            s = "true" if v else "false"
        elif isinstance(v, str):
            s = '"' + v.replace('"', '\\"') + '"'
        elif isinstance(v, float) and math.isinf(v):
            s = "inf" if v > 0 else "-inf"
        else:
            s = repr(v)
        lines.append(f'"{k}" = {s}')
    return "\n".join(lines) + "\n"


def configure(mod, case: str | None = None, config: dict | None = None, sets: list[str] | None = None,
              used: bool = True) -> dict:
    """Every input rule in one place: resolve a scene's configuration (each value against its
    declaration), the scene's rules between parameters (``mod.check``), and, with ``used``, that every
    setting chosen (a --set, or a config file's value other than its case's) is one the run uses
    (``refuse_unused``; a sweep checks that over all its points, a resume a run that was accepted)."""
    cfg = resolve(mod.PARAMS, mod.CASES, case, config, sets)
    if hasattr(mod, "check"):
        mod.check(cfg)
    if used:
        refuse_unused(mod, cfg, chosen_keys(mod, case, config, sets))
    return cfg


def chosen_keys(mod, case: str | None, config: dict | None, sets: list[str] | None) -> list[str]:
    """The keys a user chose: each --set's, and a config file's whose value is not its case's (a run's own
    config.toml holds every key: only those it changed count)."""
    keys = [item.split("=", 1)[0].strip() for item in sets or [] if "=" in item]
    if config:
        base_case = case if case is not None else config.get("case")
        base = resolve(mod.PARAMS, mod.CASES, base_case)
        mine = resolve(mod.PARAMS, mod.CASES, base_case, {k: v for k, v in config.items() if k != "case"})
        keys += [k for k in config if k in base and mine[k] != base[k] and not _same(mine[k], base[k])]
    return list(dict.fromkeys(keys))


def _same(a, b) -> bool:
    return isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)


def refuse_unused(mod, cfg: dict | list[dict], chosen: list[str]):
    """Refuse a chosen setting the resolved run does not use (the scene's ``unused(cfg)``: key -> why it has
    no effect and what to do instead): a setting is never ignored without a word.  With several
    configurations (a sweep's points), a setting is refused when none of them uses it."""
    if not hasattr(mod, "unused"):
        return
    cfgs = cfg if isinstance(cfg, list) else [cfg]
    idle = [mod.unused(c) for c in cfgs]
    for k in chosen:
        if idle and all(k in i for i in idle):
            what = "this run" if len(cfgs) == 1 else "any point of this sweep"
            raise ConfigError(k, cfgs[0][k], f"a setting {what} uses: {k} has no effect here: {idle[0][k]}")


def specs_of(mod) -> dict:
    """key -> Param of a scene."""
    return {p.key: p for p in mod.PARAMS}
