"""The engine: what a scene builds and steps.

- ``materials``: materials and the contact parameters of material pairs (SI units);
- ``builder``: ``ModelBuilder``, particles, walls and material pairs checked, then the device arrays;
- ``model``: ``Model`` (what a run does not change) and ``State`` (what it does);
- ``solver``: ``Solver``, the step loop over the kernels of ``rollsim.kernels``;
- ``walls``: walls as a scene declares them, their NumPy geometry and their surfaces;
- ``timestep``: the stability limit of the explicit step; ``restitution``: the damping for a restitution;
- ``threads``, ``reorder``, ``pairs``, ``monitor``, ``flags``, ``resources``: the thread driver, the
  storage re-sort, the host pair search, the tracked-particle monitor, the flag tests, the memory and disk
  checks.

The names a scene file uses most are here too (``from rollsim.engine import Solver``) and in ``rollsim``
itself (``import rollsim as rs; rs.Solver``).
"""

from .builder import ModelBuilder
from .flags import is_active, is_fixed, is_moving
from .materials import (ContactParams, HertzMindlin, Material, Restitution, Rolling, RollingModel,
                        damping_from_restitution)
from .model import Model, State
from .monitor import TrackParticle
from .solver import Solver
from .timestep import stability_limit

__all__ = [
    "ContactParams",
    "HertzMindlin",
    "Material",
    "Model",
    "ModelBuilder",
    "Restitution",
    "Rolling",
    "RollingModel",
    "Solver",
    "State",
    "TrackParticle",
    "damping_from_restitution",
    "is_active",
    "is_fixed",
    "is_moving",
    "stability_limit",
]
