"""The scripts in bench/ that regenerate a docs page import and set up their runs (the long runs
themselves are the pages' commands, not tests)."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import warp as wp

BENCH = Path(__file__).resolve().parents[1] / "bench"


def load(path: Path):
    sys.path.insert(0, str(path.parent))  # the scripts import their siblings
    try:
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(path.parent))


@pytest.mark.parametrize("path", sorted(BENCH.glob("*.py")) + sorted((BENCH / "dev").glob("*.py")),
                         ids=lambda p: str(p.relative_to(BENCH)))
def test_every_bench_script_imports(path):
    mod = load(path)
    assert callable(getattr(mod, "main", None)), f"{path.name} has no main()"


def test_the_liggghts_pile_deck_is_written(tmp_path):
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    mod = load(BENCH / "liggghts_pile.py")
    cfg = resolve(pp.PARAMS, pp.CASES, "compare-rough")
    deck = mod.deck(cfg, tmp_path)
    text = Path(deck).read_text()
    assert "rolling_friction epsd" in text and "pair_style gran" in text
    # no tension, as rollsim's pile; --liggghts-tension writes LIGGGHTS' default (the dashpot may pull)
    assert "model hooke/stiffness tangential history rolling_friction epsd absolute_damping on limitForce on" in text
    pulls = Path(mod.deck(cfg, tmp_path / "tension", mod.DeckOptions(tension=True))).read_text()
    assert "absolute_damping on\n" in pulls and "limitForce" not in pulls
    # the frozen base 1e9 x denser (only the epsd rolling inertia sees it), or of the grains' density
    heavy = (tmp_path / "base.data").read_text().split("Atoms", 1)[1].split()
    assert float(heavy[3]) == 2500.0 * 1e9
    mod.deck(cfg, tmp_path / "light" / "liggghts", mod.DeckOptions(tension=True, light_base=True))
    assert mod.DeckOptions.of(tmp_path / "light") == mod.DeckOptions(tension=True, light_base=True)
    mod.deck(cfg, tmp_path / "matched" / "liggghts")
    assert mod.DeckOptions.of(tmp_path / "matched") == mod.DeckOptions()
    # LIGGGHTS' own skin (in grain radii): written as its neighbor distance, read back, named in the label
    mod.deck(cfg, tmp_path / "skin" / "liggghts", mod.DeckOptions(skin=0.6))
    assert f"neighbor {0.6 * cfg['particles.radius']:.10g} bin" in (tmp_path / "skin" / "liggghts" / "in.pile").read_text()
    assert mod.DeckOptions.of(tmp_path / "skin") == mod.DeckOptions(skin=0.6)
    assert "skin 0.6 r" in mod.DeckOptions(skin=0.6).label() and "skin" not in mod.DeckOptions().label()


def test_the_hertz_pile_deck_states_the_materials_and_no_tension(tmp_path):
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    mod = load(BENCH / "liggghts_pile.py")
    cfg = resolve(pp.PARAMS, pp.CASES, "compare-2000", sets=["contact.model=hertz", "material.youngs_modulus=2e7",
                                                             "material.poisson_ratio=0.25", "rolling.mu_r=0.4"])
    text = Path(mod.deck(cfg, tmp_path)).read_text()
    assert "pair_style gran model hertz tangential history rolling_friction epsd limitForce on" in text
    assert "youngsModulus peratomtype 20000000 20000000" in text and "poissonsRatio peratomtype 0.25 0.25" in text
    assert "coefficientRollingFriction peratomtypepair 2 0.4 0.4 0.4 0.4" in text
    assert "hooke" not in text and "kn peratomtypepair" not in text
    assert "nparticles 2000" in text and "particlerate 4463" in text


def test_the_converged_pile_deck_pours_the_pile_size_presets_4000(tmp_path):
    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp
    from rollsim.studies.sweep_design import PRESETS

    mod = load(BENCH / "liggghts_pile.py")
    cfg = resolve(pp.PARAMS, pp.CASES, "compare-4000", sets=["rolling.mu_r=0.4"])
    zipped = PRESETS["pile-size"]["zip"]
    k = zipped["pour.count"].index("4000")
    assert (cfg["base.radius"], cfg["pour.radius"], cfg["pour.rate"]) == tuple(
        float(zipped[key][k]) for key in ("base.radius", "pour.radius", "pour.rate"))
    text = Path(mod.deck(cfg, tmp_path)).read_text()
    assert "nparticles 4000" in text and "particlerate 7084" in text and "rolling_friction epsd" in text


def test_the_liggghts_ensemble_table_is_welch_on_the_seeds():
    mod = load(BENCH / "liggghts_pile.py")
    rows = [{"mu_r": 0.1, "seed": k, "rollsim_angle_deg": a, "liggghts_angle_deg": b, "rollsim_height_m": 0.02,
             "liggghts_height_m": 0.021, "rollsim_wall_s": 10.0, "liggghts_wall_s": 20.0}
            for k, (a, b) in enumerate([(20.0, 21.0), (22.0, 22.0), (24.0, 23.0)])]
    line = mod.ensemble_table(rows, [0.1])[2]
    # means 22 and 22, standard deviations 2 and 1: half-widths t(0.975, 2) s / sqrt(3); the difference
    # t(0.975, 2.94) sqrt(4/3 + 1/3) (Welch-Satterthwaite: (5/3)^2 / ((4/3)^2 / 2 + (1/3)^2 / 2) = 2.94)
    assert "| 22.00 ± 4.97 | 22.00 ± 2.48 | +0.00 ± 4.16 | agree |" in line, line
    assert "| 30 / 60 | 0.50 |" in line
    rows[0]["liggghts_angle_deg"], rows[1]["liggghts_angle_deg"], rows[2]["liggghts_angle_deg"] = 30.0, 31.0, 32.0
    assert "| differ |" in mod.ensemble_table(rows, [0.1])[2]


def test_a_finished_liggghts_point_is_not_rerun(tmp_path):
    import json

    from rollsim.params import resolve
    from rollsim.scenes import poured_pile as pp

    mod = load(BENCH / "liggghts_pile.py")
    cfg = resolve(pp.PARAMS, pp.CASES, "compare-rough", sets=["rolling.mu_r=0.1"])
    mod.deck(cfg, tmp_path / "liggghts")
    row = {"mu_r": 0.1, "seed": 1, "rollsim_angle_deg": 20.0}
    (tmp_path / "result.json").write_text(json.dumps(row))
    assert mod.run_point(cfg, tmp_path) == row  # read back, nothing run
    for other in (mod.DeckOptions(tension=True), mod.DeckOptions(light_base=True)):
        with pytest.raises(SystemExit, match="another LIGGGHTS deck"):  # the point's deck is not this one
            mod.run_point(cfg, tmp_path, other)
    with pytest.raises(SystemExit, match=r"another rollsim configuration \(pour.sites\)"):  # rollsim's side differs
        mod.run_point(cfg | {"pour.sites": "random"}, tmp_path)
    assert mod.run_point(cfg | {"pour.sites": "random"}, tmp_path, check_config=False) == row  # --other-deck reads it
    assert mod.rollsim_settings(tmp_path, cfg | {"pour.sites": "random"}) == "pour.sites = lattice"
    ran = json.loads((tmp_path / "liggghts" / "config.json").read_text())
    del ran["pour.sites"]  # a point run before the key existed ran at its default
    (tmp_path / "liggghts" / "config.json").write_text(json.dumps(ran))
    assert mod.run_point(cfg, tmp_path) == row


def test_the_hertz_pile_page_compares_each_modulus_with_the_softest(tmp_path, capsys):
    import json

    mod = load(BENCH / "hertz_pile.py")
    soft, stiff = tmp_path / "soft", tmp_path / "stiff"
    for d, sets, angles in ((soft, ["contact.model=hertz"], (18.0, 19.0, 20.0)),
                            (stiff, ["contact.model=hertz", "material.youngs_modulus=63e9", "time.dt=1e-6"],
                             (22.0, 23.0, 24.0))):
        d.mkdir()
        (d / "sweep.json").write_text(json.dumps({"scene": "poured-pile", "case": "small", "grid": {}, "sets": sets,
                                                  "seeds": 3}))
        head = "id,seed,status,wall_time_s,angle_of_repose_deg,height_diameter_angle_deg,silhouette_angle_deg,n_in_pile"
        (d / "sweep.csv").write_text("\n".join([head] + [f"p{k},{k},done,10,{a},{a},{a},500" for k, a in
                                                         enumerate(angles)]) + "\n")
    assert mod.main(["--sweeps", str(soft), str(stiff)]) == 0
    out = capsys.readouterr().out
    assert "rollsim sweep poured-pile --case small --set contact.model=hertz --set material.youngs_modulus=63e9" in out
    # equal spreads (s = 1, n = 3): the difference 4 +- t(0.975, 4) sqrt(2/3) = 4 +- 2.27
    assert "| 6.3e+10 | 0.3 | 1e-06 | 3 | 23.00 ± 2.48 |" in out and "+4.00 ± 2.27 (differs) | reference |" in out
    assert "| reference | -4.00 ± 2.27 (differs) |" in out


def test_the_single_contact_cases_start_touching_or_about_to():
    """bench/liggghts_contact.py: the pocket grain touches its three fixed spheres, the roll-off grain its one,
    at zero overlap; the pair starts 5 um apart and closes."""
    import numpy as np

    mod = load(BENCH / "liggghts_contact.py")
    r = 0.002
    cases = mod.scenarios(r)
    for name in ("pocket", "roll-off"):
        parts = cases[name][0]
        grain = np.array(parts[-1][0])
        for x, _, _, fixed in parts[:-1]:
            assert fixed and abs(np.linalg.norm(grain - np.array(x)) - 2 * r) < 1e-15
    (xa, va, _, _), (xb, vb, _, _) = cases["pair"][0]
    gap = np.linalg.norm(np.subtract(xb, xa)) - 2 * r
    assert 0 < gap < 1e-5 and np.dot(np.subtract(vb, va), np.subtract(xb, xa)) < 0


def test_the_closed_drum_deck_turns_both_meshes_and_dumps_at_rollsims_snapshots(tmp_path):
    """bench/liggghts_drum.py: the fill is rollsim's (the same grains at the same sites), the mantle's vertices
    lie on the drum's circle and the discs' at its ends, both meshes turn about +y at the drum's period, each
    wall pair has its own friction, and a dump is written at each of rollsim's snapshot steps."""
    import math

    import numpy as np

    from rollsim.params import resolve
    from rollsim.scenes import drum

    mod = load(BENCH / "liggghts_drum.py")
    cfg = resolve(drum.PARAMS, drum.CASES, "closed", sets=["drum.end_mu=0.3", "drum.mantle_mu_r=0.2"])
    path = mod.deck(cfg, tmp_path)
    text = path.read_text()
    period = 60.0 / cfg["drum.rpm"]
    assert text.count(f"axis 0. 1. 0. period {period:.12g}") == 2
    atoms = [ln.split() for ln in (tmp_path / "fill.data").read_text().splitlines()[11:] if ln.strip()]
    assert len(atoms) == drum.grains(cfg)
    solver, _ = drum.build(cfg)
    x = solver.state.particle_x.numpy().astype(float) + solver.model.origin
    np.testing.assert_allclose(np.array([[float(v) for v in a[4:7]] for a in atoms]), x, atol=1e-9)

    def vertices(name):
        return np.array([[float(v) for v in ln.split()[1:]] for ln in (tmp_path / name).read_text().splitlines()
                         if ln.strip().startswith("vertex")])

    m = vertices("mantle.stl")
    np.testing.assert_allclose(np.hypot(m[:, 0], m[:, 2]), cfg["drum.radius"], rtol=1e-9)
    e = vertices("ends.stl")
    assert set(np.round(e[:, 1], 12)) == {0.0, cfg["drum.length"]} and np.hypot(e[:, 0], e[:, 2]).max() <= \
        cfg["drum.radius"] * (1 + 1e-9)
    friction = next(ln for ln in text.splitlines() if "coefficientFriction" in ln).split()[-9:]
    assert [float(v) for v in friction[:3]] == [0.5, 0.5, 0.3]  # grain-grain, grain-mantle, grain-ends
    rolling = next(ln for ln in text.splitlines() if "coefficientRollingFriction" in ln).split()[-9:]
    assert [float(v) for v in rolling[:3]] == [0.1, 0.2, 0.1]
    steps = mod.snapshot_steps(cfg)
    runs = [int(ln.split()[1]) for ln in text.splitlines() if ln.startswith("run ")]
    assert np.cumsum(runs).tolist() == steps and len(steps) == cfg["drum.revolutions"] * cfg["drum.samples"]
    assert text.count("write_dump") == len(steps)
    assert steps[0] == round((cfg["drum.start_up"] + 1 / cfg["drum.samples"]) * period / cfg["time.dt"])
    assert math.isclose(period, 2 * math.pi / drum.omega(cfg))


