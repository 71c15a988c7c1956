"""The rollsim contact law: every term, in the order the kernels evaluate it.

One implementation serves sphere-sphere and sphere-wall contacts.  The functions
are ``@wp.func`` closures generated per :class:`ContactLaw` (the compile-time
choice of sub-models and the floating-point precision) by
:func:`make_contact_law`; continuous coefficients (k, c, mu, mu_r, ...) are
runtime data in a :class:`PairParams` ``wp.struct``.

Conventions (contact between particle i and j, or i and a plane wall):

* ``n`` is the unit normal pointing from j to i (wall: from the wall's closest point to i);
  overlap ``d = R_i + R_j - |x_i - x_j| > 0`` (wall: ``d = R_i - (x_i - p).n`` for a plane, every
  primitive's in ``walls.py``; a moving wall's surface velocity and spin are the partner's v_j, w_j).
* Effective radius ``R* = R_i R_j / (R_i + R_j)`` (wall: ``R* = R_i``).
* Lever arms ``a_i = R_i - d/2`` and ``a_j = R_j - d/2``: the contact point is
  the middle of the overlap, for a wall too (LAMMPS/LIGGGHTS ``cr = r - d/2``).
* Relative velocity of i with respect to j at the contact point
  ``v_rel = v_i + w_i x (-a_i n) - v_j - w_j x (a_j n)``,
  ``v_n = v_rel . n`` (negative while approaching), ``v_t = v_rel - v_n n``.
* Relative rolling angular velocity ``w_roll = (w_i - w_j) - ((w_i - w_j).n) n``
  (torsion excluded).
* Forces and torques returned are those **on i**; j receives ``-F`` and the
  torque ``(-a_j n) x F_t - M``.

Sub-models (each cites its source in its docstring):

* normal: linear spring-dashpot without tension (Cundall & Strack 1979), or Hertz with the
  viscoelastic damping of Tsuji, Tanaka & Ishida (1992) (LIGGGHTS ``model hertz``, EDEM);
* tangential: incremental spring with history, dashpot and Coulomb slider
  (Cundall & Strack 1979; LIGGGHTS ``tangential history``), its stiffness and damping constant
  (linear) or Mindlin's at the current overlap (Hertz-Mindlin);
* rolling: ``none``, ``cdt`` (Zhou et al. 1999), ``viscous`` (Zhou et al. 1999,
  capped), ``epsd`` (Ai, Chen, Rotter & Ooi 2011), ``paper`` (the source paper:
  rolling spring, rolling damper and rolling slider with plastic memory).
"""


import collections
import dataclasses
import functools

import warp as wp

# Rolling-model codes stored per material pair (PairParams.rolling_model).
ROLL_NONE = 0
ROLL_CDT = 1
ROLL_VISCOUS = 2
ROLL_EPSD = 3
ROLL_PAPER = 4
ROLLING_CODES = {"none": ROLL_NONE, "cdt": ROLL_CDT, "viscous": ROLL_VISCOUS, "epsd": ROLL_EPSD, "paper": ROLL_PAPER}
ROLLING_WITH_SPRING = ("epsd", "paper")

# Contact-width rule of the ``paper`` model (PairParams.width_rule).
WIDTH_CHORD = 0  # B = 2 a, a = radius of the overlap lens (exact geometric chord)
WIDTH_HERTZ = 1  # B = 2 sqrt(R* d), the Hertz contact diameter
WIDTH_FIXED = 2  # B = PairParams.width (a user length)
WIDTH_CODES = {"chord": WIDTH_CHORD, "hertz": WIDTH_HERTZ, "fixed": WIDTH_FIXED}

# A stand-in for an infinite rolling limit ("no slider") that stays finite in float32.
NO_LIMIT = 1.0e30

# Normal-law codes stored per material pair (PairParams.normal_model).
NORMAL_LINEAR = 0
NORMAL_HERTZ = 1
NORMAL_CODES = {"linear": NORMAL_LINEAR, "hertz": NORMAL_HERTZ}
# constants of the Hertz-Mindlin law, as Python floats: an arithmetic expression of literals inside a
# kernel would be evaluated in float32
FOUR_THIRDS = 4.0 / 3.0
SPHERE_VOLUME = 4.0 / 3.0 * 3.141592653589793  # V = SPHERE_VOLUME R^3
TSUJI = -2.0 * (5.0 / 6.0) ** 0.5  # c = TSUJI beta sqrt(S m*)


