"""The statistics of a calibration: the value x* of a parameter x (e.g. rolling.mu_r) at which a simulated
quantity y (e.g. the angle of repose) reproduces a measured target, with a 95 % interval that holds x* on
any monotone response, whatever its shape; and where to run next.

The model: nothing but monotonicity.  The runs at a level x give y = f(x) + e, e ~ N(0, sigma^2) the
run-to-run scatter (the same at every x; sigma = 0 for a deterministic scene), f monotone over the
bracket [lo, hi] the user gives (its direction read from the runs at the two ends).  The laboratory
reports T with a 95 % half-width U: the true value is T_0 = T - e_T, e_T ~ N(0, sigma_T^2), sigma_T =
U / 1.96, and x* is where f(x*) = T_0.  No curve is fitted to decide where x* is not: a line or a
parabola through levels far apart misses a response that is 1 / x, saturating or kinked (the cdt ball's
stopping distance is 1 / mu_r: a parabola through 0.04, 0.12 and 0.2 misses its root by 19 %), and its
miss is not in any interval built from the scatter.

The interval (test inversion, with monotonicity; the principle of probabilistic bisection, Horstein 1963,
Waeber, Frazier & Henderson 2013).  A level x with n runs and mean m is *below* the target when
s (m - T) < -c(n) and *above* it when s (m - T) > c(n) (s the direction), where

    c(n) = q sqrt(sigma_T^2 + s_p^2 / n),      q = t_{0.975, nu}

with s_p^2 the pooled pure error (each level's runs about their own mean: no curve enters it) and nu the
Welch-Satterthwaite degrees of freedom of the sum (infinite where the laboratory's part is exact, as with
sigma = 0).  Each statement is a one-sided test at 2.5 %: a level at or above x* is called below only if
its mean, or the laboratory's T, erred by more than c, and monotonicity carries the statement to every x
on that side of it.  So x* lies in

    [L, H] = [the highest level below the target, the lowest level above it]

unless a test at one of the two levels next to x* erred: at most 2.5 % on each side.  Where no level is
below (above) the target, the interval reaches the bracket's end: it holds x* if x* is in the bracket (the
user's statement), and the result says it is bounded there by the bracket alone.  For a deterministic
scene (sigma = 0: two seeds give the same bits, or the scene has no seed) c = U exactly, the interval is
{x : |f(x) - T| <= U} to the levels' resolution (f^-1(T -+ U) with U > 0, the root's bracket with U =
0), and it holds x* exactly when the laboratory's error is within its U: 95 %.

The estimate: the root of the straight line through the means of the two levels that straddle T (the
secant of the last bracket; its error is the curvature's over that bracket, which the design shrinks).

Where to run next (``next_levels``).  The interval can narrow only at its ends, so each new level goes
into the gap between an end and the nearest level not yet on its side (the larger of the two gaps),
at the point where the secant through the gap's two levels predicts the end's threshold T -+ c: a
bracketing root-finder on f = T - c and f = T + c (regula falsi, kept 5 % inside the gap, and bisection
where the secant leaves it), each level run ``k`` times at once and never again, so that no level's test
is looked at after each of its runs (a level sampled until it is called would be called wrongly far more
than 2.5 % of the time).  When both gaps are within the tolerance the ends sit at their thresholds; the
width left is then the laboratory's and the scatter's, and new levels get twice the runs (c shrinks
towards the laboratory's q sigma_T).  A deterministic scene: one run per level, and a third root-finder
for the estimate (f = T), each to the tolerance.  A bracket end not yet on its side gets more runs
(doubling) before the design goes on: it must be called for the interval to be bounded.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .stats import t_quantile

Z95 = 1.959963984540054  # the normal 97.5 % quantile: a laboratory's 95 % half-width U is 1.96 sigma_T
INSIDE = 0.05  # a new level keeps this fraction of its gap from either end (the root-finder's safeguard)
END_RUNS = 16  # the most runs a bracket end gets while it is not yet called (then the interval stays open)


def pure_error(levels: dict) -> tuple[float, int]:
    """(s_p^2, degrees of freedom): the pooled variance of each level's runs about their own mean (levels with
    two runs or more); (nan, 0) without replicates."""
    ss, dof = 0.0, 0
    for ys in levels.values():
        if len(ys) > 1:
            a = np.asarray(ys, dtype=float)
            ss += float(((a - a.mean()) ** 2).sum())
            dof += len(a) - 1
    return (ss / dof, dof) if dof else (math.nan, 0)


def threshold(u95: float, s2: float, dof: int, n: int, deterministic: bool) -> float:
    """c(n): how far a level's mean of n runs must lie from T to be called below or above it."""
    lab = (u95 / Z95) ** 2
    sim = 0.0 if deterministic else s2 / n
    total = lab + sim
    if total == 0:
        return 0.0
    nu = math.inf if sim == 0 else total**2 / (sim**2 / dof)
    q = Z95 if nu > 1e7 else t_quantile(0.975, nu)
    return q * math.sqrt(total)


