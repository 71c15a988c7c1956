"""Rotating drum: the dynamic angle of repose of the flowing free surface in a horizontal drum turning
at a constant speed (the rotary-drum calibration of friction and rolling friction).

The drum is an infinite cylinder wall (``kernels/walls.py``) of radius ``drum.radius`` about the y axis,
turning at ``drum.rpm`` (its surface velocity and spin enter every contact with it), over ``drum.length``
along its axis, either

* ``drum.ends = periodic``: periodic along the axis, a slice of a long drum without end walls, whose
  friction raises the angle near them (Yang, Yu, McElroy & Bao 2008, Powder Technology 188: the end
  walls' effect reaches about a drum radius in), so that the angle is the bulk's; or
* ``drum.ends = closed``: closed by two end discs of radius R at y = 0 and y = L turning with the mantle
  (spin Omega about +y, as the mantle), as laboratory drums are built (GranuDrum, the revolution powder
  analyser): the camera looks through the end wall at y = 0.

Each wall has its own material pair with the grains: the mantle's friction and rolling friction
``drum.mantle_mu``, ``drum.mantle_mu_r`` and the ends' ``drum.end_mu``, ``drum.end_mu_r`` (glass ends
on a steel or acrylic mantle); ``grain`` (the default) takes the grains' contact.mu, rolling.mu_r.  The
Froude number Fr = omega^2 R / g names the regime (rolling: about 1e-4 < Fr < 1e-2; Mellmann 2001, Powder
Technology 118).

The fill: ``drum.fill`` of the drum's volume at a packing fraction of 0.6, N = fill pi R^2 L 0.6 / V_p
grains, placed at random on the lowest sites of a jittered cubic lattice (pitch 2.1 r_max) inside the
drum, at rest; the drum turns from t = 0.  After ``drum.start_up`` revolutions (the fill falls, settles
and the flow establishes itself), ``drum.samples`` snapshots per revolution over ``drum.revolutions``
revolutions are taken.

The views.  The grains each measurement looks at: the **bulk view**, the grains at least
``drum.bulk_margin`` from either end wall (all grains in a periodic drum), and in a closed drum the
**wall view**, the grains whose centres lie within ``drum.view_depth`` of the front end wall (y = 0):
the layer a camera sees through the glass, which the laboratory's image analysis fits; and the **all
view**, every grain (a bin's surface is then the highest grain along the whole axis, which the ends'
friction raises: what a periodic drum's estimator would read in a closed drum).

The dynamic angle, by two estimators on the same snapshots (bins of ``drum.bin`` grain diameters in x;
the surface of a bin is its highest grain centre plus r):

* ``profile`` (``surface_angle``): the surface profile over |x| < R / 2, averaged over one revolution's
  snapshots (time-averaged positions), fitted by a line z = a + b x by least squares; that revolution's
  angle is atan |b|.
* ``frames`` (``chord_angle``): in each snapshot a line fitted to the bins over the middle
  ``drum.chord_fraction`` of the free surface's chord (the chord: where the fitted line meets the
  mantle, z = a + b x on x^2 + z^2 = R^2; the line refitted on its own chord three times from a first
  fit over |x| < R / 2), atan |b| averaged over the revolution's snapshots.

``drum.estimator`` picks the headline (``dynamic_angle_deg``: the wall view in a closed drum, else the
bulk view).  ``profile`` is the default: a laboratory's image analysis averages the detected interface
over many images and takes its slope about the drum's centre (the GranuDrum's flowing angle: Lumay et
al. 2012, Powder Technology 224), as ``profile`` does; ``frames`` fits each image, then averages.  On the
same snapshots the two agree to within a degree, with the same rise with mu_r, and both recover synthetic
beds of known slope (``tests/test_drum_closed.py``; docs/bench/drum-estimators.md).  The summary gives
every view by both estimators, each as the mean over the revolutions, their standard deviation and the
95 % interval of the mean (Student t over the revolutions), and drum.png draws the last snapshot's
cross-section with each view's fitted surface.

Run it:  rollsim run drum --case closed --out out/drum
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

import rollsim as rs
from rollsim.engine.flags import is_moving
from rollsim.measure.drum_surface import chord_angle, revolution_stats, surface_angle, surface_profile
from rollsim.params import Case, Param, exact

from rollsim.scenes import poured_pile as pp
from rollsim.scenes.pile.setup import grain_material, grains_unused, wall_material

NAME = "drum"
DESCRIPTION = "a rotating drum: the dynamic angle of repose of the flowing surface against rotation speed"

SHARED = ("particles.", "contact.", "material.", "rolling.")  # the grains and their law, as the poured pile's
OWN = {  # the pile's settings with the drum's defaults and meaning (time.* as the pile's but dt)
    "time.dt": {"default": 4e-5}, "precision": {"default": "float32"},
    "seed": {"help": "random seed (radii and the fill's sites)"},
    "output.frame_interval": {"default": 0.5},
    "output.render": {"help": "draw drum.png (the cross-section with the fitted surface)"},
}
PARAMS = [p for p in pp.PARAMS if p.key.startswith(SHARED)] + [
    Param("drum.radius", 0.04, "m", "inner radius R of the drum", lo=0, lo_open=True, hi=100),
    Param("drum.length", 0.032, "m", "length along the axis (periodic: of the slice; closed: between the end walls)",
          lo=0, lo_open=True, hi=100),
    Param("drum.ends", "periodic", "-", "'periodic' (a slice of a long drum) or 'closed' (end discs turning with "
          "the mantle)", kind=str, choices=("periodic", "closed")),
    Param("drum.mantle_mu", "grain", "-", "friction coefficient of the grain-mantle pair ('grain': contact.mu)",
          lo=0, hi=10, also=("grain",)),
    Param("drum.mantle_mu_r", "grain", "-", "rolling coefficient of the grain-mantle pair ('grain': rolling.mu_r)",
          lo=0, hi=1, also=("grain",)),
    Param("drum.end_mu", "grain", "-", "closed: friction coefficient of the grain-end wall pair ('grain': "
          "contact.mu)", lo=0, hi=10, also=("grain",)),
    Param("drum.end_mu_r", "grain", "-", "closed: rolling coefficient of the grain-end wall pair ('grain': "
          "rolling.mu_r)", lo=0, hi=1, also=("grain",)),
    Param("drum.view_depth", 0.004, "m", "closed: the wall view takes the grains whose centres lie within this of "
          "the front end wall (y = 0)", lo=0, lo_open=True, hi=100),
    Param("drum.bulk_margin", 0.008, "m", "closed: the bulk view leaves out the grains within this of either end wall",
          lo=0, hi=100),
    Param("drum.estimator", "profile", "-", "the headline angle: 'profile' (a revolution's mean profile over "
          "|x| < R/2, then a line) or 'frames' (a line per snapshot over the middle of the chord, then the mean)",
          kind=str, choices=("profile", "frames")),
    Param("drum.bin", 1.0, "-", "width of the surface's bins in x, in grain diameters", lo=0.25, hi=10),
    Param("drum.chord_fraction", 0.6, "-", "frames: the middle fraction of the free surface's chord fitted", lo=0.1,
          hi=1),
    Param("drum.fill", 0.35, "-", "fraction of the drum's volume the bulk fills (packing 0.6)", lo=0.05, hi=0.6),
    Param("drum.rpm", 10.0, "1/min", "rotation speed (Froude number omega^2 R / g in the summary)", lo=0,
          lo_open=True, hi=1000),
    Param("drum.start_up", 1.0, "-", "revolutions before the measurement (the fill settles, the flow sets in)",
          lo=0.25, hi=1000),
    Param("drum.revolutions", 3, "-", "revolutions measured (one angle each)", kind=int, lo=2, hi=1000),
    Param("drum.samples", 12, "-", "snapshots per measured revolution", kind=int, lo=2, hi=10000),
] + [dataclasses.replace(p, **OWN.get(p.key, {})) for p in pp.PARAMS if p.key in OWN or p.key.startswith("time.")]

CASES = {
    "drum": Case("a drum of radius 40 mm (20 grain diameters across), a 32 mm periodic slice, 35 % filled (about "
                 "1000 spheres of radius 2 mm), turning at 10 rpm (Fr = 0.0045: the rolling regime); 1 revolution "
                 "of start-up, 3 measured at 12 snapshots each; dt 4e-5 s, float32 (the fast pile's settings)", {}),
    "closed": Case("the drum closed by end discs turning with it, as a laboratory builds it: radius 40 mm, 40 mm "
                   "between the ends (about 1260 spheres), 35 % filled, 10 rpm; the wall view (grains within 4 mm of "
                   "the front disc) and the bulk view (8 mm or more from either end); bins of 1.5 grain diameters; "
                   "the ends' and the mantle's friction the grains' (drum.end_mu, drum.end_mu_r, drum.mantle_mu, "
                   "drum.mantle_mu_r set them per pair); dt 4e-5 s in float64 (float32 reads the wall view lower at "
                   "mu_r 0.4: docs/bench/drum-estimators.md)",
                   {"drum.ends": "closed", "drum.length": 0.04, "drum.bin": 1.5, "precision": "float64"}),
}


# what a sweep tabulates (sweep.csv; the plots' quantity, its scatter and short name) and averages over seeds
RESULTS = (["dynamic_angle_deg", "dynamic_angle_sd", "froude", "n_removed", "sim_time", "steps"],
           ("dynamic_angle_deg", "dynamic_angle_sd", "dynamic_angle"))
AGGREGATES = [("dynamic_angle_deg", "dynamic_angle")]

def unused(cfg: dict) -> dict:
    """The settings this configuration does not read (the grains' law's: ``setup.grains_unused``; the end
    walls' in a periodic drum)."""
    out = grains_unused(cfg)
    if cfg["drum.ends"] == "periodic":
        for k in ("drum.end_mu", "drum.end_mu_r", "drum.view_depth", "drum.bulk_margin"):
            out[k] = "drum.ends = periodic has no end walls (set drum.ends=closed)"
    return out


def pair_value(cfg: dict, key: str, grain_key: str) -> float:
    """A wall pair's coefficient: its own setting, or the grains' (``grain``)."""
    v = cfg[key]
    return cfg[grain_key] if v == "grain" else float(v)


def grains(cfg: dict) -> int:
    """N = fill pi R^2 L 0.6 / (4/3 pi r^3 (1 + w^2)) (E[r^3] of radii uniform in r (1 +- w))."""
    r = cfg["particles.radius"]
    vp = 4.0 / 3.0 * math.pi * r**3 * (1.0 + cfg["particles.radius_spread"] ** 2)
    return max(1, int(cfg["drum.fill"] * math.pi * cfg["drum.radius"] ** 2 * cfg["drum.length"] * 0.6 / vp))


def omega(cfg: dict) -> float:
    return cfg["drum.rpm"] * 2.0 * math.pi / 60.0


def check(cfg: dict):
    from rollsim.errors import ConfigError

    rmax = cfg["particles.radius"] * (1.0 + cfg["particles.radius_spread"])
    if cfg["drum.radius"] < 8 * rmax:
        raise ConfigError("drum.radius", cfg["drum.radius"], f">= 8 r_max = {exact(8 * rmax)} m (a surface to measure)")
    # three cells of 2 r_max + skin (0.2 r) across the periodic axis (the cell list's minimum)
    need = 3 * (2 * rmax + rs.engine.model.SKIN_FRACTION * cfg["particles.radius"] * (1 - cfg["particles.radius_spread"]))
    if cfg["drum.ends"] == "closed":
        if cfg["drum.view_depth"] <= rmax:  # a grain resting on the glass has its centre r from it
            raise ConfigError("drum.view_depth", cfg["drum.view_depth"], f"> r_max = {exact(rmax)} m (the wall view "
                              f"takes the grains touching the front disc)")
        need = max(2.1 * rmax, 2 * cfg["drum.bulk_margin"] + 2 * rmax)
        if cfg["drum.length"] < need:
            raise ConfigError("drum.length", cfg["drum.length"], f">= {exact(need)} m (a grain between the end walls "
                              f"and a bulk view 2 r_max wide between drum.bulk_margin of each)")
    elif cfg["drum.length"] < need * (1 + 1e-6):
        raise ConfigError("drum.length", cfg["drum.length"], f">= {exact(need * (1 + 1e-6))} m (three neighbour cells "
                          f"along the periodic axis)")
    if len(fill_sites(cfg, np.random.default_rng(0))) < grains(cfg):
        raise ConfigError("drum.fill", cfg["drum.fill"], "a fill whose grains fit the lattice in the drum (lower it)")
    revs = cfg["drum.start_up"] + cfg["drum.revolutions"]
    fi = cfg["output.frame_interval"]
    if fi > 0 and revs * 60.0 / cfg["drum.rpm"] / fi > 100_000:
        raise ConfigError("output.frame_interval", fi, f">= {exact(revs * 60.0 / cfg['drum.rpm'] / 100_000)} s "
                          f"(at most 100000 frames)")


def fill_sites(cfg: dict, rng) -> np.ndarray:
    """Sites of a cubic lattice of pitch 2.1 r_max in the drum (clear of its wall by 1.05 r_max), each
    jittered by up to 0.02 r_max, lowest first (ties in random order)."""
    rmax = cfg["particles.radius"] * (1.0 + cfg["particles.radius_spread"])
    pitch = 2.1 * rmax
    big_r, length = cfg["drum.radius"], cfg["drum.length"]
    g = np.arange(-big_r + 1.05 * rmax, big_r - 1.05 * rmax + 1e-12, pitch)
    ny = max(1, int(length // pitch))
    gy = (np.arange(ny) + 0.5) * (length / ny)
    x, y, z = np.meshgrid(g, gy, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    pts = pts[np.hypot(pts[:, 0], pts[:, 2]) <= big_r - 1.05 * rmax]
    order = np.lexsort((rng.uniform(size=len(pts)), pts[:, 2]))
    return pts[order] + rng.uniform(-0.02 * rmax, 0.02 * rmax, size=(len(pts), 3))


def build(cfg: dict, threads: int = 1):
    """The drum (a spinning cylinder wall about y, periodic along y) and its fill at rest: (solver, radii)."""
    rng = np.random.default_rng(cfg["seed"])
    r0, w = cfg["particles.radius"], cfg["particles.radius_spread"]
    n = grains(cfg)
    radii = r0 * (1.0 + w * rng.uniform(-1.0, 1.0, n))
    x = fill_sites(cfg, rng)[:n]
    rho = cfg["particles.density"]
    m0 = rho * 4.0 / 3.0 * math.pi * r0**3
    b = rs.ModelBuilder(precision=cfg["precision"], orientation=False)
    grain = grain_material(b, cfg, m0)

    def own(prefix):  # the grains' settings with this wall pair's friction and rolling friction
        return cfg | {"contact.mu": pair_value(cfg, f"drum.{prefix}_mu", "contact.mu"),
                      "rolling.mu_r": pair_value(cfg, f"drum.{prefix}_mu_r", "rolling.mu_r")}

    wall = wall_material(b, own("mantle"), grain, m0, "drum")
    big_r, length = cfg["drum.radius"], cfg["drum.length"]
    b.add_cylinder((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), big_r, wall, spin=omega(cfg))
    pad = 2.0 * r0
    if cfg["drum.ends"] == "closed":
        # both discs about +y, turning as the mantle does (a disc is touched from either side)
        ends = wall_material(b, own("end"), grain, m0, "ends")
        for y in (0.0, length):
            b.add_disc((0.0, y, 0.0), (0.0, 1.0, 0.0), big_r, ends, spin=omega(cfg))
        b.set_domain((-big_r - pad, -pad, -big_r - pad), (big_r + pad, length + pad, big_r + pad))
    else:
        b.set_domain((-big_r - pad, 0.0, -big_r - pad), (big_r + pad, length, big_r + pad),
                     periodic=(False, True, False))
    b.add_spheres(x, radii, grain)
    model, state = b.finalize()
    solver = rs.Solver(model, state, dt=cfg["time.dt"], dt_fraction=cfg["time.dt_fraction"],
                       gravity=(0.0, 0.0, -9.81), force_dt=cfg["time.force_dt"], threads=threads)
    return solver, radii


def section(model, state) -> tuple[np.ndarray, np.ndarray]:
    """The moving grains' world positions (the drum's axis is the world's y axis) and radii."""
    mov = is_moving(state.particle_flags.numpy())
    return state.particle_x.numpy().astype(float)[mov] + model.origin, model.radius_np[mov]


def views(cfg: dict, x: np.ndarray) -> dict:
    """Each view's grains (boolean masks on ``x``): ``bulk`` (at least drum.bulk_margin from either end; all
    in a periodic drum) and, closed, ``wall`` (centres within drum.view_depth of the front end, y = 0) and
    ``all`` (every grain, the ends' layers included: a bin's surface is then the highest grain along the
    whole axis, where the ends' friction raises it)."""
    if cfg["drum.ends"] == "periodic":
        return {"bulk": np.ones(len(x), bool)}
    y, m = x[:, 1], cfg["drum.bulk_margin"]
    return {"bulk": (y >= m) & (y <= cfg["drum.length"] - m), "wall": y < cfg["drum.view_depth"],
            "all": np.ones(len(x), bool)}


def snapshot(cfg: dict, x: np.ndarray, r: np.ndarray) -> dict:
    """One snapshot measured, each view's (surface profile as JSON lists, ``frames`` angle or None): grain
    centres ``x`` in the drum's frame (its axis along y through the origin) and radii ``r``."""
    bin_width = cfg["drum.bin"] * 2.0 * cfg["particles.radius"]
    out = {}
    for view, sel in views(cfg, x).items():
        centres, top = surface_profile(x[sel], r[sel], cfg["drum.radius"], bin_width)
        a = chord_angle(x[sel], r[sel], cfg["drum.radius"], bin_width, cfg["drum.chord_fraction"])[0]
        out[view] = ([centres.tolist(), [None if not np.isfinite(v) else float(v) for v in top]],
                     a if np.isfinite(a) else None)
    return out


def measure(cfg: dict, profiles: dict, chords: dict) -> dict:
    """The summary's angles from the snapshots' (``snapshot``) profiles and ``frames`` angles per view,
    drum.samples to a revolution: per view and estimator the revolutions' angles, their mean, standard
    deviation and 95 % half-width (``{view}_{estimator}_deg`` ...), and the headline (``dynamic_angle_deg``:
    the wall view where there is one, else the bulk's, by drum.estimator)."""
    k, revs = cfg["drum.samples"], cfg["drum.revolutions"]
    measured = {}  # view -> estimator -> (per-revolution angles, mean, sd, 95 % half-width)
    profs = {}  # view -> the snapshots' profiles as arrays
    for view in profiles:
        profs[view] = [(np.array(c), np.array([np.nan if v is None else v for v in z])) for c, z in profiles[view]]
        ch = np.array([np.nan if v is None else v for v in chords[view]], float)
        per = {"profile": [surface_angle(profs[view][i * k:(i + 1) * k])[0] for i in range(revs)],
               "frames": [float(np.nanmean(ch[i * k:(i + 1) * k])) if np.isfinite(ch[i * k:(i + 1) * k]).any()
                          else math.nan for i in range(revs)]}
        measured[view] = {est: (angles, *revolution_stats(angles)) for est, angles in per.items()}
    view = "wall" if "wall" in measured else "bulk"
    head = measured[view][cfg["drum.estimator"]]
    return {"dynamic_angle_deg": head[1], "dynamic_angle_sd": head[2], "dynamic_angle_ci95": head[3],
            "revolution_angles_deg": head[0], "view": view, "estimator": cfg["drum.estimator"],
            **{f"{v}_{est}_{q}": val for v, by in measured.items() for est, got in by.items()
               for q, val in zip(("revolutions_deg", "deg", "sd", "ci95"), got)},
            "surface_slope": surface_angle(profs["bulk"])[1]}


def simulate_run(cfg: dict, *, progress: bool = False, frame_cb=None, checkpoint=None, resume=None, threads: int = 1):
    """Turn the drum, sample, measure: (summary, solver, frame entries, last snapshot).  Resumable between
    snapshots (the loop's variables and the profiles so far are in each checkpoint)."""
    from rollsim.io.checkpoint import state_arrays
    from rollsim.progress import Progress
    from rollsim.scenes.blocks import frame_if_due, restore_run, steps_of

    solver, radii = build(cfg, threads)
    model, state = solver.model, solver.state
    dt = solver.dt
    period = 2.0 * math.pi / omega(cfg)
    total = (cfg["drum.start_up"] + cfg["drum.revolutions"]) * period
    start = cfg["drum.start_up"] * period
    frame_every = steps_of(cfg["output.frame_interval"], dt)
    names = list(views(cfg, np.zeros((0, 3))))
    loop = {"next_frame": 0, "entries": [], "profiles": {v: [] for v in names}, "chords": {v: [] for v in names},
            "sample": 0, "wall_time_s": 0.0, "particle_steps": 0}
    restore_run(solver, resume, loop)
    bar = Progress(enabled=bool(progress))
    bar.phase("turn", total, "s simulated", solver.time, bound=True)
    t0 = time.perf_counter()
    n_samples = cfg["drum.samples"] * cfg["drum.revolutions"]

    def wall():
        return loop["wall_time_s"] + time.perf_counter() - t0

    def run_to(step_target):
        while solver.steps_done < step_target:
            n = step_target - solver.steps_done
            if frame_every:
                n = min(n, max(1, loop["next_frame"] - solver.steps_done))
            solver.run(steps=n)
            loop["particle_steps"] += n * model.particle_count
            frame_if_due(solver, loop, frame_cb, frame_every)
            bar.update(solver.time, f"{loop['particle_steps'] / max(wall(), 1e-9) / 1e6:.2f} M particle-steps/s")

    if checkpoint is not None:
        checkpoint.start(solver.steps_done)
    while loop["sample"] < n_samples:
        t_sample = start + (loop["sample"] + 1) * period / cfg["drum.samples"]
        run_to(int(round(t_sample / dt)))
        x, r = section(model, state)
        for view, (profile, chord) in snapshot(cfg, x, r).items():
            loop["profiles"][view].append(profile)
            loop["chords"][view].append(chord)
        loop["sample"] += 1
        if checkpoint is not None and checkpoint.due(solver.steps_done, dt):
            checkpoint.write(solver.steps_done, state_arrays(state),
                             {"steps_done": solver.steps_done, "dt": dt, "loop": loop | {"wall_time_s": wall()},
                              "progress": f"snapshot {loop['sample']} of {n_samples}, t = {solver.time:.4g} s"})
    wall_s = wall()
    bar.close()
    om = omega(cfg)
    summary = {
        **measure(cfg, loop["profiles"], loop["chords"]),
        "rpm": cfg["drum.rpm"],
        "omega": om,
        "froude": om * om * cfg["drum.radius"] / 9.81,
        "n_particles": model.particle_count,
        "n_removed": int(state.removed.numpy()[0]),
        "sim_time": solver.time,
        "measured_from": start,
        "steps": solver.steps_done,
        "dt": dt,
        "dt_limit": solver.limit.dt,
        "dt_limit_mode": solver.limit.mode,
        "wall_time_s": wall_s,
        "particle_steps_per_s": loop["particle_steps"] / wall_s if wall_s > 0 else None,
    }
    return summary, solver, loop["entries"]


def simulate(cfg: dict, *, progress: bool = False, threads: int = 1):
    return simulate_run(cfg, progress=progress, threads=threads)[:2]


def cost(cfg: dict) -> float:
    """Particle-steps of a run (the sweep's ordering and ETA)."""
    revs = cfg["drum.start_up"] + cfg["drum.revolutions"]
    return grains(cfg) * revs * 60.0 / cfg["drum.rpm"] / (cfg["time.dt"] or 4e-5)


def resources(cfg: dict) -> dict:
    n = grains(cfg)
    fi = cfg["output.frame_interval"]
    revs = cfg["drum.start_up"] + cfg["drum.revolutions"]
    frames = 1 + (int(revs * 60.0 / cfg["drum.rpm"] / fi) + 1 if fi > 0 else 0)
    return {"memory_bytes": 2 * n * pp.CHECKPOINT_BYTES_PER_PARTICLE + 10_000_000,
            "disk_bytes": frames * n * pp.VTU_BYTES_PER_PARTICLE + 2 * n * pp.CHECKPOINT_BYTES_PER_PARTICLE + 1_000_000,
            "what": f"{n} particles, {frames} VTK frames", "drivers": "drum.fill / drum.radius / drum.length",
            "disk_drivers": "output.frame_interval (raise)"}


def render_section(path: Path, model, state, summary: dict, cfg: dict, title: str):
    """drum.png: the grains' x-z cross-section (coloured by speed), the drum and each view's surface in this
    snapshot (the ``frames`` line over its window)."""
    from rollsim.io.plots import _plt

    plt = _plt()
    x, r = section(model, state)
    v = np.linalg.norm(state.particle_v.numpy().astype(float)[is_moving(state.particle_flags.numpy())], axis=1)
    big_r = cfg["drum.radius"]
    fig, ax = plt.subplots(figsize=(6, 6))
    sc = ax.scatter(x[:, 0], x[:, 2], c=v, s=8, cmap="viridis")
    phi = np.linspace(0, 2 * math.pi, 200)
    ax.plot(big_r * np.cos(phi), big_r * np.sin(phi), "k-", lw=1)
    bin_width = cfg["drum.bin"] * 2 * cfg["particles.radius"]
    for (view, sel), style in zip(((v, s) for v, s in views(cfg, x).items() if v != "all"), ("r-", "m--")):
        angle, b, a, window = chord_angle(x[sel], r[sel], big_r, bin_width, cfg["drum.chord_fraction"])
        if np.isfinite(angle):
            xx = np.array(window)
            got = summary.get(f"{view}_{cfg['drum.estimator']}_deg")
            ax.plot(xx, a + b * xx, style, lw=2, label=f"{view} view: {angle:.1f} deg in this snapshot"
                    + (f", {got:.1f} deg over the run ({cfg['drum.estimator']})" if got is not None else ""))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"{title}\ndynamic angle {summary['dynamic_angle_deg']:.1f} +- {summary['dynamic_angle_ci95']:.1f} deg "
                 f"(95 %, {len(summary['revolution_angles_deg'])} revolutions), Fr {summary['froude']:.2g}")
    if ax.get_legend_handles_labels()[0]:  # a view too thin for a surface in this snapshot draws no line
        ax.legend(loc="upper right", fontsize=8)
    fig.colorbar(sc, ax=ax, label="speed [m/s]", shrink=0.7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(cfg: dict, out: Path, case: str | None = None, *, progress: bool = True, checkpoint=None, resume=None,
        extra=None, threads: int = 1) -> dict:
    """Simulate and write every output (VTK frames of the grains and the drum, drum.png); summary.json last."""
    from rollsim.engine.walls import mesh

    from rollsim.scenes.pile.report import run_with_wall_frames

    def drum_mesh(solver):
        m = solver.model
        pts, tri = mesh(m.walls, solver.time, cfg["drum.length"], m.origin)
        # the infinite drum drawn over its periodic slice: the mesh's rings at y = 0 and y = L
        pts[:, 1] = np.where(pts[:, 1] > m.origin[1], m.origin[1] + cfg["drum.length"], m.origin[1])
        return pts, tri

    return run_with_wall_frames(
        Path(out), "drum", cfg, NAME, case, simulate_run, drum_mesh,
        lambda solver, summary, title: render_section(Path(out) / "drum.png", solver.model, solver.state, summary,
                                                      cfg, title),
        progress=progress, checkpoint=checkpoint, resume=resume, extra=extra, threads=threads)


def report(summary: dict) -> str:
    return (f"dynamic angle {summary['dynamic_angle_deg']:.2f} +- {summary['dynamic_angle_ci95']:.2f} deg (95 %, "
            f"{len(summary['revolution_angles_deg'])} revolutions; sd {summary['dynamic_angle_sd']:.2f}) at "
            f"{summary['rpm']:g} rpm, Fr {summary['froude']:.3g}; {summary['n_particles']} spheres; "
            f"{summary['steps']} steps in {summary['wall_time_s']:.1f} s")


if __name__ == "__main__":  # python scenes/drum.py [--case C] [--set K=V] --out DIR: as rollsim run on this file
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
