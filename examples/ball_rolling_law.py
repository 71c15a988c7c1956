"""The source paper's ball on a plate, with the rolling law as a user's own choice of parameters: a rolling
spring K_r = gamma K_n d R, a rolling damper C_r and a rolling slider (B zeta_r / 2) F_n
(``kernels/contact_law.py``, ``shared/paper-cases.md``).

What it shows: a stage-form scene file that builds its own contact law from ``rs.Rolling`` and records
a time series in ``loop`` (so a resumed run keeps it).  At the defaults (the paper's fig. 14: V = 0.1 m/s,
omega = 1 rad/s counter-clockwise, gamma 0.1, zeta_r 3, C_r 0.01 N m s, C_s 136.758 N s/m) the ball rolls
out, reverses and stops: the paper reports a maximum displacement of 0.016 m, and rollsim's built-in
``ball-on-plate --case fig14`` gives 0.01650 m (``docs/paper-comparison.md``).  Change the law with
--set rolling.gamma=..., rolling.zeta_r=..., rolling.c_r=... and compare.

    rollsim run examples/ball_rolling_law.py --out out/ball-law
    rollsim sweep examples/ball_rolling_law.py --grid rolling.zeta_r=0.3,1,3 --out out/ball-law-zeta
"""

import math

import numpy as np

import rollsim as rs
from rollsim.params import Param

NAME = "ball-rolling-law"
KN = 10822786.69  # N/m, the paper's K_n (= pi/2 x 6.89e6)
PARAMS = [
    Param("ball.v0", 0.1, "m/s", "initial velocity along +x", lo=-10, hi=10),
    Param("ball.omega0", 1.0, "rad/s", "initial spin, counter-clockwise in the x-z plane seen from -y (back-spin)",
          lo=-100, hi=100),
    Param("rolling.gamma", 0.1, "-", "rolling stiffness K_r = gamma K_n d R", lo=0, hi=1e3),
    Param("rolling.zeta_r", 3.0, "-", "rolling slider (B zeta_r / 2) F_n (inf: none)", lo=0, lo_open=True,
          allow_inf=True),
    Param("rolling.c_r", 0.01, "N m s/rad", "rolling damping C_r", lo=0, hi=1e6),
    Param("contact.ct", 136.758, "N s/m", "tangential damping C_s", lo=0, hi=1e9),
    Param("time.t_end", 12.0, "s", "simulated time", lo=0, lo_open=True, hi=100),
    Param("output.check_interval", 0.005, "s", "simulated time between samples of the ball", lo=0, lo_open=True,
          hi=1),
]
RESULTS = ["max_displacement", "final_displacement", "final_speed"]
R, RHO = 0.1, 1946.0  # the paper's ball


def build(cfg):
    b = rs.ModelBuilder(precision="float64")
    ball, plate = b.add_material(rs.Material("ball", RHO)), b.add_material(rs.Material("plate", RHO))
    law = rs.Rolling(model="paper", gamma=cfg["rolling.gamma"], zeta_r=cfg["rolling.zeta_r"], c_r=cfg["rolling.c_r"],
                     width="chord")
    b.set_contact(ball, plate, rs.ContactParams(kn=KN, kt=KN, cn=1637.58, ct=cfg["contact.ct"], mu=0.8, rolling=law))
    b.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), plate)
    m = RHO * 4 / 3 * math.pi * R**3
    # at the static overlap m g / K_n; counter-clockwise seen from -y is -y in the rolling sense
    b.add_sphere((0.0, 0.0, R - m * 9.81 / KN), R, ball, v=(cfg["ball.v0"], 0.0, 0.0),
                 omega=(0.0, -cfg["ball.omega0"], 0.0))
    model, state = b.finalize()
    return rs.Solver(model, state, gravity=(0.0, 0.0, -9.81))


def control(cfg, solver, loop):
    st = solver.state
    loop.setdefault("x", []).append(float(st.particle_x.numpy()[0, 0]))
    loop.setdefault("v", []).append(float(st.particle_v.numpy()[0, 0]))
    return False


def measure(cfg, solver, loop):
    control(cfg, solver, loop)
    x, v = np.array(loop["x"]), np.array(loop["v"])
    return {"max_displacement": float(x.max()), "final_displacement": float(x[-1]), "final_speed": float(abs(v[-1])),
            "paper_max_displacement": 0.016}


def report(s):
    return (f"max displacement {s['max_displacement'] * 1e3:.2f} mm (the paper's fig. 14: 16 mm), final "
            f"{s['final_displacement'] * 1e3:.2f} mm, |v| {s['final_speed']:.1e} m/s at the end")


if __name__ == "__main__":
    from rollsim.scenes.blocks import script_main

    script_main(__file__)
