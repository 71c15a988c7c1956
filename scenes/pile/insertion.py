"""The poured pile's insertion: where a batch of particles goes in the insertion cylinder (a jittered
lattice or uniform Monte Carlo sites, never onto a particle already there) and its activation on the
device (``Pour``)."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

import rollsim as rs
from rollsim.engine.flags import is_active, is_moving
from rollsim.kernels.particles import make_particle_kernels


def insertion_sites(cfg: dict) -> int:
    """How many particles of the largest radius the insertion cylinder holds without overlap (the
    lattice of ``Pour.insert``: pitch 2.05 r_max)."""
    rmax = cfg["particles.radius"] * (1.0 + cfg["particles.radius_spread"])
    rc, hc = cfg["pour.radius"], cfg["pour.height"]
    pitch = 2.05 * rmax
    if rc < rmax or hc < 2 * rmax:
        return 0
    nz = int((hc - 2 * rmax + 1e-12) // pitch) + 1
    if (rc - rmax) / pitch > 2000:  # a huge cylinder: the area ratio is exact enough (and cheap)
        return int(min(math.pi * (rc - rmax) ** 2 / pitch**2 * nz, 2**62))
    g = np.arange(-rc + rmax, rc - rmax + 1e-12, pitch)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    return int(np.count_nonzero(np.hypot(gx, gy) <= rc - rmax)) * nz


def near_pairs(a: np.ndarray, b: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs (i, j) of points a[i], b[j] with |a_i - b_j| <= ``reach`` on every axis, and some
    farther (those in neighbouring cells of side ``reach``); no pair nearer than ``reach`` is missed.  A
    cell list (NumPy, no loop over the points): b binned, each a looked up in its 27 neighbour cells."""
    if not len(a) or not len(b):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    lo = np.minimum(a.min(0), b.min(0))
    ca = np.floor((a - lo) / reach).astype(np.int64) + 1  # + 1: a neighbour cell index is never negative
    cb = np.floor((b - lo) / reach).astype(np.int64) + 1
    dims = np.maximum(ca.max(0), cb.max(0)) + 2

    def key(c):
        return (c[..., 2] * dims[1] + c[..., 1]) * dims[0] + c[..., 0]

    kb = key(cb)
    order = np.argsort(kb, kind="stable")
    cells, start, count = np.unique(kb[order], return_index=True, return_counts=True)
    off = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 3)
    kn = key(ca[:, None, :] + off[None, :, :]).ravel()  # (len(a) * 27) neighbour cells
    pos = np.minimum(np.searchsorted(cells, kn), len(cells) - 1)
    hit = cells[pos] == kn
    ia = np.repeat(np.arange(len(a)), 27)[hit]
    st, ct = start[pos[hit]], count[pos[hit]]
    i = np.repeat(ia, ct)
    first = np.repeat(np.cumsum(ct) - ct, ct)
    j = order[np.repeat(st, ct) + np.arange(int(ct.sum())) - first]
    return i, j


def clear_of(cand: np.ndarray, xe: np.ndarray, re: np.ndarray, rmax: float) -> np.ndarray:
    """The candidate sites (spheres of radius rmax) that overlap none of the spheres (xe, re): a site is
    dropped where |c - x_e| <= rmax + r_e + 1e-9 (the norm as ``np.linalg.norm`` computes it, tested only
    on the pairs a cell list finds within reach: ``tests/test_pile.py`` holds this to the all-pairs test)."""
    if not len(xe) or not len(cand):
        return cand
    i, j = near_pairs(cand, xe, rmax + float(re.max()) + 1e-6)
    d = np.linalg.norm(cand[i] - xe[j], axis=1)
    hit = np.zeros(len(cand), dtype=bool)
    hit[i[d <= rmax + re[j] + 1e-9]] = True  # not (d > limit): a nan distance drops the site, as before
    hit[i[np.isnan(d)]] = True
    return cand[~hit]


def random_sites(rng, want: int, zb: float, rc: float, hc: float, rmax: float, xe, re, tries: int = 10000):
    """Up to ``want`` sites uniform in the cylinder (axis z, radius rc, from zb to zb + hc), each a sphere of
    radius rmax wholly inside it, clear of each other and of the spheres (xe, re) already there: Monte Carlo
    with ``tries`` candidates at most (LIGGGHTS ``insert/rate/region ... overlapcheck yes ntry_mc``).  A
    candidate is taken when it is clear of every site taken before it (farther than 2 rmax + 1e-9), in the
    order drawn.  The distances are those of the pairs a cell list finds (``near_pairs``, NumPy), so only the
    greedy choice itself, over the candidates that conflict with an earlier one, runs one at a time."""
    out = np.zeros((0, 3))
    lim = 2 * rmax + 1e-9
    left = tries
    while len(out) < want and left > 0:
        n = min(left, 4 * want)
        left -= n
        rho = (rc - rmax) * np.sqrt(rng.uniform(0.0, 1.0, n))  # uniform over the disc's area
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        cand = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(zb + rmax, zb + hc - rmax, n)])
        # clear of the spheres there and of the sites of earlier rounds (spheres of rmax: the same limit);
        # one too near an earlier candidate of this round is not taken if that one was (not (d > lim): a
        # nan distance takes no site)
        cand = clear_of(clear_of(cand, xe, re, rmax), out, np.full(len(out), rmax), rmax)
        i, j = near_pairs(cand, cand, 2.5 * rmax)
        i, j = i[j < i], j[j < i]
        hit = ~(np.linalg.norm(cand[j] - cand[i], axis=1) > lim)
        i, j = i[hit], j[hit]
        order = np.argsort(i, kind="stable")
        i, j = i[order], j[order]
        start = np.searchsorted(i, np.arange(len(cand) + 1))
        taken = np.zeros(len(cand), dtype=bool)
        room = want - len(out)
        for k in range(len(cand)):
            if room == 0:
                break
            if start[k] < start[k + 1] and taken[j[start[k]:start[k + 1]]].any():
                continue
            taken[k] = True
            room -= 1
        out = np.concatenate([out, cand[taken]])
    return out


