"""Plots (matplotlib, off-screen Agg backend): the paper-style plots of a ball run, the profile of a pile."""

from __future__ import annotations

from pathlib import Path

from .output import atomic_path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_ball(ts: dict, radius: float, out_dir: Path, title: str):
    """velocity.png: v and w R against t; displacement.png: displacement against t."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    ax.plot(ts["t"], ts["v"], label="centre velocity v [m/s]")
    ax.plot(ts["t"], ts["omega"] * radius, "--", label="ω R [m/s]")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("velocity [m/s]")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(Path(out_dir) / "velocity.png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    ax.plot(ts["t"], ts["s"], color="C2")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("displacement [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(Path(out_dir) / "displacement.png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def plot_pile_profile(path: Path, rep, title: str):
    """``profile.png``: the three angle-of-repose methods of ``rollsim.measure.repose`` side by side.  Left: the
    height map's points against the distance from the axis, each sector's profile and its fitted line in
    its slope window; right: the side-view silhouettes with their flank fits."""
    plt = _plt()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    if rep.grid_r is not None and len(rep.grid_r):
        step = max(1, len(rep.grid_r) // 20000)
        ax.plot(rep.grid_r[::step] * 1e3, rep.grid_h[::step] * 1e3, ",", color="0.7", label="height map")
    for k, ((pu, ph), line) in enumerate(zip(rep.sector_profiles or [], rep.sector_lines or [])):
        ax.plot(pu * 1e3, ph * 1e3, "-", lw=0.8, color=f"C{k % 10}", alpha=0.6)
        if line is not None:
            a, b, u0, u1 = line
            ax.plot([u0 * 1e3, u1 * 1e3], [(a + b * u0) * 1e3, (a + b * u1) * 1e3], "-", lw=2, color=f"C{k % 10}")
    ax.set_title(f"sectors: {rep.angle_deg:.1f} ± {rep.sector_std_deg:.1f}°;  2H/D: "
                 f"{rep.height_diameter_angle_deg:.1f}°", fontsize=10)
    if rep.footprint_radius == rep.footprint_radius:  # not nan
        ax.plot([0, rep.footprint_radius * 1e3], [rep.height * 1e3, 0], "k--", lw=1, label="H and D/2")
    ax.set_xlabel("distance from the axis [mm]")
    ax.set_ylabel("height above the base [mm]")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    for k, (theta, s, outline, fits) in enumerate(rep.silhouettes or []):
        bx.plot(s * 1e3, outline * 1e3, "-", lw=0.8, color=f"C{k}", label=f"view {theta * 57.29578:.0f}°")
        for sign, fit in zip((1.0, -1.0), fits):
            if fit is not None:
                _, a, b, u0, u1, *_ = fit
                bx.plot([sign * u0 * 1e3, sign * u1 * 1e3], [(a + b * u0) * 1e3, (a + b * u1) * 1e3], "-", lw=2,
                        color=f"C{k}")
    bx.set_title(f"side-view silhouettes: {rep.silhouette_angle_deg:.1f} ± {rep.silhouette_std_deg:.1f}°",
                 fontsize=10)
    bx.set_xlabel("across the view [mm]")
    bx.set_ylabel("height above the base [mm]")
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