@dataclasses.dataclass(frozen=True)
class ContactLaw:
    """Compile-time choice of sub-models; the cache key of every kernel factory.

    precision   "float32" | "float64"
    tangential  False: no tangential force at all; True: spring + dashpot + slider with history
    rolling     sorted tuple of the rolling models the scene's pairs use, without "none"
                (empty: no rolling resistance is compiled in)
    pairs       True when particle-particle contacts exist (more than one particle)
    tension     False (default): the normal force is clipped at zero (no attraction while
                the dashpot pulls during unloading); True: F_n = k_n d - c_n v_n unclipped
    periodic    (x, y, z): periodic boundaries of the domain box along each axis
                (minimum-image contacts, the cell list wraps); particles that leave a
                periodic side re-enter on the other
    orientation True (default): integrate each particle's orientation quaternion q (with
                rotation); False: no q is kept (a scene that never reads it saves its
                per-particle cost: a sine, a cosine, two square roots and a division per step)
    normal      sorted tuple of the normal laws the pairs use: ("linear",) (default), ("hertz",)
                or both (then the pair's ``normal_model`` code selects at run time); a law not
                in it is not compiled
    sleep       True: particles whose neighbourhood has come to rest sleep (``kernels/sleep.py``: held at
                rest, not integrated, their contacts with other sleepers not evaluated); False
                (default): none of it is compiled
    shaped_walls True: walls beyond planes (cylinders, cone frustums: ``kernels/walls.py``) are compiled in;
                False (default): every wall is a plane
    moving_walls True: walls translate and spin (``walls.py``: a velocity and a spin about the axis, on during
                a time window); False (default): walls are fixed
    """

    precision: str = "float64"
    tangential: bool = True
    rolling: tuple[str, ...] = ()
    pairs: bool = False
    tension: bool = False
    periodic: tuple[bool, bool, bool] = (False, False, False)
    orientation: bool = True
    normal: tuple[str, ...] = ("linear",)
    sleep: bool = False
    shaped_walls: bool = False
    moving_walls: bool = False

    @property
    def quaternion(self) -> bool:
        """The orientation quaternion is kept only with rotation and when the scene asks for it."""
        return self.rotation and self.orientation

    @property
    def rotation(self) -> bool:
        """Angular state is needed only when a tangential force or a rolling torque exists."""
        return self.tangential or bool(self.rolling)

    @property
    def rolling_spring(self) -> bool:
        """A per-contact rolling spring is needed only by ``epsd`` and ``paper``."""
        return any(m in ROLLING_WITH_SPRING for m in self.rolling)

    @property
    def float_type(self):
        return wp.float64 if self.precision == "float64" else wp.float32


@functools.cache
def make_pair_params_struct(float_type):
    """``PairParams``: runtime coefficients of one material pair, SI units.

    kn [N/m], kt [N/m], cn [N s/m], ct [N s/m], mu [-]; rolling_model (code);
    mu_r [-] (cdt, viscous, epsd: limit mu_r R* F_n); eta_r [-] (epsd damping ratio);
    c_r [N m s/rad] (viscous, paper: absolute rolling damping); gamma [-] (paper
    stiffness coefficient); zeta_r [-] (paper limit factor); width_rule (code) and
    width [m] (paper contact width B when width_rule is fixed); kr_coef [-] (epsd rolling
    stiffness k_r = kr_coef k_n R*^2: 2.25 mu_r^2 for LIGGGHTS epsd, or k_t/k_n x a user factor).
    Hertz-Mindlin (normal_model = NORMAL_HERTZ): e_star, g_star [Pa] (E*, G* of the pair), beta [-]
    (Tsuji's ln e / sqrt(ln^2 e + pi^2)), rho_i, rho_j [kg/m^3] (the densities of the row's particle
    and its partner: m* per contact from the radii; rho_j = 0 for a wall, of infinite mass); kn, kt,
    cn, ct unused.
    """
    ft = float_type

    @wp.struct
    class PairParams:
        kn: ft
        kt: ft
        cn: ft
        ct: ft
        mu: ft
        rolling_model: wp.int32
        mu_r: ft
        eta_r: ft
        c_r: ft
        gamma: ft
        zeta_r: ft
        width_rule: wp.int32
        width: ft
        kr_coef: ft
        normal_model: wp.int32
        e_star: ft
        g_star: ft
        beta: ft
        rho_i: ft
        rho_j: ft

    return PairParams