@dataclasses.dataclass(frozen=True)
class Calibrated:
    """The calibrated x: estimate, 95 % interval [lo, hi]; ``bounded_lo`` / ``bounded_hi``: whether each end
    is a level called on its side (else it is the bracket's end); ``width_by``: what sets the width (the
    laboratory's U, the run-to-run scatter, or the levels' resolution); each end's threshold parts."""
    x: float
    lo: float
    hi: float
    bounded_lo: bool
    bounded_hi: bool
    deterministic: bool
    direction: float
    scatter_sd: float
    scatter_dof: int
    width_by: str
    lab_floor: float  # the half-width the laboratory's U alone gives: U / |f'| from the straddling secant

    @property
    def bounded(self) -> bool:
        return self.bounded_lo and self.bounded_hi

    @property
    def half_width(self) -> float:
        return 0.5 * (self.hi - self.lo)


class Bracket:
    """The runs of a calibration by level (x -> the values of its runs) and what they say of x*."""

    def __init__(self, xs, ys, target: float, u95: float, lo: float, hi: float, deterministic: bool | None = None):
        self.levels = {}
        for x, y in zip(xs, ys, strict=True):
            self.levels.setdefault(float(x), []).append(float(y))
        self.target, self.u95, self.lo, self.hi = float(target), float(u95), float(lo), float(hi)
        self.s2, self.dof = pure_error(self.levels)
        # deterministic: told so (a scene without a seed), or every replicate the same bits
        self.deterministic = bool(deterministic) if deterministic is not None else (self.dof > 0 and self.s2 == 0.0)
        m_lo, m_hi = self.mean(self.lo), self.mean(self.hi)
        self.direction = 1.0 if not (math.isfinite(m_lo) and math.isfinite(m_hi)) or m_hi >= m_lo else -1.0

    def mean(self, x: float) -> float:
        ys = self.levels.get(float(x))
        return float(np.mean(ys)) if ys else math.nan

    def c(self, n: int) -> float:
        return threshold(self.u95, self.s2, max(self.dof, 1), n, self.deterministic)

    def side(self, x: float) -> int:
        """-1: the level is below the target; +1: above it; 0: not called; 2: on it (a deterministic scene's
        level that hits an exact target).  A deterministic scene's level on a threshold, |f - T| = U, is on
        the interval's edge, so its comparisons include equality."""
        m = self.mean(x)
        if self.deterministic:  # against the thresholds themselves, as the root-finders see them
            below = self.direction * (m - (self.target - self.direction * self.u95)) <= 0
            above = self.direction * (m - (self.target + self.direction * self.u95)) >= 0
            return 2 if below and above else (-1 if below else (1 if above else 0))
        d = self.direction * (m - self.target)
        c = self.c(len(self.levels[x]))
        return -1 if d < -c else (1 if d > c else 0)

    def sides(self) -> dict:
        return {x: self.side(x) for x in sorted(self.levels)}

    def ends(self, sides=None) -> tuple[float, float]:
        """(L, H): the highest level below the target and the lowest above it (-inf / inf where none is)."""
        sides = sides or self.sides()
        below = [x for x, s in sides.items() if s in (-1, 2)]
        above = [x for x, s in sides.items() if s in (1, 2)]
        return (max(below) if below else -math.inf), (min(above) if above else math.inf)

    def monotone(self, sides=None) -> bool:
        """Whether every level called below lies below every level called above (else f is not monotone over
        the bracket, or the scatter is not what the runs say)."""
        sides = sides or self.sides()
        L, H = self.ends(sides)
        return L <= H

    def secant(self, a: float, b: float, value: float) -> float:
        """Where the straight line through the means at a and b reaches ``value`` (the midpoint for equal means)."""
        ma, mb = self.mean(a), self.mean(b)
        if ma == mb:
            return 0.5 * (a + b)
        return a + (b - a) * (value - ma) / (mb - ma)

    def straddle(self) -> tuple[float, float] | None:
        """The two adjacent levels whose means lie either side of T, nearest the interval's middle."""
        xs = sorted(self.levels)
        pairs = [(a, b) for a, b in zip(xs, xs[1:]) if (self.mean(a) - self.target) * (self.mean(b) - self.target) <= 0]
        if not pairs:
            return None
        L, H = self.ends()
        mid = 0.5 * (max(L, self.lo) + min(H, self.hi))
        return min(pairs, key=lambda p: abs(0.5 * (p[0] + p[1]) - mid))

    def result(self) -> Calibrated:
        sides = self.sides()
        L, H = self.ends(sides)
        lo, hi = (L if math.isfinite(L) else self.lo), (H if math.isfinite(H) else self.hi)
        pair = self.straddle()
        x = min(max(self.secant(*pair, self.target), lo), hi) if pair else 0.5 * (lo + hi)
        slope = (self.mean(pair[1]) - self.mean(pair[0])) / (pair[1] - pair[0]) if pair and pair[1] > pair[0] else 0.0
        floor = self.u95 / abs(slope) if slope else math.inf
        # what sets the width: the gaps at the ends (resolution) against the threshold's parts
        gaps = self.gaps(sides)
        lab = (self.u95 / Z95) ** 2
        sim = 0.0 if self.deterministic or not math.isfinite(self.s2) else self.s2 / max(
            len(self.levels.get(L, [1])), len(self.levels.get(H, [1])), 1)
        if max(gaps) >= 0.5 * (hi - lo) or (lab == 0 and sim == 0):
            by = "the levels' resolution"
        else:
            by = "the laboratory's U" if lab >= sim else "the run-to-run scatter"
        return Calibrated(x, lo, hi, math.isfinite(L), math.isfinite(H), self.deterministic, self.direction,
                          math.sqrt(self.s2) if math.isfinite(self.s2) else math.nan, self.dof, by, floor)

    def gaps(self, sides=None) -> tuple[float, float]:
        """The gaps at the interval's ends: from L to the lowest level above it not called below, and from the
        highest level below H not called above to H (the bracket's span where an end is open)."""
        sides = sides or self.sides()
        L, H = self.ends(sides)
        span = self.hi - self.lo
        if not (math.isfinite(L) and math.isfinite(H)):
            return span, span
        if L >= H:
            return 0.0, 0.0
        nl = min(x for x, s in sides.items() if x > L and s in (0, 1, 2))
        nh = max(x for x, s in sides.items() if x < H and s in (-1, 0, 2))
        return nl - L, H - nh


