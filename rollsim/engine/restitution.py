"""The damping that makes a no-tension impact return the restitution asked for (``contact.restitution_mode
= exact``), for the linear spring-dashpot and the Hertz law with Tsuji's dashpot.

Why it is needed.  The usual damping for a restitution e (``tsuji``: the linear law's
zeta = -ln e / sqrt(pi^2 + ln^2 e), c_n = 2 zeta sqrt(m* k_n); the Hertz law's beta = ln e / sqrt(ln^2 e +
pi^2), Tsuji, Tanaka & Ishida 1992) is derived for a contact that lasts until the overlap is back to zero,
the dashpot pulling at the end.  A contact whose normal force is clipped at zero (rollsim's default, and
LIGGGHTS' ``limitForce on``) ends earlier, when k d + c d' reaches 0, while the grains still separate: the
dashpot's pull is lost and the grain leaves faster (Schwager & Poeschel 2007, Granular Matter 9:465, for
the linear law).  With ``tsuji`` an input of 0.5 returns about 0.55 (Hertz, docs/hertz-impact.md).

What ``exact`` solves.  In the contact's own units (overlap and time scaled so that the impact speed is 1
and the elastic term has coefficient 1) the impact depends on the damping alone:

    linear:  x'' = -x - 2 zeta x'                        F ~ x + 2 zeta x'
    Hertz:   x'' = -x^(3/2) - sqrt(5) |beta| x^(1/4) x'   F ~ x^(3/2) + sqrt(5) |beta| x^(1/4) x'

(the Hertz form: m* d'' = -(4/3) E* sqrt(R*) d^(3/2) - 2 sqrt(5/6) |beta| sqrt(S_n m*) d', S_n = 2 E*
sqrt(R* d), scaled by d = v T x, T^2 = m* / (K sqrt(d)), K = (4/3) E* sqrt(R*): the ratio of the two terms
is sqrt(5) |beta|), from x = 0, x' = 1 until F first reaches 0; the restitution is -x' there.  The
function e(damping) is tabulated once, by fourth-order Runge-Kutta (step 2e-5 in these units) over a
grid of damping values, for all of them at once, and inverted by interpolation: the damping that gives e
exactly (to ~1e-6: ``tests/test_restitution.py`` checks the table and a DEM impact of each law).
"""

from __future__ import annotations

import functools
import math

import numpy as np

MODES = ("tsuji", "exact")
STEP = 5e-4  # the tabulation's RK4 step, in the contact's units (an impact lasts about 3)
START = 1e-3  # the integration starts here from the impact's series x = t - t^2 ..., x' = 1 - ...
GRID = 201  # damping values tabulated
E_MIN = 0.05  # the lowest restitution ``exact`` reaches (the table's heaviest damping)


def _clipped(law: str, damping: np.ndarray) -> np.ndarray:
    """The restitution of a no-tension impact for each damping value (zeta for the linear law, |beta| for
    the Hertz law), in the scaled form of the module docstring."""
    d = np.asarray(damping, dtype=float)
    # the first instant from the series at t -> 0 (the Hertz damping's x^(1/4) is not smooth at x = 0, so
    # Runge-Kutta starts past it): linear x = t - zeta t^2, x' = 1 - 2 zeta t; Hertz x = t - (4 sqrt(5) |beta|
    # / 45) t^(9/4), x' = 1 - (sqrt(5) |beta| / 5) t^(5/4), to O(t^(5/2))
    t0 = START
    if law == "linear":
        x = t0 - d * t0**2
        v = 1.0 - 2.0 * d * t0
    else:
        x = t0 - 4.0 * math.sqrt(5.0) * d / 45.0 * t0**2.25
        v = 1.0 - math.sqrt(5.0) * d / 5.0 * t0**1.25
    e = np.full_like(d, np.nan)
    live = np.ones(d.shape, dtype=bool)

    if law == "linear":
        def force(x, v):
            return x + 2.0 * d * v
    else:
        s5 = math.sqrt(5.0)

        def force(x, v):
            xp = np.maximum(x, 0.0)
            return xp**1.5 + s5 * d * xp**0.25 * v

    def acc(x, v):
        return -force(x, v)

    h = STEP
    f_prev = force(x, v)
    for _ in range(int(12.0 / h)):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        xn = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        vn = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        fn = force(xn, vn)
        ended = live & (fn <= 0.0) & (f_prev > 0.0)
        if ended.any():  # the force's zero between the two steps, by linear interpolation
            w = f_prev[ended] / (f_prev[ended] - fn[ended])
            e[ended] = -(v[ended] + w * (vn[ended] - v[ended]))
            live &= ~ended
        if not live.any():
            break
        x, v, f_prev = np.where(live, xn, x), np.where(live, vn, v), np.where(live, fn, f_prev)
    return e


