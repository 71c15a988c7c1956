"""Host twins of the kernels' particle-flag tests (``kernels/primitives.py``), on ``particle_flags`` arrays."""

import numpy as np

from ..kernels.primitives import FLAG_ACTIVE, FLAG_FIXED


def is_active(flags: np.ndarray) -> np.ndarray:
    """Host twin of the kernels' flag test: the particles in the simulation (``particle_flags`` array)."""
    return (flags & FLAG_ACTIVE) != 0


def is_fixed(flags: np.ndarray) -> np.ndarray:
    """The fixed particles (a rough base): in the simulation, never moved."""
    return (flags & FLAG_FIXED) != 0


def is_moving(flags: np.ndarray) -> np.ndarray:
    """Host twin of ``kernels.primitives.is_moving``: active and not fixed."""
    return is_active(flags) & ~is_fixed(flags)
