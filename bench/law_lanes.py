"""The contact law in the CPU's vector lanes, and what it would save the step
(``python bench/law_lanes.py --pile out/pile-large/n4000-sort1000 --doc docs/bench/law-lanes.md``; the pile is
``bench/pile_large.py``'s).

On one thread each contact's law is a chain of dependent operations (two projections, a Coulomb and a rolling
limit, each a square root and a division), and Warp's per-thread code runs one contact at a time.  Here the
same law runs in the vector lanes, 8 float32 or 4 float64 contacts at once (``law_lanes``: C++ vector
extensions through ``wp.func_native``, the scalar law's operations in its order, no fused multiply-add:
bitwise the scalar law, ``tests/test_bench_scripts.py``), and the step is rebuilt around it
(``make_batched_step``: blocks of ``BLOCK`` particles, their touching pairs gathered, the law once, the
results added up in row order; bitwise ``step_one_kernel.pair_step``, checked on the pile).  Timed, one
thread, rounds interleaved, the best of each:

1. the law alone on random contacts that take every branch: the scalar law, a contact at a time in one
   loop, against ``law_lanes`` [ns per contact] (the random contacts take the scalar law's branches at
   random, which it pays in mispredictions; the lanes compute both sides of each and select);
2. the step on the pile at rest with dt = 0 (forces only; nothing moves, so every launch does the same
   work): ``pair_step``, the batched step, and the batched step without its law call (what reading the
   rows, gathering and adding up cost) [ns per particle-step].

The law covered (``lanes_law_supported``): the linear normal law without tension, the tangential spring,
no rolling or epsd rolling, no sleep; the pair's coefficients travel with each contact.
"""


import argparse
import functools
import re
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

from rollsim.kernels.contact_law import make_contact_law
from rollsim.kernels.integrate import make_motion_struct, motion
from rollsim.kernels.neighbours import finish_step
from rollsim.kernels.primitives import FLAG_ACTIVE, SLOT_FREE, index_hint, is_moving, make_geometry, share_vector
from rollsim.kernels.rows import make_row_functions
from rollsim.kernels.step_one_kernel import launch_one_kernel_step, model_inputs, state_inputs
from rollsim.kernels.walls import make_wall_shape_struct

# particles per block of the batched step: about 80 contacts of a settled pile, 10 vectors of 8 float32 lanes
BLOCK = 32

# rows of lanes_in: the contact's geometry, both particles' velocities, its springs and its coefficients
IN = {name: k for k, name in enumerate((
    "n0", "n1", "n2", "d", "ri", "rj", "vi0", "vi1", "vi2", "wi0", "wi1", "wi2", "vj0", "vj1", "vj2", "wj0", "wj1",
    "wj2", "inertia_r", "s0", "s1", "s2", "r0", "r1", "r2", "kn", "cn", "kt", "ct", "mu", "mu_r", "kr_coef", "eta_r"))}
# rows of lanes_out: F on i, T on i, T on j, the new shear and rolling springs
OUT = {name: k for k, name in enumerate((
    "f0", "f1", "f2", "ti0", "ti1", "ti2", "tj0", "tj1", "tj2", "s0", "s1", "s2", "r0", "r1", "r2"))}
LANES_BYTES = 32


def lanes_law_supported(law) -> bool:
    """Whether ``law_lanes`` evaluates this ``ContactLaw``'s particle pairs: linear normal law without
    tension, tangential spring, rolling none or epsd, no sleep (a sleeper's resting pairs are evaluated
    without storing their springs, which the batched step does not do)."""
    return (law.pairs and law.normal == ("linear",) and law.tangential and law.rolling in ((), ("epsd",))
            and not law.tension and not law.sleep)