def test_the_large_pile_scales_the_converged_set_up_as_the_pile_size_preset_does():
    """N^(1/3) lengths and an N^(2/3) rate from the converged 4000: the preset's own 20 000-sphere set-up
    (docs/bench/pile-cost.md: base 0.1609 m, cylinder 0.04827 m, 20715 spheres/s) within 0.5 %."""
    mod = load(BENCH / "pile_large.py")
    assert mod.settings(4000) == {k: pytest.approx(v) for k, v in mod.BASE.items()}
    s = mod.settings(20000)
    assert s["base.radius"] == pytest.approx(0.1609, rel=5e-3)
    assert s["pour.radius"] == pytest.approx(0.04827, rel=5e-3)
    assert s["pour.rate"] == pytest.approx(20715, rel=5e-3)


def test_the_roofline_bounds_follow_the_measured_ceilings():
    """The page's bounds: bytes over the triad's bandwidth at the state's footprint (the level it lives in),
    flops over the chains' rate; a made-up machine and step give the hand-computed numbers."""
    mod = load(BENCH / "roofline.py")
    triad = [{"footprint_bytes": 1e6, "GB_per_s": 100.0}, {"footprint_bytes": 1e8, "GB_per_s": 20.0}]
    assert mod.bandwidth_at(triad, 5e5) == 100.0 and mod.bandwidth_at(triad, 5e6) == 20.0
    assert mod.bandwidth_at(triad, 1e9) == 20.0
    mach = {"triad": {"float64": triad, "float32": triad}, "numpy_copy": {n: 1.0 for n in mod.TRIAD_ELEMENTS},
            "flops": {p: {"independent_GFLOP_per_s": 10.0, "dependent_GFLOP_per_s": 1.0} for p in ("float64", "float32")},
            "launch_us": 9.0}
    mach["triad"] = {p: triad + [{"footprint_bytes": 2e8, "GB_per_s": 20.0}] * (len(mod.TRIAD_ELEMENTS) - 2)
                     for p in ("float64", "float32")}
    row = {"n": 1000, "precision": "float64", "ns_per_particle_step": 200.0, "ns_whole_step": 210.0,
           "contacts_per_particle": 4.0, "bytes_per_particle": 1000.0, "instructions": {}}
    md = mod.page(mach, [row], "python bench/roofline.py")
    flops = 2 * sum(mod.FLOPS_PER_CONTACT.values()) + mod.FLOPS_PER_PARTICLE
    # footprint 1 MB: 100 GB/s, 10 ns memory bound (x20); flops / 10 GFLOP/s the arithmetic bound
    assert f"| 1000 | float64 | 200 (210) | 4.00 | 100 | 1000 | 1.0 MB | 100.0 | 10 | 20.0 | {flops} | {flops / 10:.0f} |" in md
    assert "divider bound" not in md  # a machine without the divider's rates: no such column


