"""A sphere on an inclined plane with rolling resistance: it stays where it is below the critical tilt
tan(theta_c) = mu_r, and above it rolls down with a = (5/7) g (sin theta - mu_r cos theta).

What it shows: a scene file in the stage form (PARAMS, build, measure); rolling resistance as a constant
torque mu_r R F_n against the rolling (cdt, Zhou et al. 1999; ``kernels/contact_law.py``).  Without
slip, m a = m g sin(theta) - F_t and (2/5) m R^2 a / R = F_t R - mu_r R m g cos(theta), so

    a = (5/7) g (sin(theta) - mu_r cos(theta))      for tan(theta) > mu_r, and 0 below it

(friction mu must hold the sphere against sliding: mu >= (2/7) tan(theta) + (5/7) mu_r).  The tilt is set
as incline.tilt_ratio = tan(theta) / mu_r: 0.8 holds the sphere, 1.25 rolls it.  The number it reproduces
is the acceleration (summary: acceleration, acceleration_analytic, acceleration_ratio).

    rollsim run examples/incline.py --set incline.tilt_ratio=1.25 --out out/incline
    rollsim sweep examples/incline.py --grid incline.tilt_ratio=0.8,0.9,1.1,1.25 --out out/incline-sweep
    python examples/incline.py --set incline.tilt_ratio=0.8 --out out/incline-held
"""

import math

import numpy as np

import rollsim as rs
from rollsim.params import Param

NAME = "incline"
PARAMS = [
    Param("incline.tilt_ratio", 1.25, "-", "tan(theta) / mu_r: below 1 the sphere holds, above it rolls", lo=0,
          hi=20),
    Param("rolling.mu_r", 0.1, "-", "rolling friction coefficient (cdt)", lo=0, lo_open=True, hi=1),
    Param("contact.mu", 0.5, "-", "sliding friction coefficient", lo=0, hi=10),
    Param("ball.radius", 0.01, "m", "sphere radius R", lo=0, lo_open=True, hi=1),
    Param("ball.density", 2500.0, "kg/m^3", "sphere density", lo=0, lo_open=True, hi=1e5),
    Param("contact.kn", 1e5, "N/m", "normal (and tangential) stiffness", lo=0, lo_open=True, hi=1e12),
    Param("time.t_end", 0.3, "s", "simulated time", lo=0, lo_open=True, hi=100),
    Param("output.check_interval", 0.005, "s", "simulated time between samples of the sphere's position", lo=0,
          lo_open=True, hi=1),
]
RESULTS = ["acceleration_ratio", "acceleration", "acceleration_analytic", "distance"]


def tilt(cfg):
    return math.atan(cfg["incline.tilt_ratio"] * cfg["rolling.mu_r"])


def build(cfg):
    """The sphere at rest on the plane through the origin whose normal is tilted by theta about y; gravity
    along -z, so the sphere's way down the slope is +x along the plane."""
    th, r, g = tilt(cfg), cfg["ball.radius"], 9.81
    m = cfg["ball.density"] * 4 / 3 * math.pi * r**3
    b = rs.ModelBuilder(precision="float64")
    ball = b.add_material(rs.Material("ball", cfg["ball.density"]))
    plane = b.add_material(rs.Material("plane", cfg["ball.density"]))
    kn = cfg["contact.kn"]
    cn = 2 * 0.3 * math.sqrt(kn * m)  # damping ratio 0.3: the settling on the plane dies out in a few ms
    b.set_contact(ball, plane, rs.ContactParams(kn=kn, kt=kn, cn=cn, ct=cn, mu=cfg["contact.mu"],
                                                rolling=rs.Rolling(model="cdt", mu_r=cfg["rolling.mu_r"])))
    normal = np.array([math.sin(th), 0.0, math.cos(th)])
    b.add_plane((0.0, 0.0, 0.0), tuple(normal), plane)
    b.add_sphere(tuple(normal * (r - m * g * math.cos(th) / kn)), r, ball)
    model, state = b.finalize()
    return rs.Solver(model, state, gravity=(0.0, 0.0, -g))


def control(cfg, solver, loop):
    """Record the sphere's distance along the slope at every check (the fit of measure())."""
    x = solver.state.particle_x.numpy()[0]
    th = tilt(cfg)
    loop.setdefault("t", []).append(solver.time)
    loop.setdefault("s", []).append(float(x[0] * math.cos(th) - x[2] * math.sin(th)))
    return False


def measure(cfg, solver, loop):
    """The acceleration: twice the quadratic coefficient of a least-squares fit s(t) over the second half of
    the run (after the contact has settled), against the analytic value."""
    control(cfg, solver, loop)
    t, s = np.array(loop["t"]), np.array(loop["s"])
    half = t >= t[-1] / 2
    a = 2 * np.polyfit(t[half], s[half], 2)[0]
    th, mu_r = tilt(cfg), cfg["rolling.mu_r"]
    a_exact = max(0.0, 5 / 7 * 9.81 * (math.sin(th) - mu_r * math.cos(th)))
    return {"acceleration": float(a), "acceleration_analytic": a_exact,
            "acceleration_ratio": float(a / a_exact) if a_exact > 0 else math.nan,
            "distance": float(s[-1] - s[0]), "tilt_deg": math.degrees(th)}


def report(summary):
    return (f"tilt {summary['tilt_deg']:.2f} deg: acceleration {summary['acceleration']:.4f} m/s^2 (analytic "
            f"{summary['acceleration_analytic']:.4f}), {summary['distance'] * 1e3:.2f} mm down the slope")


if __name__ == "__main__":
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