_BODY = r"""
#if !defined(__CUDA_ARCH__)
{
#pragma clang fp contract(off)
typedef @T@ R;
typedef R V __attribute__((vector_size(@LANES@), aligned(sizeof(@T@))));
typedef @I@ M __attribute__((vector_size(@LANES@)));
const int L = @LANES@ / sizeof(@T@);
const @T@* B = (const @T@*)lanes_in.data;
@T@* O = (@T@*)lanes_out.data;
const int S = lanes_in.shape[1];
auto splat = [](R x) { V v = {}; for (int l = 0; l < L; ++l) v[l] = x; return v; };
auto sel = [](M m, V a, V b) { return (V)((m & (M)a) | (~m & (M)b)); };
const V zero = splat(R(0.0)), one = splat(R(1.0)), half = splat(R(0.5)), DT = splat(dt);
const V c1 = splat(R(1.0e-4)), c375 = splat(R(0.375)), c3125 = splat(R(0.3125)), two = splat(R(2.0));
for (int c = 0; c < n_c; c += L) {
#define LD(k) (*(const V*)(B + (k) * S + c))
#define ST(k, v) (*(V*)(O + (k) * S + c) = (v))
    const V n0 = LD(@IN.n0@), n1 = LD(@IN.n1@), n2 = LD(@IN.n2@), d = LD(@IN.d@), ri = LD(@IN.ri@), rj = LD(@IN.rj@);
    const V kn = LD(@IN.kn@), cn = LD(@IN.cn@), kt = LD(@IN.kt@), ct = LD(@IN.ct@), mu = LD(@IN.mu@);
    /* lever arms, R*, the relative velocity at the contact point */
    const V ai = ri - half * d, aj = rj - half * d;
    const V rstar = ri * rj / (ri + rj);
    const V wi0 = LD(@IN.wi0@), wi1 = LD(@IN.wi1@), wi2 = LD(@IN.wi2@), wj0 = LD(@IN.wj0@), wj1 = LD(@IN.wj1@), wj2 = LD(@IN.wj2@);
    V vr0 = LD(@IN.vi0@) - LD(@IN.vj0@), vr1 = LD(@IN.vi1@) - LD(@IN.vj1@), vr2 = LD(@IN.vi2@) - LD(@IN.vj2@);
    const V a0 = ai * wi0 + aj * wj0, a1 = ai * wi1 + aj * wj1, a2 = ai * wi2 + aj * wj2;
    vr0 = vr0 - (a1 * n2 - a2 * n1);
    vr1 = vr1 - (a2 * n0 - a0 * n2);
    vr2 = vr2 - (a0 * n1 - a1 * n0);
    const V vn = vr0 * n0 + vr1 * n1 + vr2 * n2;
    /* normal: F_n = max(0, k_n d - c_n v_n), as Warp's max: (a >= b) ? a : ((b == b) ? b : a) */
    V fn = kn * d - cn * vn;
    fn = sel(zero >= fn, zero, sel(fn == fn, fn, zero));
    V f0 = fn * n0, f1 = fn * n1, f2 = fn * n2;
    const V vt0 = vr0 - vn * n0, vt1 = vr1 - vn * n1, vt2 = vr2 - vn * n2;
    /* tangential spring: project, increment, Coulomb */
    const V s0 = LD(@IN.s0@), s1 = LD(@IN.s1@), s2 = LD(@IN.s2@);
    V sn = s0 * n0 + s1 * n1 + s2 * n2;
    V st0 = s0 - sn * n0, st1 = s1 - sn * n1, st2 = s2 - sn * n2;
    V ss = s0 * s0 + s1 * s1 + s2 * s2;
    V u = sn * sn * (one / ss);
    V series = one + u * (half + u * (c375 + u * c3125));
    V lt2 = st0 * st0 + st1 * st1 + st2 * st2;
    V scale = sel(ss > zero, sel(u < c1, series, sel(lt2 > zero, __builtin_elementwise_sqrt(ss / lt2), zero)), one);
    const V t0 = st0 * scale + vt0 * DT, t1 = st1 * scale + vt1 * DT, t2 = st2 * scale + vt2 * DT;
    /* Warp negates a scalar as 0 - x (so -(+0) is +0), a vector component as -x: the same here */
    const V g0 = (zero - kt) * t0 - ct * vt0, g1 = (zero - kt) * t1 - ct * vt1, g2 = (zero - kt) * t2 - ct * vt2;
    const V fmax = mu * fn;
    const V mag2 = g0 * g0 + g1 * g1 + g2 * g2;
    const M slip = mag2 > fmax * fmax;
    const V cs = sel(slip, fmax / __builtin_elementwise_sqrt(mag2), one);
    const M at_limit = slip & (kt > zero);
    const V keep = sel(at_limit, zero, one), take = sel(at_limit, (zero - cs) / kt, zero);
    const V ft0 = g0 * cs, ft1 = g1 * cs, ft2 = g2 * cs;
    ST(@OUT.s0@, t0 * keep + g0 * take); ST(@OUT.s1@, t1 * keep + g1 * take); ST(@OUT.s2@, t2 * keep + g2 * take);
    f0 = f0 + ft0; f1 = f1 + ft1; f2 = f2 + ft2;
    ST(@OUT.f0@, f0); ST(@OUT.f1@, f1); ST(@OUT.f2@, f2);
    V m0 = zero, m1 = zero, m2 = zero;
#if @EPSD@
    /* epsd rolling: project, increment, the plastic limit */
    const V wr0 = wi0 - wj0, wr1 = wi1 - wj1, wr2 = wi2 - wj2;
    const V wn = wr0 * n0 + wr1 * n1 + wr2 * n2;
    const V wl0 = wr0 - wn * n0, wl1 = wr1 - wn * n1, wl2 = wr2 - wn * n2;
    const V k_r = LD(@IN.kr_coef@) * kn * rstar * rstar;
    const V c_r = LD(@IN.eta_r@) * two * __builtin_elementwise_sqrt(LD(@IN.inertia_r@) * k_r);
    const V mmax = LD(@IN.mu_r@) * rstar * fn;
    const V r0 = LD(@IN.r0@), r1 = LD(@IN.r1@), r2 = LD(@IN.r2@);
    sn = r0 * n0 + r1 * n1 + r2 * n2;
    st0 = r0 - sn * n0; st1 = r1 - sn * n1; st2 = r2 - sn * n2;
    ss = r0 * r0 + r1 * r1 + r2 * r2;
    u = sn * sn * (one / ss);
    series = one + u * (half + u * (c375 + u * c3125));
    lt2 = st0 * st0 + st1 * st1 + st2 * st2;
    scale = sel(ss > zero, sel(u < c1, series, sel(lt2 > zero, __builtin_elementwise_sqrt(ss / lt2), zero)), one);
    const V q0 = st0 * scale + wl0 * DT, q1 = st1 * scale + wl1 * DT, q2 = st2 * scale + wl2 * DT;
    const V mk0 = (zero - k_r) * q0, mk1 = (zero - k_r) * q1, mk2 = (zero - k_r) * q2;
    const V mm2 = mk0 * mk0 + mk1 * mk1 + mk2 * mk2;
    const M plastic = mm2 > mmax * mmax;
    const V cr = sel(plastic, mmax / __builtin_elementwise_sqrt(mm2), one);
    const V damp = sel(plastic, zero, c_r);
    m0 = mk0 * cr - damp * wl0; m1 = mk1 * cr - damp * wl1; m2 = mk2 * cr - damp * wl2;
    ST(@OUT.r0@, q0 * cr); ST(@OUT.r1@, q1 * cr); ST(@OUT.r2@, q2 * cr);
#endif
    /* torques: c = n x F_t, T_i = M - a_i c, T_j = -(a_j c) - M */
    const V x0 = n1 * ft2 - n2 * ft1, x1 = n2 * ft0 - n0 * ft2, x2 = n0 * ft1 - n1 * ft0;
    ST(@OUT.ti0@, m0 - ai * x0); ST(@OUT.ti1@, m1 - ai * x1); ST(@OUT.ti2@, m2 - ai * x2);
    ST(@OUT.tj0@, -(aj * x0) - m0); ST(@OUT.tj1@, -(aj * x1) - m1); ST(@OUT.tj2@, -(aj * x2) - m2);
#undef LD
#undef ST
}
}
#endif
"""


