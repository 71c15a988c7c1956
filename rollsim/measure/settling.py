"""When a granular system has come to rest: the settling criterion of the pile scenes.

    settled at the first check t_c with  KE(t) / N  <  ke   at every check t in (t_c - hold, t_c]

KE is the kinetic energy (translation and rotation) of the N moving particles (``Solver.energy``),
checked every ``check`` steps; ``hold`` is counted in steps (the criterion needs ``hold_steps /
check`` checks in a row below the threshold).  A physical measure instead of a fixed duration: a pile
that comes to rest early stops early, one that keeps creeping runs on, up to ``max_time`` after the
start (then it is reported as not settled).  The hold window rules out a moment of low kinetic energy
that is not rest: the apex of a bounce, the turning point of an oscillation (``tests/test_settle.py``
checks the stop time on a bouncing sphere whose decay is known in closed form).
"""

from __future__ import annotations


def settle(solver, loop: dict, advance, *, start: float, ke: float, hold_steps: int, check: int, max_time: float,
           between=None) -> bool:
    """Advance ``solver`` by ``advance(check)`` until the criterion above holds or ``max_time`` has passed
    since simulated time ``start``; returns whether it settled.  ``loop`` holds the resumable state
    (``calm_for``: steps below the threshold so far; ``ke_per``: the last kinetic energy per particle;
    ``settled``) and is updated in place; ``between()`` runs after each check that did not settle (the
    scene's checkpoint)."""
    while solver.time - start < max_time:
        advance(check)
        en = solver.energy()
        loop["ke_per"] = en["kinetic"] / max(en["count"], 1.0)
        loop["calm_for"] = loop["calm_for"] + check if loop["ke_per"] < ke else 0
        if loop["calm_for"] >= hold_steps:
            loop["settled"] = True
            return True
        if between is not None:
            between()
    return False