def test_the_roofline_divider_bound_counts_each_division_and_root():
    """The divider's bound: the hand count of one contact's divisions and square roots (the stick path, and
    every branch) times the unit's ns per operation, per owned contact; made-up rates give the hand sums."""
    mod = load(BENCH / "roofline.py")
    stick = mod.DIV_SQRT_PER_CONTACT["stick"].values()
    branch = mod.DIV_SQRT_PER_CONTACT["behind a branch"].values()
    assert (sum(d for d, _ in stick), sum(s for _, s in stick)) == (5, 2)  # kernels/contact_law.py, read by hand
    assert (sum(d for d, _ in branch), sum(s for _, s in branch)) == (5, 4)
    unit = {"div_ns": 1.0, "sqrt_ns": 10.0, "div_latency_ns": 3.0, "sqrt_latency_ns": 20.0}
    assert mod.divider_ns(unit) == 5 * 1.0 + 2 * 10.0
    assert mod.divider_ns(unit, "all") == 10 * 1.0 + 6 * 10.0
    triad = [{"footprint_bytes": 1e9, "GB_per_s": 100.0}] * len(mod.TRIAD_ELEMENTS)
    mach = {"triad": {"float64": triad, "float32": triad}, "numpy_copy": {n: 1.0 for n in mod.TRIAD_ELEMENTS},
            "flops": {p: {"independent_GFLOP_per_s": 10.0, "dependent_GFLOP_per_s": 1.0} for p in ("float64", "float32")},
            "launch_us": 9.0, "divider": {"float64": unit}}
    row = {"n": 1000, "precision": "float64", "ns_per_particle_step": 200.0, "ns_whole_step": 210.0,
           "contacts_per_particle": 4.0, "bytes_per_particle": 1000.0, "instructions": {}}
    md = mod.page(mach, [row], "python bench/roofline.py")
    # 2 owned contacts: 2 x 25 = 50 ns (2 x 70 = 140 with every branch); 200 / 50 = 4.0
    assert "| 50 (140) | 4.0 |" in md
    assert "| float64 | 1.00 | 3.00 | 10.00 | 20.00 |" in md