def _snippet(law) -> str:
    """The native body for ``law``: its float type, lane width, rolling model and the row numbers filled in."""
    t, i = ("float", "int") if law.precision == "float32" else ("double", "long long")
    s = (_BODY.replace("@LANES@", str(LANES_BYTES)).replace("@T@", t).replace("@I@", i)
         .replace("@EPSD@", "1" if "epsd" in law.rolling else "0"))
    s = re.sub(r"@IN\.(\w+)@", lambda m: str(IN[m.group(1)]), s)
    s = re.sub(r"@OUT\.(\w+)@", lambda m: str(OUT[m.group(1)]), s)
    if "@" in s:
        raise AssertionError("an unfilled placeholder in law_lanes' body")
    return s


def lanes_of(law) -> int:
    """Contacts per vector operation: 8 in float32, 4 in float64."""
    return LANES_BYTES // (4 if law.precision == "float32" else 8)


@functools.cache
def make_lanes_law(law):
    """``law_lanes(n_c, dt, lanes_in, lanes_out)`` for ``law`` (``lanes_law_supported``): contacts 0 ..
    n_c - 1 of ``lanes_in`` ((len(IN), C), C a multiple of ``lanes_of(law)``, columns n_c .. up to the next
    multiple read and written, their values unused) into ``lanes_out`` ((len(OUT), C)).  Without epsd the
    rolling spring rows are left as they are (the law has none)."""
    if not lanes_law_supported(law):
        raise ValueError(f"law_lanes does not cover {law}")
    ft = law.float_type

    @wp.func_native(_snippet(law))
    def law_lanes(n_c: int, dt: ft, lanes_in: wp.array2d(dtype=ft), lanes_out: wp.array2d(dtype=ft)):
        ...

    return law_lanes


_PUT = r"""
#if !defined(__CUDA_ARCH__)
{
@T@* q = (@T@*)lanes_in.data + c;
const int S = lanes_in.shape[1];
@ROWS@
}
#endif
"""
_GET3 = r"""
#if !defined(__CUDA_ARCH__)
const @T@* q = (const @T@*)lanes_out.data + row * lanes_out.shape[1] + c;
const int S = lanes_out.shape[1];
return wp::vec_t<3, @T@>(q[0], q[S], q[2 * S]);
#else
return wp::vec_t<3, @T@>();
#endif
"""
# what ``lanes_put`` writes into each row of its column: an argument's name, or a vector argument's component
_PUT_VALUES = {"n0": "n.c[0]", "n1": "n.c[1]", "n2": "n.c[2]", "d": "d", "ri": "ri", "rj": "rj",
               "vi0": "vi.c[0]", "vi1": "vi.c[1]", "vi2": "vi.c[2]", "wi0": "wi.c[0]", "wi1": "wi.c[1]", "wi2": "wi.c[2]",
               "vj0": "vj.c[0]", "vj1": "vj.c[1]", "vj2": "vj.c[2]", "wj0": "wj.c[0]", "wj1": "wj.c[1]", "wj2": "wj.c[2]",
               "inertia_r": "inertia_r", "s0": "s.c[0]", "s1": "s.c[1]", "s2": "s.c[2]", "r0": "r.c[0]", "r1": "r.c[1]",
               "r2": "r.c[2]", "kn": "p.kn", "cn": "p.cn", "kt": "p.kt", "ct": "p.ct", "mu": "p.mu", "mu_r": "p.mu_r",
               "kr_coef": "p.kr_coef", "eta_r": "p.eta_r"}
