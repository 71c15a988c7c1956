"""Contact-law sub-models through a thin wrapper kernel against an independent NumPy implementation."""

import math

import numpy as np
import pytest
import warp as wp

import rollsim as rs
from rollsim.kernels.contact_law import ContactLaw, make_contact_law
from rollsim.engine.builder import ModelBuilder

ALL_MODELS = ("cdt", "epsd", "paper", "viscous")


# ---------------------------------------------------------------- NumPy reference
def _proj(s, n):
    st = s - (s @ n) * n
    lt = np.linalg.norm(st)
    return st * (np.linalg.norm(s) / lt) if lt > 0 else np.zeros(3)


def _cap(v, vmax):
    m = np.linalg.norm(v)
    return (v * (vmax / m), True) if m > vmax else (v, False)


def reference(c, n, d, ri, rj, wall, vi, wi, vj, wj, inertia_r, s, r, dt, law, hertz=None):
    """F on i, F_t, M, s', r' from the equations of DESIGN.md / paper-cases.md, written independently.
    hertz = (E*, G*, rho_i, rho_j) for a Hertz-Mindlin pair (``c`` a ``HertzMindlin``)."""
    ai = ri - d / 2
    aj = 0.0 if wall else rj - d / 2
    rstar = ri if wall else ri * rj / (ri + rj)
    vrel = vi - vj + np.cross(wi, -ai * n) - np.cross(wj, aj * n)
    vn = vrel @ n
    if hertz is None:
        kn, kt, ct = c.kn, c.kt, c.ct
        fn = c.kn * d - c.cn * vn if law.tension else max(0.0, c.kn * d - c.cn * vn)
    else:  # Hertz 1882 with Tsuji et al. 1992's damping; Mindlin 1949 (LIGGGHTS model hertz, EDEM)
        e_star, g_star, rho_i, rho_j = hertz
        mi = rho_i * 4 / 3 * math.pi * ri**3
        mstar = mi if wall else 1 / (1 / mi + 1 / (rho_j * 4 / 3 * math.pi * rj**3))
        beta = math.log(c.restitution) / math.sqrt(math.log(c.restitution) ** 2 + math.pi**2)
        s_n = 2 * e_star * math.sqrt(rstar * d)
        kt = 8 * g_star * math.sqrt(rstar * d)
        kn = 4 / 3 * e_star * math.sqrt(rstar * d)  # secant: F_el = kn d
        ct = -2 * math.sqrt(5 / 6) * beta * math.sqrt(kt * mstar)
        fn = max(0.0, 4 / 3 * e_star * math.sqrt(rstar) * d**1.5 + 2 * math.sqrt(5 / 6) * beta * math.sqrt(s_n * mstar) * vn)
    f_n = fn
    fn = abs(fn)  # the limits below: mu |F_n|, as LIGGGHTS (with tension F_n may be negative)
    ft = np.zeros(3)
    s1 = s.copy()
    if law.tangential:
        vt = vrel - vn * n
        s1 = _proj(s, n) + vt * dt
        ft, slid = _cap(-kt * s1 - ct * vt, c.mu * fn)
        if slid and kt > 0:
            s1 = -ft / kt
    m = np.zeros(3)
    r1 = r.copy()
    ro = c.rolling
    wrel = wi - wj
    wroll = wrel - (wrel @ n) * n
    model = ro.model.value
    if model == "cdt":
        lw = np.linalg.norm(wroll)
        m = -ro.mu_r * rstar * fn * wroll / lw if lw > 0 else np.zeros(3)
    elif model == "viscous":
        m, _ = _cap(-ro.c_r * wroll, ro.mu_r * rstar * fn)
    elif model == "epsd":
        kr = 2.25 * kn * ro.mu_r**2 * rstar**2
        cr = ro.eta_r * 2 * math.sqrt(inertia_r * kr)
        r1 = _proj(r, n) + wroll * dt
        mk, slid = _cap(-kr * r1, ro.mu_r * rstar * fn)
        if slid:
            m = mk
            r1 = -mk / kr
        else:
            m = mk - cr * wroll
    elif model == "paper":
        kr = ro.gamma * kn * d * rstar
        if ro.width == "chord":
            h = d if wall else d * (2 * rj - d) / (2 * (ri + rj - d))
            b = 2 * math.sqrt(h * (2 * ri - h))
        elif ro.width == "hertz":
            b = 2 * math.sqrt(rstar * d)
        else:
            b = ro.width
        zeta = 1e30 if math.isinf(ro.zeta_r) else ro.zeta_r
        r1 = _proj(r, n) + wroll * dt
        m, slid = _cap(-kr * r1 - ro.c_r * wroll, 0.5 * b * zeta * fn)
        if slid and kr > 0:
            r1 = -m / kr
    return f_n * n + ft, ft, m, s1, r1


