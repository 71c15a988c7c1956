"""The thread driver of the threaded one-kernel step (``Solver(threads=T)``, T > 1, CPU device, particle
pairs): the particles are split into T slabs of equal work (``_partition``, set at each list rebuild),
and T Python threads each launch ``step_threads.pair_threads`` on their slab, once per chunk
(``wp.launch`` releases the GIL).  The kernels loop over the steps themselves, with spin barriers
between the phases of a step (``kernels/sync.py``: a waiter yields its core after ~50 us, so more
threads than cores still progress), and return for a list rebuild (cells on one thread, rows in T index
ranges, ``neighbours.mark_deferred``).  The result is bitwise the one thread's
(``tests/test_threads.py``), for any partition: the driver moves work between the threads by their
measured speed without changing a bit.
"""

from __future__ import annotations

import os

import numpy as np
import warp as wp

from ..kernels.neighbours import (MARK_EDIT, MARK_REBUILD, REBUILD_FULL, REBUILD_NOW, launch_build_rows, launch_rebuild,
                                  mark_deferred)
from ..kernels.step_threads import deferred_struct, launch_pair_threads
from .flags import is_moving
from .model import SCRATCH_STRIDE

# Fewer particles per thread and the threaded step is slower than one thread (its list rebuilds cost
# host work, about 1-3 ms each, and small slabs defer a large share of their particles): measured by
# ``python bench/thread_scaling.py`` (docs/bench/thread-scaling.md).
MIN_PARTICLES_PER_THREAD = 1500


def _yield_address() -> int:
    """The address of the C library's ``sched_yield`` (Windows: ``SwitchToThread``), 0 if there is none:
    the threads' spin barriers call it after spinning ~50 us (``kernels/sync.py``)."""
    import ctypes
    import ctypes.util

    try:
        if os.name == "nt":
            fn = ctypes.windll.kernel32.SwitchToThread
        else:
            fn = ctypes.CDLL(ctypes.util.find_library("c") or None).sched_yield
        return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)
    except (OSError, AttributeError):
        return 0