assert set(_PUT_VALUES) == set(IN)


@functools.cache
def make_lanes_io(law):
    """``lanes_put(lanes_in, c, n, d, ri, rj, vi, wi, vj, wj, inertia_r, s, r, p)``: one contact's law inputs
    (``p`` its ``PairParams``) into column c of ``lanes_in``, each row at a constant multiple of the row length
    from one address (Warp's two-index store computes each address anew, with its strides); ``lanes_get3(lanes_out, row, c)``: rows row .. row + 2
    of column c as a vector.  Returns (lanes_put, lanes_get3)."""
    cl = make_contact_law(law)
    ft, vec3, P = law.float_type, cl.vec3, cl.PairParams
    t = "float" if law.precision == "float32" else "double"
    rows = "\n".join(f"q[{IN[name]} * S] = {value};" for name, value in _PUT_VALUES.items())

    @wp.func_native(_PUT.replace("@T@", t).replace("@ROWS@", rows))
    def lanes_put(lanes_in: wp.array2d(dtype=ft), c: int, n: vec3, d: ft, ri: ft, rj: ft, vi: vec3, wi: vec3, vj: vec3,
                  wj: vec3, inertia_r: ft, s: vec3, r: vec3, p: P):
        ...

    @wp.func_native(_GET3.replace("@T@", t))
    def lanes_get3(lanes_out: wp.array2d(dtype=ft), row: int, c: int) -> vec3:
        ...

    return lanes_put, lanes_get3


