"""rollsim: discrete element method with rolling resistance, in NVIDIA Warp kernels.

The package in layers, each importing only its own and those below it (``tests/test_architecture.py``):
``rollsim.kernels`` (the Warp kernels), the base modules here (``errors``, ``params``, ``progress``),
``rollsim.engine`` (builder, model, solver, walls, materials), ``rollsim.measure`` (angles, settling,
statistics, calibration), ``rollsim.io``, ``rollsim.scenes``, ``rollsim.runs``, ``rollsim.studies`` and
``rollsim.app`` (the command line).
"""

from . import _warp  # noqa: F401  (Warp settings before the first kernel loads)
from . import kernels  # noqa: F401  (rollsim.kernels, mapped from the top-level kernels/ folder)
from .errors import ConfigError, SimulationError
from .kernels.contact_law import ContactLaw
from . import engine, measure  # noqa: F401  (rs.engine, rs.measure: the public API as folders)
from .engine import (ContactParams, HertzMindlin, Material, Model, ModelBuilder, Restitution, Rolling,
                     RollingModel, Solver, State, TrackParticle, stability_limit)

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "ContactLaw",
    "ContactParams",
    "HertzMindlin",
    "Material",
    "Restitution",
    "Model",
    "ModelBuilder",
    "Rolling",
    "RollingModel",
    "SimulationError",
    "Solver",
    "State",
    "TrackParticle",
    "stability_limit",
]