def test_the_instruction_count_reads_callgrinds_compressed_positions():
    """callgrind's ``--dump-instr=yes`` positions (absolute, +n, -n, *) become each address's own count, a
    call's inclusive cost (the line after ``calls=``) is not an instruction's, and only the kernel's range
    [lo, hi) is kept."""
    mod = load(BENCH / "step_instructions.py")
    text = "\n".join([
        "positions: instr line", "events: Ir", "fn=(1) 0x1000",
        "0x1000 0 5",      # lo: offset 0
        "+4 0 7",          # 0x1004
        "* 0 1",           # 0x1004 again (a second cost line of the same instruction)
        "calls=3 0x9000",
        "+2 0 1000",       # 0x1006: a call's inclusive cost, skipped
        "+3 0 2",          # 0x1009
        "-9 0 4",          # 0x1000
        "0x2000 0 9",      # hi: outside
        "0x0ff0 0 9",      # below lo: outside
    ])
    assert mod.parse_callgrind(text, 0x1000, 0x2000) == {0x0: 9, 0x4: 8, 0x9: 2}


def test_the_instruction_kinds_and_the_loops_they_run_in():
    """AT&T instructions sort into kinds by their operands (a stack operand is a stack load or, as a move's
    destination, a store), and each address goes to the loop whose rate its count per particle-step is
    nearest on a log scale."""
    mod = load(BENCH / "step_instructions.py")
    assert mod.kind("vmulsd %xmm1,%xmm2,%xmm3") == "floating-point arithmetic"
    assert mod.kind("vucomisd %xmm1,%xmm2") == "floating-point arithmetic"
    assert mod.kind("vmulsd 0x40(%rsp),%xmm2,%xmm3") == "stack load"  # a folded reload
    assert mod.kind("vmovsd %xmm1,0x50(%rsp)") == "stack store"
    assert mod.kind("vmovsd 0x50(%rsp),%xmm1") == "stack load"
    assert mod.kind("vmovsd 0x8(%r13,%rax,1),%xmm1") == "other memory"
    assert mod.kind("vunpcklpd %xmm1,%xmm2,%xmm3") == "register move or shuffle"
    assert mod.kind("imul 0x2f0(%rbx),%rax") == "other memory"
    assert mod.kind("jbe 0x1190") == "integer or branch"
    rates = {"particle": 1.0, "entry": 3.0, "contact": 2.0}
    steps = 100
    counts = {0: 100, 1: 290, 2: 210, 3: 160, 4: 10}  # 1.0, 2.9, 2.1, 1.6 (nearer 2 than 1 on a log scale), 0.1
    cls = mod.classify(counts, steps, rates)
    assert cls == {0: "particle", 1: "entry", 2: "contact", 3: "contact", 4: "rare"}
    ins = {0: "vaddsd %xmm1,%xmm2,%xmm3", 1: "cmp %eax,%ecx", 2: "vmulsd %xmm1,%xmm2,%xmm3",
           3: "vmovsd %xmm1,0x8(%rsp)", 4: "vsqrtsd %xmm1,%xmm1,%xmm1"}
    s = mod.summarise(counts, ins, steps, rates)
    assert s["per_particle_step"] == 7.7 and s["per_class"]["rare"] == pytest.approx(0.1)
    assert s["per_unit"]["contact"] == pytest.approx((2.1 + 1.6) / 2.0)
    assert s["contact_body_by_kind"]["floating-point arithmetic"] == pytest.approx(2.1 / 2.0)
    assert s["contact_body_by_kind"]["stack store"] == pytest.approx(1.6 / 2.0)