# ---------------------------------------------------------------- wrapper kernel
def _wrapper(law):
    cl = make_contact_law(law)
    vec3, PP, ft, contact_pair = cl.vec3, cl.PairParams, law.float_type, cl.contact_pair

    @wp.kernel(enable_backward=False, module="unique")
    def evaluate(p: wp.array(dtype=PP), n: wp.array(dtype=vec3), d: wp.array(dtype=ft), ri: wp.array(dtype=ft),
                 rj: wp.array(dtype=ft), wall: wp.array(dtype=wp.int32), vi: wp.array(dtype=vec3),
                 wi: wp.array(dtype=vec3), vj: wp.array(dtype=vec3), wj: wp.array(dtype=vec3),
                 inertia_r: wp.array(dtype=ft), s: wp.array(dtype=vec3), r: wp.array(dtype=vec3), dt: ft,
                 f_out: wp.array(dtype=vec3), ft_out: wp.array(dtype=vec3), m_out: wp.array(dtype=vec3),
                 s_out: wp.array(dtype=vec3), r_out: wp.array(dtype=vec3)):
        i = wp.tid()
        f, f_t, m, s1, r1, ai, aj = contact_pair(p[i], n[i], d[i], ri[i], rj[i], wall[i] != 0, vi[i], wi[i], vj[i],
                                                 wj[i], inertia_r[i], s[i], r[i], dt)
        f_out[i] = f
        ft_out[i] = f_t
        m_out[i] = m
        s_out[i] = s1
        r_out[i] = r1

    return evaluate, PP, vec3, ft


def _assert_matches_numpy(law, kernel, PP, vec3, ft, structs, cases, hertz=None, dt=1e-5):
    """Evaluate ``cases`` (``_case_arrays`` rows, their pair structs beside) in the wrapper kernel and
    check every output against ``reference`` to 1e-9 relative (``hertz``: per case (E*, G*, rho_i, rho_j))."""
    col = lambda k: np.array([c[k] for c in cases])  # noqa: E731
    params = wp.array(structs, dtype=PP)
    arrs = [wp.array(col(k), dtype=vec3 if col(k).ndim == 2 else ft) for k in (1, 2, 3, 4)]
    wall = wp.array(col(5).astype(np.int32), dtype=wp.int32)
    rest = [wp.array(col(k), dtype=vec3 if col(k).ndim == 2 else ft) for k in range(6, 13)]
    outs = [wp.zeros(len(cases), dtype=vec3) for _ in range(5)]
    wp.launch(kernel, len(cases), inputs=[params, *arrs, wall, *rest, dt, *outs])
    got = [o.numpy() for o in outs]
    for k, c in enumerate(cases):
        ref = reference(*c, dt, law, hertz=None if hertz is None else hertz[k])
        for name, g, e in zip(("F", "F_t", "M", "s", "r"), (x[k] for x in got), ref):
            if name == "r" and not law.rolling_spring:
                continue
            scale = max(np.linalg.norm(e), 1e-300)
            assert np.linalg.norm(g - e) <= 1e-9 * scale + 1e-300, (law.normal, name, k, c[0], g, e)