def _grid(law: str) -> np.ndarray:
    """The damping values tabulated: up to a restitution below 0.05, squared spacing (dense where e -> 1, where
    the response bends most against the damping)."""
    top = 3.0 if law == "linear" else 2.5
    return top * np.linspace(0.0, 1.0, GRID) ** 2


@functools.cache
def table(law: str) -> tuple[np.ndarray, np.ndarray]:
    """(damping values, restitution of a no-tension impact) for ``law`` ('linear' or 'hertz'), restitution
    falling as the damping grows."""
    damping = _grid(law)
    return damping, _clipped(law, damping)


def damping_for(law: str, e: float) -> float:
    """zeta (linear) or |beta| (Hertz) whose no-tension impact returns e (0 for e >= 1)."""
    if e >= 1.0:
        return 0.0
    d, r = table(law)
    if not r[-1] <= e:
        from ..errors import ConfigError

        raise ConfigError("contact.restitution", e, f">= {r[-1]:.4g} with contact.restitution_mode = exact (the "
                          "heaviest damping it tabulates)")
    return float(np.interp(e, r[::-1], d[::-1]))


PHASES = 32  # where in a step the contact begins: the discrete response is averaged over this many


def _discrete(law: str, damping: np.ndarray, h: float) -> np.ndarray:
    """The restitution of a no-tension impact under rollsim's own semi-implicit Euler step of scaled size h
    (module docstring's units: the impact speed 1, the elastic coefficient 1), for each damping value,
    averaged over ``PHASES`` evenly spread places in a step where the contact begins.  The step, as
    ``kernels/integrate.py`` takes it: the force from the overlap and speed at the step's start, clipped at
    zero, then v += h f, then x += h v; the contact begins at the first step with x > 0 (x = phi h, phi in
    (0, 1]) and the restitution is the speed once the grain has left (x <= 0)."""
    d = np.repeat(np.asarray(damping, dtype=float)[:, None], PHASES, axis=1)
    x = np.broadcast_to(h * (np.arange(PHASES) + 0.5) / PHASES, d.shape).copy()
    v = np.ones_like(d)
    e = np.full_like(d, np.nan)
    live = np.ones(d.shape, dtype=bool)
    s5 = math.sqrt(5.0)
    for _ in range(int(40.0 / h) + 10):
        xp = np.maximum(x, 0.0)
        f = xp + 2.0 * d * v if law == "linear" else xp**1.5 + s5 * d * xp**0.25 * v
        v = np.where(live, v - h * np.maximum(f, 0.0), v)
        x = np.where(live, x + h * v, x)
        left = live & (x <= 0.0)
        e[left] = -v[left]
        live &= ~left
        if not live.any():
            break
    return np.nanmean(e, axis=1)


def discrete_damping(law: str, e: float, h: float) -> float:
    """zeta (linear) or |beta| (Hertz) whose impact under rollsim's step of scaled size h returns e on average
    over where in a step the contact begins (``_discrete``); 0 for e >= 1."""
    if e >= 1.0:
        return 0.0
    d = _grid(law)
    r = _discrete(law, d, h)
    r = np.minimum.accumulate(r)  # monotone falling, for the inversion (it is, but for rounding)
    if not r[-1] <= e:
        from ..errors import ConfigError

        raise ConfigError("contact.restitution", e, f">= {r[-1]:.4g} with contact.restitution_mode = exact at this time "
                          "step (the heaviest damping it tabulates)")
    return float(np.interp(e, r[::-1], d[::-1]))


def tsuji_zeta(e: float) -> float:
    """The linear law's zeta for e with the contact lasting to zero overlap (``tsuji`` mode)."""
    return 0.0 if e >= 1.0 else -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2)


def zeta(e: float, mode: str = "tsuji") -> float:
    """The linear law's damping ratio for restitution e in ``mode``."""
    return tsuji_zeta(e) if mode == "tsuji" else damping_for("linear", e)


def beta(e: float, mode: str = "tsuji") -> float:
    """The Hertz law's beta (negative, LIGGGHTS' sign) for restitution e in ``mode``."""
    if e >= 1.0:
        return 0.0
    if mode == "tsuji":
        return math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)
    return -damping_for("hertz", e)
