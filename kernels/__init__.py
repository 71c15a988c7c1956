"""Device code of rollsim: Warp kernels and ``@wp.func`` sub-models (no I/O, no argparse).

Installed as ``rollsim.kernels``.  Modules, bottom up (each imports only those above it):

* ``primitives``   flags, keys, fault codes, the periodic separation, ``is_moving``, ``index_hint``
* ``contact_law``  the contact law: every term, with its source
* ``walls``        wall geometry (planes, cylinders, cone frustums) and wall motion: overlap, normal, surface velocity
* ``sync``         the threads' spin barrier and cycle counter (native snippets)
* ``integrate``    semi-implicit Euler and the blow-up guards (``advance``, fused into the step kernels)
* ``neighbours``   Verlet rows on a cell grid, rebuilt on a displacement trigger; the domain keeper
* ``rows``         the per-entry functions every way of stepping shares
* ``step_walls``, ``step_one_kernel``, ``step_threads``, ``step_two_pass``: one module per way of stepping
* ``step``         the ways, and the launcher of a step's force kernels
* ``particles``    insertion and the energy reduction; ``monitor``: the tracked-particle monitor
"""

from .contact_law import ContactLaw, make_contact_law, make_pair_params_struct  # noqa: F401
from .primitives import FLAG_ACTIVE, FLAG_FIXED, wall_key  # noqa: F401
from .step import Way, launch_step, step_kernels  # noqa: F401
