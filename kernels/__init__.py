"""Device code of rollsim: Warp kernels and ``@wp.func`` sub-models (no I/O, no argparse).

Installed as ``rollsim.kernels``.
"""

from .contact_law import ContactLaw, make_contact_law, make_pair_params_struct  # noqa: F401
from .forces import FLAG_ACTIVE, FLAG_FIXED, make_force_kernel, launch_step, wall_key  # noqa: F401
from .integrate import make_advance  # noqa: F401
