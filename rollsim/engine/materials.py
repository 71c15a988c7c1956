"""Materials and the contact parameters of material pairs (host side, SI units).

A :class:`Material` carries what belongs to the solid: density, and for the Hertz-Mindlin law its
Young's modulus E and Poisson's ratio nu.  Everything else belongs to the *pair* (LIGGGHTS
``peratomtypepair`` style): a linear spring-dashpot pair is a :class:`ContactParams` (stiffness,
damping, friction), a Hertz-Mindlin pair a :class:`HertzMindlin` (restitution, friction; E* and G*
from the two materials); both carry the rolling-resistance model with its coefficients
(:class:`Rolling`).  Which laws a model's pairs use decides what is compiled (``ContactLaw.normal``).
"""

from __future__ import annotations

import dataclasses
import enum
import math

from ..errors import ConfigError


class RollingModel(str, enum.Enum):
    """Rolling-resistance models (see ``rollsim/kernels/contact_law.py`` for the equations)."""

    NONE = "none"
    CDT = "cdt"  # constant directional torque, Zhou et al. 1999
    VISCOUS = "viscous"  # M = -C_r w_roll, capped at mu_r R* F_n
    EPSD = "epsd"  # elastic-plastic spring-dashpot, Ai et al. 2011
    PAPER = "paper"  # the source paper: K_r = gamma k_n d R*, absolute C_r, limit (B zeta_r/2) F_n


def _check(name: str, value, ok: bool, allowed: str):
    if not ok:
        raise ConfigError(name, value, allowed)


def _finite_ge(name, value, lo=0.0):
    _check(name, value, isinstance(value, (int, float)) and math.isfinite(value) and value >= lo, f"a finite number >= {lo:g}")


@dataclasses.dataclass(frozen=True)
class Material:
    """A solid material.  density [kg/m^3] > 0; youngs_modulus E [Pa] > 0 and poisson_ratio nu in
    (-1, 0.5] for the Hertz-Mindlin law (None: the material is used in linear pairs only)."""

    name: str
    density: float
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None

    def __post_init__(self):
        _check(f"material '{self.name}'.density", self.density,
               isinstance(self.density, (int, float)) and math.isfinite(self.density) and self.density > 0, "> 0 kg/m^3")
        if self.youngs_modulus is not None:
            _check(f"material '{self.name}'.youngs_modulus", self.youngs_modulus,
                   isinstance(self.youngs_modulus, (int, float)) and math.isfinite(self.youngs_modulus)
                   and self.youngs_modulus > 0, "> 0 Pa")
        if self.poisson_ratio is not None:
            _check(f"material '{self.name}'.poisson_ratio", self.poisson_ratio,
                   isinstance(self.poisson_ratio, (int, float)) and -1.0 < self.poisson_ratio <= 0.5, "> -1 and <= 0.5")

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def rayleigh_time(self, radius: float) -> float:
        """The Rayleigh time of a sphere of this material, T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)
        [s] (the time a Rayleigh surface wave takes across the sphere; EDEM users take 20-40 % of it as
        the time step: Li, Xu & Thornton 2005, Powder Technol. 160:219)."""
        return math.pi * radius * math.sqrt(self.density / self.shear_modulus) / (0.1631 * self.poisson_ratio + 0.8766)


