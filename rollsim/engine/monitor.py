"""Host side of the tracked-particle monitor (device kernel: ``rollsim/kernels/monitor.py``)."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..kernels import monitor as kmon


class TrackParticle:
    """Follows one particle rolling along ``direction`` on a wall of normal ``normal``.

    The rolling axis is ``normal x direction``; the wall passes through ``point``.  Pure forward
    rolling is a contact point at rest, v = w (R - d/2) (d the overlap: the lever arm of the contact
    forces, ``kernels/monitor.py``).
    Summary quantities (see :meth:`summary`) are accumulated on the device every
    step; a time-series row is kept every ``record_every`` steps.
    """

    def __init__(self, model, state, *, index=0, direction=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                 point=(0.0, 0.0, 0.0), record_every=1, slip_tol=None, stop_tol=1e-4):
        self.model = model
        self.state = state
        self.dt = None
        self.index = int(index)
        e = np.asarray(direction, float)
        e = e / np.linalg.norm(e)
        nrm = np.asarray(normal, float)
        nrm = nrm / np.linalg.norm(nrm)
        self.e = e
        self.axis = np.cross(nrm, e)
        self.normal = nrm
        self.radius = float(model.radius_np[self.index])
        # positions on the device are relative to the model's origin
        self.plane_offset = float((np.asarray(point, float) - np.asarray(model.origin, float)) @ nrm)
        x0 = state.particle_x.numpy()[self.index].astype(float)
        v0 = state.particle_v.numpy()[self.index].astype(float)
        w0 = state.particle_omega.numpy()[self.index].astype(float) if state.particle_omega is not None else np.zeros(3)
        self.x0 = x0
        self.v0 = float(v0 @ e)
        self.w0 = float(w0 @ self.axis)
        d0 = self.radius - (x0 @ nrm - self.plane_offset)
        slip0 = self.v0 - self.w0 * (self.radius - 0.5 * d0 if d0 > 0 else self.radius)
        # at rest: the contact point's |v - w (R - d/2)| below 1e-3 of the initial speed scale (the slip, the
        # centre's speed or the rim's, whichever is largest: a ball started rolling at v = w R slips only by
        # w d/2 and counts as rolling) + 1e-6 m/s; a sign change of the slip counts too (kernels/monitor.py)
        scale = max(abs(slip0), abs(self.v0), abs(self.w0 * self.radius))
        self.slip_tol = 1e-3 * scale + 1e-6 if slip_tol is None else float(slip_tol)
        self.stop_tol = float(stop_tol)
        self.record_every = max(int(record_every), 1)
        self.stats = None
        self.series = None

    def allocate(self, total_steps: int):
        dev = self.model.device
        st = np.zeros(kmon.STATS_SIZE)
        st[kmon.T_ROLL] = -1.0
        st[kmon.LAST_MOVE] = -1.0
        self.stats = wp.array(st, dtype=wp.float64, device=dev)
        rows = total_steps // self.record_every + 1
        self.series = wp.zeros((rows, len(kmon.SERIES_COLUMNS)), dtype=wp.float64, device=dev)
        self.total_steps = total_steps

    advances = True  # launch(advance=True) also advances the step counter (the solver's choice)

    def launch(self, state, dt, advance: bool = False):
        self.dt = float(dt)
        wp.launch(
            kmon.make_monitor_kernel(self.model.law, advance),
            dim=1,
            inputs=[self.index, self.radius, wp.vec3d(*self.x0), wp.vec3d(*self.e), wp.vec3d(*self.axis),
                    wp.vec3d(*self.normal), self.plane_offset, float(dt),
                    self.slip_tol, self.stop_tol, self.record_every, state.particle_x, state.particle_v,
                    state.particle_omega, state.particle_q, state.step, self.stats, self.series],
            device=self.model.device,
        )

    def timeseries(self) -> dict:
        """Recorded rows as a dict of column -> array (rows actually reached)."""
        data = self.series.numpy()
        rows = min(self.total_steps // self.record_every + 1, data.shape[0])
        return {c: data[:rows, k] for k, c in enumerate(kmon.SERIES_COLUMNS)}

    def summary(self) -> dict:
        """Summary of the run so far; final values are read from the current state."""
        st = self.stats.numpy()
        ts = self.timeseries()
        dt = self.dt
        t_end = int(self.state.step.numpy()[0]) * dt
        i = self.index
        x = self.state.particle_x.numpy()[i].astype(float)
        v = float(self.state.particle_v.numpy()[i].astype(float) @ self.e)
        w = float(self.state.particle_omega.numpy()[i].astype(float) @ self.axis) if self.state.particle_omega \
            is not None else 0.0
        t_roll = st[kmon.T_ROLL]
        last_move = st[kmon.LAST_MOVE]
        if last_move < 0:
            stop_time = 0.0
        elif last_move >= t_end - 0.5 * dt:
            stop_time = None
        else:
            stop_time = last_move + dt
        tail = ts["t"] >= ts["t"][-1] - 0.1 * ts["t"][-1]
        final_amp_v = float(np.max(np.abs(ts["v"][tail]))) if np.any(tail) else math.nan
        final_amp_s = float(0.5 * (np.max(ts["s"][tail]) - np.min(ts["s"][tail]))) if np.any(tail) else math.nan
        return {
            "final_velocity": v,
            "final_angular_velocity": w,
            "time_to_pure_rolling": None if t_roll < 0 else float(t_roll),
            "max_displacement": float(st[kmon.MAX_DISP]),
            "final_displacement": float((x - self.x0) @ self.e),
            "stop_time": stop_time,
            "direction_reversals": int(st[kmon.REVERSALS]),
            "final_velocity_amplitude": final_amp_v,
            "final_displacement_amplitude": final_amp_s,
            "initial_velocity": self.v0,
            "initial_angular_velocity": self.w0,
        }
