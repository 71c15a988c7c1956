"""The step loop: a short list of launcher calls, replayed from a captured graph.

    step():  [list rebuild, on a flagged step]  ->  contact forces with the integration and the domain
             wrap/removal fused in (``kernels/step.py``: one kernel, or two passes on CUDA)  ->
             bookkeeping (step counter, rebuild flags, monitors)

With several CPU threads the chunks run on ``threads.ThreadDriver`` instead (the same bits).

``run()`` captures a few steps once with ``wp.ScopedCapture`` and replays them
(``GRAPH_STEPS``): measured on the ball scene, a step costs ~300 us when launched from Python
(argument packing of four launches) and ~2.5 us when replayed.  Capturing costs
as much as launching, so the graphs are short and kept; a chunk (250 steps) replays them.
There is no host round trip inside a chunk.  Between chunks the host
only advances the progress bar, checks the flags (contact-slot or cell overflow, the
integrator's blow-up guard) and keeps a device-side copy of the state at the chunk's
start, so that a blow-up is reported with the last good state (at most one chunk old).

Energy guard (off where walls move, or where gravity has a component along a periodic axis: both do
work): within one ``run()`` call nothing adds energy (the scene inserts particles between calls), so from the end of its first chunk on the mechanical energy E = kinetic + potential (-m g.x) + elastic
(contact springs) can only fall, up to the symplectic integrator's bounded fluctuation.
After every chunk, E(now) - E(chunk start) > ENERGY_GROWTH x (kinetic + elastic at the
chunk start) + 1e-9 |E| stops the run: an unstable step pumping energy into bounces is
caught even when no value is yet non-finite or fast.

Set-up checks (before any kernel runs): dt against the stability limit of the stiffest
mode (``timestep.py``), the initial speeds (|v| dt <= ``MAX_INITIAL_STEP`` R: a faster
particle could cross much of a contact in one step) and the initial overlaps (at most
``max_initial_overlap`` of the smaller radius: a heavier overlap stores an energy
k d^2 / 2 that would explode the pack; the error gives the count and the worst pair).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import warp as wp

from ..errors import ConfigError, SimulationError
from .flags import is_moving
from ..kernels.integrate import FAULT_NONFINITE, FAULT_SPEED, MAX_STEP_OVER_RADIUS, motion
from ..kernels.monitor import advance_step
from ..kernels.neighbours import (clear_cells, end_step, launch_rebuild, launch_remove_outside, make_grid_kernels,
                                 mark_deferred, request_rebuild)
from ..kernels.primitives import FAULT_OVERLAP, MAX_OVERLAP
from ..kernels.step import Way, launch_step, step_kernels
from .model import State, estimate_bytes
from .threads import MIN_PARTICLES_PER_THREAD, ThreadDriver
from .timestep import StabilityLimit, stability_limit

DEFAULT_DT_FRACTION = 0.05  # default dt = 1/20 of the stability limit (t_c/dt ~ 60 for the paper ball)
MAX_INITIAL_STEP = 0.1  # refuse initial speeds with |v| dt > 0.1 R (unless force_dt)
MAX_INITIAL_OVERLAP = 0.1  # refuse initial overlaps deeper than 10 % of the smaller radius
ENERGY_GROWTH = 1.0  # stop when E rises over a chunk by more than this x (kinetic + elastic) at its start


class Solver:
    """Integrates ``state`` of ``model`` with a fixed time step.

    dt           [s] time step; None: ``dt_fraction`` x the stability limit
    dt_fraction  fraction of the limit used when dt is None (0 < f <= 1)
    gravity      [m/s^2] vector
    force_dt     accept a dt above the stability limit, or initial speeds above MAX_INITIAL_STEP R / dt
                 (at your own risk: the blow-up guard still stops a run that explodes)
    graph        replay captured graphs (False: launch every kernel from Python)
    max_initial_overlap  largest initial overlap accepted, as a fraction of the smaller radius
    keep_last_good       keep a device copy of the state at each chunk's start (reported on a blow-up)
    guards       False switches the blow-up guards off (speed, overlap, energy: for tests of the search
                 on deliberately overlapping clouds)
    threads      CPU threads (default 1) of the one-kernel pair step (``rollsim/engine/threads.py``): bitwise the
                 one thread's result (``tests/test_threads.py``).  CPU device, particle pairs only
                 (without pairs, or with ``two_pass``, one thread); at most one thread per
                 ``MIN_PARTICLES_PER_THREAD`` particles (``self.threads`` is the number used).
    two_pass     run the two-pass step (CUDA's: full rows, per-entry results) on the CPU as well; the
                 same bits as the one-kernel step (a check of the CUDA path where there is no GPU)
    impact_speed [m/s] the fastest approach a Hertz-Mindlin contact must be stable at (its stiffness grows
                 with the overlap; ``timestep.py``); None: the fastest initial particle or a fall through
                 the domain's height
    sort_every   re-sort the particles in storage in cell order for memory locality at every multiple of this
                 many steps (a chunk ends there: the same steps however ``run`` is called; ``reorder.py``; LAMMPS'
                 ``atom_modify sort``); 0: never (particle pairs only; not with a particle monitor, which
                 follows a slot)
    partial_rebuild  a list rebuild rebuilds only the rows around the particles that moved more than this
                 fraction of the skin since their rows were built (0 <= f <= 0.5; ``kernels/neighbours.py``):
                 every row lists what is within reach of the reference positions, so the contacts, and the
                 bits, are those of rebuilding every row; 0: every row at every rebuild (the two-pass step
                 always rebuilds every row)
    """

    MIN_PARTICLES_PER_THREAD = MIN_PARTICLES_PER_THREAD  # ``rollsim/engine/threads.py``

    def __init__(self, model, state, *, dt: float | None = None, dt_fraction: float = DEFAULT_DT_FRACTION,
                 gravity=(0.0, 0.0, -9.81), force_dt: bool = False, graph: bool = True,
                 max_initial_overlap: float = MAX_INITIAL_OVERLAP, keep_last_good: bool = True,
                 guards: bool = True, threads: int = 1, two_pass: bool = False, impact_speed: float | None = None,
                 sort_every: int = 0, partial_rebuild: float = 0.0):
        self.model = model
        self.state = state
        self.law = model.law
        self.limit: StabilityLimit = stability_limit(model, impact_speed, state)
        if not (0 < dt_fraction <= 1):
            raise ConfigError("dt_fraction", dt_fraction, "0 < dt_fraction <= 1")
        auto_dt = dt is None
        if dt is None:
            dt = dt_fraction * self.limit.dt
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", dt, "a finite time step > 0 s")
        dt = self._exact_restitution(dt, dt_fraction if auto_dt else None, impact_speed)
        if dt > self.limit.dt and not force_dt:
            raise ConfigError("dt", dt, f"<= {self.limit.dt!r} s, the stability limit of the "
                              f"{self.limit.mode} mode (force it with Solver(force_dt=True); from the command line "
                              f"--set time.force_dt=true)")
        self.dt = float(dt)
        self.force_dt = force_dt
        self.check_initial_state(max_initial_overlap)
        self.keep_last_good = keep_last_good
        self._good = None
        # moving walls do work on the particles, so a rise of the mechanical energy is no sign of a blow-up
        # there; the speed, overlap and finiteness guards stay
        self.energy_guard = guards and not self.law.moving_walls
        self.max_overlap = MAX_OVERLAP if guards else math.inf  # the overlap guard, x the smaller radius
        self.max_step = MAX_STEP_OVER_RADIUS if guards else math.inf  # the speed guard, |v| dt / R
        g = np.asarray(gravity, dtype=float)
        self.gravity = model.vec3(*g.tolist())
        self.gravity_np = g
        # gravity along a periodic axis (a chute: gravity tilted, the flow wrapping round) does work without
        # bound, and -m g.x jumps by m g L at each wrap: the energy guard would call the steady flow a blow-up
        if any(per and g[k] != 0.0 for k, per in enumerate(self.law.periodic)):
            self.energy_guard = False
        self.monitors = []
        self.use_graph = graph
        self.steps_done = 0
        self.wall_time = 0.0
        self._graphs = {}  # (steps, outputs on the last) -> captured graph (kept across run() calls)
        self.row_widenings = 0  # times the rows were widened (automatic row length)
        self.cell_widenings = 0  # times the cell slots were given more places (estimated places)
        if not (isinstance(threads, int) and threads >= 1):
            raise ConfigError("threads", threads, "an integer >= 1")
        if not (isinstance(sort_every, int) and not isinstance(sort_every, bool) and sort_every >= 0):
            raise ConfigError("sort_every", sort_every, "an integer >= 0 (steps; 0: never)")
        self.sort_every = sort_every if self.law.pairs else 0
        self.sorts = 0  # re-sorts that moved particles
        if self.sort_every:
            from .reorder import allocate

            allocate(state)
        # one CPU thread runs the pair step as one kernel in index order, CPU threads its threaded form (the
        # same bits); CUDA (or ``two_pass``) the two passes (the same bits); walls only: one kernel
        cpu = wp.get_device(model.device).is_cpu
        if not self.law.pairs:
            self.way = Way.WALLS
        elif cpu and not two_pass:
            self.way = Way.ONE_KERNEL
        else:
            self.way = Way.TWO_PASS
        if not self.way.owner_rows:
            threads = 1  # CUDA runs every particle in parallel already
        self.threads = max(1, min(threads, model.particle_count // max(1, self.MIN_PARTICLES_PER_THREAD)))
        if self.threads > 1:
            self.way = Way.THREADS
        state.allocate_step_arrays(self.law, self.way.owner_rows, self.threads)
        if not (isinstance(partial_rebuild, (int, float)) and not isinstance(partial_rebuild, bool)
                and 0.0 <= partial_rebuild <= 0.5):
            raise ConfigError("partial_rebuild", partial_rebuild, "0 <= partial_rebuild <= 0.5 (a fraction of the skin)")
        # the two-pass step's full rows carry mirror links into other rows: those are rebuilt all at once
        self.partial_rebuild = float(partial_rebuild) if self.law.pairs and self.way.owner_rows else 0.0
        if self.partial_rebuild and state.moved.shape[0] != model.particle_count:
            state.allocate_partial(model.particle_count)
        self._fit_rows()
        # the rebuild launches behind a conditional (``wp.capture_if``) on the CPU, where reading the
        # flag costs no transfer; on CUDA they are launched every step and return at once unless flagged
        self._gate_rebuild = self.law.pairs and cpu
        self._driver = None  # the thread driver (``threads > 1``), made on the first run
        self._preload()

    def _exact_restitution(self, dt: float, dt_fraction: float | None, impact_speed) -> float:
        """Set the ``exact`` pairs' damping for this time step (``timestep.at_step``: the damping whose
        impact under this very step returns the restitution asked for), before anything runs; the damping moves
        the stability limit and, with an automatic step, the step: a few rounds to their fixed point.  Returns
        the step."""
        from .builder import pair_params_array
        from .timestep import at_step

        m = self.model
        original = m.contacts
        for _ in range(6):
            tables = at_step(dataclasses.replace(m, contacts=original), dt, self.limit)
            if tables is None:
                return dt
            m.contacts = tables[0]  # the particle pairs' (the walls' rows: tables[1])
            m.pair_params = pair_params_array(m.law.float_type, m.materials, tables[0], m.device, tables[1])
            self.limit = stability_limit(m, impact_speed, self.state)
            new = dt if dt_fraction is None else dt_fraction * self.limit.dt
            if new == dt:
                break
            dt = new
        return dt

    def _fit_rows(self):
        """Rows of the kind this solver's step reads (``run`` rebuilds them at its start): owner rows for
        the one-kernel step (each pair only in the row that evaluates it: about half a Verlet row, half
        the row memory streamed per step), full Verlet rows with mirror links for the two-pass step.
        With automatic row length K is set to the longest such row at the current positions +
        ``ROW_MARGIN`` (owner rows: after compacting the rows held, so that their history stays).  The
        kind is noted on the state (``row_kind``; ``checkpoint.restore_state`` clears it)."""
        st, m = self.state, self.model
        kind = "owner" if self.way.owner_rows else "full"
        if not self.law.pairs or getattr(st, "row_kind", None) == kind:
            return
        longest = st.keep_owner_entries() if self.way.owner_rows else 0
        if m.auto_slots:
            from .pairs import verlet_row_fill
            from .model import ROW_MARGIN

            flags = st.particle_flags.numpy()
            fill = verlet_row_fill(st.particle_x.numpy(), m.radius_np, flags, m.walls, m.skin, m.grid,
                                   self.law.periodic, owner_rows=self.way.owner_rows)
            k = max(fill + ROW_MARGIN, longest, 1)
            if k != st.contact_id.shape[1] and (self.way.owner_rows or k > st.contact_id.shape[1]):
                st.resize_rows(k)
                self._graphs.clear()
                self._good = None  # the last-good copy is of the old rows' shape
        st.row_kind = kind

    def _preload(self):
        """Compile/load every kernel of this law now, so run() times only the simulation."""
        from ..kernels.particles import make_energy_kernel

        kernels = [*step_kernels(self.law, self.way), advance_step]
        if self.energy_guard:
            kernels.append(make_energy_kernel(self.law))
        if self.law.pairs:  # the neighbour search only where particles can meet
            kernels += [clear_cells, end_step, request_rebuild, mark_deferred, *make_grid_kernels(self.law)]
        for k in kernels:
            wp.load_module(k.module, device=self.model.device)

    @property
    def time(self) -> float:
        return self.steps_done * self.dt

    def add_monitor(self, monitor):
        from ..kernels.monitor import make_monitor_kernel

        if self.sort_every:
            raise ConfigError("sort_every", self.sort_every, "0 with a particle monitor (it follows a slot, and "
                              "sorting moves the particles between slots)")
        wp.load_module(make_monitor_kernel(self.law).module, device=self.model.device)
        grid = self.model.grid
        if grid.auto_capacity and self.state.cell_particles.shape[1] < grid.capacity_bound:
            # a monitored chunk cannot be rerun, so the cell slots cannot widen on demand: the bound at once
            self.state.resize_cells(grid.capacity_bound)
        self.monitors.append(monitor)
        self._graphs.clear()  # captured graphs do not include the new monitor
        return monitor

    def step(self, outputs: bool = True):
        """One time step: the list rebuild (with particle pairs, when flagged), forces with the
        integration and the domain wrap/removal, bookkeeping (launches only, no host sync).
        ``outputs`` False: the step writes no outputs (force, torque, contact count, elastic energy) and
        computes no elastic energy (``run`` asks for them on the last step of each chunk only, after
        which the energy guard, the scene and the writers read them)."""
        if self.law.pairs:
            if self._gate_rebuild:  # CPU: the rebuild launches only on a flagged step (rebuild[0])
                wp.capture_if(self.state.rebuild, on_true=lambda: launch_rebuild(
                    self.law, self.model, self.state, owned_only=self.way.owner_rows, partial=self.partial_rebuild))
            else:  # each returns at once on an unflagged step
                launch_rebuild(self.law, self.model, self.state, owned_only=self.way.owner_rows,
                               partial=self.partial_rebuild)
        launch_step(self.law, self.model, self.state, self.gravity, self.dt, way=self.way, outputs=outputs,
                    max_overlap=self.max_overlap, max_step=self.max_step)
        self.bookkeeping()

    def bookkeeping(self):
        """The end of a step: the step counter (and the rebuild flags), then the monitors.  Without
        particle pairs a monitor that can (``advances``) advances the counter itself: one launch less."""
        mons = self.monitors
        if not self.law.pairs and mons and getattr(mons[0], "advances", False):
            mons[0].launch(self.state, self.dt, advance=True)
            mons = mons[1:]
        else:
            self._end_step()
        for m in mons:
            m.launch(self.state, self.dt)

    def _end_step(self):
        if self.way.owner_rows:
            return  # the one-kernel pair step's last particle ended it
        if self.law.pairs:
            wp.launch(end_step, dim=1, inputs=[self.state.rebuild, self.state.step], device=self.model.device)
        else:
            wp.launch(advance_step, dim=1, inputs=[self.state.step], device=self.model.device)

    def request_rebuild(self):
        """Wrap/remove the particles and rebuild the neighbour lists at the next step (``run`` does it at
        its start, after whatever the host changed between calls: insertion, restored or edited positions)."""
        if self.law.pairs:
            launch_remove_outside(self.law, self.model, self.state)
            wp.launch(request_rebuild, dim=1, inputs=[self.state.rebuild], device=self.model.device)

    def set_wall_motion(self, index: int, velocity=(0.0, 0.0, 0.0), spin: float = 0.0,
                        window=(0.0, float("inf"))):
        """Set wall ``index``'s motion from now on (``walls.py``: translation ``velocity`` [m/s] and ``spin``
        [rad/s] during ``window`` (t_on, t_off) [s]; its point moves from where it was built, by
        V clamp(t - t_on, 0, t_off - t_on)): the wall must have been built moving (``moving=True``).  The
        rows are refitted at the next ``run`` (a translating wall is listed in every row)."""
        from .walls import upload_motion

        upload_motion(self.model, index, velocity, spin, window)
        self.state.row_kind = None

    @property
    def rebuilds(self) -> int:
        """Neighbour-list rebuilds so far (0 without particle pairs)."""
        return int(self.state.rebuild.numpy()[2]) if self.law.pairs else 0

    def rebuild_stats(self) -> dict:
        """With partial rebuilds: the rows rebuilt (a full rebuild's: every moving particle's) and the partial
        rebuilds since the state was built (``neighbours.STAT_*``, saved with the state); without, an empty dict."""
        if not self.partial_rebuild:
            return {}
        from ..kernels.neighbours import STAT_PARTIAL, STAT_ROWS

        s = self.state.rebuild_stats.numpy()
        return {"rows_rebuilt": int(s[STAT_ROWS]), "partial_rebuilds": int(s[STAT_PARTIAL])}

    # steps per captured graph: a chunk is replayed as several such graphs.  On the CPU, Warp records a launch
    # in Python at about the cost of running it on a small pile, and a graph is captured again whenever the
    # rows or the cell slots widen (a growing pile widens its rows several times), while a replay is one call:
    # on the default pile graphs of 1 to 10 steps ran alike, and 25 steps spent several times as long
    # capturing (``bench/graph_steps.py``, docs/bench/graph-steps.md); the launches, and the bits, are the
    # same for any length.  CUDA captures natively and pays per graph launched instead: longer graphs there.
    GRAPH_STEPS = 2
    GRAPH_STEPS_CUDA = 25

    def _capture(self, steps: int, outputs: bool = True):
        with wp.ScopedCapture(device=self.model.device) as cap:
            for k in range(steps):
                self.step(outputs=outputs and k == steps - 1)
        return cap.graph

    def _replay(self, n: int):
        """n steps as captured graphs of ``GRAPH_STEPS`` (``GRAPH_STEPS_CUDA`` on CUDA; outputs only on the
        last step of the n), the same launches in the same order as n calls of ``step``."""
        g = self.GRAPH_STEPS if wp.get_device(self.model.device).is_cpu else self.GRAPH_STEPS_CUDA
        full, rest = divmod(n, g)
        if rest == 0:
            full, rest = full - 1, g
        for key in [(g, False)] * full + [(rest, True)]:
            if key not in self._graphs:
                self._graphs[key] = self._capture(*key)
            wp.capture_launch(self._graphs[key])

    def run(self, t_end: float | None = None, *, steps: int | None = None, progress: bool = False,
            chunk: int = 250):
        """Advance by ``steps`` (or to simulated time ``t_end``); returns the wall time [s]."""
        if steps is None:
            if t_end is None:
                raise ConfigError("t_end", "(none given)", "t_end [s] or steps")
            steps = int(round(t_end / self.dt))
        steps = int(steps)
        for m in self.monitors:
            if m.stats is None:
                m.allocate(self.steps_done + steps)
                if self.steps_done == 0:
                    m.launch(self.state, self.dt)  # record the initial state as row 0
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", unit_scale=True, leave=False, mininterval=0.5)
        chunk = max(1, min(int(chunk), steps)) if steps else 1
        t_sort = time.perf_counter()
        self._sort_if_due()  # host work of the run, timed with it
        t_sort = time.perf_counter() - t_sort
        self._fit_rows()  # rows restored from a checkpoint may be of the other kind
        self.request_rebuild()
        t0 = time.perf_counter() - t_sort
        done = 0
        e_prev = None  # the energy baseline is taken after the first chunk (the elastic part needs forces)
        while done < steps:
            n = min(chunk, steps - done)
            if self.sort_every:  # a chunk ends at each multiple of sort_every: the sorts' steps do not depend
                # on how the steps were split into run() calls and chunks
                n = min(n, self.sort_every - self.steps_done % self.sort_every)
                if done and self._sort_if_due():
                    self.request_rebuild()
            self._keep()
            if self.threads > 1:
                if self._driver is None:
                    self._driver = ThreadDriver(self, self.threads)
                self._driver.run(n, motion(self.law, self.model, self.state, self.gravity, self.dt, self.max_step))
            elif self.use_graph:
                self._replay(n)
            else:
                for k in range(n):
                    self.step(outputs=k == n - 1)
            if self._widen_rows() or self._widen_cells():
                continue  # the chunk again, from its start, with longer rows or more places per cell slot
            done += n
            self.steps_done += n
            if bar is not None:
                wp.synchronize_device(self.model.device)
                bar.update(n)
            self.check()
            if self.energy_guard:
                e_now = self.energy()
                if e_prev is not None:
                    self._check_energy(e_prev, e_now, n)
                e_prev = e_now
        wp.synchronize_device(self.model.device)
        dtw = time.perf_counter() - t0
        self.wall_time += dtw
        if bar is not None:
            bar.close()
        return dtw

    def _sort_if_due(self) -> bool:
        """Re-sort the particles (``reorder.resort``) at every step > 0 that is a multiple of ``sort_every``,
        once (``State.sorted_at``, saved in checkpoints, holds the step of the last); the caller flags the
        rebuild.  Returns whether particles moved."""
        if not self.sort_every:
            return False
        st = self.state
        if not self.steps_done or self.steps_done % self.sort_every or int(st.sorted_at.numpy()[0]) == self.steps_done:
            return False  # (not at step 0: the order a run starts in is its builder's)
        from .reorder import resort

        k0 = st.contact_id.shape[1]
        moved = resort(self.model, st)
        st.sorted_at.assign(np.array([self.steps_done], dtype=np.int64))
        if st.contact_id.shape[1] != k0:  # wider rows: new arrays
            self._graphs.clear()
            self._good = None
        self.sorts += int(moved)
        return moved

    def check_initial_state(self, max_overlap: float = MAX_INITIAL_OVERLAP):
        """Refuse initial speeds too high for dt and heavy initial overlaps (ConfigError).

        Checked on the active, moving particles now (host copies, once per solver)."""
        from .pairs import initial_overlaps

        m = self.model
        st = self.state
        flags = st.particle_flags.numpy()
        moving = is_moving(flags)
        if not moving.any():
            return
        r = m.radius_np
        speed = np.linalg.norm(st.particle_v.numpy().astype(float), axis=1)
        ratio = np.where(moving, speed * self.dt / r, 0.0)
        k = int(np.argmax(ratio))
        if ratio[k] > MAX_INITIAL_STEP and not self.force_dt:
            raise ConfigError("particle.v", f"{speed[k]:.4g} m/s (particle {k})",
                              f"|v| dt <= {MAX_INITIAL_STEP:g} R = {MAX_INITIAL_STEP * r[k] / self.dt:.4g} m/s "
                              f"at dt = {self.dt:.4g} s (it moves {ratio[k]:.3g} R per step); lower dt or the speed")
        rep = initial_overlaps(m, st, max_overlap)
        if rep["count_over"] and rep["worst"] > max_overlap:
            raise ConfigError("initial overlap", f"{rep['count']} overlapping contacts, worst {rep['worst']:.0%} of "
                              f"the smaller radius ({rep['worst_pair']})",
                              f"overlaps <= {max_overlap:.0%} of the smaller radius; "
                              f"{rep['count_over']} exceed it: place the particles apart")

    def energy(self) -> dict:
        """Kinetic, potential and elastic energy of the moving particles [J], and their count (a device
        reduction: ``kernels/particles.py``)."""
        from ..kernels.particles import make_energy_kernel

        if self._energy_buf is None:
            self._energy_buf = wp.zeros(4, dtype=wp.float64, device=self.model.device)
        m, st, buf = self.model, self.state, self._energy_buf
        buf.zero_()
        wp.launch(make_energy_kernel(self.law), dim=m.particle_count,
                  inputs=[m.particle_inv_mass, m.particle_inv_inertia, self.gravity, st.particle_flags, st.particle_x,
                          st.particle_v, st.particle_omega, st.particle_e, buf], device=m.device)
        kin, pot, ela, count = (float(v) for v in buf.numpy())
        return {"kinetic": kin, "potential": pot, "elastic": ela, "total": kin + pot + ela, "count": int(count)}

    _energy_buf = None

    def _check_energy(self, e0, e1, steps):
        active = e0["kinetic"] + e0["elastic"]
        tol = ENERGY_GROWTH * active + 1e-9 * (abs(e0["kinetic"]) + abs(e0["potential"]) + abs(e0["elastic"]))
        if e1["total"] - e0["total"] > tol and math.isfinite(e1["total"]):
            v = np.linalg.norm(self.state.particle_v.numpy().astype(float), axis=1)
            part = int(np.nanargmax(v))
            step = self.steps_done
            raise SimulationError(
                f"blow-up at step {step} (t = {step * self.dt:.6g} s): the mechanical energy grew without input "
                f"from {e0['total']:.6g} J to {e1['total']:.6g} J over {steps} steps (kinetic + elastic "
                f"{active:.3g} J at the start; fastest particle {part}); likely cause: {self._cause('an unstable step', part)}",
                last_good=self.last_good(), step=step, particle=part)

    def _cause(self, otherwise: str, part: int | None = None) -> str:
        """The likely cause of a blow-up, with dt and the limit of the mode the guard saw (``observed_mode``;
        the overall limit where it cannot tell)."""
        seen = self.observed_mode(part) if part is not None else None
        if seen is not None and seen != self.limit.mode:
            limit, mode = self.limit.modes[seen], seen
            where = f"the motion that tripped the guard is in the {mode} mode, whose limit is {limit:.4g} s"
        else:
            limit, mode = self.limit.dt, self.limit.mode
            where = f"limit {limit:.4g} s, {mode}"
        cause = "dt is above the stability limit (forced)" if self.dt > limit else otherwise
        return f"{cause} (dt = {self.dt:.4g} s; {where}; the overall limit is {self.limit.dt:.4g} s, {self.limit.mode})"

    def observed_mode(self, part: int) -> str | None:
        """The stability mode (a key of ``limit.modes``) whose motion dominates particle ``part``: its
        kinetic energy split along the normal of its first contact (a wall, or the partner's direction;
        the nearest wall when it touches nothing),
        across it, and in rotation, 1/2 m (v.n)^2, 1/2 m |v - (v.n) n|^2, 1/2 I |w|^2; the largest names
        the mode (normal, tangential, rolling) of its contact's material pair.  None when it cannot tell
        (non-finite values, no contact, or the pair has no such mode)."""
        st, m = self.state, self.model
        v = st.particle_v.numpy()[part].astype(float)
        w = st.particle_omega.numpy()[part].astype(float) if st.particle_omega is not None else np.zeros(3)
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
            return None
        row = st.contact_id.numpy()[part]
        keys = row[row != -1]
        x = st.particle_x.numpy().astype(float)
        wall_n = None
        if m.wall_count:
            from .walls import gaps

            d_walls, wall_n = (a[0] for a in gaps(m.walls, x[part], m.radius_np[part], self.time)[:2])
        if len(keys) == 0 and m.wall_count:  # (off its partner just now, e.g. bouncing) the nearest wall
            keys = np.array([-2 - int(np.argmin(np.abs(d_walls)))])
        if len(keys) == 0:
            return None
        key = int(keys[0])
        mat = m.materials[int(m.material_np[part])].name
        if key <= -2:
            n = wall_n[-2 - key]
            other = m.materials[int(m.wall_material_np[-2 - key])].name
        else:
            n = x[key] - x[part]
            other = m.materials[int(m.material_np[key])].name
        n = n / max(np.linalg.norm(n), 1e-300)
        mass, r = float(m.mass_np[part]), float(m.radius_np[part])
        vn = float(v @ n)
        energies = {"normal": 0.5 * mass * vn * vn, "tangential": 0.5 * mass * float(np.sum((v - vn * n) ** 2)),
                    "rolling": 0.5 * 0.4 * mass * r * r * float(w @ w)}
        for kind in sorted(energies, key=energies.get, reverse=True):
            for name in (f"{mat}-{other}/{kind}", f"{other}-{mat}/{kind}"):
                if name in self.limit.modes:
                    return name
        return None

    def _keep(self):
        if not self.keep_last_good:
            return
        if self._good is None:
            self._good = {}
            for f in dataclasses.fields(self.state):
                a = getattr(self.state, f.name)
                # the evolving state only; forces, contact counts and energies are recomputed every step
                if a is not None and f.name not in State.TRANSIENT + ("particle_f", "particle_t", "contact_count",
                                                                      "particle_e", "overflow", "fault"):
                    self._good[f.name] = wp.empty_like(a)
        for name, a in self._good.items():
            wp.copy(a, getattr(self.state, name))

    def _widen_rows(self) -> bool:
        """On a slot overflow with automatic row length (``Model.auto_slots``): put the state back to the
        chunk's start, widen every row to max(K + 2, 1.25 K) entries and return True (the chunk is run
        again; rows hold keys in order, so the trajectory is the one longer rows would have given).
        Small steps: the step's cost grows with K (``model.ROW_MARGIN`` says by how much)."""
        m, st = self.model, self.state
        if not (m.auto_slots and self._good is not None and not self.monitors
                and int(st.overflow.numpy()[0]) == 1):
            return False
        from .resources import check_memory

        k0 = st.contact_id.shape[1]
        k = max(k0 + 2, int(math.ceil(1.25 * k0)))
        grid = m.grid
        check_memory(estimate_bytes(m.law, m.particle_count, k, grid.cell_total, st.cell_particles.shape[1],
                                    self.way.owner_rows, wp.get_device(m.device).is_cpu),
                     f"{m.particle_count} particles with {k} contact slots each", device=m.device)
        self._restart_chunk(lambda: st.resize_rows(k))
        self.row_widenings += 1
        return True

    def _restart_chunk(self, grow):
        """Put the state back to the chunk's start (``_good``), ``grow()`` the arrays that overflowed, clear
        the flags and the captured graphs (they hold the old arrays) and rebuild the rows next step."""
        st = self.state
        for name, a in self._good.items():
            wp.copy(getattr(st, name), a)
        grow()
        st.overflow.zero_()
        st.fault.zero_()
        self._good = None
        self._graphs.clear()
        self.request_rebuild()

    def _widen_cells(self) -> bool:
        """On a cell-slot overflow with estimated places (``GridSpec.auto_capacity``; rare, e.g. hash
        collisions of full cells): put the state back to the chunk's start, give every slot
        max(C + 2, 1.5 C) places and return True (the chunk is run again; the rows, and so the trajectory,
        do not depend on the places)."""
        m, st = self.model, self.state
        if not (m.grid.auto_capacity and self._good is not None and not self.monitors
                and int(st.overflow.numpy()[0]) == 2):
            return False
        from .resources import check_memory

        c0 = st.cell_particles.shape[1]
        c = max(c0 + 2, int(math.ceil(1.5 * c0)))
        check_memory(estimate_bytes(m.law, m.particle_count, st.contact_id.shape[1], m.grid.cell_total, c,
                                    self.way.owner_rows, wp.get_device(m.device).is_cpu),
                     f"{m.particle_count} particles and {m.grid.cell_total} cell slots of {c} places", device=m.device)
        self._restart_chunk(lambda: st.resize_cells(c))
        self.cell_widenings += 1
        return True

    def last_good(self) -> dict | None:
        if self._good is None:
            return None
        return {k: a.numpy().copy() for k, a in self._good.items()}

    def check(self):
        """Raise if a contact found no free history slot, a cell overflowed (never drop contacts
        silently) or the blow-up guard tripped (non-finite values, a particle faster than R/2 per step,
        an overlap deeper than R/2)."""
        flag = int(self.state.overflow.numpy()[0])
        if flag == 0:
            return
        if flag == 1:
            raise SimulationError(
                f"contact-slot overflow: a particle has more than {self.state.contact_id.shape[1]} partners within "
                "the Verlet skin; raise contact_slots (or leave it unset: the rows then grow as needed)")
        if flag == 2:
            raise SimulationError(
                f"cell-list overflow: a cell holds more than {self.state.cell_particles.shape[1]} particles "
                "(overlapping particles?); raise cell_capacity")
        part, step = (int(v) for v in self.state.fault.numpy())
        step += 1
        good = self.last_good()
        t = step * self.dt
        if flag == FAULT_NONFINITE:
            what = "non-finite position or velocity"
        elif flag == FAULT_OVERLAP:
            what = (f"a contact overlap deeper than {MAX_OVERLAP:.0%} of the smaller radius (the particle went "
                    "through much of its partner: too fast for the contact stiffness, or unstable)")
        elif flag == FAULT_SPEED:
            v = self.state.particle_v.numpy()[part].astype(float)
            what = (f"particle moving {np.linalg.norm(v) * self.dt / self.model.radius_np[part]:.3g} R per step "
                    f"(|v| = {np.linalg.norm(v):.4g} m/s; the guard stops at {MAX_STEP_OVER_RADIUS:g} R)")
        else:
            what = f"fault code {flag}"
        raise SimulationError(
            f"blow-up at step {step} (t = {t:.6g} s), particle {part}: {what}; likely cause: "
            f"{self._cause('an impact too fast for dt, or an unstable configuration', part)}",
            last_good=good, step=step, particle=part)
