"""Shared pieces of the LIGGGHTS 3.8 input decks that the benchmarks generate (bench speed, bench/liggghts_pile.py).

Atom type 1 are the grains, type 2 the second body (base particles or a floor wall); every
per-type-pair property is written as the symmetric 2 x 2 table ``2 v11 v12 v12 v22``.
"""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path


# The density factor of frozen base spheres in a linear-law deck.  With absolute damping a frozen sphere's
# mass enters one term only, the epsd rolling inertia I_r = 1.4 m_i R_i^2 m_j R_j^2 / (m_i R_i^2 + m_j R_j^2)
# (LIGGGHTS rolling_model_epsd.h); rollsim's fixed sphere adds nothing to it (I_r = 1.4 m_i R_i^2, as for
# a wall), so a base 1e9 times denser makes LIGGGHTS' I_r rollsim's to 1e-9.
BASE_DENSITY_FACTOR = 1e9


def pair_table(v11, v12, v22) -> str:
    return f"2 {v11:.10g} {v12:.10g} {v12:.10g} {v22:.10g}"


def table3(v11, v12, v13, v22, v23, v33) -> str:
    """A symmetric 3 x 3 per-type-pair table (three atom types: the grains and two walls or bodies)."""
    return f"3 {v11:.10g} {v12:.10g} {v13:.10g} {v12:.10g} {v22:.10g} {v23:.10g} {v13:.10g} {v23:.10g} {v33:.10g}"


def linear_constants(cfg: dict) -> tuple[float, float, float, float]:
    """The linear law's constants a deck writes, from a resolved configuration: (k_n, k_t, c_n of a grain
    pair at m* = m / 2, c_n of a grain-wall pair at m* = m), c_n from contact.restitution
    (``materials.damping_from_restitution``) with m the mass of a sphere of particles.radius."""
    from ..engine.materials import damping_from_restitution

    r0, rho = cfg["particles.radius"], cfg["particles.density"]
    m0 = rho * 4 / 3 * math.pi * r0**3
    kn = cfg["contact.kn"]
    e = cfg["contact.restitution"]
    return kn, cfg["contact.kt_over_kn"] * kn, damping_from_restitution(e, kn, m0 / 2), damping_from_restitution(e, kn, m0)


def stl_facet(lines: list, tri, normal):
    """One ASCII-STL facet (a triangle of three (x, y, z) vertices and its normal) appended to ``lines``."""
    lines.append(f" facet normal {normal[0]:.8g} {normal[1]:.8g} {normal[2]:.8g}\n  outer loop")
    lines += [f"   vertex {v[0]:.10g} {v[1]:.10g} {v[2]:.10g}" for v in tri]
    lines.append("  endloop\n endfacet")


def material_fixes(kn, kt, cn, ct, mu, mu_r, eta_r) -> list[str]:
    """``fix property/global`` lines of hooke/stiffness with absolute damping: kn, kt, mu, mu_r, eta_r the
    same for every pair; cn, ct (gamman_abs, gammat_abs) as (grain-grain, grain-type 2, type 2-type 2)."""
    return [
        f"fix m1 all property/global kn peratomtypepair {pair_table(kn, kn, kn)}",
        f"fix m2 all property/global kt peratomtypepair {pair_table(kt, kt, kt)}",
        f"fix m3 all property/global gamman_abs peratomtypepair {pair_table(*cn)}",
        f"fix m4 all property/global gammat_abs peratomtypepair {pair_table(*ct)}",
        f"fix m5 all property/global coefficientFriction peratomtypepair {pair_table(mu, mu, mu)}",
        f"fix m6 all property/global coefficientRollingFriction peratomtypepair {pair_table(mu_r, mu_r, mu_r)}",
        f"fix m7 all property/global coefficientRollingViscousDamping peratomtypepair "
        f"{pair_table(eta_r, eta_r, eta_r)}",
    ]


def hertz_fixes(youngs, poisson, restitution, mu, mu_r, eta_r) -> list[str]:
    """``fix property/global`` lines of ``model hertz``: both types of the same material (youngs [Pa],
    poisson [-]; ``peratomtype`` takes one value per type, without the count); restitution, mu, mu_r, eta_r
    the same for every pair.  LIGGGHTS derives E*, G*, beta and the Tsuji damping from them as rollsim's
    ``materials.HertzMindlin`` does."""
    def per_type(v):
        return f"{v:.10g} {v:.10g}"

    def per_pair(v):
        return pair_table(v, v, v)

    return [
        f"fix m1 all property/global youngsModulus peratomtype {per_type(youngs)}",
        f"fix m2 all property/global poissonsRatio peratomtype {per_type(poisson)}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair {per_pair(restitution)}",
        f"fix m4 all property/global coefficientFriction peratomtypepair {per_pair(mu)}",
        f"fix m5 all property/global coefficientRollingFriction peratomtypepair {per_pair(mu_r)}",
        f"fix m6 all property/global coefficientRollingViscousDamping peratomtypepair {per_pair(eta_r)}",
    ]


def _command(deck: str, procs: int) -> list[str]:
    cmd = ["liggghts", "-in", deck, "-log", "log.liggghts"]
    if procs > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(procs)] + cmd
    return cmd


class Started:
    """A LIGGGHTS run in the background (``start_deck``): ``wait()`` gives its wall seconds and raises
    ``subprocess.CalledProcessError`` as ``run_deck`` does when it failed."""

    def __init__(self, workdir: Path, deck: str, procs: int = 1):
        self.cmd = _command(deck, procs)
        self._screen = open(workdir / "screen.txt", "w")  # '-screen none' crashes this build during insertion
        self.t0 = time.perf_counter()
        self.proc = subprocess.Popen(self.cmd, cwd=workdir, stdout=self._screen, stderr=subprocess.STDOUT)

    def wait(self) -> float:
        rc = self.proc.wait()
        wall = time.perf_counter() - self.t0
        self._screen.close()
        if rc != 0:
            raise subprocess.CalledProcessError(rc, self.cmd)
        return wall

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._screen.close()


def start_deck(workdir: Path, deck: str, procs: int = 1) -> Started:
    """Start ``liggghts -in deck`` in workdir without waiting (to run beside a rollsim run, one core each)."""
    return Started(workdir, deck, procs)


def run_deck(workdir: Path, deck: str, procs: int = 1) -> float:
    """Run ``liggghts -in deck`` in workdir (screen output to screen.txt, log to log.liggghts); wall seconds."""
    return start_deck(workdir, deck, procs).wait()