@dataclasses.dataclass(frozen=True)
class Rolling:
    """Rolling resistance of a pair.

    model   RollingModel
    mu_r    [-]         cdt, viscous, epsd: limit torque mu_r R* F_n (0 < mu_r <= 1)
    eta_r   [-]         epsd: damping ratio, C_r = eta_r 2 sqrt(I_r k_r) (>= 0)
    c_r     [N m s/rad] viscous, paper: absolute rolling damping (>= 0)
    gamma   [-]         paper: rolling stiffness K_r = gamma k_n d R* (>= 0)
    zeta_r  [-]         paper: limit (B zeta_r / 2) F_n; inf = no slider
    width   paper: contact width B: "chord" (overlap-lens diameter), "hertz" (2 sqrt(R* d)),
            or a length in metres (> 0)
    kr_over_kt  epsd: None (default) k_r = 2.25 k_n mu_r^2 R*^2 (LIGGGHTS epsd); a number f > 0:
            k_r = f k_t R*^2 (the Iwashita-Oda style stiffness of LIGGGHTS epsd2 at f = 1, which has no dashpot)
    """

    model: RollingModel = RollingModel.NONE
    mu_r: float = 0.0
    eta_r: float = 0.0
    c_r: float = 0.0
    gamma: float = 0.0
    zeta_r: float = math.inf
    width: str | float = "chord"
    kr_over_kt: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "model", RollingModel(self.model))
        m = self.model
        if m in (RollingModel.CDT, RollingModel.VISCOUS, RollingModel.EPSD):
            _check("rolling.mu_r", self.mu_r, isinstance(self.mu_r, (int, float)) and 0 < self.mu_r <= 1,
                   f"0 < mu_r <= 1 for the '{m.value}' model")
        _finite_ge("rolling.eta_r", self.eta_r)
        _finite_ge("rolling.c_r", self.c_r)
        _finite_ge("rolling.gamma", self.gamma)
        _check("rolling.zeta_r", self.zeta_r, isinstance(self.zeta_r, (int, float)) and self.zeta_r > 0
               and not math.isnan(self.zeta_r), "> 0 (inf: no rolling slider)")
        if isinstance(self.width, str):
            _check("rolling.width", self.width, self.width in ("chord", "hertz"), "'chord', 'hertz' or a length > 0 m")
        else:
            _check("rolling.width", self.width, math.isfinite(self.width) and self.width > 0, "'chord', 'hertz' or a length > 0 m")
        if self.kr_over_kt is not None:
            _check("rolling.kr_over_kt", self.kr_over_kt, isinstance(self.kr_over_kt, (int, float))
                   and math.isfinite(self.kr_over_kt) and self.kr_over_kt > 0, "> 0 (or unset: 2.25 k_n mu_r^2 R*^2)")
        if m == RollingModel.PAPER:
            _check("rolling.gamma/c_r", (self.gamma, self.c_r), self.gamma > 0 or self.c_r > 0,
                   "the paper model needs gamma > 0 or c_r > 0")
        if m == RollingModel.VISCOUS:
            _check("rolling.c_r", self.c_r, self.c_r > 0, "> 0 N m s for the viscous model")


@dataclasses.dataclass(frozen=True)
class Restitution:
    """The restitution e a linear pair's c_n was derived for, its ``mode`` (``tsuji`` or ``exact``) and the reduced
    mass ``mstar`` [kg] it is meant for (``damping_from_restitution``)."""

    e: float
    mode: str = "tsuji"
    mstar: float = 0.0

    def __post_init__(self):
        _check("contact.restitution", self.e, isinstance(self.e, (int, float)) and 0.0 < self.e <= 1.0, "> 0 and <= 1")
        _check_mode(self.mode)
        _check("contact.restitution mstar", self.mstar, math.isfinite(self.mstar) and self.mstar > 0, "> 0 kg")