def test_the_simulated_misses_and_mispredictions_are_summed_per_loop(tmp_path):
    """With several events a cost line gives one count per event, trailing zeros left out; each loop's L1
    misses (D1mr + D1mw), L2 misses (DLmr + DLmw) and mispredicted branches (Bcm + Bim) are summed per
    particle-step; the L2's geometry comes from sysfs, and one valgrind cannot simulate is refused."""
    mod = load(BENCH / "step_instructions.py")
    text = "\n".join([
        "positions: instr line", "events: Ir Dr Dw D1mr D1mw DLmr DLmw Bc Bcm Bi Bim", "fn=(1) 0x1000",
        "0x1000 0 100 10 0 2 0 1",           # trailing zeros left out
        "+4 0 200 0 0 0 1 0 1 50 5 4 1",
        "* 0 10",
        "0x3000 0 7 7 7 7 7 7 7 7 7 7 7",    # outside
    ])
    events, counts = mod.parse_events(text, 0x1000, 0x2000)
    assert events[0] == "Ir" and counts == {0: [100, 10, 0, 2, 0, 1, 0, 0, 0, 0, 0],
                                            4: [210, 0, 0, 0, 1, 0, 1, 50, 5, 4, 1]}
    assert mod.parse_callgrind(text, 0x1000, 0x2000) == {0: 100, 4: 210}
    w = mod.waits(events, counts, {0: "particle", 4: "contact"}, 10)
    assert w["particle"] == {"L1 data misses": 0.2, "L2 misses": 0.1, "mispredicted branches": 0.0}
    assert w["contact"] == {"L1 data misses": 0.1, "L2 misses": 0.1, "mispredicted branches": 0.6}
    assert w["entry"]["L2 misses"] == 0.0
    # a file without the simulated events: zeros
    assert mod.waits(["Ir"], {0: [5]}, {0: "particle"}, 1)["particle"]["L2 misses"] == 0.0

    def cache(level, size, ways, line):
        d = tmp_path / f"index{level}"
        d.mkdir(exist_ok=True)
        for name, v in (("level", level), ("size", size), ("ways_of_associativity", ways),
                        ("coherency_line_size", line)):
            (d / name).write_text(f"{v}\n")

    assert mod.l2_geometry(tmp_path) is None  # nothing there
    cache(1, "48K", 12, 64)
    cache(2, "1024K", 16, 64)
    assert mod.l2_geometry(tmp_path) == (1024 * 1024, 16, 64)
    cache(2, "1280K", 10, 64)  # 2048 sets: a power of two
    assert mod.l2_geometry(tmp_path) == (1280 * 1024, 10, 64)
    cache(2, "1536K", 16, 64)  # 1536 sets: valgrind cannot simulate it
    assert mod.l2_geometry(tmp_path) is None