def _random_params(rng, model):
    kn = 10 ** rng.uniform(3, 7)
    rolling = {
        "none": rs.Rolling(),
        "cdt": rs.Rolling("cdt", mu_r=rng.uniform(0.01, 0.5)),
        "viscous": rs.Rolling("viscous", mu_r=rng.uniform(0.01, 0.5), c_r=10 ** rng.uniform(-4, 0)),
        "epsd": rs.Rolling("epsd", mu_r=rng.uniform(0.01, 0.5), eta_r=rng.uniform(0, 1)),
        "paper": rs.Rolling("paper", gamma=rng.uniform(0, 1), c_r=10 ** rng.uniform(-4, -1),
                            zeta_r=[rng.uniform(0.1, 5), math.inf][int(rng.integers(2))],
                            width=["chord", "hertz", 1e-3][int(rng.integers(3))]),
    }[model]
    return rs.ContactParams(kn=kn, kt=kn * rng.uniform(0.2, 1.0), cn=rng.uniform(0, 50), ct=rng.uniform(0, 5),
                            mu=rng.uniform(0.05, 1.0), rolling=rolling)


def _case_arrays(rng, count, models):
    cases = []
    for k in range(count):
        model = models[k % len(models)]
        c = _random_params(rng, model)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        ri = rng.uniform(1e-3, 0.1)
        rj = rng.uniform(1e-3, 0.1)
        wall = bool(rng.random() < 0.4)
        d = rng.uniform(1e-6, 0.02) * ri
        vel = lambda: rng.normal(scale=0.3, size=3)  # noqa: E731
        spin = lambda: rng.normal(scale=20.0, size=3)  # noqa: E731
        vj = np.zeros(3) if wall else vel()
        wj = np.zeros(3) if wall else spin()
        s = rng.normal(scale=1e-5, size=3) * rng.choice([0.0, 1.0, 100.0])
        r = rng.normal(scale=1e-3, size=3) * rng.choice([0.0, 1.0, 100.0])
        inertia_r = rng.uniform(1e-6, 1e-2)
        cases.append((c, n, d, ri, rj, wall, vel(), spin(), vj, wj, inertia_r, s, r))
    return cases


def _random_contacts_match_numpy(law, rng, count, models):
    """``count`` random contacts of ``models`` (no tangential parameters when the law has none) through the
    wrapper kernel against ``reference``; returns the cases."""
    kernel, PP, vec3, ft = _wrapper(law)
    cases = _case_arrays(rng, count, models)
    if not law.tangential:
        cases = [(rs.ContactParams(kn=c.kn, cn=c.cn, rolling=c.rolling),) + tuple(rest) for c, *rest in cases]
    structs = [ModelBuilder._pair_struct(PP, ft, c[0]) for c in cases]
    _assert_matches_numpy(law, kernel, PP, vec3, ft, structs, cases)
    return cases


@pytest.mark.parametrize("models", [("none",), ("cdt",), ("viscous",), ("epsd",), ("paper",), ALL_MODELS])
@pytest.mark.parametrize("tangential", [True, False])
def test_contact_pair_matches_numpy(models, tangential):
    rng = np.random.default_rng(hash((models, tangential)) % 2**32)
    rolling = tuple(sorted(m for m in models if m != "none"))
    law = ContactLaw(precision="float64", tangential=tangential, rolling=rolling, pairs=True)
    _random_contacts_match_numpy(law, rng, 400, models)