def runs_per_level(bracket: Bracket, tolerance: float | None, k0: int = 2) -> int:
    """k: the runs each new level gets: 1 for a deterministic scene; else the runs of the inner levels so far
    (k0 at first), doubled for as long as both ends sit within the tolerance of their thresholds while the
    interval is still wider than it (the width left is the laboratory's and the scatter's)."""
    if bracket.deterministic:
        return 1
    inner = [len(ys) for x, ys in bracket.levels.items() if x not in (bracket.lo, bracket.hi)]
    k = max([k0, *inner])
    gl, gh = bracket.gaps()
    if tolerance is not None and max(gl, gh) <= tolerance and bracket.result().half_width > tolerance:
        k *= 2
    return k


def _inside(a: float, b: float, x: float) -> float:
    """The secant's x where it lies INSIDE of the gap (a, b) from either end, else the gap's middle (Dekker's
    safeguard: bisection where the secant leaves the bracket or would crawl along one end)."""
    if not (math.isfinite(x) and a + INSIDE * (b - a) <= x <= b - INSIDE * (b - a)):
        return 0.5 * (a + b)
    return x


def next_levels(bracket: Bracket, tolerance: float | None, k: int) -> list[tuple[float, int]]:
    """The next levels to run, most useful first, each with its runs: (x, runs); [] when nothing is left to
    do.  An open end first (more runs at the bracket's end, doubling, up to END_RUNS); then, for a
    deterministic scene, the root-finders of T - U, T + U and T (the widest bracket first) until each is
    within the tolerance; else the gaps at the interval's two ends (the larger first), each at its
    threshold's secant prediction."""
    b = bracket
    sides = b.sides()
    L, H = b.ends(sides)
    opened = [(end, len(b.levels.get(end, []))) for end, shut in ((b.lo, L), (b.hi, H)) if not math.isfinite(shut)]
    if opened:
        return [(end, max(n, 1)) for end, n in opened if n < END_RUNS]
    out = []
    if b.deterministic:
        pts = sorted(b.levels)
        for value in sorted({b.target - b.direction * b.u95, b.target + b.direction * b.u95, b.target}):
            g = [b.direction * (b.mean(x) - value) for x in pts]
            lo_x = max((x for x, gx in zip(pts, g) if gx < 0), default=None)
            hi_x = min((x for x, gx in zip(pts, g) if gx > 0), default=None)
            if lo_x is None or hi_x is None or any(gx == 0 for gx in g):
                continue  # beyond the runs, or hit exactly
            width = hi_x - lo_x
            if tolerance is not None and 0.5 * width <= tolerance:
                continue
            # the secant of the two levels nearest the root (superlinear near it), kept inside the bracket
            (_, p), (_, q) = sorted(zip(np.abs(g), pts))[:2]
            x = b.secant(min(p, q), max(p, q), value)
            out.append((width, _inside(lo_x, hi_x, x)))
        picked = []
        for _, x in sorted(out, reverse=True):
            if x not in b.levels and x not in picked:
                picked.append(x)
        return [(x, 1) for x in picked]
    gl, gh = b.gaps(sides)
    if L >= H:
        return []
    low = (gl, L, min(x for x, s in sides.items() if x > L and s != -1), b.target - b.direction * b.c(k))
    high = (gh, max(x for x, s in sides.items() if x < H and s != 1), H, b.target + b.direction * b.c(k))
    for _, a, z, value in sorted((low, high), key=lambda g: -g[0]):
        x = _inside(a, z, b.secant(a, z, value))
        if float(x) in b.levels or any(abs(x - v) < 1e-12 for v, _ in out):
            x = 0.5 * (a + z)
        if float(x) not in b.levels:
            out.append((x, k))
    return out