def test_the_instructions_page_sets_the_small_pack_beside():
    """With ``--small`` the waits' table has both sizes, each with its state and time, and the text compares
    their L2 misses and times."""
    mod = load(BENCH / "step_instructions.py")

    def row(prec, size, l2_misses, mb):
        waits = {c: {"L1 data misses": 1.0, "L2 misses": l2_misses / 4, "mispredicted branches": 1.0}
                 for c in mod.CLASSES}
        return {"precision": prec, "size": size, "rates": {"particle": 1.0, "entry": 3.0, "contact": 2.0},
                "per_particle_step": 1000.0, "per_class": dict.fromkeys(mod.CLASSES, 250.0),
                "per_unit": {"particle": 250.0, "entry": 83.3, "contact": 125.0}, "moving_share": 0.9,
                "contact_body_by_kind": dict.fromkeys(mod.KINDS, 10.0), "waits": waits, "state_mb": mb,
                "l2": (1048576, 16, 64)}

    rows = [row("float64", 4000, 8.0, 3.4), row("float32", 4000, 4.0, 2.0)]
    small = [row("float64", 1000, 0.4, 0.9), row("float32", 1000, 0.2, 0.5)]
    md = mod.page(rows, {"float64": 140.0, "float32": 115.0}, "cmd", small, {"float64": 136.0, "float32": 114.0})
    assert "| 1000 | float64 | 0.9 | 136.0 | per particle | 250 | 1.00 | 0.10 | 1.00 |" in md
    assert "| 4000 | float32 | 2.0 | 115.0 | per particle |" in md
    assert "| | | | | all | 1000 | 4.00 | 8.00 | 4.00 |" in md
    assert "an L2 of 1024 KiB, 16 ways, 64 B lines" in md
    assert "fall to 0.4 per particle-step at float64 (20 times fewer), and the step takes 136.0 ns against 140.0" in md
    assert md.index("| 1000 | float64") < md.index("| 4000 | float64")
    assert "fall to" not in mod.page(rows, {"float64": 140.0, "float32": 115.0}, "cmd")
    assert "does not follow the L2 misses" in md
    noisy = mod.page(rows, {"float64": 140.0, "float32": 115.0}, "cmd", small, {"float64": 204.0, "float32": 114.0})
    assert "more than 10 % apart" in noisy and "does not follow" not in noisy


