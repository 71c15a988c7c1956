"""Warp start-up settings, applied once when rollsim is imported.

Quiet start-up (``ROLLSIM_WARP_VERBOSE=1`` restores Warp's messages, including the
native "CUDA driver not found" notice that a CPU-only machine prints at every
start), no backward kernels, and a kernel cache in ``ROLLSIM_KERNEL_CACHE`` when
that variable is set (the test suite points it at a git-ignored folder in the
repository, so a second run loads every kernel in a few milliseconds).
"""

import logging
import os
import sys

import warp as wp

VERBOSE = bool(os.environ.get("ROLLSIM_WARP_VERBOSE"))
if not VERBOSE:
    wp.config.log_level = logging.ERROR
wp.config.enable_backward = False
if os.environ.get("ROLLSIM_KERNEL_CACHE"):
    wp.config.kernel_cache_dir = os.environ["ROLLSIM_KERNEL_CACHE"]


def _init_quietly():
    """wp.init() with the native library's stderr notices sent to /dev/null (errors still raise)."""
    if VERBOSE:
        wp.init()
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_init_quietly()