def step(xs, ys, target: float, u95: float, lo: float, hi: float, tolerance: float | None,
         deterministic: bool | None = None, min_runs: int = 12, k0: int = 2):
    """One round of the sequential design on the runs so far: (Calibrated, the reason to stop or None, the
    next levels with their runs).  It stops on the tolerance (a bounded interval of half-width <= tolerance,
    with ``min_runs`` runs at least unless deterministic: an interval narrow enough at once rests on a
    scatter of few degrees of freedom) or when nothing is left to run (the root-finders are within the
    tolerance, or an end of the bracket stays uncalled after END_RUNS runs).  The budget is the caller's."""
    b = Bracket(xs, ys, target, u95, lo, hi, deterministic)
    cal = b.result()
    if tolerance is not None and cal.bounded and cal.half_width <= tolerance and (b.deterministic or len(xs) >= min_runs):
        return cal, f"tolerance: the half-width {cal.half_width:.4g} <= {tolerance:g}", []
    k = runs_per_level(b, tolerance, k0)
    if tolerance is not None and cal.bounded and not b.deterministic and max(b.gaps()) <= tolerance and \
            b.s2 / k <= 0.1 * (u95 / Z95) ** 2:
        return cal, (f"resolved: both ends are within the tolerance of their thresholds and more runs would narrow "
                     f"the interval by 5 % at most: its half-width {cal.half_width:.4g} is the laboratory's U's"), []
    nxt = next_levels(b, tolerance, k)
    if not nxt:
        if not cal.bounded:
            end = "lower" if not cal.bounded_lo else "upper"
            return cal, (f"open: the bracket's {end} end is not called {'below' if end == 'lower' else 'above'} the "
                         f"target after {END_RUNS} runs there (the interval reaches it: widen --over)"), []
        return cal, ("exact: a level hit the target" if cal.half_width == 0 else
                     "resolved: every root-finder is within the tolerance"), []
    return cal, None, nxt


def start_levels(lo: float, hi: float, deterministic: bool, k0: int = 2) -> list[float]:
    """The start design: the bracket's ends and middle, ``k0`` runs each (one for a deterministic scene)."""
    return [v for v in (lo, 0.5 * (lo + hi), hi) for _ in range(1 if deterministic else k0)]
