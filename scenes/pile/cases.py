"""The poured pile's named cases (``rollsim list``): the converged pile and its quick and flat variants, the
LIGGGHTS comparisons, the laboratory protocols (lifting cylinder, funnel) and the column collapses."""

from rollsim.params import Case

FUNNEL = {"protocol": "funnel", "funnel.outlet": 0.04, "funnel.height": 0.03, "funnel.angle": 30.0,
          "funnel.length": 0.06, "base.kind": "rough", "base.radius": 0.0941, "pour.count": 4000,
          "pour.radius": 0.025, "pour.rate": 3542.0, "pour.follow": False, "pour.z": 0.07,
          "pour.sites": "random", "time.dt": 4e-5, "precision": "float32", "settle.ke": 1e-9}

CASES = {
    "flat": Case("600 spheres poured onto a flat floor (low mu_r: the bottom layer rolls away, a flat mound)",
                 {"base.kind": "flat", "base.radius": 0.1, "pour.count": 600, "settle.max_time": 1.0}),
    "rough": Case("the converged pile (docs/pile-size.md: within 1 deg of the 20 000-sphere pile): 4000 spheres poured "
                  "gently at random sites of a cylinder of radius 28.2 mm kept 20 mm above the pile, 7084/s, onto a "
                  "rough base of radius 94.1 mm (the pile-size preset's N = 4000); dt 4e-5 s, float32, settled at "
                  "1e-9 J per particle: together equal to float64 at dt 1e-5 s and 1e-10 J (docs/bench/pile-cost.md); "
                  "no sleep (docs/bench/sleep.md: it moves the 2H/D angle by +0.25 +- 0.23 deg)",
                  {"base.kind": "rough", "base.radius": 0.0941, "pour.count": 4000, "pour.radius": 0.02823,
                   "pour.rate": 7084.0, "pour.sites": "random", "time.dt": 4e-5, "precision": "float32",
                   "settle.ke": 1e-9}),
    "lifting-cylinder": Case("the lifting cylinder test at the converged pile's size and fast settings: 4000 spheres "
                             "poured gently (7084/s, from a cylinder of radius 30 mm kept 20 mm above the fill) "
                             "into a tube of inner diameter 80 mm (20 grain diameters) on the rough base of radius "
                             "94.1 mm, settled, the tube lifted at 50 mm/s; dt 4e-5 s, float32, 1e-9 J, as the "
                             "rough case",
                             {"protocol": "lifting-cylinder", "cylinder.diameter": 0.08, "cylinder.height": 0.2,
                              "cylinder.speed": 0.05, "base.kind": "rough", "base.radius": 0.0941,
                              "pour.count": 4000, "pour.radius": 0.03, "pour.rate": 7084.0, "pour.sites": "random",
                              "time.dt": 4e-5, "precision": "float32", "settle.ke": 1e-9}),
    "funnel": Case("the fixed-funnel poured cone at the converged pile's fast settings: a funnel of half-angle 30 deg "
                   "with an outlet of 40 mm (10 grain diameters: Beverloo's discharge about 6900 grains/s, above the "
                   "feed) held 30 mm above the rough base of radius 94.1 mm, fed at 3542 grains/s (half the rough "
                   "case's rate) from a cylinder of radius 25 mm near its top, until the cone reaches the outlet (up to "
                   "4000 spheres); dt 4e-5 s, float32, 1e-9 J",
                   FUNNEL),
    "funnel-large": Case("the fixed funnel scaled 1.5 times whole, its feed 2.25 times (the same feed per area of the "
                         "cone): an outlet of 60 mm held 45 mm above a rough base of radius 150 mm, a funnel 90 mm long, "
                         "fed at 7970 grains/s from a cylinder of radius 37.5 mm, until the cone reaches the outlet (about "
                         "7000 spheres at mu_r 0.1, 5100 at 0.4); within 1 deg of the funnel scaled twice at mu_r 0.1 "
                         "(-0.22 +- 0.63 deg, 4 seeds each, float32: docs/protocols.md, its size study); dt 4e-5 s, "
                         "float64 (float32 reads -0.24 +- 0.48 deg against it at mu_r 0.1: not shown equal), 1e-9 J",
                         FUNNEL | {"funnel.outlet": 0.06, "funnel.height": 0.045, "funnel.length": 0.09,
                                   "base.radius": 0.15, "pour.count": 20000, "pour.radius": 0.0375,
                                   "pour.rate": 7970.0, "pour.z": 0.105, "precision": "float64"}),
    **{f"collapse-a{a}": Case(f"the axisymmetric column collapse (Lube et al. 2004): {n} spheres poured into a tube of "
                             f"{d * 1e3:.0f} mm ({d / 0.004:.0f} grain diameters) on a flat floor, settled into a column "
                             f"of aspect ratio a = h_i / r_i near {a}, the tube lifted at 1 m/s; the deposit's runout "
                             f"and height against theirs in summary.json; dt 4e-5 s, float32, 1e-9 J; "
                             f"each settling 1 s at most (lone grains spinning about the vertical on the floor keep the "
                             f"kinetic energy up: the law has no twisting resistance)",
                             {"protocol": "lifting-cylinder", "cylinder.diameter": d, "cylinder.height": 0.25,
                              "cylinder.speed": 1.0, "base.kind": "flat", "base.radius": half, "pour.count": n,
                              "pour.radius": d / 2 - 0.004, "pour.rate": 5000.0, "pour.sites": "random",
                              "time.dt": 4e-5, "precision": "float32", "settle.ke": 1e-9, "settle.max_time": 1.0})
       for a, d, n, half in ((0.5, 0.08, 1700, 0.12), (2, 0.06, 2900, 0.14), (5, 0.04, 2200, 0.15))},
    "small": Case("600 spheres poured gently onto a rough base of radius 50 mm, for quick looks: NOT converged "
                  "(docs/pile-size.md: -2.8 +- 3.4 deg at mu_r 0.1 and -5.7 +- 3.4 deg at mu_r 0.4 against the "
                  "20 000-sphere pile, 3 seeds each; about 12 s a run)",
                  {"base.kind": "rough", "base.radius": 0.05, "pour.count": 600}),
    "compare-rough": Case("the LIGGGHTS comparison (bench/liggghts_pile.py): as small, from a fixed cylinder "
                          "(bottom 50 mm above the base) so that both codes pour alike; exactly 1 s of settling in both",
                          {"base.kind": "rough", "base.radius": 0.05, "pour.count": 600, "pour.follow": False,
                           "pour.z": 0.05, "settle.ke": 1e-30, "settle.hold": 1.0, "settle.max_time": 1.0}),
    "compare-flat": Case("as compare-rough on a flat floor", {"base.kind": "flat", "base.radius": 0.1,
                                                              "pour.count": 600, "pour.follow": False,
                                                              "pour.z": 0.05, "settle.ke": 1e-30,
                                                              "settle.hold": 1.0, "settle.max_time": 1.0}),
    "compare-2000": Case("the LIGGGHTS comparison on a 2000-sphere pile: poured as the pile-size preset pours its "
                         "N = 2000 (base 74.7 mm, cylinder 22.4 mm, 4463/s), from a fixed "
                         "cylinder 55 mm above the floor (20 mm above the tallest pile's top); exactly 1 s of settling",
                         {"base.kind": "rough", "base.radius": 0.0747, "pour.count": 2000, "pour.radius": 0.0224,
                          "pour.rate": 4463.0, "pour.follow": False, "pour.z": 0.055, "settle.ke": 1e-30,
                          "settle.hold": 1.0, "settle.max_time": 1.0}),
    "compare-4000": Case("the LIGGGHTS comparison on the converged pile (docs/pile-size.md): 4000 spheres poured as "
                         "the pile-size preset pours them (base 94.1 mm, cylinder 28.2 mm, 7084/s), from a fixed "
                         "cylinder 61 mm above the floor (20 mm above the tallest pile's top), at random sites in it "
                         "as LIGGGHTS inserts; exactly 1 s of settling",
                         {"base.kind": "rough", "base.radius": 0.0941, "pour.count": 4000, "pour.radius": 0.02823,
                          "pour.rate": 7084.0, "pour.follow": False, "pour.z": 0.061, "pour.sites": "random",
                          "settle.ke": 1e-30, "settle.hold": 1.0, "settle.max_time": 1.0}),
    "peer-rough": Case("the set-up of shared/reference/peers.md: 4000 spheres, r 2 mm, rough base of radius 60 mm, "
                       "2000/s from a cylinder kept 20 mm above the pile (slow: tens of minutes)",
                       {"base.kind": "rough", "base.radius": 0.06, "pour.count": 4000}),
}