ContactFuncs = collections.namedtuple("ContactFuncs", [
    "vec3",
    "torques",
    "PairParams",
    "project_tangent",
    "normal_linear",
    "normal_hertz",
    "secant_stiffness",
    "tangential_history",
    "rolling_cdt",
    "rolling_viscous",
    "epsd_stiffness",
    "paper_stiffness",
    "rolling_stiffness",
    "contact_energy",
    "rolling_epsd",
    "rolling_paper",
    "contact_width",
    "rolling_torque",
    "contact_pair",
])
ContactFuncs.__doc__ = "The ``@wp.func`` sub-models of one ``ContactLaw`` (``make_contact_law``), by name."


@functools.cache
def make_contact_law(law: ContactLaw):
    """Build the ``@wp.func`` sub-models for ``law``; returns them as a ``ContactFuncs``."""
    ft = law.float_type
    vec3 = wp.types.vector(3, ft)
    PairParams = make_pair_params_struct(ft)
    models = law.rolling
    single_model = len(models) == 1
    normals = law.normal
    single_normal = len(normals) == 1

    @wp.func
    def project_tangent(s: vec3, n: vec3):
        """Rotate a history vector into the current tangent plane, keeping its length.

        s' = (s - (s.n) n) |s| / |s - (s.n) n|   (LIGGGHTS ``tangential history``; Luding 2008).
        With u = (s.n)^2 / |s|^2 (the squared sine of the tilt of s out of the plane) and a unit n,
        |s - (s.n) n|^2 = |s|^2 (1 - u), so the scale is (1 - u)^(-1/2): taken as its series
        1 + u/2 + 3u^2/8 + 5u^3/16 for u < 1e-4 (the first term left out, 35u^4/128 < 3e-17, is below
        double rounding; the tilt of one step is far below that bound), else as
        sqrt(|s|^2 / |s - (s.n) n|^2) (zero when the projection is).  The series needs no square root
        and its one division, 1/|s|^2, does not wait for n, so the projection leaves the chain of
        dependent operations each contact is (the two forms agree to rounding).
        """
        sn = wp.dot(s, n)
        st = s - sn * n
        ss = wp.dot(s, s)
        scale = ft(1.0)  # s = 0: st = 0 whatever the scale
        if ss > ft(0.0):
            u = sn * sn * (ft(1.0) / ss)
            if u < ft(1.0e-4):
                scale = ft(1.0) + u * (ft(0.5) + u * (ft(0.375) + u * ft(0.3125)))
            else:
                lt2 = wp.dot(st, st)
                scale = ft(0.0)
                if lt2 > ft(0.0):
                    scale = wp.sqrt(ss / lt2)
        return st * scale

    @wp.func
    def normal_linear(d: ft, vn: ft, kn: ft, cn: ft):
        """Linear spring-dashpot normal force (Cundall & Strack 1979), by default without tension.

        F_n = max(0, k_n d - c_n v_n)   (law.tension: F_n = k_n d - c_n v_n, unclipped);
        v_n < 0 while the particles approach.
        """
        fn = kn * d - cn * vn
        if wp.static(not law.tension):
            fn = wp.max(ft(0.0), fn)
        return fn

    @wp.func
    def normal_hertz(d: ft, vn: ft, rstar: ft, mstar: ft, e_star: ft, g_star: ft, beta: ft):
        """Hertz normal force with Tsuji's viscoelastic damping, and Mindlin's tangential coefficients.

        F_n = (4/3) E* sqrt(R*) d^(3/2) - c_n v_n,  c_n = -2 sqrt(5/6) beta sqrt(S_n m*),  S_n = 2 E* sqrt(R* d)
        (Hertz 1882; Johnson 1985 sec. 4.2; Tsuji, Tanaka & Ishida 1992, Powder Technol. 71:239; written
        as LIGGGHTS ``model hertz`` and EDEM's Hertz-Mindlin do), by default without tension (F_n >= 0);
        beta = ln e / sqrt(ln^2 e + pi^2) <= 0, so c_n >= 0; v_n < 0 while approaching.
        Mindlin (1949) for the tangential spring at this overlap: k_t = S_t = 8 G* sqrt(R* d),
        c_t = -2 sqrt(5/6) beta sqrt(S_t m*) (LIGGGHTS ``tangential history`` on ``model hertz``: the
        increment's stiffness is the current one, no loading-history dependence).
        Returns (F_n, k_n secant = (4/3) E* sqrt(R* d) (F_n,elastic = k_n d: the rolling stiffness of
        epsd and paper scales with it), k_t, c_t).
        """
        sq = wp.sqrt(rstar * d)
        k_sec = ft(FOUR_THIRDS) * e_star * sq
        s_n = ft(2.0) * e_star * sq
        s_t = ft(8.0) * g_star * sq
        damp = ft(TSUJI) * beta
        fn = k_sec * d - damp * wp.sqrt(s_n * mstar) * vn
        if wp.static(not law.tension):
            fn = wp.max(ft(0.0), fn)
        return fn, k_sec, s_t, damp * wp.sqrt(s_t * mstar)

    @wp.func
    def pair_mass(p: PairParams, ri: ft, rj: ft, is_wall: wp.bool):
        """m* = m_i m_j / (m_i + m_j) of this contact from the pair's densities and the radii
        (m = rho 4/3 pi R^3, as ``ModelBuilder`` gives every particle); a wall: m* = m_i."""
        mi = p.rho_i * ft(SPHERE_VOLUME) * ri * ri * ri
        m = mi
        if not is_wall:
            mj = p.rho_j * ft(SPHERE_VOLUME) * rj * rj * rj
            m = mi * mj / (mi + mj)
        return m

    @wp.func
    def secant_stiffness(p: PairParams, d: ft, rstar: ft):
        """The normal force over the overlap, F_n,elastic / d: k_n (linear) or (4/3) E* sqrt(R* d) (Hertz)."""
        k = p.kn
        if wp.static("hertz" in normals):
            if wp.static(single_normal) or p.normal_model == NORMAL_HERTZ:
                k = ft(FOUR_THIRDS) * p.e_star * wp.sqrt(rstar * d)
        return k

    @wp.func
    def tangential_history(s: vec3, n: vec3, vt: vec3, dt: ft, kt: ft, ct: ft, mu: ft, fn: ft):
        """Tangential spring, dashpot and Coulomb slider (Cundall & Strack 1979).

        s <- project(s) + v_t dt;  F_t = -k_t s - c_t v_t;
        if |F_t| > mu F_n:  F_t <- mu F_n F_t/|F_t|  and  s <- -F_t / k_t
        (the slider: the spring is left exactly at the limit, so a sliding contact
        carries only the Coulomb force; the dashpot is inactive while sliding, as in
        LIGGGHTS, but unlike LIGGGHTS the stick test includes the dashpot, so
        |F_t| <= mu F_n always holds).  Returns (F_t on i, new s).

        The branch sets scalar factors only (F_t <- c F_t, s <- keep s + take F_t): a vector assigned
        under a condition costs a select per component in the generated code.
        """
        s1 = project_tangent(s, n) + vt * dt
        f = -kt * s1 - ct * vt
        fmax = mu * fn
        mag2 = wp.dot(f, f)
        c = ft(1.0)
        keep = ft(1.0)
        take = ft(0.0)
        if mag2 > fmax * fmax:  # |F_t| > mu F_n (the square root only for a sliding contact)
            c = fmax / wp.sqrt(mag2)
            if kt > ft(0.0):
                keep = ft(0.0)
                take = -c / kt  # s = -c F_t / k_t: the spring exactly at the limit
        return f * c, s1 * keep + f * take

    @wp.func
    def rolling_cdt(w_roll: vec3, m_max: ft):
        """Constant directional torque (Zhou, Wright, Yang, Xu & Yu 1999, model A; LIGGGHTS ``cdt``).

        M = -M_max w_roll/|w_roll|,  M_max = mu_r R* F_n.  No static equilibrium:
        after the stop the torque flips with w_roll every step (a known defect).
        """
        mag2 = wp.dot(w_roll, w_roll)
        c = ft(0.0)
        if mag2 > ft(0.0):
            c = -m_max / wp.sqrt(mag2)
        return w_roll * c

    @wp.func
    def rolling_viscous(w_roll: vec3, c_r: ft, m_max: ft):
        """Viscous rolling torque, capped (Zhou et al. 1999, model B, with the plastic cap).

        M = -c_r w_roll, scaled to |M| = M_max = mu_r R* F_n when larger.
        """
        m = -c_r * w_roll
        mag2 = wp.dot(m, m)
        c = ft(1.0)
        if mag2 > m_max * m_max:
            c = m_max / wp.sqrt(mag2)
        return m * c

    @wp.func
    def epsd_stiffness(p: PairParams, kn: ft, rstar: ft):
        """epsd rolling stiffness k_r = kr_coef k_n R*^2 [N m/rad] (kr_coef = 2.25 mu_r^2: LIGGGHTS epsd,
        Ai et al. 2011 eq. 13 with k_t = k_n; or f k_t / k_n for a user k_r = f k_t R*^2, as LIGGGHTS epsd2);
        k_n = ``secant_stiffness`` (the pair's k_n, or Hertz's at the current overlap).
        Mirrored on the host by ``materials.ContactParams.rolling_stiffness`` (the time step)."""
        return p.kr_coef * kn * rstar * rstar

    @wp.func
    def paper_stiffness(p: PairParams, kn: ft, d: ft, rstar: ft):
        """The source paper's rolling stiffness K_r = gamma K_n d_n R* [N m/rad]: gamma times the elastic
        normal force times the radius (R* for two spheres, R for a sphere on a plate).
        Mirrored on the host by ``materials.ContactParams.rolling_stiffness`` (the time step)."""
        return p.gamma * kn * d * rstar

    @wp.func
    def rolling_stiffness(p: PairParams, d: ft, rstar: ft):
        """The rolling spring's stiffness of this pair's model (0 for a model without a spring)."""
        k_r = ft(0.0)
        if p.rolling_model == ROLL_EPSD:
            k_r = epsd_stiffness(p, secant_stiffness(p, d, rstar), rstar)
        elif p.rolling_model == ROLL_PAPER:
            k_r = paper_stiffness(p, secant_stiffness(p, d, rstar), d, rstar)
        return k_r

    @wp.func
    def rolling_epsd(r: vec3, n: vec3, w_roll: vec3, dt: ft, k_r: ft, c_r: ft, m_max: ft):
        """Elastic-plastic spring-dashpot (Ai, Chen, Rotter & Ooi 2011, Powder Technol. 206:269, eqs 6-12; LIGGGHTS ``epsd``).

        r <- project(r) + w_roll dt;  M_k = -k_r r;  if |M_k| > M_max: M_k <- M_max M_k/|M_k|,
        r <- -M_k/k_r (plastic, damping off: Ai's f = 0);  else M = M_k - c_r w_roll.
        k_r = kr_coef k_n R*^2 (kr_coef = 2.25 mu_r^2: LIGGGHTS epsd; or a user k_r = f k_t R*^2),
        c_r = eta_r 2 sqrt(I_r k_r), M_max = mu_r R* F_n (set by the caller).
        Returns (M on i, new r).
        """
        r1 = project_tangent(r, n) + w_roll * dt
        mk = -k_r * r1
        mag2 = wp.dot(mk, mk)
        c = ft(1.0)
        damp = c_r
        if mag2 > m_max * m_max:
            c = m_max / wp.sqrt(mag2)  # plastic: M = c M_k, r = -M / k_r = c r
            damp = ft(0.0)
        return mk * c - damp * w_roll, r1 * c

    @wp.func
    def rolling_paper(r: vec3, n: vec3, w_roll: vec3, dt: ft, k_r: ft, c_r: ft, m_max: ft):
        """The source paper's rolling law: M = min(K_r d_r - C_r w, mu_r F_n) with plastic memory.

        r <- project(r) + w_roll dt;  M = -K_r r - C_r w_roll;  if |M| > M_max:
        M <- M_max M/|M| and r <- -M/K_r (the spring keeps only the limit, so the slider has
        plastic memory and a finite stopping distance exists).  The cap applies to the total
        (spring + damper), as the paper's min() is written.  K_r = gamma k_n d R*,
        M_max = (B zeta_r / 2) F_n, set by the caller.  Returns (M on i, new r).
        """
        r1 = project_tangent(r, n) + w_roll * dt
        m = -k_r * r1 - c_r * w_roll
        mag2 = wp.dot(m, m)
        c = ft(1.0)
        keep = ft(1.0)
        take = ft(0.0)
        if mag2 > m_max * m_max:
            c = m_max / wp.sqrt(mag2)
            if k_r > ft(0.0):
                keep = ft(0.0)
                take = -c / k_r  # r = -c M / K_r
        return m * c, r1 * keep + m * take

    @wp.func
    def contact_width(ri: ft, rj: ft, is_wall: wp.bool, d: ft, rstar: ft, rule: wp.int32, width: ft):
        """Contact width B of the ``paper`` model (the paper leaves B undefined).

        chord: B = 2a, a the radius of the overlap lens.  For spheres at distance
        D = R_i + R_j - d the cap height on i is h = d (2 R_j - d) / (2 D), a^2 = h (2 R_i - h)
        (cancellation-free form); for a wall h = d, a^2 = d (2 R_i - d).
        hertz: B = 2 sqrt(R* d).  fixed: B = width.
        """
        b = width
        if rule == WIDTH_CHORD:
            h = d
            if not is_wall:
                h = d * (ft(2.0) * rj - d) / (ft(2.0) * (ri + rj - d))
            b = ft(2.0) * wp.sqrt(wp.max(h * (ft(2.0) * ri - h), ft(0.0)))
        elif rule == WIDTH_HERTZ:
            b = ft(2.0) * wp.sqrt(rstar * d)
        return b

    @wp.func
    def rolling_torque(
        p: PairParams, r: vec3, n: vec3, w_roll: vec3, dt: ft, d: ft, fn: ft,
        ri: ft, rj: ft, is_wall: wp.bool, rstar: ft, inertia_r: ft, kn: ft,
    ):
        """Dispatch to the rolling models compiled into this law; returns (M on i, new r).

        With one model in the law there is no runtime branch; otherwise the pair's
        ``rolling_model`` code selects among the compiled ones only.
        """
        m = vec3(ft(0.0), ft(0.0), ft(0.0))
        r1 = r
        code = p.rolling_model
        if wp.static("cdt" in models):
            if wp.static(single_model) or code == ROLL_CDT:
                m = rolling_cdt(w_roll, p.mu_r * rstar * fn)
        if wp.static("viscous" in models):
            if wp.static(single_model) or code == ROLL_VISCOUS:
                m = rolling_viscous(w_roll, p.c_r, p.mu_r * rstar * fn)
        if wp.static("epsd" in models):
            if wp.static(single_model) or code == ROLL_EPSD:
                k_r = epsd_stiffness(p, kn, rstar)
                c_r = p.eta_r * ft(2.0) * wp.sqrt(inertia_r * k_r)
                m, r1 = rolling_epsd(r, n, w_roll, dt, k_r, c_r, p.mu_r * rstar * fn)
        if wp.static("paper" in models):
            if wp.static(single_model) or code == ROLL_PAPER:
                k_r = paper_stiffness(p, kn, d, rstar)
                b = contact_width(ri, rj, is_wall, d, rstar, p.width_rule, p.width)
                m, r1 = rolling_paper(r, n, w_roll, dt, k_r, p.c_r, ft(0.5) * b * p.zeta_r * fn)
        return m, r1

    @wp.func
    def contact_pair(
        p: PairParams, n: vec3, d: ft,
        ri: ft, rj: ft, is_wall: wp.bool,
        vi: vec3, wi: vec3, vj: vec3, wj: vec3,
        inertia_r: ft, s: vec3, r: vec3, dt: ft,
    ):
        """Evaluate one contact: normal, then tangential, then rolling.

        The slider limits mu F_n and M_max take F_n >= 0 (the default, no tension); with law.tension they
        take |F_n|, so that a contact whose dashpot pulls keeps friction of the right sign (LIGGGHTS
        ``hooke/stiffness`` without ``limitForce``: ``xmu * fabs(Fn)``, ``fabs(Fn) * reff * rmu``).

        Returns (F on i, F_t on i, M on i, new shear spring s, new rolling spring r, a_i, a_j).
        The torque on i is (-a_i n) x F_t + M = M - a_i (n x F_t); on j, (-a_j n) x F_t - M =
        -a_j (n x F_t) - M (``torques``: one cross product for both).
        inertia_r is the rolling inertia I_r = [1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2)]^-1
        (used by epsd damping only).
        """
        half = ft(0.5)
        ai = ri - half * d
        aj = rj - half * d
        rstar = ri
        if not is_wall:
            rstar = ri * rj / (ri + rj)
        else:
            aj = ft(0.0)
        v_rel = vi - vj
        if wp.static(law.rotation):
            # w_i x (-a_i n) - w_j x (a_j n) = -(a_i w_i + a_j w_j) x n: one cross product
            v_rel = v_rel - wp.cross(ai * wi + aj * wj, n)
        vn = wp.dot(v_rel, n)
        fn = ft(0.0)
        kn = p.kn  # the secant normal stiffness (the rolling springs scale with it)
        kt = p.kt
        ct = p.ct
        if wp.static("linear" in normals):
            if wp.static(single_normal) or p.normal_model == NORMAL_LINEAR:
                fn = normal_linear(d, vn, p.kn, p.cn)
        if wp.static("hertz" in normals):
            if wp.static(single_normal) or p.normal_model == NORMAL_HERTZ:
                fn, kn, kt, ct = normal_hertz(d, vn, rstar, pair_mass(p, ri, rj, is_wall), p.e_star, p.g_star, p.beta)
        f = fn * n
        f_lim = fn  # the normal force the Coulomb and rolling limits scale with
        if wp.static(law.tension):
            f_lim = wp.abs(fn)  # a pulling contact still has friction, mu |F_n| (LIGGGHTS' fabs(Fn))
        f_t = vec3(ft(0.0), ft(0.0), ft(0.0))
        m = vec3(ft(0.0), ft(0.0), ft(0.0))
        s1 = s
        r1 = r
        if wp.static(law.tangential):
            vt = v_rel - vn * n
            f_t, s1 = tangential_history(s, n, vt, dt, kt, ct, p.mu, f_lim)
            f = f + f_t
        if wp.static(len(models) > 0):
            w_rel = wi - wj
            w_roll = w_rel - wp.dot(w_rel, n) * n
            m, r1 = rolling_torque(p, r, n, w_roll, dt, d, f_lim, ri, rj, is_wall, rstar, inertia_r, kn)
        return f, f_t, m, s1, r1, ai, aj

    @wp.func
    def contact_energy(p: PairParams, d: ft, rstar: ft, s1: vec3, r1: vec3):
        """Elastic energy held by one contact [J]: k_n d^2/2 + k_t |s|^2/2 + k_r |r|^2/2, the springs as
        ``contact_pair`` left them (the energy guard of ``Solver`` and the ``particle_e`` output).  Hertz:
        the normal part is (8/15) E* sqrt(R*) d^(5/2) = (2/5) k_n d^2 (k_n the secant stiffness), the
        tangential one k_t |s|^2 / 2 at the current k_t = 8 G* sqrt(R* d)."""
        e = ft(0.5) * p.kn * d * d
        kt = p.kt
        if wp.static("hertz" in normals):
            if wp.static(single_normal) or p.normal_model == NORMAL_HERTZ:
                sq = wp.sqrt(rstar * d)
                e = ft(0.4) * ft(FOUR_THIRDS) * p.e_star * sq * d * d
                kt = ft(8.0) * p.g_star * sq
        if wp.static(law.tangential):
            e = e + ft(0.5) * kt * wp.dot(s1, s1)
        if wp.static(law.rolling_spring):
            e = e + ft(0.5) * rolling_stiffness(p, d, rstar) * wp.dot(r1, r1)
        return e

    @wp.func
    def torques(n: vec3, f_t: vec3, m: vec3, ai: ft, aj: ft):
        """The torques of one contact: on i, (-a_i n) x F_t + M; on j, (-a_j n) x F_t - M."""
        c = wp.cross(n, f_t)
        return m - ai * c, -(aj * c) - m

    return ContactFuncs(
        vec3=vec3,
        torques=torques,
        PairParams=PairParams,
        project_tangent=project_tangent,
        normal_linear=normal_linear,
        normal_hertz=normal_hertz,
        secant_stiffness=secant_stiffness,
        tangential_history=tangential_history,
        rolling_cdt=rolling_cdt,
        rolling_viscous=rolling_viscous,
        epsd_stiffness=epsd_stiffness,
        paper_stiffness=paper_stiffness,
        rolling_stiffness=rolling_stiffness,
        contact_energy=contact_energy,
        rolling_epsd=rolling_epsd,
        rolling_paper=rolling_paper,
        contact_width=contact_width,
        rolling_torque=rolling_torque,
        contact_pair=contact_pair,
    )