@pytest.mark.parametrize("tangential", [True, False])
def test_contact_pair_with_tension_matches_numpy(tangential):
    """law.tension: F_n = k_n d - c_n v_n unclipped, and the Coulomb and rolling limits on |F_n| (LIGGGHTS
    hooke/stiffness without limitForce); the random set holds pulling contacts, and there the friction
    still opposes the slip."""
    rng = np.random.default_rng(11 + tangential)
    law = ContactLaw(precision="float64", tangential=tangential, rolling=ALL_MODELS, pairs=True, tension=True)
    cases = _random_contacts_match_numpy(law, rng, 800, ALL_MODELS)
    pulling = [c for c in cases if reference(*c, 1e-5, law)[0] @ c[1] < 0]
    assert len(pulling) > 50
    if tangential:  # a sliding, pulling contact: F_t against the slip velocity, |F_t| = mu |F_n|
        against = sliding = 0
        for c in pulling:
            f, f_t, *_ = reference(*c, 1e-5, law)
            p, n = c[0], c[1]
            if np.linalg.norm(f_t) >= p.mu * abs(f @ n) * (1 - 1e-12) and np.linalg.norm(c[11]) == 0:
                ai = c[3] - c[2] / 2
                aj = 0.0 if c[5] else c[4] - c[2] / 2
                vrel = c[6] - c[8] + np.cross(c[7], -ai * n) - np.cross(c[9], aj * n)
                sliding += 1
                against += f_t @ (vrel - (vrel @ n) * n) < 0
        assert sliding > 10 and against == sliding


def test_coulomb_and_rolling_limits_hold():
    """|F_t| <= mu F_n and |M| <= M_max on random contacts, sliding and rolling at the limits."""
    rng = np.random.default_rng(7)
    law = ContactLaw(precision="float64", tangential=True, rolling=ALL_MODELS, pairs=True)
    kernel, PP, vec3, ft = _wrapper(law)
    cases = _case_arrays(rng, 800, ("cdt", "viscous", "epsd", "paper"))
    dt = 1e-5
    col = lambda k: np.array([c[k] for c in cases])  # noqa: E731
    params = wp.array([ModelBuilder._pair_struct(PP, ft, c[0]) for c in cases], dtype=PP)
    ins = [wp.array(col(k), dtype=vec3 if col(k).ndim == 2 else ft) for k in (1, 2, 3, 4)]
    rest = [wp.array(col(k), dtype=vec3 if col(k).ndim == 2 else ft) for k in range(6, 13)]
    outs = [wp.zeros(len(cases), dtype=vec3) for _ in range(5)]
    wp.launch(kernel, len(cases), inputs=[params, *ins, wp.array(col(5).astype(np.int32), dtype=wp.int32), *rest, dt,
                                          *outs])
    f, f_t, m, s1, r1 = (o.numpy() for o in outs)
    slid = at_cap = 0
    for k, c in enumerate(cases):
        p, n, d = c[0], c[1], c[2]
        fn = f[k] @ n
        assert fn >= 0
        lim = p.mu * fn
        assert np.linalg.norm(f_t[k]) <= lim * (1 + 1e-12) + 1e-300
        slid += np.linalg.norm(f_t[k]) >= lim * (1 - 1e-12) and lim > 0
        ro = p.rolling
        rstar = c[3] if c[5] else c[3] * c[4] / (c[3] + c[4])
        if ro.model.value in ("cdt", "viscous", "epsd"):
            mmax = ro.mu_r * rstar * fn
            if ro.model.value == "epsd":  # the spring is capped; the dashpot acts only below the cap
                kr = 2.25 * p.kn * ro.mu_r**2 * rstar**2
                assert np.linalg.norm(kr * r1[k]) <= mmax * (1 + 1e-9) + 1e-300
            else:
                assert np.linalg.norm(m[k]) <= mmax * (1 + 1e-12) + 1e-300
            at_cap += np.linalg.norm(m[k]) >= mmax * (1 - 1e-9) and mmax > 0
    assert slid > 50 and at_cap > 50  # the random set exercises both limits


def _two_particle_model(law_rolling="epsd", slots=None):
    b = rs.ModelBuilder(precision="float64", contact_slots=slots)
    m = b.add_material(rs.Material("glass", 2500.0))
    w = b.add_material(rs.Material("floor", 2500.0))
    roll = rs.Rolling(law_rolling, mu_r=0.1, eta_r=0.3) if law_rolling == "epsd" else rs.Rolling()
    c = rs.ContactParams(kn=1e4, kt=3e3, cn=0.5, ct=0.1, mu=0.5, rolling=roll)
    b.set_contact(m, m, c)
    b.set_contact(m, w, c)
    b.add_plane((0, 0, 0), (0, 0, 1), w)
    b.set_domain((-0.2, -0.2, -0.01), (0.2, 0.2, 0.2))
    b.add_sphere((0.0, 0.0, 0.0019), 0.002, m, v=(0.3, 0.1, 0.0), omega=(5.0, -3.0, 20.0))
    b.add_sphere((0.0038, 0.0005, 0.0019), 0.0021, m, v=(-0.2, 0.0, 0.05), omega=(-1.0, 7.0, 0.0))
    return b.finalize()


