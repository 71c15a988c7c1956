"""Neighbour search: a dense cell list over the domain box, rebuilt every step by kernels only.

Cells are cubes of side h >= 2 R_max (R_max: the largest radius), so every particle
touching particle i has its centre in one of the 27 cells around i's cell.  Each
cell holds up to ``cell_capacity`` particle indices.  Building the list:

1. ``clear_cells``      count[c] = 0 for every cell;
2. ``bin_particles``    each active particle takes a place in its cell with an atomic
                        counter (an overfull cell sets ``overflow[0] = 2``: never silent);
3. ``sort_cells``       each cell sorts its indices ascending (insertion sort), so the
                        candidate order, and with it the force summation order, does not
                        depend on the order the atomics ran in: results are the same on
                        every run and on the CPU and CUDA devices.

Everything is a kernel launch, so the whole step (binning included) can be captured in
a graph and replayed without a host round trip.  wp.HashGrid would do the binning too,
but its CPU build is a host call that a CPU graph does not record, and the DESIGN notes
measured its fixed cost growing with dim^3.

Particles outside the domain box are removed (``remove_outside``: flag cleared, counted)
before binning, so every binned particle lies inside the grid; along a periodic axis
(``law.periodic``) they are wrapped back instead, x <- lo + (x - lo) - L floor((x - lo) / L).
Cells may be boxes (h_x, h_y, h_z all >= 2 R_max): a periodic axis needs a whole number
of cells, at least 3, across its length.
"""

import functools

import warp as wp

from .contact_law import ContactLaw
from .forces import FLAG_ACTIVE, FLAG_FIXED


@wp.kernel(enable_backward=False)
def clear_cells(cell_count: wp.array(dtype=wp.int32)):
    cell_count[wp.tid()] = 0


@wp.kernel(enable_backward=False)
def sort_cells(cell_count: wp.array(dtype=wp.int32), cell_particles: wp.array2d(dtype=wp.int32)):
    c = wp.tid()
    n = wp.min(cell_count[c], cell_particles.shape[1])
    for a in range(1, n):
        key = cell_particles[c, a]
        b = a - 1
        while b >= 0 and cell_particles[c, b] > key:
            cell_particles[c, b + 1] = cell_particles[c, b]
            b -= 1
        cell_particles[c, b + 1] = key


@functools.cache
def make_grid_kernels(law: ContactLaw):
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    periodic = law.periodic

    @wp.func
    def wrap(x: ft, lo: ft, length: ft):
        """x wrapped into [lo, lo + length) (unchanged when inside)."""
        y = x
        if x < lo or x >= lo + length:
            u = x - lo
            u = u - length * wp.floor(u / length)
            if u >= length:  # rounding
                u = ft(0.0)
            y = lo + u
        return y

    @wp.kernel(enable_backward=False, module="unique")
    def remove_outside(
        domain_lo: vec3,
        domain_hi: vec3,
        box_len: vec3,
        particle_x: wp.array(dtype=vec3),
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        removed_out: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        f = particle_flags[i]
        if (f & FLAG_ACTIVE) == 0 or (f & FLAG_FIXED) != 0:
            return
        x = particle_x[i]
        if wp.static(periodic[0]):
            x[0] = wrap(x[0], domain_lo[0], box_len[0])
        if wp.static(periodic[1]):
            x[1] = wrap(x[1], domain_lo[1], box_len[1])
        if wp.static(periodic[2]):
            x[2] = wrap(x[2], domain_lo[2], box_len[2])
        if wp.static(periodic[0] or periodic[1] or periodic[2]):
            particle_x[i] = x
        inside = True
        for k in range(3):
            if not (x[k] >= domain_lo[k] and x[k] <= domain_hi[k]):  # also catches NaN
                inside = False
        if not inside:
            particle_flags[i] = 0
            for k in range(contact_id.shape[1]):
                contact_id[i, k] = -1
            wp.atomic_add(removed_out, 0, 1)

    @wp.kernel(enable_backward=False, module="unique")
    def bin_particles(
        domain_lo: vec3,
        inv_h: vec3,
        dims: wp.vec3i,
        particle_x: wp.array(dtype=vec3),
        particle_flags: wp.array(dtype=wp.int32),
        cell_count: wp.array(dtype=wp.int32),
        cell_particles: wp.array2d(dtype=wp.int32),
        overflow_out: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        if (particle_flags[i] & FLAG_ACTIVE) == 0:
            return
        x = particle_x[i]
        cx = int(wp.floor((x[0] - domain_lo[0]) * inv_h[0]))
        cy = int(wp.floor((x[1] - domain_lo[1]) * inv_h[1]))
        cz = int(wp.floor((x[2] - domain_lo[2]) * inv_h[2]))
        cx = wp.clamp(cx, 0, dims[0] - 1)
        cy = wp.clamp(cy, 0, dims[1] - 1)
        cz = wp.clamp(cz, 0, dims[2] - 1)
        c = (cz * dims[1] + cy) * dims[0] + cx
        slot = wp.atomic_add(cell_count, c, 1)
        if slot < cell_particles.shape[1]:
            cell_particles[c, slot] = i
        else:
            overflow_out[0] = 2

    return remove_outside, bin_particles


def launch_neighbour_update(law: ContactLaw, model, state, record: bool = False):
    """Remove particles outside the domain, then rebuild the cell list (all launches); ``record``: return
    the four ``wp.Launch`` objects to replay instead."""
    remove_outside, bin_particles = make_grid_kernels(law)
    g = model.grid
    dev = model.device
    return [
        wp.launch(remove_outside, dim=model.particle_count, inputs=[g.lo, g.hi, g.length, state.particle_x,
                                                                   state.particle_flags, state.contact_id,
                                                                   state.removed], device=dev, record_cmd=record),
        wp.launch(clear_cells, dim=g.cell_total, inputs=[state.cell_count], device=dev, record_cmd=record),
        wp.launch(bin_particles, dim=model.particle_count, inputs=[g.lo, g.inv_h, g.dims, state.particle_x,
                                                                  state.particle_flags, state.cell_count,
                                                                  state.cell_particles, state.overflow], device=dev,
                  record_cmd=record),
        wp.launch(sort_cells, dim=g.cell_total, inputs=[state.cell_count, state.cell_particles], device=dev,
                  record_cmd=record),
    ]
