"""A sweep's design: which points it runs.  The scenes' key results and averaged quantities (what
sweep.csv and points.csv hold), the presets (the paper's pile study, the pile-size study), the
``--grid`` / ``--zip`` / ``--seeds`` lists and their points, the stored definition, the ``--calibrate``
target."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path

from ..errors import ConfigError


class _SceneDeclared(Mapping):
    """Scene name -> what its module declares as ``attr``: ``RESULTS`` (the key numbers of sweep.csv, and
    (quantity, scatter column, short name) for the plots) or ``AGGREGATES`` ((summary key, column prefix) of
    the quantities points.csv averages over a point's seeds).  A scene that declares none has none."""

    def __init__(self, attr: str):
        self.attr = attr

    def _scenes(self) -> dict:
        from ..runs.registry import all_scenes

        return {name: getattr(mod, self.attr) for name, mod in all_scenes().items() if hasattr(mod, self.attr)}

    def __getitem__(self, name):
        from ..runs.registry import get_scene, is_scene_file

        if is_scene_file(name):  # a scene file: its own declaration
            mod = get_scene(name)
            if not hasattr(mod, self.attr):
                raise KeyError(name)
            return getattr(mod, self.attr)
        return self._scenes()[name]

    def __iter__(self):
        return iter(self._scenes())

    def __len__(self):
        return len(self._scenes())


SCENE_RESULTS = _SceneDeclared("RESULTS")
SCENE_AGGREGATES = _SceneDeclared("AGGREGATES")

PILE_SIZES = (20000, 10000, 4000, 2000, 600)  # spheres poured, the pile-size preset

PAPER_RADII = (0.0015, 0.002, 0.003)  # the paper-pile-study's particle radii [m]
PAPER_N = 4000  # its spheres per pile: the converged size of docs/pile-size.md


def froude_pour(r: float, ref: float = 0.002, n: int = PAPER_N) -> dict:
    """The rough pour of ``n`` spheres of radius ``r``, Froude-similar to the pile-size preset's pour of
    ``n`` spheres of radius ``ref``: every length scales as r (base disc, cylinder, gap), every time as
    sqrt(r / g) (batch interval, settling hold and limit), speeds as sqrt(g r), the rate as 1 / time and the
    settling energy as m g d (r^4).  The only dimensionless numbers that change with r are then the ones
    that hold the physics of size: the stiffness k_n / (rho g d^2) and the damping time against the fall
    time."""
    q, s = r / ref, (n / 600) ** (1 / 3)  # s: pile-size's scaling of the 600-sphere rough pour to n
    t = math.sqrt(q)
    vals = {"particles.radius": r, "base.radius": 0.05 * s * q, "pour.radius": 0.015 * s * q,
            "pour.height": 0.02 * q, "pour.gap": 0.02 * q, "pour.rate": 2000 * s**2 / t, "pour.interval": 0.01 * t,
            "pour.speed": 0.3 * t, "settle.ke": 1e-10 * q**4, "settle.hold": 0.05 * t, "settle.max_time": 2.0 * t}
    return {k: f"{v:.4g}" for k, v in vals.items()}


PRESETS = {
    # the source paper's pile study: angle of repose vs rolling resistance and particle size, 4 seeds per
    # point, on the converged pile (4000 spheres: docs/pile-size.md finds its mean within 1 deg of the
    # 20 000-sphere pile's at mu_r = 0.1 and 0.4, with 10 seeds and the whole 95 % interval; 2000 reads
    # 1.1 deg low at mu_r = 0.4).  The same N for every radius, poured Froude-similar
    # (``froude_pour``): then the pile has the same shape in diameters, covers its base alike and is as far
    # from the size-converged regime at every radius, so only the physics that depends on size (gravity
    # against stiffness, the time scales of damping) can change its angle -- the paper's claim under test.
    # The same pile height in diameters would be the same N here; the same feed rate for every radius
    # (not Froude-similar) would make the pour rate, which moves the angle (docs/pile-size.md), a hidden
    # second variable of the size effect.
    "paper-pile-study": {
        "scene": "poured-pile", "case": "small",
        "grid": {"rolling.mu_r": ["0", "0.1", "0.2", "0.3", "0.4"]},
        "zip": {k: [froude_pour(r)[k] for r in PAPER_RADII] for k in froude_pour(PAPER_RADII[0])},
        # dt = 2e-5 s: 0.29 of the stability limit at r = 1.5 mm, and the angle there moves by less than
        # the 1e-5 s ensemble's 95 % half-width (docs/pile-dt.md: bench/pile_dt.py); about x1.5 faster
        "sets": [f"pour.count={PAPER_N}", "time.dt=2e-5", "output.frame_interval=0", "output.render=false"],
        "seeds": 4,
        "report": "paper_study:paper_pile_report",
        "calibrate": None,
    },
    # pile-size convergence (docs/pile-size.md): the rough case's pour scaled with the pile.  With
    # s = (N / 600)^(1/3) the base disc and the insertion cylinder grow as s, so the pile covers its base as
    # the 600-sphere pile covers its own; the rate grows as s^2, so the cylinder feeds the same number of
    # particles per area per second (the same feed density; the drop height, pour.gap, is kept).  The
    # cheapest points first: a 20 000-sphere run takes most of an hour on one core, and a sweep cut short
    # then leaves the small sizes complete rather than a few large piles (studies/pile_size.py).
    "pile-size": {
        "scene": "poured-pile", "case": "small",
        "grid": {"rolling.mu_r": ["0.1", "0.4"]},
        "zip": {"pour.count": [str(n) for n in PILE_SIZES],
                "base.radius": [f"{0.05 * (n / 600) ** (1 / 3):.4g}" for n in PILE_SIZES],
                "pour.radius": [f"{0.015 * (n / 600) ** (1 / 3):.4g}" for n in PILE_SIZES],
                "pour.rate": [f"{2000 * (n / 600) ** (2 / 3):.0f}" for n in PILE_SIZES]},
        "sets": ["output.frame_interval=0", "output.render=false"],
        "seeds": 3,
        "report": "pile_size:pile_size_report",
        "figure": ("pile_size", "plot_pile_size", "pile-size.png"),
        "order": "cheapest-first",
        "calibrate": None,
    },
}


def parse_lists(items: list[str], flag: str, specs: dict) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(flag, item, "KEY=V1,V2,... (comma-separated values)")
        k, text = item.split("=", 1)
        k = k.strip()
        if k not in specs:
            from ..params import unknown_key

            raise unknown_key(k, specs)
        if k in out:
            raise ConfigError(flag, k, "each key once")
        vals = [v.strip() for v in text.split(",")]
        if not vals or any(v == "" for v in vals):
            raise ConfigError(f"{flag} {k}", text, "one or more comma-separated values")
        out[k] = vals
    return out


def make_points(grid: dict, zipped: dict, seeds: int = 1, base_seed: int | None = None) -> list[dict]:
    """The Cartesian product of the grid lists times the zipped tuples: a list of {key: value text}; with
    ``seeds`` K > 1, each point K times, with ``seed`` = base_seed, base_seed + 1, ... (each an ordinary,
    resumable point: replicate realisations of the same configuration)."""
    if zipped:
        lens = {k: len(v) for k, v in zipped.items()}
        if len(set(lens.values())) != 1:
            raise ConfigError("--zip", lens, "lists of one length (their values are taken together)")
    keys = list(grid)
    combos = list(itertools.product(*[grid[k] for k in keys])) if keys else [()]
    ztuples = list(zip(*zipped.values())) if zipped else [()]
    points = []
    for combo in combos:
        for zt in ztuples:
            p = dict(zip(keys, combo)) | dict(zip(zipped, zt))
            if seeds > 1:
                points += [p | {"seed": str(base_seed + k)} for k in range(seeds)]
            else:
                points.append(p)
    return points


def swept_keys(defn: dict) -> list[str]:
    return list(defn["grid"]) + list(defn["zip"])


def define(scene: str, case, grid, zipped, sets, preset=None, seeds: int = 1) -> dict:
    """A sweep's definition (stored in DIR/sweep.json; a rerun must give the same one)."""
    defn = {"scene": scene, "case": case, "grid": grid, "zip": zipped, "sets": list(sets), "preset": preset}
    if seeds > 1:
        defn["seeds"] = seeds
    return defn


def point_sets(defn: dict, values: dict) -> list[str]:
    """The ``--set`` list of one point: the sweep's common settings, then the point's own values."""
    return [*defn["sets"], *[f"{k}={v}" for k, v in values.items()]]


def check_points(mod, defn: dict) -> list[dict]:
    """Every point's configuration, resolved and checked as its run would check it (each value against
    its declaration, then the scene's rules between parameters), before anything runs or is written: a
    bad value anywhere in the grid is refused with the message that point's run would give."""
    from ..params import configure, refuse_unused

    seeds = defn.get("seeds", 1)
    points = make_points(defn["grid"], defn["zip"], seeds, base_seed(defn) if seeds > 1 else None)
    cfgs = [configure(mod, defn["case"], None, point_sets(defn, p), used=False) for p in points]
    chosen = [s.split("=", 1)[0].strip() for s in defn["sets"] if "=" in s] + list(defn["grid"]) + list(defn["zip"])
    refuse_unused(mod, cfgs, [k for k in chosen if k != "seed"])  # a setting no point uses is refused
    return cfgs


def base_seed(defn: dict) -> int:
    """The first seed of the replicates: the common --set seed=S, else the scene's (case's) default."""
    from ..runs.registry import get_scene
    from ..params import configure

    return int(configure(get_scene(defn["scene"]), defn["case"], None, defn["sets"], used=False)["seed"])


def parse_calibrate(text: str, defn: dict, over: str | None):
    if "=" not in text:
        raise ConfigError("--calibrate", text, "QUANTITY=TARGET, e.g. angle_of_repose_deg=32")
    qty, t = text.split("=", 1)
    try:
        target = float(t)
    except ValueError:
        raise ConfigError("--calibrate", text, "a numeric target after '='") from None
    if not math.isfinite(target):
        raise ConfigError("--calibrate", text, "a finite target")
    results = SCENE_RESULTS[defn["scene"]][0]
    if qty not in results:
        raise ConfigError("--calibrate", qty, "one of " + ", ".join(results))
    if over is None or over not in swept_keys(defn):
        raise ConfigError("--over", over, "one of the swept keys: " + ", ".join(swept_keys(defn)))
    return qty, target


def sweep_command(d: Path, state: dict) -> str:
    """The ``rollsim sweep`` command that continues the sweep in ``d`` (its definition, from sweep.json)."""
    import shlex

    parts = ["rollsim", "sweep", state["scene"]]
    preset = PRESETS.get(state.get("preset") or "")
    if preset is not None:
        parts += ["--preset", state["preset"]]
        sets = list(state.get("sets", []))[len(preset.get("sets", [])):]  # what the command line added to the preset's
    else:
        parts += ["--case", state["case"]] if state.get("case") else []
        for flag in ("grid", "zip"):
            for k, vals in state.get(flag, {}).items():
                parts += [f"--{flag}", f"{k}={','.join(vals)}"]
        sets = list(state.get("sets", []))
    for kv in sets:
        parts += ["--set", kv]
    if state.get("seeds", 1) > 1 and state["seeds"] != (preset or {}).get("seeds", 1):
        parts += ["--seeds", str(state["seeds"])]
    return " ".join(shlex.quote(a) for a in [*parts, "--out", str(d)])
