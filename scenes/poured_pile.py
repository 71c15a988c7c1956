"""Poured pile: spheres poured from a small cylinder onto a base settle into a cone; its angle of repose.

Base: ``flat`` (an infinite plane z = 0; particles that roll beyond the domain are removed)
or ``rough`` (a hexagonal layer of fixed spheres of the mean radius on a disc of radius
``base.radius``, nothing below it: particles that fall over the rim are removed).

Pour: ``pour.count`` particles at ``pour.rate`` per second, inserted every ``pour.interval``
seconds as a batch at random non-overlapping places in a vertical cylinder of radius
``pour.radius`` and height ``pour.height`` on the pour axis, moving down at ``pour.speed``:
random sites of a fixed jittered lattice (``pour.sites=lattice``, the default; successive
batches then fall down the same columns) or uniform Monte Carlo sites (``random``, as LIGGGHTS
inserts; docs/pile-liggghts.md measures what the choice changes).
With ``pour.follow=true`` the cylinder's bottom is kept ``pour.gap`` above the pile top
(the highest settled particle near the axis, |v| < 0.05 m/s), a gentle pour; otherwise it
stays at ``pour.z``.  Then the pile settles until the kinetic energy per particle stays
below ``settle.ke`` for ``settle.hold`` seconds (or ``settle.max_time`` passes).

The host touches the device only between batches (insertion, frames, the settle check):
no per-step round trips, no per-particle Python.

Protocol (``protocol``): ``pour`` as above, or ``lifting-cylinder``, the laboratory's lifting (hollow)
cylinder test: the grains are poured as above into a tube of inner diameter ``cylinder.diameter``
standing on the base (a cylinder wall, ``kernels/walls.py``), settled, and the tube is lifted at
``cylinder.speed`` until its lower rim is 2 r_max above the fill's top; the material slumps into a cone
that settles and is measured as a poured pile is.  Or ``funnel``, the fixed-funnel poured cone (the
principle of ISO 4324 and ASTM C1444): the grains are fed at ``pour.rate`` into a conical funnel (half-angle
``funnel.angle``) whose outlet of diameter ``funnel.outlet`` is held ``funnel.height`` above the base; the
cone grows under it until its apex reaches the outlet (the settled top near the axis within r_max of it),
when the feed stops; what is in the funnel stays there, and the cone below the outlet is measured.

Run it:  rollsim run poured-pile --case rough --out out/pile

This module holds the scene's parameters, cases, checks, the resumable pour-and-settle loop and its
outputs; its parts are in ``scenes/pile/``: the set-up (base, contact law, domain, model), the insertion
and the measurement report, which other pile protocols share.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

import rollsim as rs
from rollsim.engine.flags import is_active, is_moving
from rollsim.params import Case, Param, exact
from rollsim.measure.repose import angle_of_repose
from rollsim.measure.settling import settle

from rollsim.scenes.pile.insertion import Pour, insertion_sites
from rollsim.scenes.pile.report import particle_point_data, report, write_profile  # noqa: F401 (report: the runner prints it)
from rollsim.scenes.pile.protocols import check_protocol, cone_top, funnel_outlet_z, lift_plan, lifting_summary
from rollsim.scenes.pile.setup import build, domain_top, grains_unused

NAME = "poured-pile"
DESCRIPTION = "spheres poured onto a flat or rough base: angle of repose vs rolling resistance"
ROLL_MODELS = tuple(m.value for m in rs.RollingModel)

PARAMS = [
    Param("particles.radius", 0.002, "m", "mean particle radius", lo=0, lo_open=True, hi=1.0),
    Param("particles.radius_spread", 0.0, "-", "radii uniform in r (1 +- spread): 0 monodisperse, 0.5 is 3:1",
          lo=0, hi=0.5),
    Param("particles.density", 2500.0, "kg/m^3", "particle density", lo=0, lo_open=True, hi=1e5),
    Param("contact.model", "linear", "-", "contact law: 'linear' (contact.kn, kt_over_kn) or 'hertz' "
          "(Hertz-Mindlin from material.youngs_modulus and material.poisson_ratio)", kind=str,
          choices=("linear", "hertz")),
    Param("material.youngs_modulus", 1e7, "Pa", "hertz: Young's modulus E of the grains and the base", lo=0,
          lo_open=True, hi=1e13),
    Param("material.poisson_ratio", 0.3, "-", "hertz: Poisson's ratio nu", lo=-1, lo_open=True, hi=0.5),
    Param("contact.kn", 1e4, "N/m", "normal stiffness", lo=0, lo_open=True, hi=1e12),
    Param("contact.kt_over_kn", 2.0 / 7.0, "-", "tangential / normal stiffness", lo=0, hi=10),
    Param("contact.restitution", 0.5, "-", "normal coefficient of restitution (linear: sets c_n per pair; hertz: Tsuji's damping)",
          lo=0.01, hi=1.0),
    Param("contact.restitution_mode", "tsuji", "-", "how contact.restitution sets the damping: 'tsuji' (the usual "
          "formula, as LIGGGHTS and EDEM: a contact clipped at zero force returns a little more, 0.55 for 0.5) or "
          "'exact' (the damping whose clipped impact returns contact.restitution: rollsim/engine/restitution.py)",
          kind=str, choices=("tsuji", "exact")),
    Param("contact.ct_over_cn", 0.0, "-", "tangential / normal damping coefficient", lo=0, hi=10),
    Param("contact.mu", 0.5, "-", "friction coefficient (particles, base and floor)", lo=0, hi=10),
    Param("rolling.model", "epsd", "-", "rolling-resistance model", kind=str, choices=ROLL_MODELS),
    Param("rolling.mu_r", 0.1, "-", "rolling coefficient (cdt, viscous, epsd); 0 switches rolling resistance off",
          lo=0, hi=1),
    Param("rolling.eta_r", 0.3, "-", "epsd: rolling damping ratio", lo=0, hi=100),
    Param("rolling.c_r", 0.0, "N m s/rad", "viscous, paper: rolling damping", lo=0, hi=1e9),
    Param("rolling.gamma", 0.0, "-", "paper: rolling stiffness coefficient", lo=0, hi=1e6),
    Param("rolling.zeta_r", 3.0, "-", "paper: rolling limit factor", lo=0, lo_open=True, allow_inf=True),
    Param("protocol", "pour", "-", "how the pile is made: 'pour' (poured onto the base) or 'lifting-cylinder' "
          "(poured into a tube of cylinder.diameter on the base, settled, the tube lifted at cylinder.speed: the "
          "material slumps into a cone) or 'funnel' (fed through a fixed funnel until the cone reaches its outlet)",
          kind=str, choices=("pour", "lifting-cylinder", "funnel")),
    Param("funnel.outlet", 0.04, "m", "funnel: outlet diameter", lo=0, lo_open=True, hi=100),
    Param("funnel.height", 0.03, "m", "funnel: height of the outlet above the base's top", lo=0, lo_open=True,
          hi=100),
    Param("funnel.angle", 30.0, "deg", "funnel: half-angle of its wall from the vertical axis", lo=5, hi=80),
    Param("funnel.length", 0.06, "m", "funnel: height of the funnel above its outlet", lo=0, lo_open=True, hi=100),
    Param("cylinder.diameter", 0.08, "m", "lifting-cylinder: inner diameter of the tube", lo=0, lo_open=True,
          hi=100),
    Param("cylinder.height", 0.2, "m", "lifting-cylinder: length of the tube (it must hold the pour)", lo=0,
          lo_open=True, hi=100),
    Param("cylinder.speed", 0.05, "m/s", "lifting-cylinder: lifting speed of the tube", lo=0, lo_open=True, hi=100),
    Param("cylinder.lift", 0.0, "m", "lifting-cylinder: how far the tube is lifted (0: until its rim is 2 r_max above "
          "the fill's top)", lo=0, hi=100),
    Param("base.kind", "rough", "-", "'flat' (plane z = 0) or 'rough' (fixed spheres on a disc)", kind=str,
          choices=("flat", "rough")),
    Param("base.radius", 0.05, "m", "rough: disc radius; flat: half-width of the domain", lo=0, lo_open=True, hi=100),
    Param("pour.count", 600, "-", "particles poured", kind=int, lo=1, hi=10_000_000),
    Param("pour.rate", 2000.0, "1/s", "particles inserted per second", lo=0, lo_open=True, hi=1e9),
    Param("pour.interval", 0.01, "s", "time between insertion batches", lo=0, lo_open=True, hi=10),
    Param("pour.radius", 0.015, "m", "radius of the insertion cylinder", lo=0, lo_open=True, hi=100),
    Param("pour.height", 0.02, "m", "height of the insertion cylinder", lo=0, lo_open=True, hi=100),
    Param("pour.follow", True, "-", "keep the cylinder's bottom pour.gap above the pile top", kind=bool),
    Param("pour.gap", 0.02, "m", "gap between pile top and cylinder bottom (pour.follow)", lo=0, hi=100),
    Param("pour.z", 0.10, "m", "bottom of the cylinder when pour.follow is false", lo=0, hi=100),
    Param("pour.speed", 0.3, "m/s", "initial downward speed of inserted particles", lo=0, hi=100),
    Param("pour.sites", "lattice", "-", "where a batch is placed in the cylinder: 'lattice' (random sites of a "
          "jittered lattice of pitch 2.05 r_max) or 'random' (uniform in the cylinder, overlap-checked Monte Carlo "
          "as LIGGGHTS insert/rate/region does)", kind=str, choices=("lattice", "random")),
    Param("settle.ke", 1e-10, "J", "settled when the kinetic energy per particle stays below this", lo=0,
          lo_open=True),
    Param("settle.hold", 0.05, "s", "for this long", lo=0, hi=100),
    Param("settle.max_time", 2.0, "s", "give up settling after this long (the summary says so)", lo=0, hi=1e4),
    Param("neighbours.skin", 0.6, "-", "Verlet skin of the neighbour lists, x the smallest radius: pairs closer than "
          "2 r_max + skin are listed, and the lists are rebuilt when a grain has moved skin / 2; larger means "
          "fewer rebuilds and longer rows, the same contacts: the result is bitwise the same for any skin "
          "(docs/bench/pile-skin.md measures the time)", lo=0, hi=10),
    Param("neighbours.sort_every", 1000, "steps", "re-sort the grains in memory in cell order every this many "
          "steps (rollsim/engine/reorder.py; LAMMPS' atom_modify sort): a pour stores them in the order they arrive, "
          "so a grain's neighbours lie far apart in memory; the same physics, the sums in another order "
          "(docs/bench/pile-order.md measures the time and the angles); 0: never", kind=int, lo=0, hi=10**9),
    Param("neighbours.partial", 0.25, "-", "a list rebuild rebuilds only the rows around the grains that moved more "
          "than this fraction of the skin since their rows were built (kernels/neighbours.py): the rows list what "
          "is within reach of those positions, so the contacts and the result are bitwise those of rebuilding "
          "every row (docs/bench/pile-partial.md measures the time); 0: every row at every rebuild", lo=0, hi=0.5),
    Param("sleep.speed", 0.0, "m/s", "a grain whose speed and spin x radius stay below this for sleep.time, "
          "in balance within half its weight, sleeps (held at rest, its resting contacts not evaluated) until its "
          "balance moves by its weight or a contact with an awake grain or a moving wall starts, opens or moves "
          "fast (kernels/sleep.py); 0: nothing sleeps.  Validated at 3e-3 (docs/bench/sleep.md, sleep on against "
          "off): no case shows equality in every quantity (the rough pile's angle and height do, its 2H/D moves by "
          "+0.25 deg), so no case sleeps by default", lo=0, hi=1),
    Param("sleep.time", 0.005, "s", "how long a grain must stay below sleep.speed to sleep", lo=0, hi=10),
    Param("time.dt", 1e-5, "s", "time step (auto: time.dt_fraction x the stability limit)", lo=0, lo_open=True,
          nullable=True),
    Param("time.dt_fraction", rs.engine.solver.DEFAULT_DT_FRACTION, "-", "fraction of the limit for an automatic dt",
          lo=0, lo_open=True, hi=1),
    Param("time.force_dt", False, "-", "accept a dt above the stability limit", kind=bool),
    Param("precision", "float64", "-", "floating-point precision of the kernels", kind=str,
          choices=("float32", "float64")),
    Param("seed", 1, "-", "random seed (radii and insertion positions)", kind=int, lo=0, hi=2**63 - 1),
    Param("output.frame_interval", 0.05, "s", "simulated time between VTK frames (0: final state only)", lo=0),
    Param("output.render", True, "-", "render pile.png off-screen with PyVista", kind=bool),
]

from rollsim.scenes.pile.cases import CASES  # noqa: E402 (the named cases, after the parameters they set)


# what a sweep tabulates (sweep.csv; the plots' quantity, its scatter and short name) and averages over seeds
RESULTS = (["angle_of_repose_deg", "sector_std_deg", "height_diameter_angle_deg", "silhouette_angle_deg", "pile_height",
            "pile_base_radius", "footprint_radius", "n_in_pile", "n_removed", "settled", "sim_time", "steps"],
           ("angle_of_repose_deg", "sector_std_deg", "angle"))
AGGREGATES = [("angle_of_repose_deg", "angle"), ("pile_height", "pile_height"), ("pile_base_radius", "pile_base_radius"),
              ("n_in_pile", "n_in_pile"), ("height_diameter_angle_deg", "angle_2h_d"),
              ("silhouette_angle_deg", "angle_silhouette"), ("footprint_radius", "footprint_radius")]

def check(cfg: dict):
    """Rules between parameters (each parameter's own range is checked by its declaration): the pour
    must be able to place its particles inside the domain, and the frames must stay countable.
    (settle.hold > settle.max_time is allowed: a fixed-duration run reported as not settled.)"""
    from rollsim.errors import ConfigError

    rmax = cfg["particles.radius"] * (1.0 + cfg["particles.radius_spread"])
    sites = insertion_sites(cfg)
    if sites == 0:
        raise ConfigError("pour.radius", cfg["pour.radius"], f"an insertion cylinder that holds a particle of radius "
                          f"{exact(rmax)} m (pour.radius >= {exact(rmax)} m and pour.height >= {exact(2 * rmax)} m)")
    per_batch = cfg["pour.rate"] * cfg["pour.interval"]
    if per_batch > sites:
        raise ConfigError("pour.rate", cfg["pour.rate"], f"<= {exact(sites / cfg['pour.interval'])} 1/s: a batch "
                          f"(pour.rate x pour.interval = {per_batch:.4g} particles) must fit the {sites} places "
                          f"of the insertion cylinder (or enlarge pour.radius / pour.height)")
    if cfg["base.kind"] == "flat" and cfg["pour.radius"] + rmax > cfg["base.radius"]:
        raise ConfigError("pour.radius", cfg["pour.radius"], f"< base.radius - r_max = "
                          f"{exact(cfg['base.radius'] - rmax)} m (the cylinder must lie inside the domain)")
    if cfg["base.kind"] == "rough" and cfg["base.radius"] < 2 * cfg["particles.radius"]:
        raise ConfigError("base.radius", cfg["base.radius"], f">= 2 x particles.radius = "
                          f"{exact(2 * cfg['particles.radius'])} m (room for one base sphere)")
    check_protocol(cfg, rmax)
    fi = cfg["output.frame_interval"]
    if fi > 0:
        frames = (cfg["pour.count"] / cfg["pour.rate"] + cfg["settle.max_time"]) / fi
        if frames > 100_000:
            raise ConfigError("output.frame_interval", fi, f">= {exact((frames * fi) / 100_000)} s (at most 100000 "
                              f"frames; this run would write {frames:.0f})")


def unused(cfg: dict) -> dict:
    """The settings this configuration does not read, key -> why (``params.refuse_unused`` refuses them when
    chosen): the grains' law's (``setup.grains_unused``) and the other protocols'."""
    out = grains_unused(cfg)
    protocol = cfg["protocol"]
    for prefix, own in (("cylinder.", "lifting-cylinder"), ("funnel.", "funnel")):
        if protocol != own:
            for k in cfg:
                if k.startswith(prefix):
                    out[k] = f"protocol = {protocol} (it is a {own} setting: set protocol={own})"
    return out


def particle_count(cfg: dict) -> int:
    """Poured particles plus the fixed base spheres (a hexagonal layer: 2 / (sqrt(3) d^2) per area)."""
    n = cfg["pour.count"]
    if cfg["base.kind"] == "rough":
        r0, rb = cfg["particles.radius"], cfg["base.radius"]
        n += int(math.pi * max(rb - r0, 0.0) ** 2 * 2.0 / (math.sqrt(3.0) * (2 * r0) ** 2) * 1.1) + 7
    return n


def cost(cfg: dict) -> float:
    """Estimated particle-steps of a run (the sweep's ordering and ETA): the pour at half its particles on
    average plus the base, then about 0.6 s of settling with all of them (measured on the rough pile:
    0.5-0.6 s at 600 and 4000 spheres)."""
    dt = cfg["time.dt"] or 1e-5
    n_base = particle_count(cfg) - cfg["pour.count"]
    pour = cfg["pour.count"] / cfg["pour.rate"]
    settle = min(0.6, cfg["settle.max_time"])
    return (pour * (n_base + cfg["pour.count"] / 2) + settle * (n_base + cfg["pour.count"])) / dt


VTU_BYTES_PER_PARTICLE = 160  # measured 73 B per particle (a 172-particle final.vtu, zlib + base64): 2x margin
CHECKPOINT_BYTES_PER_PARTICLE = 1400  # a checkpoint measured 950 B per particle (epsd, float64): 1.5x margin


def resources(cfg: dict) -> dict:
    """Memory and disk this configuration needs (estimates, before anything is built: the particle
    arrays on the device and their host copies; ModelBuilder.finalize checks the exact device size)."""
    n = particle_count(cfg)
    rmax = cfg["particles.radius"] * (1.0 + cfg["particles.radius_spread"])
    side = 2 * cfg["base.radius"] + 8 * cfg["particles.radius"]
    box_cells = (side / (2 * rmax)) ** 2 * max(1.0, (domain_top(cfg) + 0.02) / (2 * rmax))
    cells = min(box_cells, 2 ** math.ceil(math.log2(max(2 * n, 64))))  # a large box gets a hashed table (~2 N)
    fi = cfg["output.frame_interval"]
    frames = 1 + (int((cfg["pour.count"] / cfg["pour.rate"] + cfg["settle.max_time"]) / fi) + 1 if fi > 0 else 0)
    disk = frames * n * VTU_BYTES_PER_PARTICLE + 2 * n * CHECKPOINT_BYTES_PER_PARTICLE + 1_000_000
    return {"memory_bytes": 2 * n * CHECKPOINT_BYTES_PER_PARTICLE + 20 * cells, "disk_bytes": disk,
            "what": f"{n} particles, {cells:.3g} cells, {frames} VTK frames",
            "drivers": "pour.count / base.radius / particles.radius",
            "disk_drivers": "output.frame_interval (raise) / pour.count (lower)"}


def simulate(cfg: dict, *, progress: bool = False, threads: int = 1):
    """Pour, settle, measure (no output files): (summary, angle report, solver)."""
    return simulate_run(cfg, progress=progress, threads=threads)[:3]


def simulate_run(cfg: dict, *, progress: bool = False, frame_cb=None, checkpoint=None, resume=None, threads: int = 1):
    """Pour, settle, measure.  frame_cb(solver, entries) writes the next frame (entries: the (time, file
    name) of those written so far) and returns its entry; it is called every output.frame_interval.  Returns (summary, angle report, solver, frame entries).

    The loop is resumable: between insertion batches (pour) or settle checks its whole state is the
    solver's state plus the variables in ``loop`` and ``Pour`` (with the random generator's state);
    ``checkpoint`` (a ``rollsim.checkpoint.Checkpointer``) saves them when due, ``resume`` = (arrays,
    meta) of such a checkpoint restores them, and the run continues with exactly the same launches."""
    from rollsim.io.checkpoint import state_arrays
    from rollsim.scenes.blocks import frame_if_due, restore_run, steps_of

    solver, first, n_base, radii, rng = build(cfg, threads)
    model, state = solver.model, solver.state
    z_base = 0.0 if cfg["base.kind"] == "flat" else 2.0 * cfg["particles.radius"]
    pour = Pour(cfg, solver, first, radii, rng, z_base)
    dt = solver.dt
    batch = max(1, int(round(cfg["pour.interval"] / dt)))
    frame_every = steps_of(cfg["output.frame_interval"], dt)
    hold_steps = max(1, int(round(cfg["settle.hold"] / dt)))
    check = max(1, min(batch, hold_steps))
    n = len(radii)
    # every variable of the loop below (saved in a checkpoint)
    loop = {"phase": "start", "particle_steps": 0, "next_frame": 0, "pour_guard": 0, "pour_end": None,
            "calm_for": 0, "settled": False, "ke_per": math.nan, "wall_time_s": 0.0, "entries": [],
            "lift": None, "fill": None}  # lifting-cylinder: the lift's window and top; the fill's settling
    lifting = cfg["protocol"] == "lifting-cylinder"
    funnel = cfg["protocol"] == "funnel"
    z_outlet = funnel_outlet_z(cfg) if funnel else math.inf


    tube = model.wall_count - 1 if lifting else None

    def lift_tube(lift):
        solver.set_wall_motion(tube, velocity=(0.0, 0.0, cfg["cylinder.speed"]), window=(lift["start"], lift["end"]))

    meta = restore_run(solver, resume, loop)
    if meta is not None:
        pour.restore(meta["pour"])
        if loop["lift"] is not None:  # the tube's motion, as it was set (a closed form of t: the same place)
            lift_tube(loop["lift"])
    from rollsim.progress import Progress

    bar = Progress(enabled=bool(progress))
    t0 = time.perf_counter()

    def wall():
        return loop["wall_time_s"] + time.perf_counter() - t0

    def moving_count():
        f = state.particle_flags.numpy()
        return int(np.count_nonzero(is_active(f)) - n_base)

    def advance(steps):
        active = moving_count()
        solver.run(steps=steps)
        loop["particle_steps"] += active * steps
        ts = loop.setdefault("thread_steps", {})  # threads -> steps run on them (a resume may change --threads)
        ts[str(solver.threads)] = ts.get(str(solver.threads), 0) + steps
        frame_if_due(solver, loop, frame_cb, frame_every)
        rate = f"{loop['particle_steps'] / max(wall(), 1e-9) / 1e6:.2f} M particle-steps/s"
        if loop["phase"] in ("start", "pour"):
            bar.update(pour.inserted, rate)
        else:  # the time simulated since the phase began
            since = {"settle": loop["pour_end"]} | ({"lift": loop["lift"]["start"], "slump": loop["lift"]["end"]}
                                                   if loop["lift"] else {})
            bar.update(solver.time - since[loop["phase"]], rate)

    def maybe_checkpoint():
        if checkpoint is None or not checkpoint.due(solver.steps_done, dt):
            return
        info = {"steps_done": solver.steps_done, "dt": dt,
                "loop": loop | {"wall_time_s": wall()},
                "pour": pour.snapshot(),
                "progress": f"{loop['phase']}: {pour.inserted} of {n} inserted, t = {solver.time:.4g} s simulated"}
        checkpoint.write(solver.steps_done, state_arrays(state), info)

    if checkpoint is not None:
        checkpoint.start(solver.steps_done)
    if loop["phase"] == "start":
        pour.insert(cfg["pour.interval"])
        loop["phase"] = "pour"
    if loop["phase"] == "pour":
        bar.phase("pour", n, "particles", pour.inserted)
    while loop["phase"] == "pour" and pour.inserted < n:
        advance(batch)
        if funnel and cone_top(cfg, state, model, z_outlet) >= z_outlet - float(model.radius_np.max()):
            loop["feed_stopped"] = True  # the cone has reached the outlet: the feed stops
            break
        before = pour.inserted
        pour.insert(batch * dt)
        loop["pour_guard"] = 0 if pour.inserted > before else loop["pour_guard"] + 1
        if loop["pour_guard"] > 1000:
            raise rs.SimulationError("the insertion cylinder stays full: lower pour.rate or raise pour.speed")
        maybe_checkpoint()
    if loop["phase"] == "pour":
        loop["phase"] = "settle"
        loop["pour_end"] = solver.time
        loop["pour_wall_s"] = wall()  # the pour's share of the wall time (the rest: settling, lifting)
    # settle: kinetic energy per moving particle below the threshold for settle.hold seconds (rollsim/measure/settling.py)
    bar.phase("settle", cfg["settle.max_time"], "s simulated", solver.time - loop["pour_end"], bound=True)
    if loop["phase"] == "settle":
        settle(solver, loop, advance, start=loop["pour_end"], ke=cfg["settle.ke"], hold_steps=hold_steps, check=check,
               max_time=cfg["settle.max_time"], between=maybe_checkpoint)
        if lifting:  # the fill has settled in the tube: lift it until its rim clears the fill's top
            loop["fill"], loop["lift"] = lift_plan(cfg, solver, loop, z_base)
            lift_tube(loop["lift"])
            loop.update(phase="lift", calm_for=0, settled=False)
    if loop["phase"] == "lift":
        bar.phase("lift", loop["lift"]["end"] - loop["lift"]["start"], "s simulated", solver.time - loop["lift"]["start"],
                  bound=True)
        while solver.time < loop["lift"]["end"]:
            advance(max(1, min(check, int(math.ceil((loop["lift"]["end"] - solver.time) / dt)))))
            maybe_checkpoint()
        loop["phase"] = "slump"
    if loop["phase"] == "slump":  # the cone left behind settles as a poured pile does
        bar.phase("settle", cfg["settle.max_time"], "s simulated", solver.time - loop["lift"]["end"], bound=True)
        settle(solver, loop, advance, start=loop["lift"]["end"], ke=cfg["settle.ke"], hold_steps=hold_steps,
               check=check, max_time=cfg["settle.max_time"], between=maybe_checkpoint)
    loop["phase"] = "done"
    wall_s = wall()
    bar.close()
    flags = state.particle_flags.numpy()
    x = state.particle_x.numpy().astype(float)
    moving = is_moving(flags)
    in_funnel = moving & (x[:, 2] - model.radius_np > z_outlet - 1e-12)  # what the funnel holds is not the cone
    moving = moving & ~in_funnel
    rep = angle_of_repose(x[moving], model.radius_np[moving], z0=z_base)
    counts = state.contact_count.numpy()
    summary = rep.as_dict() | {
        "n_inserted": pour.inserted,
        "n_in_pile": int(moving.sum()),
        "n_removed": int(state.removed.numpy()[0]),
        "n_base_particles": n_base,
        "pour_batches_clamped": pour.clamped,
        "pour_time": loop["pour_end"],
        "sim_time": solver.time,
        "steps": solver.steps_done,
        "dt": dt,
        "dt_limit": solver.limit.dt,
        "dt_limit_mode": solver.limit.mode,
        "settled": loop["settled"],
        "final_ke_per_particle": loop["ke_per"],
        "wall_time_s": wall_s,
        "pour_wall_s": loop.get("pour_wall_s"),
        "particle_steps_per_s": loop["particle_steps"] / wall_s if wall_s > 0 else None,
        "thread_steps": dict(loop.get("thread_steps", {})),  # threads of the step -> steps run on them
        "mean_contacts_per_particle": float(counts[moving].mean()) if moving.any() else 0.0,
        "list_rebuilds": solver.rebuilds,  # the neighbour lists' rebuilds (the skin's cost: bench/pile_skin.py)
        # with partial rebuilds: the rows rebuilt in all and the rebuilds that were partial (bench/pile_partial.py)
        **{f"list_{k}": v for k, v in solver.rebuild_stats().items()},
        "device_bytes_per_particle": model.bytes_per_particle(state, cells=True),  # as it ended
        # what the memory is made of: entries per row and places per cell slot as the run ended
        "contact_slots": int(state.contact_id.shape[1]), "row_widenings": solver.row_widenings,
        "cell_slots": int(state.cell_particles.shape[0]), "cell_places": int(state.cell_particles.shape[1]),
        "cell_widenings": solver.cell_widenings,
        "contact_law": {"precision": solver.law.precision, "tangential": solver.law.tangential,
                        "rolling": list(solver.law.rolling)},
        "protocol": cfg["protocol"],
    }
    if funnel:
        summary |= {"feed_stopped": bool(loop.get("feed_stopped", False)), "n_in_funnel": int(in_funnel.sum()),
                    "outlet_height": z_outlet - z_base}
    if lifting:
        summary |= lifting_summary(cfg, loop, summary)
    return summary, rep, solver, loop["entries"]


def run(cfg: dict, out: Path, case: str | None = None, *, progress: bool = True, checkpoint=None, resume=None,
        extra=None, threads: int = 1) -> dict:
    """Simulate and write every output; summary.json last (extra: provenance etc., merged into it);
    ``threads``: CPU threads of the step (the result is bitwise the same)."""
    from rollsim.io.output import write_json, write_pvd, write_vtu, write_wall_frame

    out = Path(out)

    def walls_frame(solver, name, entries):
        """The walls beside the grains (the lifting cylinder's tube): ``walls_K.vtu`` with each
        ``pile_K.vtu``, and walls.pvd over them (the entries, from the grains' frames, survive a resume)."""
        from rollsim.engine.walls import mesh

        m = solver.model
        if not m.law.shaped_walls:
            return
        write_wall_frame(out, name, *mesh(m.walls, solver.time, cfg["base.radius"], m.origin), solver.time, entries,
                         "pile_")

    def frame(solver, entries):
        pts, pd = particle_point_data(solver.model, solver.state)
        name = f"frames/pile_{len(entries):05d}.vtu"
        write_vtu(out / name, pts, pd)
        write_pvd(out / "pile.pvd", [*entries, (solver.time, name)])  # an interrupted run's frames open too
        walls_frame(solver, f"frames/walls_{len(entries):05d}.vtu", entries)
        return solver.time, name

    summary, rep, solver, entries = simulate_run(cfg, progress=progress, frame_cb=frame, checkpoint=checkpoint,
                                             resume=resume, threads=threads)
    pts, pd = particle_point_data(solver.model, solver.state)
    write_vtu(out / "final.vtu", pts, pd)
    write_pvd(out / "pile.pvd", [*entries, (solver.time, "final.vtu")])
    walls_frame(solver, "walls.vtu", entries)
    write_profile(out, rep, f"{NAME} {case or ''}")
    if cfg["output.render"]:
        from rollsim.io.render import render_pile

        render_pile(out / "final.vtu", out / "pile.png", color_by="height", title=f"{NAME} {case or ''}: "
                    f"angle {summary['angle_of_repose_deg']:.1f} deg, height {summary['pile_height'] * 1e3:.1f} mm")
    if checkpoint is not None:
        extra = (extra or {}) | {"checkpoints": checkpoint.report(summary["wall_time_s"])}
    write_json(out / "summary.json", summary | {"scene": NAME, "case": case, "config": cfg} | (extra or {}))
    return summary | {"case": case}




if __name__ == "__main__":  # python scenes/poured_pile.py [--case C] [--set K=V] --out DIR: as rollsim run on this file
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
