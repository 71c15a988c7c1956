"""The step loop: a short list of launcher calls, replayed from a captured graph.

    step():  contact forces  ->  integration  ->  bookkeeping (step counter, monitors)

``run()`` captures a chunk of steps once with ``wp.ScopedCapture`` and replays
it: measured on the ball scene, a step costs ~300 us when launched from Python
(argument packing of four launches) and ~2.5 us when replayed.  Capturing costs
as much as launching, so the chunk is short (250 steps) and its graph is kept.
There is no host round trip inside a chunk.  Between chunks the host
only advances the progress bar and checks the contact-slot overflow flag.
"""

from __future__ import annotations

import math
import time

import numpy as np
import warp as wp

from .errors import ConfigError, SimulationError
from .kernels.forces import launch_contact_forces
from .kernels.integrate import launch_integrate
from .kernels.neighbours import launch_neighbour_update
from .kernels.monitor import advance_step
from .timestep import StabilityLimit, stability_limit

DEFAULT_DT_FRACTION = 0.05  # default dt = 1/20 of the stability limit (t_c/dt ~ 60 for the paper ball)


class Solver:
    """Integrates ``state`` of ``model`` with a fixed time step.

    dt           [s] time step; None: ``dt_fraction`` x the stability limit
    dt_fraction  fraction of the limit used when dt is None (0 < f <= 1)
    gravity      [m/s^2] vector
    force_dt     accept a dt above the stability limit (at your own risk)
    graph        replay captured graphs (False: launch every kernel from Python)
    """

    def __init__(self, model, state, *, dt: float | None = None, dt_fraction: float = DEFAULT_DT_FRACTION,
                 gravity=(0.0, 0.0, -9.81), force_dt: bool = False, graph: bool = True):
        self.model = model
        self.state = state
        self.law = model.law
        self.limit: StabilityLimit = stability_limit(model)
        if not (0 < dt_fraction <= 1):
            raise ConfigError("dt_fraction", dt_fraction, "0 < dt_fraction <= 1")
        if dt is None:
            dt = dt_fraction * self.limit.dt
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", dt, "a finite time step > 0 s")
        if dt > self.limit.dt and not force_dt:
            raise ConfigError("dt", dt, f"<= {self.limit.dt:.6g} s, the stability limit of the "
                              f"{self.limit.mode} mode (force it with force_dt / --force-dt)")
        self.dt = float(dt)
        g = np.asarray(gravity, dtype=float)
        self.gravity = model.vec3(*g.tolist())
        self.gravity_np = g
        self.monitors = []
        self.use_graph = graph
        self.steps_done = 0
        self.wall_time = 0.0
        self._graphs = {}  # steps per chunk -> captured graph (kept across run() calls)
        self._preload()

    def _preload(self):
        """Compile/load every kernel of this law now, so run() times only the simulation."""
        from .kernels.forces import make_force_kernel
        from .kernels.integrate import make_integrate_kernel
        from .kernels.neighbours import make_grid_kernels, sort_cells

        kernels = [make_force_kernel(self.law), make_integrate_kernel(self.law), advance_step]
        if self.law.pairs:  # the neighbour search only where particles can meet
            kernels += [sort_cells, *make_grid_kernels(self.law)]
        for k in kernels:
            wp.load_module(k.module, device=self.model.device)

    @property
    def time(self) -> float:
        return self.steps_done * self.dt

    def add_monitor(self, monitor):
        from .kernels.monitor import make_monitor_kernel

        wp.load_module(make_monitor_kernel(self.law).module, device=self.model.device)
        self.monitors.append(monitor)
        self._graphs.clear()  # captured graphs do not include the new monitor
        return monitor

    def step(self):
        """One time step: neighbour update (with particle pairs), forces, integration, bookkeeping
        (launches only, no host sync)."""
        if self.law.pairs:
            launch_neighbour_update(self.law, self.model, self.state)
        launch_contact_forces(self.law, self.model, self.state, self.dt)
        launch_integrate(self.law, self.model, self.state, self.gravity, self.dt)
        wp.launch(advance_step, dim=1, inputs=[self.state.step], device=self.model.device)
        for m in self.monitors:
            m.launch(self.state, self.dt)

    def _capture(self, steps: int):
        with wp.ScopedCapture(device=self.model.device) as cap:
            for _ in range(steps):
                self.step()
        return cap.graph

    def run(self, t_end: float | None = None, *, steps: int | None = None, progress: bool = False,
            chunk: int = 250):
        """Advance by ``steps`` (or to simulated time ``t_end``); returns the wall time [s]."""
        if steps is None:
            if t_end is None:
                raise ConfigError("t_end", None, "t_end [s] or steps")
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
        t0 = time.perf_counter()
        graphs = self._graphs
        done = 0
        while done < steps:
            n = min(chunk, steps - done)
            if self.use_graph:
                if n not in graphs:
                    graphs[n] = self._capture(n)
                wp.capture_launch(graphs[n])
            else:
                for _ in range(n):
                    self.step()
            done += n
            self.steps_done += n
            if bar is not None:
                wp.synchronize_device(self.model.device)
                bar.update(n)
            self.check()
        wp.synchronize_device(self.model.device)
        dtw = time.perf_counter() - t0
        self.wall_time += dtw
        if bar is not None:
            bar.close()
        return dtw

    def check(self):
        """Raise if a contact found no free history slot or a cell overflowed (never drop contacts silently)."""
        flag = int(self.state.overflow.numpy()[0])
        if flag == 1:
            raise SimulationError(
                f"contact-slot overflow: a particle has more than {self.model.contact_slots} simultaneous "
                "contacts; raise contact_slots")
        if flag == 2:
            raise SimulationError(
                f"cell-list overflow: a cell holds more than {self.model.grid.capacity} particles "
                "(overlapping particles?); raise cell_capacity")