@pytest.mark.parametrize("mode", ["one-kernel", "two-threads", "two-pass"])
def test_newton_third_law_on_a_pair_is_exact(mode, monkeypatch):
    monkeypatch.setattr(rs.Solver, "MIN_PARTICLES_PER_THREAD", 1)  # two particles on two threads all the same
    model, state = _two_particle_model()
    solver = rs.Solver(model, state, dt=1e-6, gravity=(0, 0, 0), max_initial_overlap=0.5,
                       threads=2 if mode == "two-threads" else 1, two_pass=mode == "two-pass")
    assert solver.way.owner_rows == (mode != "two-pass") and solver.threads == (2 if mode == "two-threads" else 1)
    model.wall_count = 0  # pair contact only, so forces and torques must balance exactly
    solver.run(steps=1)
    f = state.particle_f.numpy()
    t = state.particle_t.numpy()
    x = state.particle_x.numpy()
    assert np.linalg.norm(f[0]) > 0
    np.testing.assert_array_equal(f[0], -f[1])
    # angular momentum balance about the origin: sum(x_i x F_i + T_i) = 0 (to rounding)
    xprev = x - 1e-6 * state.particle_v.numpy()  # forces were computed at the previous positions
    total = np.cross(xprev[0], f[0]) + np.cross(xprev[1], f[1]) + t[0] + t[1]
    assert np.linalg.norm(total) <= 1e-12 * np.linalg.norm(f[0]) * 0.01 + 1e-18
    # the pair is evaluated once, by its owner (the lower index): the springs live in its entry only;
    # two passes: the partner's mirror entry holds exactly the opposite force; one kernel: owner rows
    # (the partner's row does not list the pair) and the partner's share went into its force and back to zero
    ids = state.contact_id.numpy()
    s = state.contact_shear.numpy()
    r = state.contact_roll.numpy()
    k0 = list(ids[0]).index(1)
    assert np.linalg.norm(s[0, k0]) > 0 and np.linalg.norm(r[0, k0]) > 0
    if mode != "two-pass":
        assert 0 not in list(ids[1])
        assert state.entry_f is None and not state.share.numpy().any()
    else:
        k1 = list(ids[1]).index(0)
        assert state.contact_mirror.numpy()[0, k0] == k1
        assert not s[1, k1].any() and not r[1, k1].any()
        ef = state.entry_f.numpy()
        np.testing.assert_array_equal(ef[1, k1], -ef[0, k0])
    assert state.contact_touch.numpy()[0, k0] == 1
    if mode == "two-pass":  # the mirror entry's flag is the two-pass step's
        assert state.contact_touch.numpy()[1, k1] == 1


def test_history_slots_open_persist_and_close():
    model, state = _two_particle_model()
    solver = rs.Solver(model, state, dt=1e-6, gravity=(0, 0, 0), max_initial_overlap=0.5)
    solver.run(steps=1)
    ids = state.contact_id.numpy()
    assert sorted(ids[0][ids[0] != -1].tolist()) == [-2, 1]  # the wall (key -2) and particle 1
    s_before = state.contact_shear.numpy()[0, list(ids[0]).index(1)].copy()
    solver.run(steps=1)
    assert np.linalg.norm(state.contact_shear.numpy()[0, list(state.contact_id.numpy()[0]).index(1)] - s_before) > 0
    # pull the particles apart and off the floor: every slot must be freed
    x = state.particle_x.numpy()
    x[1] += (0.05, 0, 0.05)
    x[0] += (0, 0, 0.05)
    state.particle_x.assign(x)
    solver.run(steps=1)
    assert np.all(state.contact_id.numpy()[:, 0] == -1)  # empty rows (a row ends at its first -1)
    # a new contact starts from zero springs even though the freed slot still holds old values
    state.particle_x.assign(x - (0, 0, 0.05) - np.array([[0, 0, 0], [0.05, 0, 0]]))
    solver.run(steps=1)
    ids = state.contact_id.numpy()
    k = list(ids[0]).index(1)
    vrel_dt = 1e-6 * 0.6  # |s| after one step is at most |v_t| dt (a few 0.1 m/s)
    assert np.linalg.norm(state.contact_shear.numpy()[0, k]) < vrel_dt * 10


