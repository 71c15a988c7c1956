"""Input validation: every rule gives one line naming the parameter, the value and the allowed range,
exit code 2, no traceback and no output directory; the config loader is fuzzed (hypothesis) so that no
input produces anything but a resolved configuration or that one-line error."""

import math
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rollsim.app.cli import main
from rollsim.errors import ConfigError
from rollsim.params import configure, read_toml
from rollsim.runs.registry import all_scenes

SCENES = all_scenes()

RULES = [
    # (scene, arguments, words the message must contain)
    ("poured-pile", ["--set", "pour.countt=10"], ["pour.countt", "did you mean 'pour.count'"]),
    ("poured-pile", ["--set", "pour.count=many"], ["pour.count", "an integer"]),
    ("poured-pile", ["--set", "pour.count=2.5"], ["pour.count", "an integer"]),
    ("poured-pile", ["--set", "pour.follow=perhaps"], ["pour.follow", "true or false"]),
    ("poured-pile", ["--set", "particles.radius=0"], ["particles.radius", "> 0 and <= 1 m"]),
    ("poured-pile", ["--set", "particles.density=-2500"], ["particles.density", "> 0"]),
    ("poured-pile", ["--set", "contact.kn=0"], ["contact.kn", "> 0"]),
    ("ball-on-plate", ["--set", "contact.cn=-1"], ["contact.cn", ">= 0"]),
    ("ball-on-plate", ["--set", "contact.mu=-0.1"], ["contact.mu", ">= 0"]),
    ("poured-pile", ["--set", "rolling.mu_r=1.5"], ["rolling.mu_r", "<= 1"]),
    ("poured-pile", ["--set", "rolling.eta_r=-0.3"], ["rolling.eta_r", ">= 0"]),
    ("poured-pile", ["--set", "rolling.model=stiff"], ["rolling.model", "'epsd'"]),
    ("ball-on-plate", ["--set", "rolling.model=paper", "--set", "rolling.gamma=0", "--set", "rolling.c_r=0"],
     ["rolling.gamma", "rolling.c_r > 0"]),
    # a size distribution that cannot be sampled (radii r (1 +- w) must stay > 0 and within 3:1)
    ("poured-pile", ["--set", "particles.radius_spread=0.8"], ["particles.radius_spread", "<= 0.5"]),
    # an insertion region that cannot hold the particles
    ("poured-pile", ["--set", "pour.radius=0.001"], ["pour.radius", "holds a particle of radius"]),
    ("poured-pile", ["--set", "pour.rate=200000"], ["pour.rate", "must fit the"]),
    ("poured-pile", ["--case", "flat", "--set", "pour.radius=0.2"], ["pour.radius", "inside the domain"]),
    ("poured-pile", ["--set", "output.frame_interval=1e-6"], ["output.frame_interval", "100000 frames"]),
    # dt above the stability limit (unless forced), and one that leaves no step
    ("poured-pile", ["--set", "time.dt=1e-3"], ["dt", "stability limit"]),
    ("ball-on-plate", ["--set", "time.dt=1", "--set", "time.force_dt=true", "--set", "time.t_end=0.5"],
     ["time.dt", "at least one step"]),
    ("ball-on-plate", ["--case", "fig99"], ["--case", "did you mean 'fig9'"]),
    ("ball-on-plate", ["--set", "ball.radius"], ["--set", "KEY=VALUE"]),
    ("ball-on-plate", ["--config", "/nonexistent/config.toml"], ["--config", "an existing TOML file"]),
]