class ThreadDriver:
    """Runs chunks of a ``Solver``'s steps on ``threads`` CPU threads (see the module doc)."""

    PARTITION_BLOCK = 16  # particles of consecutive index that go to one thread (no cache line written by two)
    AXIS_EVERY = 16  # the slab axis is chosen again at every 16th rebuild
    # partial list rebuilds between two partitions: a partial rebuild changes the rows of few particles and
    # moves none far, so the slabs it keeps stay about as even (and any partition gives the same bits); a
    # full rebuild (the host changed particles: insertion, a sort) always partitions anew
    REPARTITION_EVERY = 8

    def __init__(self, solver, threads: int):
        from concurrent.futures import ThreadPoolExecutor

        self.solver = solver
        self.model, self.state, self.law, self.threads = solver.model, solver.state, solver.law, threads
        self._spans = None  # the threads' particles (members[first .. end - 1]), set when partitioned
        self._kept = 0  # partial rebuilds since the last partition
        self._axis = None
        self._pool = ThreadPoolExecutor(max_workers=max(1, self.threads - 1), thread_name_prefix="rollsim")
        dev = self.model.device
        self._sync = wp.zeros(2, dtype=wp.int64, device=dev)  # barrier counter, abort
        self._removed_t = wp.zeros(self.threads, dtype=wp.int32, device=dev)
        self._done = wp.zeros(1, dtype=wp.int32, device=dev)
        self._busy = wp.zeros(self.threads, dtype=wp.int64, device=dev)
        self._shares = np.ones(self.threads)  # work shares of the threads (``_balance``)
        self._partitions = 0
        self._work_done = np.zeros(self.threads)
        self._ticks = np.zeros(self.threads)
        self._slots = wp.zeros(1, dtype=wp.int32, device=dev)
        self._yield = _yield_address()
        self._part = wp.zeros(self.model.particle_count, dtype=wp.int32, device=dev)
        self._members = wp.zeros(self.model.particle_count, dtype=wp.int32, device=dev)

    def _partition(self) -> np.ndarray:
        """The thread of each particle: blocks of ``PARTITION_BLOCK`` consecutive indices (so that two
        threads rarely write one cache line), in T slabs along one axis, thread t's of work (a moving
        particle weighs 1 + the entries of its row: the contacts it will evaluate; the rows before the
        rebuild) in proportion to its measured speed (``_balance``: equal shares until measured).  Of
        the three axes, the one whose slabs cut the fewest pairs of those rows: only pairs across a
        slab face make deferred particles (``step_threads.pair_threads``).  Any partition gives the same bits."""
        st, T, B = self.state, self.threads, self.PARTITION_BLOCK
        flags = st.particle_flags.numpy()
        x = st.particle_x.numpy()
        ids = st.contact_id.numpy()
        n = len(flags)
        nb = -(-n // B)
        pad = nb * B - n
        moving = is_moving(flags)
        w = moving * (1.0 + (ids != -1).sum(axis=1))
        wb = np.pad(w, (0, pad)).reshape(nb, B)
        block_w = wb.sum(axis=1)
        frac = np.cumsum(self._shares)[:-1] / np.sum(self._shares)
        axes = range(3) if self._partitions % self.AXIS_EVERY == 0 else [self._axis]
        self._partitions += 1
        if len(axes) > 1:
            owner, k = np.nonzero(ids > np.arange(n)[:, None])  # owned entries with a particle partner
            jb, ob = ids[owner, k] // B, owner // B
        best = None
        for axis in axes:
            xb = np.pad(x[:, axis], (0, pad)).reshape(nb, B)
            coord = (xb * wb).sum(axis=1) / np.maximum(block_w, 1e-300)
            order = np.argsort(coord, kind="stable")
            cum = np.cumsum(block_w[order])
            total = float(cum[-1]) if nb else 0.0
            cuts = [0] + [int(np.searchsorted(cum, total * f, side="left")) if total else int(nb * f)
                          for f in frac] + [nb]
            part_b = np.empty(nb, dtype=np.int32)
            for t in range(T):
                part_b[order[cuts[t]:cuts[t + 1]]] = t
            cross = int(np.count_nonzero(part_b[jb] != part_b[ob])) if len(axes) > 1 else 0
            if best is None or cross < best[0]:
                best = (cross, part_b, axis)
        part = np.repeat(best[1], B)[:n]
        self._axis = best[2]
        self._slab_work = np.bincount(part, weights=w, minlength=T)
        return part

    def _balance(self):
        """New work shares from the threads' speeds since the last rebuild (work per tick, ``busy``),
        half and half with the old shares (the machine is noisy)."""
        work, ticks = self._work_done, self._ticks
        if np.all(ticks > 0) and np.all(work > 0):
            speed = work / ticks
            self._shares = 0.5 * self._shares / self._shares.sum() + 0.5 * speed / speed.sum()
        self._work_done = np.zeros(self.threads)
        self._ticks = np.zeros(self.threads)

    def _on_threads(self, fn):
        """fn(t) on thread t of T (0 on this one), together; the first error is raised after all returned.
        A thread that fails sets the abort flag, which releases the others from their barriers."""
        sync = self._sync.numpy()

        def guarded(t):
            try:
                fn(t)
            except BaseException:
                sync[1] = 1
                raise

        futures = [self._pool.submit(guarded, t) for t in range(1, self.threads)]
        err = None
        try:
            guarded(0)
        except BaseException as exc:
            err = exc
        for fut in futures:
            try:
                fut.result()
            except BaseException as exc:
                err = err or exc
        if err is not None:
            raise err

    def _rebuild_threaded(self):
        """A flagged step's list rebuild for the threaded step: the cells (this thread), the owner rows (in T
        index ranges of equal numbers of rows to build, one per thread), the partition (anew after a full
        rebuild and after every ``REPARTITION_EVERY`` partial ones), then its deferred shares (``mark_deferred``)."""
        law, model, st = self.law, self.model, self.state
        partial = self.solver.partial_rebuild
        launch_rebuild(law, model, st, rows=False, partial=partial)
        n, T = model.particle_count, self.threads
        # index ranges of equal numbers of rows to build: the moving particles' (a fixed or inactive particle's
        # row is empty), in a partial rebuild those marked
        is_partial = bool(partial) and st.rebuild.numpy()[REBUILD_NOW] != REBUILD_FULL
        # a partial rebuild's rows left to build: the marked ones (``mark_rows`` built the moved ones)
        if is_partial:
            work = np.isin(st.moved.numpy(), (MARK_REBUILD, MARK_EDIT))
        else:
            work = is_moving(st.particle_flags.numpy())
        cum = np.cumsum(work)
        cuts = [0] + [int(np.searchsorted(cum, cum[-1] * t / T, side="right")) for t in range(1, T)] + [n]

        def rows(t):
            a, b = cuts[t], cuts[t + 1]
            if b > a:
                launch_build_rows(law, model, st, first=a, count=b - a, owned_only=True,
                                  scratch_row=t * SCRATCH_STRIDE, partial=bool(partial))

        self._on_threads(rows)
        if is_partial and self._spans is not None and self._kept < self.REPARTITION_EVERY:
            self._kept += 1
        else:
            self._kept = 0
            self._balance()
            part = self._partition()
            members = np.argsort(part, kind="stable").astype(np.int32)  # each thread's particles, in index order
            ends = np.cumsum(np.bincount(part, minlength=T))
            self._spans = [(int(e - c), int(e)) for e, c in zip(ends, np.bincount(part, minlength=T))]
            self._part.assign(part)
            self._members.assign(members)
        while True:
            wp.launch(mark_deferred, dim=1, inputs=[st.particle_flags, st.contact_id, self._part, st.defer,
                                                    st.defer_slot, st.defer_head, st.defer_tail, st.defer_link,
                                                    self._slots], device=model.device)
            need = int(self._slots.numpy()[0])
            if need <= st.defer_link.shape[0]:
                break
            st.grow_defer_slots(law, int(1.5 * need) + 64)

    def run(self, steps: int, adv):
        """``steps`` steps of ``step_threads.pair_threads`` on ``self.threads`` threads (``adv``: the step's
        ``integrate.Motion``); a monitor gets its record after every step."""
        law, model, st, T = self.law, self.model, self.state, self.threads
        monitors = self.solver.monitors
        flags = st.rebuild.numpy()  # a view: the CPU device
        sync, done, removed = self._sync.numpy(), self._done.numpy(), self._removed_t.numpy()
        left = steps
        while left > 0:
            if flags[REBUILD_NOW] or self._spans is None:
                if self._spans is None:
                    flags[REBUILD_NOW] = REBUILD_FULL
                self._rebuild_threaded()
            deferred = deferred_struct(law, st)  # after the rebuild: it may have grown the slots
            n = 1 if monitors else left  # a monitor records every step
            sync[:] = 0
            removed[:] = 0
            done[0] = 0

            def launch(t, n=n, deferred=deferred):
                a, b = self._spans[t]
                launch_pair_threads(law, model, st, adv, deferred, thread=t, threads=T, members=self._members,
                                    first=a, end=b, steps=n, outputs=n == left, yield_fn=self._yield,
                                    removed=self._removed_t[t:t + 1], sync=self._sync, done=self._done,
                                    busy=self._busy[t:t + 1], max_overlap=self.solver.max_overlap)

            self._on_threads(launch)
            self._work_done += self._slab_work * int(done[0])
            self._ticks += self._busy.numpy()
            if removed.any():
                st.removed.numpy()[0] += int(removed.sum())
            left -= int(done[0])
            if monitors:
                self.solver.bookkeeping()