class Pour:
    """Host-side insertion: places a batch of particles without overlaps, then activates it on the device."""

    def __init__(self, cfg, solver, first, radii, rng, z_base):
        self.cfg, self.solver, self.first, self.radii, self.rng = cfg, solver, first, radii, rng
        self.inserted = 0
        self.clamped = 0  # batches poured from below pour.gap because the domain top was reached
        self.z_base = z_base
        self.activate = make_particle_kernels(solver.law)
        self.due = 0.0  # fractional particles owed by the rate

    def snapshot(self) -> dict:
        """What a checkpoint keeps of the pour (JSON-able): the count inserted, the fraction owed, the
        clamped batches and the random generator's state; ``restore`` sets them back."""
        return {"inserted": self.inserted, "due": self.due, "clamped": self.clamped, "rng": self.rng.bit_generator.state}

    def restore(self, saved: dict) -> None:
        self.inserted, self.due = int(saved["inserted"]), float(saved["due"])
        self.clamped = int(saved.get("clamped", 0))
        self.rng.bit_generator.state = saved["rng"]

    def region_bottom(self, x, v, active):
        if not self.cfg["pour.follow"]:
            return self.cfg["pour.z"]
        rc = self.cfg["pour.radius"]
        near = active & (np.hypot(x[:, 0], x[:, 1]) < rc + 4 * self.cfg["particles.radius"]) & \
            (np.linalg.norm(v, axis=1) < 0.05)
        top = self.z_base if not np.any(near) else float(np.max(x[near, 2] + self.solver.model.radius_np[near]))
        return max(top, self.z_base) + self.cfg["pour.gap"]

    def insert(self, dt_elapsed):
        cfg = self.cfg
        n_total = len(self.radii)
        self.due += cfg["pour.rate"] * dt_elapsed
        want = min(int(self.due), n_total - self.inserted)
        if want <= 0:
            return 0
        st = self.solver.state
        flags = st.particle_flags.numpy()
        x = st.particle_x.numpy().astype(float)
        v = st.particle_v.numpy().astype(float)
        active = is_active(flags)
        zb = self.region_bottom(x, v, is_moving(flags))
        rc, hc = cfg["pour.radius"], cfg["pour.height"]
        rmax = float(self.radii.max())
        top = float(self.solver.model.grid.hi_np[2])  # site centres stay r_max below the cylinder top
        if zb + hc > top:
            # the pile grew taller than the domain allows for (a narrow pile of few large particles): pour from
            # as high as the domain allows instead (sites overlapping the pile are dropped below, as always)
            zb = top - hc
            self.clamped += 1
        if rc < rmax or hc < 2 * rmax:
            raise rs.ConfigError("pour.radius/pour.height", (rc, hc), f"a cylinder that holds a particle of radius "
                                 f"{rmax:.3g} m")
        near = active & (x[:, 2] > zb - 2 * rmax) & (np.hypot(x[:, 0], x[:, 1]) < rc + 2 * rmax)
        if cfg["pour.sites"] == "random":
            pick = random_sites(self.rng, want, zb, rc, hc, rmax, x[near], self.solver.model.radius_np[near])
            return self._activate(pick)
        # candidate sites: a jittered lattice of pitch 2.05 r_max inside the cylinder (no mutual overlaps)
        pitch = 2.05 * rmax
        g = np.arange(-rc + rmax, rc - rmax + 1e-12, pitch)
        gz = np.arange(zb + rmax, zb + hc - rmax + 1e-12, pitch)
        cand = np.stack(np.meshgrid(g, g, gz, indexing="ij"), -1).reshape(-1, 3)
        cand = cand[np.hypot(cand[:, 0], cand[:, 1]) <= rc - rmax]
        cand += self.rng.uniform(-0.02, 0.02, cand.shape) * rmax
        cand = clear_of(cand, x[near], self.solver.model.radius_np[near], rmax)  # not onto particles in the cylinder
        k = min(want, len(cand))
        return self._activate(cand[self.rng.choice(len(cand), size=k, replace=False)] if k else cand[:0])

    def _activate(self, pick):
        """Activate the next len(pick) particles at the sites ``pick``, falling at pour.speed."""
        k = len(pick)
        if k == 0:
            return 0  # the cylinder is full this time; the rate debt carries over
        cfg, st = self.cfg, self.solver.state
        vel = np.zeros((k, 3))
        vel[:, 2] = -cfg["pour.speed"]
        ft = np.float64 if self.solver.law.precision == "float64" else np.float32
        vec3 = self.solver.model.vec3
        dev = self.solver.model.device
        wp.launch(self.activate, dim=k, inputs=[self.first + self.inserted, wp.array(pick.astype(ft), dtype=vec3, device=dev),
                                               wp.array(vel.astype(ft), dtype=vec3, device=dev), st.particle_flags,
                                               st.particle_x, st.particle_v, st.particle_omega, st.particle_q],
                  device=dev)
        self.inserted += k
        self.due -= k
        return k