@functools.cache
def make_batched_step(law, with_law: bool = True):
    """The batched step for ``law`` (``lanes_law_supported``), launched over ceil(N / ``BLOCK``) blocks in
    order on one CPU thread: a block's rows read (walls evaluated, touching pairs gathered), ``law_lanes``
    once (``with_law`` False: not at all, to time the rest; the results are then garbage), then each
    particle in index order adds its results up in row order, gives its partners their shares, stores its
    springs and takes its step, as ``step_one_kernel.pair_step`` does: the same bits (``pile_step`` checks
    them on the pile, ``tests/test_bench_scripts.py`` on a speed-pack tile)."""
    ft = law.float_type
    cl = make_contact_law(law)
    vec3 = cl.vec3
    PairParams = cl.PairParams
    contact_energy = cl.contact_energy
    rf = make_row_functions(law)
    Share = share_vector(law)
    Motion = make_motion_struct(law)
    WallShape = make_wall_shape_struct(law)
    separation = make_geometry(law)
    law_lanes = make_lanes_law(law)
    epsd = "epsd" in law.rolling
    particle_state, wall_entry, update_touch, owns = rf.particle_state, rf.wall_entry, rf.update_touch, rf.owns
    load_springs, store_springs, moving_partner, take_step, still = (rf.load_springs, rf.store_springs,
                                                                     rf.moving_partner, rf.take_step, rf.still)
    overlap_fault = rf.overlap_fault

    lanes_put, get = make_lanes_io(law)

    @wp.func
    def gather_row(
        particle_radius: wp.array(dtype=ft), particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32), wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3), wall_material: wp.array(dtype=wp.int32), wall_shape: WallShape,
        material_count: int, pair_params: wp.array(dtype=PairParams), particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32), contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3), contact_roll: wp.array2d(dtype=vec3), max_overlap: ft,
        motion: Motion, outputs: int, i: int, c0: int, lanes_in: wp.array2d(dtype=ft),
        lanes_slot: wp.array2d(dtype=wp.int32),
    ):
        """Row i's owned entries in row order (``rows.row_pass`` up to the law): its walls evaluated (their sums
        returned), each touching pair's law inputs put in column c, c0 onwards, of ``lanes_in`` (its entry, moving
        partner and coefficients in ``lanes_slot``), a pair entry not in contact untouched (its flag cleared, its
        springs zeroed); returns (wall sums as a ``Share``, the next free column)."""
        xi, vi, wi, ri, mi, inertia_i = particle_state(i, motion.particle_x, motion.particle_v,
                                                       motion.particle_omega, particle_radius, particle_material,
                                                       particle_rolling_inertia)
        dt = motion.dt
        box_len = motion.box_len
        own_f = vec3(ft(0.0), ft(0.0), ft(0.0))
        own_t = own_f
        own_e = ft(0.0)
        count = int(0)
        c = c0
        k = int(0)
        k_end = contact_id.shape[1]
        while k < k_end:
            key = contact_id[i, k]
            if key == SLOT_FREE:
                break
            if key < 0:
                touching, f, t, e = wall_entry(wall_point, wall_normal, wall_material, wall_shape, material_count,
                                               pair_params, contact_shear, contact_roll, i, k, -2 - key, xi, vi, wi,
                                               ri, mi, inertia_i, dt, max_overlap, motion.overflow, motion.step,
                                               motion.fault, outputs, True)
                if touching:
                    own_f = own_f + f
                    own_t = own_t + t
                    own_e = own_e + e
                    count += 1
                update_touch(contact_touch, contact_shear, contact_roll, i, k, touching)
            elif owns(i, key, particle_flags):
                j = index_hint(key)
                touching = bool(False)
                rj = particle_radius[j]
                delta = separation(xi, motion.particle_x[j], box_len)
                reach = ri + rj
                dist2 = wp.dot(delta, delta)
                if dist2 < reach * reach and (particle_flags[j] & FLAG_ACTIVE) != 0:
                    dist = wp.sqrt(dist2)
                    d = reach - dist
                    if d > ft(0.0) and dist > ft(0.0):
                        touching = True
                        if d > max_overlap * wp.min(ri, rj):
                            overlap_fault(motion.overflow, motion.fault, i, motion.step)
                        pi = index_hint(mi * material_count + particle_material[j])
                        p = pair_params[pi]
                        inertia_r = ft(0.0)
                        if wp.static(epsd):  # as rows.pair_entry
                            ij = particle_rolling_inertia[j]
                            inertia_r = inertia_i
                            if ij > ft(0.0):
                                inertia_r = inertia_i * ij / (inertia_i + ij)
                        s, r = load_springs(contact_shear, contact_roll, i, k, False)
                        lanes_put(lanes_in, c, delta * (ft(1.0) / dist), d, ri, rj, vi, wi, motion.particle_v[j],
                                  motion.particle_omega[j], inertia_r, s, r, p)
                        lanes_slot[c, 0] = k
                        lanes_slot[c, 1] = moving_partner(j, particle_flags)
                        lanes_slot[c, 2] = pi
                        c += 1
                if not touching:
                    update_touch(contact_touch, contact_shear, contact_roll, i, k, False)
            k += 1
        return Share(own_f[0], own_f[1], own_f[2], own_t[0], own_t[1], own_t[2], own_e, ft(count)), c

    @wp.kernel(enable_backward=False, module="unique")
    def pair_step_lanes(
        # Model:
        particle_radius: wp.array(dtype=ft),
        particle_rolling_inertia: wp.array(dtype=ft),
        particle_material: wp.array(dtype=wp.int32),
        wall_point: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        wall_shape: WallShape,
        material_count: int,
        pair_params: wp.array(dtype=PairParams),
        max_overlap: ft,
        domain_lo: vec3,
        domain_hi: vec3,
        # In:
        outputs: int,
        # State out:
        particle_flags: wp.array(dtype=wp.int32),
        contact_id: wp.array2d(dtype=wp.int32),
        contact_touch: wp.array2d(dtype=wp.int8),
        contact_shear: wp.array2d(dtype=vec3),
        contact_roll: wp.array2d(dtype=vec3),
        share: wp.array(dtype=Share),
        particle_f_out: wp.array(dtype=vec3),
        particle_t_out: wp.array(dtype=vec3),
        contact_count_out: wp.array(dtype=wp.int32),
        particle_e_out: wp.array(dtype=ft),
        motion: Motion,
        removed_out: wp.array(dtype=wp.int32),
        # Scratch (``lanes_arrays``): the block's gathered contacts, their entries, its rows' wall sums and
        # the first column of each of its rows
        lanes_in: wp.array2d(dtype=ft),
        lanes_out: wp.array2d(dtype=ft),
        lanes_slot: wp.array2d(dtype=wp.int32),
        lanes_own: wp.array(dtype=Share),
        lanes_first: wp.array(dtype=wp.int32),
    ):
        n = particle_flags.shape[0]
        first = index_hint(wp.tid()) * wp.static(BLOCK)
        last = wp.min(first + wp.static(BLOCK), n)
        c = int(0)
        i = first
        while i < last:
            lanes_first[i - first] = c
            if is_moving(particle_flags[i]):
                own, c = gather_row(particle_radius, particle_rolling_inertia, particle_material, wall_point,
                                    wall_normal, wall_material, wall_shape, material_count, pair_params,
                                    particle_flags, contact_id, contact_touch, contact_shear, contact_roll,
                                    max_overlap, motion, outputs, i, c, lanes_in, lanes_slot)
                lanes_own[i - first] = own
            i += 1
        lanes_first[last - first] = c
        if wp.static(with_law):
            law_lanes(c, motion.dt, lanes_in, lanes_out)
        i = first
        while i < last:
            if not still(particle_flags, i, outputs, particle_f_out, particle_t_out, contact_count_out,
                         particle_e_out):
                own = lanes_own[i - first]
                own_f = vec3(own[0], own[1], own[2])
                own_t = vec3(own[3], own[4], own[5])
                own_e = own[6]
                count = int(own[7])
                c = lanes_first[i - first]
                c_end = lanes_first[i - first + 1]
                while c < c_end:  # the row's touching pairs, in row order (``rows.row_pass``)
                    k = lanes_slot[c, 0]
                    jm = lanes_slot[c, 1]
                    f = get(lanes_out, wp.static(OUT["f0"]), c)
                    ti = get(lanes_out, wp.static(OUT["ti0"]), c)
                    tj = get(lanes_out, wp.static(OUT["tj0"]), c)
                    s1 = get(lanes_out, wp.static(OUT["s0"]), c)
                    r1 = vec3(ft(0.0), ft(0.0), ft(0.0))
                    if wp.static(law.rolling_spring):
                        r1 = get(lanes_out, wp.static(OUT["r0"]), c)
                    e = ft(0.0)
                    if outputs != 0:
                        ri = lanes_in[wp.static(IN["ri"]), c]
                        rj = lanes_in[wp.static(IN["rj"]), c]
                        e = ft(0.5) * contact_energy(pair_params[index_hint(lanes_slot[c, 2])],
                                                     lanes_in[wp.static(IN["d"]), c], ri * rj / (ri + rj), s1, r1)
                    store_springs(contact_shear, contact_roll, i, k, s1, r1)
                    own_f = own_f + f
                    own_t = own_t + ti
                    own_e = own_e + e
                    count += 1
                    if jm >= 0:  # -F, the torque on j, half the energy, one contact
                        nf = -f
                        share[jm] = share[jm] + Share(nf[0], nf[1], nf[2], tj[0], tj[1], tj[2], e, ft(1.0))
                    update_touch(contact_touch, contact_shear, contact_roll, i, k, True)
                    c += 1
                got = share[i]
                share[i] = Share()
                take_step(i, got, own_f, own_t, own_e, count, outputs, particle_f_out, particle_t_out,
                          contact_count_out, particle_e_out, motion, domain_lo, domain_hi, particle_flags, contact_id,
                          removed_out)
            i += 1
        if last == n:
            finish_step(motion.rebuild, motion.step)

    return pair_step_lanes