@dataclasses.dataclass(frozen=True)
class ContactParams:
    """Linear spring-dashpot contact of a material pair.

    kn [N/m] > 0, kt [N/m] >= 0, cn [N s/m] >= 0, ct [N s/m] >= 0, mu [-] >= 0.
    The tangential force is compiled in only if some pair has mu > 0 and kt or ct > 0.  ``restitution``:
    what cn was derived from (``Restitution``); with its mode ``exact`` the solver derives cn again for its
    time step (and ct in proportion).
    """

    kn: float
    kt: float = 0.0
    cn: float = 0.0
    ct: float = 0.0
    mu: float = 0.0
    rolling: Rolling = Rolling()
    restitution: "Restitution | None" = None

    def __post_init__(self):
        _check("contact.kn", self.kn, isinstance(self.kn, (int, float)) and math.isfinite(self.kn) and self.kn > 0, "> 0 N/m")
        _finite_ge("contact.kt", self.kt)
        _finite_ge("contact.cn", self.cn)
        _finite_ge("contact.ct", self.ct)
        _finite_ge("contact.mu", self.mu)

    @property
    def tangential(self) -> bool:
        return self.mu > 0 and (self.kt > 0 or self.ct > 0)

    @property
    def kr_coef(self) -> float:
        """epsd: k_r = kr_coef k_n R*^2."""
        ro = self.rolling
        if ro.kr_over_kt is not None:
            if self.kt <= 0:
                raise ConfigError("rolling.kr_over_kt", ro.kr_over_kt, "unset when contact.kt = 0 (k_r = f k_t R*^2)")
            return ro.kr_over_kt * self.kt / self.kn
        return 2.25 * ro.mu_r**2

    def rolling_stiffness(self, rstar: float, overlap_over_rstar: float) -> float:
        """k_r [N m/rad] of this pair's rolling spring, the host twin of ``contact_law.epsd_stiffness`` and
        ``paper_stiffness``: epsd k_r = kr_coef k_n R*^2; paper K_r = gamma k_n d R* at the overlap
        d = overlap_over_rstar x R*; 0 for a model without a spring."""
        ro = self.rolling
        if ro.model == RollingModel.EPSD:
            return self.kr_coef * self.kn * rstar**2
        if ro.model == RollingModel.PAPER:
            return ro.gamma * self.kn * overlap_over_rstar * rstar * rstar
        return 0.0


SQRT_5_6 = math.sqrt(5.0 / 6.0)


def hertz_beta(e: float) -> float:
    """beta = ln e / sqrt(ln^2 e + pi^2) (Tsuji, Tanaka & Ishida 1992; LIGGGHTS ``model hertz``, EDEM):
    negative for e < 1, 0 for e >= 1 (no damping)."""
    if e >= 1.0:
        return 0.0
    return math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)