def test_the_row_pass_copies_of_an_entry_change_no_bit():
    """The row pass with two copies of an owned entry (the solver's) and with one build different kernels
    that end a run of the settled pack bitwise the same (``bench/entry_split.py`` stops otherwise)."""
    from rollsim.kernels.step_one_kernel import make_one_kernel_step
    from rollsim.scenes.speed_pack import build, settled_tile, tiled, tiles

    mod = load(BENCH / "entry_split.py")
    r = mod.measure(1000, "float32", 1, 20)
    assert r["n"] >= 1000 and r["one_copy_ns"] > 0 and r["two_copies_ns"] > 0
    model, _ = build(tiled(settled_tile(lambda m: None), tiles(1000)), tiles(1000), True, "float32")
    ids = {}
    for split in (True, False):
        with mod.row_pass(split):
            kern = make_one_kernel_step(model.law)
            wp.load_module(kern.module, device="cpu")
            ids[split] = kern.module.get_module_identifier()  # from the hash of the kernel's code
    assert ids[True] != ids[False]


def test_the_static_mix_counts_stack_operands_and_the_upper_vector_registers(tmp_path):
    """``static_mix`` reads an object's instructions with objdump: those with a stack operand, and those that
    name xmm16-31 (AVX-512's registers, which valgrind's CPU lacks)."""
    import shutil
    import subprocess

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or shutil.which("objdump") is None:
        pytest.skip("needs a C compiler and objdump")
    mod = load(BENCH / "step_instructions.py")
    src = tmp_path / "t.s"
    src.write_text(".text\n.globl f\nf:\n  movq %rax, 8(%rsp)\n  vaddps %xmm17, %xmm1, %xmm2\n"
                   "  vaddps %xmm3, %xmm1, %xmm2\n  ret\n")
    subprocess.run([cc, "-c", str(src), "-o", str(tmp_path / "t.o")], check=True)
    assert mod.static_mix(str(tmp_path / "t.o")) == {"instructions": 4, "stack": 1, "upper_registers": 1}


