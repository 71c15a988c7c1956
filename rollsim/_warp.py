"""Warp start-up settings, applied once when rollsim is imported.

Quiet start-up (``ROLLSIM_WARP_VERBOSE=1`` restores Warp's messages), no backward
kernels, and a kernel cache in ``ROLLSIM_KERNEL_CACHE`` when that variable is set
(the test suite points it at a git-ignored folder in the repository, so a second
run loads every kernel in a few milliseconds).
"""

import logging
import os

import warp as wp

if not os.environ.get("ROLLSIM_WARP_VERBOSE"):
    wp.config.log_level = logging.ERROR
wp.config.enable_backward = False
if os.environ.get("ROLLSIM_KERNEL_CACHE"):
    wp.config.kernel_cache_dir = os.environ["ROLLSIM_KERNEL_CACHE"]