@dataclasses.dataclass(frozen=True)
class HertzMindlin:
    """Hertz-Mindlin contact of a material pair (``kernels/contact_law.py``: ``normal_hertz``,
    ``tangential_mindlin``).  restitution e in (0, 1] (sets the Tsuji damping, beta = ``hertz_beta``; with
    restitution_mode ``exact`` the beta whose impact with the force clipped at zero returns e),
    mu [-] >= 0 the Coulomb friction, rolling the rolling resistance on top.  E* and G* come from the
    two materials' E and nu,

        1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j,   1/G* = 2(2 - nu_i)(1 + nu_i)/E_i + 2(2 - nu_j)(1 + nu_j)/E_j,

    unless e_star / g_star [Pa] override them for this pair.  A wall is a material like any other (its
    E and nu enter E*, G*), of infinite mass and radius.  ``tangential``: False switches the Mindlin
    force off for this pair (also when mu = 0)."""

    restitution: float = 1.0
    mu: float = 0.0
    rolling: Rolling = Rolling()
    e_star: float | None = None
    g_star: float | None = None
    tangential_force: bool = True
    restitution_mode: str = "tsuji"  # "exact": beta whose clipped impact returns e at the run's step (restitution.py)
    beta_at_step: float | None = None  # exact: the solver's |beta| for its time step (``restitution.at_step``)

    def __post_init__(self):
        _check("contact.restitution", self.restitution, isinstance(self.restitution, (int, float)) and
               0.0 < self.restitution <= 1.0, "> 0 and <= 1")
        _finite_ge("contact.mu", self.mu)
        _check_mode(self.restitution_mode)
        for name in ("e_star", "g_star"):
            v = getattr(self, name)
            if v is not None:
                _check(f"contact.{name}", v, isinstance(v, (int, float)) and math.isfinite(v) and v > 0, "> 0 Pa")

    @property
    def tangential(self) -> bool:
        return self.tangential_force and self.mu > 0

    @property
    def beta(self) -> float:
        if self.beta_at_step is not None:
            return -self.beta_at_step
        if self.restitution_mode == "tsuji":
            return hertz_beta(self.restitution)
        from .restitution import beta

        return beta(self.restitution, self.restitution_mode)

    def moduli(self, a: Material, b: Material) -> tuple[float, float]:
        """(E*, G*) [Pa] of this pair of materials (the overrides where given)."""
        for m in (a, b):
            if (self.e_star is None or self.g_star is None) and (m.youngs_modulus is None or m.poisson_ratio is None):
                raise ConfigError(f"material '{m.name}'", "no youngs_modulus / poisson_ratio",
                                  "E and nu for a Hertz-Mindlin pair (Material(..., youngs_modulus=, poisson_ratio=)), "
                                  "or e_star and g_star on the pair")
        e = self.e_star
        if e is None:
            e = 1.0 / ((1 - a.poisson_ratio**2) / a.youngs_modulus + (1 - b.poisson_ratio**2) / b.youngs_modulus)
        g = self.g_star
        if g is None:
            g = 1.0 / (2 * (2 - a.poisson_ratio) * (1 + a.poisson_ratio) / a.youngs_modulus
                       + 2 * (2 - b.poisson_ratio) * (1 + b.poisson_ratio) / b.youngs_modulus)
        return e, g

    def kr_coef(self, e_star: float, g_star: float) -> float:
        """epsd: k_r = kr_coef k_n R*^2 with k_n = (4/3) E* sqrt(R* d), the secant normal stiffness at the
        current overlap (F_n = k_n d), as LIGGGHTS evaluates epsd on ``model hertz``: kr_coef = 2.25 mu_r^2;
        with kr_over_kt = f, k_r = f k_t R*^2 at the Mindlin k_t = 8 G* sqrt(R* d): kr_coef = 6 f G*/E*."""
        ro = self.rolling
        if ro.kr_over_kt is not None:
            return ro.kr_over_kt * 6.0 * g_star / e_star
        return 2.25 * ro.mu_r**2

    def stiffness_at(self, e_star: float, g_star: float, rstar: float, d: float) -> tuple[float, float, float]:
        """(S_n, S_t, k_n secant) [N/m] at the overlap d: S_n = 2 E* sqrt(R* d) = dF_n/dd, S_t = 8 G* sqrt(R* d),
        k_n = (4/3) E* sqrt(R* d) = F_n / d."""
        sq = math.sqrt(rstar * d)
        return 2.0 * e_star * sq, 8.0 * g_star * sq, 4.0 / 3.0 * e_star * sq

    def max_overlap(self, e_star: float, rstar: float, mstar: float, v: float) -> float:
        """The largest overlap of an elastic impact at speed v (Hertz; Johnson 1985, sec. 11.4):
        d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)."""
        return (15.0 * mstar * v * v / (16.0 * e_star * math.sqrt(rstar))) ** 0.4


def hertz_contact_time(e_star: float, rstar: float, mstar: float, v: float) -> float:
    """The duration of an elastic Hertz impact at speed v: t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5)
    (Johnson 1985, eq. 11.24)."""
    return 2.868 * (mstar**2 / (rstar * e_star**2 * v)) ** 0.2


def damping_from_restitution(e: float, kn: float, mstar: float, mode: str = "tsuji") -> float:
    """c_n [N s/m] giving the normal coefficient of restitution e for a linear spring-dashpot of stiffness
    k_n on the reduced mass m*: c_n = 2 zeta sqrt(m* k_n); 0 for e >= 1.  ``tsuji``: zeta = -ln e /
    sqrt(pi^2 + ln^2 e) (``shared/reference/verification.md`` 3.3; Tsuji et al. 1992), exact for a
    contact that lasts to zero overlap; ``exact``: the zeta whose impact with the normal force clipped at
    zero returns e (``rollsim/engine/restitution.py``)."""
    from .restitution import zeta

    _check_mode(mode)
    return 2.0 * zeta(e, mode) * math.sqrt(mstar * kn)


def _check_mode(mode: str):
    from .restitution import MODES

    if mode not in MODES:
        raise ConfigError("contact.restitution_mode", mode, "one of " + ", ".join(MODES))
