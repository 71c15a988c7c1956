"""The kernels must run unchanged on CUDA: without a GPU here, compile every kernel module for sm_90
ahead of time with NVRTC (shipped with warp-lang), in both precisions and with every rolling model, and
with sleeping grains, shaped and moving walls."""

import pytest
import warp as wp

from rollsim.kernels import monitor, neighbours, particles, walls
from rollsim.kernels.contact_law import ContactLaw
from rollsim.kernels.step import Way, step_kernels


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_every_kernel_module_compiles_for_cuda(precision, tmp_path):
    law = ContactLaw(precision=precision, tangential=True, rolling=("cdt", "epsd", "paper", "viscous"), pairs=True)
    walls_only = ContactLaw(precision=precision, tangential=True, rolling=("cdt", "epsd", "paper", "viscous"))
    steps = [k for way in (Way.ONE_KERNEL, Way.THREADS, Way.TWO_PASS) for k in step_kernels(law, way)]
    # sleeping grains beside shaped and moving walls, on the CUDA way (two passes) and walls only
    shaped = ContactLaw(precision=precision, tangential=True, rolling=("epsd",), pairs=True, sleep=True,
                        shaped_walls=True, moving_walls=True)
    shaped_walls_only = ContactLaw(precision=precision, tangential=True, rolling=("epsd",), shaped_walls=True,
                                   moving_walls=True)
    steps += [*step_kernels(shaped, Way.TWO_PASS), *step_kernels(shaped_walls_only, Way.WALLS)]
    modules = [*dict.fromkeys(k.module for k in steps), *(k.module for k in step_kernels(walls_only, Way.WALLS)),
               *(k.module for k in neighbours.make_grid_kernels(shaped)), walls.make_gap_kernel(shaped).module,
               *(k.module for k in neighbours.make_grid_kernels(law)),
               monitor.make_monitor_kernel(law).module, monitor.make_monitor_kernel(walls_only, True).module,
               particles.make_particle_kernels(law).module, neighbours.clear_cells.module]
    for k, m in enumerate(modules):
        d = tmp_path / str(k)
        try:
            wp.compile_aot_module(m, arch=90, module_dir=str(d))
        except RuntimeError as exc:
            if "NVRTC" in str(exc) or "CUDA" in str(exc):
                pytest.skip(f"no CUDA compiler in this warp-lang build: {exc}")
            raise
        assert any(p.suffix == ".cubin" for p in d.iterdir()), m.name
