"""The ways of stepping, and one launcher for the step's force kernels (the integration is fused into the
last kernel of each: the forces go from registers to the update, with no extra launch).

| way          | where                                   | module               | kernels                          |
|--------------|-----------------------------------------|----------------------|----------------------------------|
| ``walls``    | no particle pairs (the ball scene)      | ``step_walls``       | ``wall_step``                    |
| ``one_kernel`` | particle pairs, one CPU thread        | ``step_one_kernel``  | ``pair_step``                    |
| ``threads``  | particle pairs, several CPU threads     | ``step_threads``     | ``pair_threads`` (+ ``pair_step``) |
| ``two_pass`` | particle pairs on CUDA (or on request)  | ``step_two_pass``    | ``pair_forces``, ``assemble_advance`` |

All ways with particle pairs give the same bits: every contact is evaluated by the same owner from the
same partner state, and every sum is taken in the same order (``rows.py``).  In the state only the rows
differ: owner rows for the one-kernel steps, full rows with mirror entries for the two-pass step.
"""

import enum

from .integrate import MAX_STEP_OVER_RADIUS, motion
from .primitives import MAX_OVERLAP
from .step_one_kernel import launch_one_kernel_step, make_one_kernel_step
from .step_threads import make_threaded_step
from .step_two_pass import launch_two_pass_step, make_two_pass_step
from .step_walls import launch_wall_step, make_wall_step


class Way(str, enum.Enum):
    """How a step runs (``Solver`` chooses: walls only, else the CPU's one kernel or threads, else two passes)."""

    WALLS = "walls"
    ONE_KERNEL = "one_kernel"
    THREADS = "threads"
    TWO_PASS = "two_pass"

    @property
    def owner_rows(self) -> bool:
        """Whether the rows list only the pairs they evaluate (the one-kernel steps)."""
        return self in (Way.ONE_KERNEL, Way.THREADS)


def step_kernels(law, way: Way) -> list:
    """The force kernels a step of this way launches (to load them before a run is timed)."""
    if way == Way.WALLS:
        return [make_wall_step(law)]
    if way == Way.TWO_PASS:
        return list(make_two_pass_step(law))
    kernels = [make_one_kernel_step(law)]
    if way == Way.THREADS:
        kernels.append(make_threaded_step(law))
    return kernels


def launch_step(law, model, state, gravity, dt, *, way: Way, first: int = 0, count: int | None = None,
                record: bool = False, outputs: bool = True, max_overlap: float = MAX_OVERLAP,
                max_step: float = MAX_STEP_OVER_RADIUS) -> list:
    """Launch the force kernels of one step of ``way`` (``threads`` launches its one-kernel form here:
    ``rollsim.engine.threads`` drives the threaded chunks), over particles first .. first + count - 1 (default:
    all; the one-kernel step always runs all of them, in order).  ``record``: return the list of
    ``wp.Launch`` to replay instead (``model``/``state``: rollsim containers).  dt = 0 computes the
    forces and moves nothing (profiling).  ``outputs`` False (particle pairs): the step writes no outputs
    (``particle_f``, ``particle_t``, ``contact_count``, ``particle_e`` keep the last written values) and
    computes no elastic energy; the motion is the same.  The step loop asks for them only on the steps
    after which they are read.  ``max_overlap`` and ``max_step``: the overlap and speed guards (``inf``:
    off)."""
    if way == Way.WALLS:
        return launch_wall_step(law, model, state, gravity, dt, first, count, record, max_overlap, max_step)
    if way == Way.TWO_PASS:
        return launch_two_pass_step(law, model, state, gravity, dt, first, count, record, outputs, max_overlap,
                                    max_step)
    if first != 0 or (count is not None and count != model.particle_count):
        raise ValueError("the one-kernel pair step runs all particles in order")
    return launch_one_kernel_step(law, model, state, motion(law, model, state, gravity, dt, max_step), record,
                                  outputs, max_overlap)