@pytest.mark.parametrize("scene,args,needles", RULES, ids=[" ".join(r[1])[:60] for r in RULES])
def test_each_rule_names_the_parameter_and_exits_2(tmp_path, capsys, scene, args, needles):
    out = tmp_path / "out"
    assert main(["run", scene, *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rollsim: error: ") and len(err.strip().splitlines()) == 1, err
    for n in needles:
        assert n in err, (n, err)
    assert not out.exists()  # refused before anything was written


def test_wrong_types_in_a_toml_file(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    for body, key in (('scene = "poured-pile"\n[pour]\ncount = "600"\n', "pour.count"),
                      ('scene = "poured-pile"\n[contact]\nmu = [0.5]\n', "contact.mu"),
                      ('scene = "poured-pile"\n[rolling]\nmodl = "epsd"\n', "did you mean 'rolling.model'"),
                      ('scene = "poured-pile"\n[pour\n', "valid TOML")):
        cfg.write_text(body)
        assert main(["run", "poured-pile", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
        assert key in capsys.readouterr().err


def test_an_output_path_that_is_not_writable(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["run", "ball-on-plate", "--out", str(tmp_path / "file" / "sub")]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_run_that_cannot_fit_memory_or_disk_is_refused_up_front(tmp_path, capsys, monkeypatch):
    import rollsim.engine.resources as res

    monkeypatch.setattr(res, "available_memory", lambda: 50 * 2**20)
    assert main(["run", "poured-pile", "--set", "pour.count=100000", "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert "memory" in err and "GiB" in err and "100" in err and not (tmp_path / "m").exists()
    monkeypatch.setattr(res, "available_memory", lambda: 64 * 2**30)
    monkeypatch.setattr(res, "free_disk", lambda path: 2 * 2**20)
    assert main(["run", "poured-pile", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "free" in err and "VTK frames" in err and not (tmp_path / "d").exists()


def test_the_memory_estimate_matches_the_allocation():
    from rollsim.scenes.speed_pack import build, settled_tile
    from rollsim.engine.model import estimate_bytes

    import dataclasses

    import warp as wp

    for fused in (True, False):  # the one-kernel step's shares, the two-pass step's per-entry results
        model, state = build(settled_tile(), 1)
        state.allocate_step_arrays(model.law, fused)
        arrays = [getattr(state, f.name) for f in dataclasses.fields(state)] + [
            model.particle_radius, model.particle_inv_mass, model.particle_inv_inertia, model.particle_material]
        real = sum(a.capacity for a in arrays if isinstance(a, wp.array))
        est = estimate_bytes(model.law, model.particle_count, model.contact_slots, model.grid.cell_total,
                             model.grid.capacity, fused)
        assert real <= est <= 1.01 * real + 8192, fused


# ---- fuzzing the config loader ---------------------------------------------------------------------

KEYS = sorted({p.key for m in SCENES.values() for p in m.PARAMS})
scalars = st.one_of(st.none(), st.booleans(), st.integers(min_value=-10**30, max_value=10**30),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(["auto", "inf", "-inf", "nan", "chord", "epsd", "none", "1e400", "0x10", ""]))
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.dictionaries(st.text(max_size=5), scalars, max_size=2))


def _mutate(key):
    return st.one_of(st.just(key), st.just(key.upper()), st.just(key + "x"), st.just(key[:-1]),
                     st.just(key.replace(".", "_")))


keys = st.sampled_from(KEYS).flatmap(_mutate) | st.text(string.ascii_lowercase + "._", min_size=1, max_size=20)
configs = st.dictionaries(keys, values, max_size=6)
set_items = st.one_of(st.tuples(st.sampled_from(KEYS), st.text(max_size=12)).map(lambda kv: f"{kv[0]}={kv[1]}"),
                      st.text(max_size=20))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=st.sampled_from(sorted(SCENES)), case=st.one_of(st.none(), st.text(max_size=8),
                                                              st.sampled_from(["rough", "flat", "fig6", "cdt"])),
       config=configs, sets=st.lists(set_items, max_size=4))
def test_fuzzed_configurations_resolve_or_give_a_config_error(scene, case, config, sets):
    mod = SCENES[scene]
    try:
        cfg = configure(mod, case, config, sets)
    except ConfigError as exc:
        assert exc.param and str(exc)  # names a parameter
        return
    for p in mod.PARAMS:  # what passes is within its declaration
        v = cfg[p.key]
        if p.kind in (int, float) and isinstance(v, (int, float)) and not isinstance(v, bool):
            assert not math.isnan(v)
            assert p.lo is None or v >= p.lo
            assert p.hi is None or v <= p.hi
    if hasattr(mod, "resources"):
        need = mod.resources(cfg)
        assert need["disk_bytes"] > 0 and need["memory_bytes"] >= 0


@settings(max_examples=150, deadline=None)
@given(text=st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_fuzzed_toml_files_load_or_give_a_config_error(tmp_path_factory, text):
    path = Path(tmp_path_factory.mktemp("toml")) / "c.toml"
    path.write_text(text, encoding="utf-8", errors="replace")
    try:
        data = read_toml(str(path))
    except ConfigError as exc:
        assert exc.param == "--config"
        return
    try:
        configure(SCENES["poured-pile"], None, data)
    except ConfigError:
        pass


@settings(max_examples=60, deadline=None)
@given(args=st.lists(st.one_of(st.sampled_from(["--set", "--case", "--config", "--checkpoint-every", "--overwrite",
                                                "rough", "fig6", "pour.count=1", "contact.mu=x", "5000steps"]),
                               set_items), max_size=6))
def test_fuzzed_command_lines_never_trace_back(tmp_path_factory, args):
    """The whole CLI path up to the output directory (here a non-empty one, so nothing runs)."""
    import contextlib
    import io

    out = Path(tmp_path_factory.mktemp("out"))
    (out / "keep").write_text("x")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(["run", "poured-pile", *[a for a in args if a != "--overwrite"], "--out", str(out)])
        except SystemExit as e:  # argparse: usage errors exit 2 with one line
            rc = e.code
    assert rc == 2, err.getvalue()
    assert "Traceback" not in err.getvalue() and len(err.getvalue().strip().splitlines()) == 1
    assert (out / "keep").exists()


def test_a_set_without_a_key_names_the_flag():
    """``--set =VALUE`` (found by the fuzz above): the message names --set, never an empty parameter."""
    mod = SCENES["ball-on-plate"]
    with pytest.raises(ConfigError) as info:
        configure(mod, None, None, ["=1"])
    assert info.value.param == "--set" and "KEY" in str(info.value)


def _another(p, v):
    """A valid value of parameter p other than v (None where the declaration allows no other)."""
    import math as _m

    if p.kind is bool:
        return not v
    if p.choices:
        others = [c for c in p.choices if c != v]
        return others[0] if others else None
    if p.kind is int:
        lo = int(p.lo) if p.lo is not None else 0
        return v + 1 if p.hi is None or v + 1 <= p.hi else (v - 1 if v - 1 >= lo else None)
    if p.kind is float:
        if v is None:
            return None
        if isinstance(v, str):
            return None
        if not _m.isfinite(v):
            return 1.0
        cand = v * 1.1 if v != 0 else (p.lo if p.lo is not None and p.lo > 0 else 0.01)
        if p.hi is not None and cand > p.hi:
            cand = v * 0.9
        return cand
    return None


def test_every_setting_of_every_case_is_used_or_refused():
    """For every scene, case and key: a --set of another valid value is refused as having no effect exactly
    when the scene's own rules (``unused``) say the resolved run does not read it, and accepted otherwise
    (or refused by an ordinary rule of its range or of the scene)."""
    from rollsim.params import configure, resolve
    from rollsim.runs.registry import all_scenes

    checked = refused = 0
    for mod in all_scenes().values():
        for case in [None, *mod.CASES]:
            base = resolve(mod.PARAMS, mod.CASES, case)
            for p in mod.PARAMS:
                v = _another(p, base[p.key])
                if v is None or p.key == "seed":
                    continue
                item = f"{p.key}={'true' if v is True else 'false' if v is False else v}"
                try:
                    cfg = configure(mod, case, None, [item])
                except ConfigError as exc:
                    if "has no effect here" in str(exc):
                        cfg = resolve(mod.PARAMS, mod.CASES, case, None, [item])
                        assert p.key in mod.unused(cfg), (mod.NAME, case, item)
                        refused += 1
                    continue
                assert p.key not in mod.unused(cfg), (mod.NAME, case, item)
                checked += 1
    assert checked > 500 and refused > 100, (checked, refused)


def test_a_setting_the_case_ignores_is_refused_in_one_line_and_really_is_ignored(tmp_path, capsys):
    """The bounce case's linear law takes contact.cn = 0 as given: a restitution, exact or not, changes
    nothing, and is refused saying so; a funnel's setting in a poured pile likewise."""
    from rollsim.app.cli import main
    from rollsim.params import resolve
    from rollsim.scenes import ball_on_plate as bp

    rc = main(["run", "ball-on-plate", "--case", "bounce", "--set", "contact.restitution_mode=exact", "--set",
               "contact.restitution=0.2", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert rc == 2 and "has no effect here" in err and "contact.cn = 0" in err and err.count("\n") == 1, err
    assert not (tmp_path / "b").exists()
    # ignored indeed: the same bits with and without it (the rule states a fact about the law)
    a = bp.simulate(resolve(bp.PARAMS, bp.CASES, "bounce", sets=["time.t_end=0.2", "output.render=false"]))
    b = bp.simulate(resolve(bp.PARAMS, bp.CASES, "bounce", sets=["time.t_end=0.2", "output.render=false",
                                                                 "contact.restitution=0.2"]))
    assert a[0]["max_displacement"] == b[0]["max_displacement"] and a[0]["final_velocity"] == b[0]["final_velocity"]
    rc = main(["run", "poured-pile", "--case", "rough", "--set", "funnel.angle=20", "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert rc == 2 and "protocol = pour" in err and err.count("\n") == 1, err


def test_a_sweep_refuses_a_setting_no_point_uses_and_takes_one_some_points_use():
    from rollsim.studies.sweep_design import check_points, define
    from rollsim.scenes import poured_pile as pp

    d = define("poured-pile", "small", {"sleep.speed": ["0", "0.003"]}, {}, ["sleep.time=0.004"])
    assert len(check_points(pp, d)) == 2  # sleep.time is used where something sleeps
    d = define("poured-pile", "small", {"rolling.mu_r": ["0.1", "0.2"]}, {}, ["sleep.time=0.004"])
    with pytest.raises(ConfigError, match="any point of this sweep"):
        check_points(pp, d)