def test_the_revision_ab_lays_out_a_revision_as_the_package_and_pairs_its_runs(tmp_path):
    mod = load(BENCH / "revision_ab.py")
    tree = mod.package_tree(tmp_path / "head", "HEAD")
    # pyproject.toml's package-dir: kernels/ and scenes/ are rollsim.kernels and rollsim.scenes
    assert (tree / "rollsim" / "__init__.py").exists()
    assert (tree / "rollsim" / "kernels" / "contact_law.py").exists()
    assert (tree / "rollsim" / "scenes" / "poured_pile.py").exists()
    with pytest.raises(SystemExit, match="no-such-revision"):
        mod.package_tree(tmp_path / "bad", "no-such-revision")
    rows = [{"wall_s": 12.0, "steps": 10, "angle_deg": 23.5}, {"wall_s": 10.0, "steps": 10, "angle_deg": 23.5},
            {"wall_s": 11.0, "steps": 10, "angle_deg": 23.5}, {"wall_s": 11.0, "steps": 10, "angle_deg": 23.5}]
    s = mod.summary(rows)
    assert s["ratios"] == [1.2, 1.0] and abs(s["mean"] - 1.1) < 1e-12 and s["same_bits"]
    rows[3]["angle_deg"] = 23.4
    assert not mod.summary(rows)["same_bits"]


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("rolling", [(), ("epsd",)])
def test_the_law_in_lanes_is_the_scalar_law_bit_for_bit(precision, rolling):
    """``bench/law_lanes.py``'s vector law against ``contact_law.contact_pair`` on random contacts that take
    every branch (997 of them: the last vector partly padding)."""
    from rollsim.kernels.contact_law import ContactLaw

    mod = load(BENCH / "law_lanes.py")
    law = ContactLaw(precision=precision, tangential=True, rolling=rolling, pairs=True)
    assert mod.lanes_law_supported(law)
    r = mod.law_alone(law, 997, rounds=1, reps=1)
    assert r["same_bits"], r
    dtype = np.float32 if precision == "float32" else np.float64
    b = mod.random_contacts(np.random.default_rng(3), 997, dtype)
    # the branches are there to be taken: fast (sliding, separating) contacts, k_t = 0, new springs
    assert np.count_nonzero(np.abs(b[mod.IN["vi0"]]) > 0.01) > 100 and np.count_nonzero(b[mod.IN["kt"]] == 0) > 10
    assert np.count_nonzero(np.all(b[mod.IN["s0"]:mod.IN["s0"] + 3] == 0, axis=0)) > 10
    for law in (ContactLaw(normal=("hertz",), tangential=True, rolling=rolling, pairs=True),
                ContactLaw(precision=precision, tangential=True, rolling=("cdt",), pairs=True),
                ContactLaw(precision=precision, tangential=True, rolling=rolling, pairs=True, tension=True)):
        assert not mod.lanes_law_supported(law)
        with pytest.raises(ValueError):
            mod.make_lanes_law(law)


def test_the_batched_step_is_pair_step_bit_for_bit():
    """One step of a speed-pack tile thrown upwards (contacts opening and closing, sliding), from the same
    state by ``pair_step`` and by ``bench/law_lanes.py``'s batched step: every output and the motion the same."""
    from rollsim.engine.solver import Solver
    from rollsim.kernels.integrate import motion
    from rollsim.kernels.step_one_kernel import launch_one_kernel_step
    from rollsim.scenes import speed_pack as bs

    mod = load(BENCH / "law_lanes.py")
    model, state = bs.build(bs.settled_tile(), (1, 1))
    v = np.zeros((model.particle_count, 3))
    v[:, 2] = 0.5
    v[:, 0] = np.linspace(-0.2, 0.2, model.particle_count)
    state.particle_v.assign(v.astype(state.particle_v.numpy().dtype))
    s = Solver(model, state, dt=bs.DT)
    s.run(steps=30)
    assert mod.lanes_law_supported(s.law)
    keys = ("particle_x", "particle_v", "particle_omega", "particle_f", "particle_t", "particle_e", "contact_count",
            "contact_shear", "contact_roll", "contact_touch", "share", "rebuild", "step")
    saved = {k: getattr(state, k).numpy().copy() for k in keys if getattr(state, k) is not None}
    adv = motion(s.law, model, state, s.gravity, s.dt)
    out = []
    for run in (lambda: launch_one_kernel_step(s.law, model, state, adv, outputs=True),
                lambda: mod.launch_batched(s.law, model, state, adv, mod.lanes_arrays(s.law, state), outputs=True)):
        for k, a in saved.items():
            getattr(state, k).assign(a)
        run()
        out.append({k: getattr(state, k).numpy().copy() for k in saved})
    assert np.count_nonzero(out[0]["contact_count"]) > 0.5 * model.particle_count
    for k in saved:
        assert np.array_equal(out[0][k], out[1][k]), k