def lanes_arrays(law, state):
    """The batched step's scratch for the state's rows: the gathered inputs, the law's outputs, each contact's
    entry, moving partner and coefficients, the block's wall sums, each row's first column."""
    lanes = lanes_of(law)
    cols = (BLOCK * state.contact_id.shape[1] + 2 * lanes - 1) // lanes * lanes
    dev, ft = state.contact_id.device, law.float_type
    return [wp.zeros((len(IN), cols), dtype=ft, device=dev), wp.zeros((len(OUT), cols), dtype=ft, device=dev),
            wp.zeros((cols, 3), dtype=wp.int32, device=dev), wp.zeros(BLOCK, dtype=share_vector(law), device=dev),
            wp.zeros(BLOCK + 1, dtype=wp.int32, device=dev)]


def launch_batched(law, model, state, adv, scratch, with_law=True, outputs=True):
    args = [*model_inputs(law, model, float(np.inf)), int(outputs), *state_inputs(state, adv), state.removed, *scratch]
    wp.launch(make_batched_step(law, with_law), dim=-(-model.particle_count // BLOCK), inputs=args, device=model.device)


def law_kernels(law):
    """The law over a batch of contacts in one thread: the scalar law a contact at a time, and ``law_lanes``;
    each ``reps`` times over (one launch: no launch cost in the time)."""
    cl, ft = make_contact_law(law), law.float_type
    vec3 = cl.vec3
    law_lanes = make_lanes_law(law)

    @wp.func
    def col(b: wp.array2d(dtype=ft), k: int, c: int):
        return vec3(b[k, c], b[k + 1, c], b[k + 2, c])

    @wp.kernel(enable_backward=False, module="unique")
    def scalar(n_c: int, reps: int, dt: ft, b: wp.array2d(dtype=ft), o: wp.array2d(dtype=ft)):
        for _ in range(reps):
            c = int(0)
            while c < n_c:
                p = cl.PairParams()
                p.kn = b[wp.static(IN["kn"]), c]
                p.cn = b[wp.static(IN["cn"]), c]
                p.kt = b[wp.static(IN["kt"]), c]
                p.ct = b[wp.static(IN["ct"]), c]
                p.mu = b[wp.static(IN["mu"]), c]
                p.mu_r = b[wp.static(IN["mu_r"]), c]
                p.kr_coef = b[wp.static(IN["kr_coef"]), c]
                p.eta_r = b[wp.static(IN["eta_r"]), c]
                n = col(b, wp.static(IN["n0"]), c)
                f, f_t, m, s1, r1, ai, aj = cl.contact_pair(
                    p, n, b[wp.static(IN["d"]), c], b[wp.static(IN["ri"]), c], b[wp.static(IN["rj"]), c], False,
                    col(b, wp.static(IN["vi0"]), c), col(b, wp.static(IN["wi0"]), c), col(b, wp.static(IN["vj0"]), c),
                    col(b, wp.static(IN["wj0"]), c), b[wp.static(IN["inertia_r"]), c], col(b, wp.static(IN["s0"]), c),
                    col(b, wp.static(IN["r0"]), c), dt)
                ti, tj = cl.torques(n, f_t, m, ai, aj)
                for k in range(3):
                    o[wp.static(OUT["f0"]) + k, c] = f[k]
                    o[wp.static(OUT["ti0"]) + k, c] = ti[k]
                    o[wp.static(OUT["tj0"]) + k, c] = tj[k]
                    o[wp.static(OUT["s0"]) + k, c] = s1[k]
                    o[wp.static(OUT["r0"]) + k, c] = r1[k]
                c += 1

    @wp.kernel(enable_backward=False, module="unique")
    def lanes(n_c: int, reps: int, dt: ft, b: wp.array2d(dtype=ft), o: wp.array2d(dtype=ft)):
        for _ in range(reps):
            law_lanes(n_c, dt, b, o)

    return scalar, lanes


def random_contacts(rng, n: int, dtype) -> np.ndarray:
    """(len(IN), n) contacts of 2 mm grains (SI units) that take every branch of the law: springs in and out
    of the tangent plane and new ones (zero), fast (sliding, separating: F_n clipped at 0) and slow
    (sticking) contacts, k_t = 0 in some, plastic and elastic rolling, each pair its own coefficients."""
    b = np.zeros((len(IN), n))
    nv = rng.normal(size=(3, n))
    nv /= np.linalg.norm(nv, axis=0)
    b[IN["n0"]:IN["n0"] + 3] = nv
    b[IN["d"]] = 1e-6 + 2e-5 * rng.random(n)
    b[IN["ri"]], b[IN["rj"]] = (2e-3 * (0.8 + 0.4 * rng.random(n)) for _ in range(2))
    fast = rng.random(n) < 0.5
    for k in ("vi0", "wi0", "vj0", "wj0"):
        b[IN[k]:IN[k] + 3] = rng.normal(size=(3, n)) * np.where(fast, 0.3, 1e-4) * (10.0 if k[0] == "w" else 1.0)
    b[IN["inertia_r"]] = 1e-10 * (0.5 + rng.random(n))
    for k in ("s0", "r0"):
        v = rng.normal(size=(3, n)) * 1e-6
        t = rng.random(n) < 0.6
        v[:, t] -= (v[:, t] * nv[:, t]).sum(0) * nv[:, t]
        v[:, rng.random(n) < 0.1] = 0.0
        b[IN[k]:IN[k] + 3] = v
    b[IN["kn"]] = 1e4 * (0.5 + rng.random(n))
    b[IN["cn"]] = 0.5 * rng.random(n)
    b[IN["kt"]] = 0.8 * b[IN["kn"]] * (rng.random(n) > 0.05)
    b[IN["ct"]] = 0.5 * b[IN["cn"]]
    b[IN["mu"]] = 0.5 * rng.random(n)
    b[IN["mu_r"]] = 0.3 * rng.random(n)
    b[IN["kr_coef"]] = 2.25 * b[IN["mu_r"]] ** 2
    b[IN["eta_r"]] = 0.3 * rng.random(n)
    return b.astype(dtype)


def law_alone(law, n: int, rounds: int, reps: int) -> dict:
    """The scalar law and ``law_lanes`` on n random contacts: best ns per contact of each, and whether every
    output is the same bits."""
    lanes = lanes_of(law)
    cols = -(-n // lanes) * lanes
    dtype = np.float32 if law.precision == "float32" else np.float64
    b = np.zeros((len(IN), cols), dtype)
    b[:, :n] = random_contacts(np.random.default_rng(7), n, dtype)
    inputs = wp.array(b, dtype=law.float_type, device="cpu")
    dt = law.float_type(4e-5)
    out, best = {}, {}
    kernels = law_kernels(law)
    for name, k in zip(("scalar", "lanes"), kernels):  # the outputs to compare, and each kernel built
        o = wp.zeros((len(OUT), cols), dtype=law.float_type, device="cpu")
        wp.launch(k, dim=1, inputs=[n, 1, dt, inputs, o], device="cpu")
        out[name], best[name] = o.numpy()[:, :n].copy(), np.inf
    for _ in range(rounds):
        for name, k in zip(("scalar", "lanes"), kernels):
            t = time.perf_counter()
            wp.launch(k, dim=1, inputs=[n, reps, dt, inputs, o], device="cpu")
            wp.synchronize_device("cpu")
            best[name] = min(best[name], (time.perf_counter() - t) / (n * reps) * 1e9)
    rows = [OUT[k] for k in OUT if law.rolling or k[0] != "r"]  # without rolling there is no rolling spring
    same = bool(np.array_equal(out["scalar"][rows].view(f"i{dtype().itemsize}"),
                               out["lanes"][rows].view(f"i{dtype().itemsize}")))
    return {"scalar_ns": best["scalar"], "lanes_ns": best["lanes"], "same_bits": same}


def pile_step(pile: Path, precision: str, rounds: int, launches: int) -> dict:
    """The three steps on ``pile`` at rest, dt = 0, interleaved: best ns per particle-step of each; whether the
    batched step's forces, torques, energies, contact counts and springs are ``pair_step``'s bits."""
    import tomllib
    import pile_order  # bench/: the pile at rest, stored in cell order

    loads = tomllib.loads
    pile_order.tomllib.loads = lambda s: loads(s) | {"precision": precision}
    try:
        s0, cfg = pile_order.pile_model(pile, True)
    finally:
        pile_order.tomllib.loads = loads
    import rollsim

    solver = rollsim.Solver(s0.model, s0.state, dt=cfg["time.dt"], partial_rebuild=0.25)
    solver.run(steps=50)
    law, m, st = solver.law, solver.model, solver.state
    if not lanes_law_supported(law):
        raise SystemExit(f"{pile}: its law is not one law_lanes covers")
    adv = motion(law, m, st, solver.gravity, 0.0)
    scratch = lanes_arrays(law, st)
    names = ("pair_step", "batched", "batched without the law")
    runs = (lambda: launch_one_kernel_step(law, m, st, adv, outputs=True),
            lambda: launch_batched(law, m, st, adv, scratch, outputs=True),
            lambda: launch_batched(law, m, st, adv, scratch, with_law=False, outputs=True))
    keys = ("particle_f", "particle_t", "particle_e", "contact_count", "contact_shear", "contact_roll", "contact_touch")
    saved = {k: getattr(st, k).numpy().copy() for k in keys}
    results = []
    for run in runs[:2]:  # the same launch from the same state, twice: every output the same bits
        for k in keys:
            getattr(st, k).assign(saved[k])
        run()
        results.append({k: getattr(st, k).numpy().copy() for k in keys})
    same = all(np.array_equal(results[0][k], results[1][k]) for k in keys)
    runs[2]()  # every kernel built before the timing
    best = dict.fromkeys(names, np.inf)
    for _ in range(rounds):
        for name, run in zip(names, runs):
            for k in keys:  # each block from the same state (the last variant's results are garbage)
                getattr(st, k).assign(saved[k])
            t = time.perf_counter()
            for _ in range(launches):
                run()
            wp.synchronize_device(m.device)
            best[name] = min(best[name], (time.perf_counter() - t) / launches / m.particle_count * 1e9)
    for k in keys:
        getattr(st, k).assign(saved[k])
    from rollsim.engine.flags import is_moving as moving

    return {"n": m.particle_count, "moving": int(np.count_nonzero(moving(st.particle_flags.numpy()))), "best": best,
            "same_bits": same}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pile", required=True, help="a bench/pile_large.py pile folder (final.vtu, config.toml)")
    ap.add_argument("--contacts", type=int, default=1000, help="random contacts for the law alone")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--doc", help="the page to write")
    a = ap.parse_args(argv)
    if a.contacts < 1 or a.rounds < 1:
        sys.exit("--contacts and --rounds: at least 1")
    if not (Path(a.pile) / "final.vtu").exists():
        sys.exit(f"--pile {a.pile}: no final.vtu (bench/pile_large.py makes one)")
    wp.init()
    cmd = " ".join(["python bench/law_lanes.py"] + sys.argv[1:])
    md = [f"# The contact law in the vector lanes (`{cmd}`)", "", __doc__.split("\n\n", 1)[1].split("\nfrom")[0].strip(),
          "", "## The law alone", "", f"{a.contacts} random contacts, {a.rounds} rounds, the best of each.", "",
          "| precision | rolling | lanes | scalar law [ns per contact] | law_lanes [ns per contact] | scalar / lanes | "
          "the same bits |", "|---|---|---|---|---|---|---|"]
    from rollsim.kernels.contact_law import ContactLaw

    law_rows, step_rows = [], []
    for precision in ("float32", "float64"):
        for rolling in ((), ("epsd",)):
            law = ContactLaw(precision=precision, tangential=True, rolling=rolling, pairs=True)
            r = law_alone(law, a.contacts, a.rounds, 200)
            law_rows.append(r["scalar_ns"] / r["lanes_ns"])
            md.append(f"| {precision} | {'epsd' if rolling else 'none'} | {lanes_of(law)} | {r['scalar_ns']:.2f} | "
                      f"{r['lanes_ns']:.2f} | {r['scalar_ns'] / r['lanes_ns']:.2f} | {'yes' if r['same_bits'] else 'NO'} |")
            print(md[-1], flush=True)
    md += ["", "## The step on the pile at rest", "",
           f"`{a.pile}`, dt = 0, {a.rounds} rounds of 100 launches each, interleaved, the best of each; "
           "ns per particle-step over every particle (fixed base ones too).", "",
           "| precision | particles (moving) | pair_step [ns] | batched [ns] | batched without the law [ns] | "
           "pair_step / batched | the law's part of the batched step | batched = pair_step, bit for bit |",
           "|---|---|---|---|---|---|---|---|"]
    for precision in ("float32", "float64"):
        r = pile_step(Path(a.pile), precision, a.rounds, 100)
        b = r["best"]
        step_rows.append((b["pair_step"] / b["batched"], 1 - b["batched without the law"] / b["batched"]))
        md.append(f"| {precision} | {r['n']} ({r['moving']}) | {b['pair_step']:.1f} | {b['batched']:.1f} | "
                  f"{b['batched without the law']:.1f} | {b['pair_step'] / b['batched']:.2f} | "
                  f"{1 - b['batched without the law'] / b['batched']:.0%} | {'yes' if r['same_bits'] else 'NO'} |")
        print(md[-1], flush=True)
    laws, steps = law_rows, step_rows
    md += ["", "What it says: alone, the law in the lanes runs {:.1f}-{:.1f} times as fast as the scalar law, with the "
           "same bits.  In the step it is {:.0%}-{:.0%} of the batched step's time, so the most the lanes could save "
           "is that part of a step; reading the rows, gathering the inputs and adding up the results cost the rest, "
           "and the batched step runs at {:.2f}-{:.2f} times the speed of `pair_step`.".format(
               min(laws), max(laws), min(s[1] for s in steps), max(s[1] for s in steps),
               min(s[0] for s in steps), max(s[0] for s in steps))]
    text = "\n".join(md) + "\n"
    if a.doc:
        Path(a.doc).write_text(text)
    else:
        print(text)


if __name__ == "__main__":
    main()