def test_particles_leaving_the_domain_are_removed_and_counted():
    model, state = _two_particle_model()
    solver = rs.Solver(model, state, dt=1e-6, gravity=(0, 0, 0), max_initial_overlap=0.5)
    solver.run(steps=1)
    x = state.particle_x.numpy()
    x[1] = (0.5, 0.0, 0.01)  # outside the domain
    state.particle_x.assign(x)
    solver.run(steps=2)
    assert state.particle_flags.numpy().tolist() == [1, 0]
    assert int(state.removed.numpy()[0]) == 1
    ids = state.contact_id.numpy()
    assert ids[0].tolist()[:2] == [-2, -1] and ids[1, 0] == -1  # only the floor left in row 0; row 1 empty


def test_slot_overflow_is_reported():
    model, state = _two_particle_model(slots=1)  # each particle touches the floor and the other one
    solver = rs.Solver(model, state, dt=1e-6, gravity=(0, 0, 0), max_initial_overlap=0.5)
    with pytest.raises(rs.SimulationError, match="overflow"):
        solver.run(steps=1)


@pytest.mark.parametrize("models", [("none",), ("epsd",), ("paper",), ALL_MODELS])
def test_hertz_mindlin_contact_pair_matches_numpy(models):
    """The Hertz-Mindlin law on random contacts (random E, nu, restitution, densities, radii) against the
    NumPy reference, and with both laws compiled (the pair's code selects) the same numbers."""
    rng = np.random.default_rng(7 + len(models))
    rolling = tuple(sorted(m for m in models if m != "none"))
    for normal in (("hertz",), ("hertz", "linear")):
        law = ContactLaw(precision="float64", tangential=True, rolling=rolling, pairs=True, normal=normal)
        kernel, PP, vec3, ft = _wrapper(law)
        cases, structs, moduli = [], [], []
        for c0, *rest in _case_arrays(rng, 300, models):
            mats = [rs.Material(f"m{k}", rng.uniform(1000, 8000), youngs_modulus=10 ** rng.uniform(6, 10),
                                poisson_ratio=rng.uniform(0.1, 0.45)) for k in range(2)]
            c = rs.HertzMindlin(restitution=rng.uniform(0.1, 1.0), mu=c0.mu, rolling=c0.rolling)
            wall = rest[4]
            e_star, g_star = c.moduli(*mats)
            cases.append((c, *rest))
            structs.append(ModelBuilder._pair_struct(PP, ft, c, mats[0], mats[1], wall))
            moduli.append((e_star, g_star, mats[0].density, mats[1].density))
        _assert_matches_numpy(law, kernel, PP, vec3, ft, structs, cases, moduli)


def test_unused_features_are_not_compiled_or_allocated():
    b = rs.ModelBuilder()
    m = b.add_material(rs.Material("a", 1000.0))
    b.set_contact(m, m, rs.ContactParams(kn=1e4, cn=1.0))  # no friction, no rolling
    b.add_plane((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, 0.01), 0.01, m)
    model, state = b.finalize()
    assert model.law == ContactLaw(precision="float64", tangential=False, rolling=(), pairs=False)
    assert state.particle_omega is None and state.contact_shear is None and state.contact_roll is None
    model2, state2 = _two_particle_model("none")
    assert model2.law.rolling == () and state2.contact_roll is None and state2.contact_shear is not None
