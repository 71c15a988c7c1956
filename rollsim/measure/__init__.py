"""The measurements: what a scene reads off its particles, and the statistics of replicates.

- ``repose``: the angle of repose of a heap (sector fits of the free surface, 2H/D, silhouette);
- ``drum_surface``: a rotating drum's free surface and its dynamic angle;
- ``settling``: the settling criterion (kinetic energy per grain below a bound for a hold time);
- ``stats``: the mean of replicates with its 95 % interval, a slope's interval, least squares;
- ``calibration``, ``calibration_joint``: the value of one parameter, or the region of two, that
  reproduces measured targets, with 95 % intervals.

Host code only (NumPy on arrays read back from a ``State``); nothing here launches a kernel.  The names a
scene file uses most are here too: ``from rollsim.measure import angle_of_repose``.
"""

from .drum_surface import chord_angle, surface_angle, surface_profile
from .repose import Repose, angle_of_repose
from .settling import settle
from .stats import mean_ci, slope_ci

__all__ = [
    "Repose",
    "angle_of_repose",
    "chord_angle",
    "mean_ci",
    "settle",
    "slope_ci",
    "surface_angle",
    "surface_profile",
]
