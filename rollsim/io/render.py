"""Off-screen renders with PyVista (VTK's EGL/OSMesa back ends; Mesa comes from install.sh)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError, SimulationError
from .output import atomic_path, listing


def _plotter(size):
    import pyvista as pv

    pv.OFF_SCREEN = True
    from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

    vtkObject.GlobalWarningDisplayOff()  # e.g. "bad X server connection" before the EGL/OSMesa fallback
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
    try:
        return pv, pv.Plotter(off_screen=True, window_size=size)
    except Exception as exc:  # no OpenGL at all
        raise SimulationError(f"off-screen rendering is unavailable ({exc}); run install.sh, which installs Mesa") \
            from None


def _shoot(pl, path, *, elevation, azimuth, zoom):
    """Look along +y from the side, tilted and turned, fit the scene, and write the PNG atomically."""
    pl.camera_position = "xz"
    pl.camera.elevation = elevation
    pl.camera.azimuth = azimuth
    pl.reset_camera()
    pl.camera.zoom(zoom)
    with atomic_path(Path(path)) as tmp:
        pl.screenshot(str(tmp))
    pl.close()


def _rotate(points, q):
    """Rotate body-frame points by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    return points @ rot.T


def render_ball_strobe(ts: dict, radius: float, path: Path, snapshots: int = 5, title: str = ""):
    """The ball at a few instants on the plate (earliest faintest); a painted band shows the rotation,
    a red line on the plate the path of the centre."""
    pv, pl = _plotter((1200, 500))
    rows = np.unique(np.linspace(0, len(ts["t"]) - 1, snapshots).round().astype(int))
    base = pv.Sphere(radius=radius, theta_resolution=64, phi_resolution=64)
    body = np.asarray(base.points)
    band = np.clip(1.0 - np.abs(body[:, 0]) / (0.3 * radius), 0.0, 1.0)  # a band around the body y-z plane
    xs = ts["x"]
    lo, hi = min(xs.min(), 0.0) - 2 * radius, max(xs.max(), 0.0) + 2 * radius
    plate = pv.Plane(center=((lo + hi) / 2, 0, 0), direction=(0, 0, 1), i_size=hi - lo, j_size=4 * radius)
    pl.add_mesh(plate, color="#b0b0b0")
    path_pts = np.column_stack([xs, ts["y"], np.full_like(xs, 1e-3 * radius)])
    pl.add_mesh(pv.lines_from_points(path_pts[:: max(1, len(xs) // 2000)]), color="#c03030", line_width=4)
    for k, row in enumerate(rows):
        q = (ts["qx"][row], ts["qy"][row], ts["qz"][row], ts["qw"][row])
        s = base.copy()
        s.points = _rotate(body, q) + np.array([ts["x"][row], ts["y"][row], ts["z"][row]])
        s["band"] = band
        pl.add_mesh(s, scalars="band", cmap=["#2a6fb0", "#f0c040"], show_scalar_bar=False, smooth_shading=True,
                    opacity=0.25 + 0.75 * (k + 1) / len(rows))
    t = ts["t"]
    pl.add_text(f"{title}\nt = 0 .. {t[-1]:.3g} s (faint: early), centre path in red, "
                f"max displacement {np.max(np.abs(xs)):.4g} m", font_size=10)
    _shoot(pl, path, elevation=20, azimuth=0, zoom=1.3)


def _scalar(pts, pdata, color_by):
    if color_by == "speed":
        return np.linalg.norm(np.asarray(pdata["velocity"], float), axis=1)
    return pts[:, 2]


def color_range(vtus, color_by: str) -> tuple[float, float]:
    """The range of the colour quantity over the moving particles of every file (one scale for a series)."""
    import meshio

    lo, hi = np.inf, -np.inf
    for f in vtus:
        mesh = meshio.read(f)
        pts = np.asarray(mesh.points)
        fixed = np.asarray(mesh.point_data.get("fixed", np.zeros(len(pts))), int) != 0
        v = _scalar(pts, mesh.point_data, color_by)[~fixed]
        if len(v):
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    if not np.isfinite(lo):
        return 0.0, 1.0
    return (lo, hi) if hi > lo else (lo, lo + 1e-12)


def render_pile(vtu: Path, path: Path, *, title: str = "", color_by: str = "speed", size=(1200, 800), clim=None,
                walls: Path | None = None):
    """Spheres at their true radii (glyphs), coloured by speed or height (over ``clim`` = (lo, hi) when
    given, else the file's own range), the base in grey, with axes; ``walls``: a triangle mesh (.vtu) of the
    walls at the same moment, drawn as a translucent grey surface where the file exists."""
    from .pilefile import read_vtu_frame

    _, mesh = read_vtu_frame(Path(vtu), min_particles=1)  # a frame that is not a readable pile is refused in one line, naming it
    pts = np.asarray(mesh.points)
    pdata = mesh.point_data
    v = np.asarray(pdata.get("velocity", np.zeros(0)))
    if v.shape != pts.shape:
        raise ConfigError("FILE", str(vtu), "a frame with a 'velocity' point array of three numbers per point "
                          "(rollsim's frames have one)")
    pv, pl = _plotter(size)
    cloud = pv.PolyData(pts)
    cloud["radius"] = np.asarray(pdata["radius"], float)
    speed = np.linalg.norm(np.asarray(pdata["velocity"], float), axis=1)
    cloud["speed [m/s]"] = speed
    cloud["height [m]"] = pts[:, 2]
    fixed = np.asarray(pdata.get("fixed", np.zeros(len(pts))), int) != 0
    sphere = pv.Sphere(radius=1.0, theta_resolution=12, phi_resolution=12)
    scalars = "speed [m/s]" if color_by == "speed" else "height [m]"
    moving = cloud.extract_points(~fixed, adjacent_cells=False) if fixed.any() else cloud
    if moving.n_points:
        glyphs = moving.glyph(geom=sphere, scale="radius", orient=False)
        pl.add_mesh(glyphs, scalars=scalars, cmap="viridis", smooth_shading=True, clim=clim,
                    scalar_bar_args={"title": scalars, "vertical": True})
    if fixed.any():
        base = cloud.extract_points(fixed, adjacent_cells=False).glyph(geom=sphere, scale="radius", orient=False)
        pl.add_mesh(base, color="#9a9a9a")
    if walls is not None and Path(walls).is_file():
        surface = pv.read(str(walls))
        if surface.n_cells:
            pl.add_mesh(surface, color="#b0b8c0", opacity=0.25, show_edges=False)
    pl.add_text(title, font_size=11)
    pl.show_axes()
    _shoot(pl, path, elevation=25, azimuth=30, zoom=1.7)


def series_file(d: Path) -> Path | None:
    """The grains' frame series of a run directory: pile.pvd, else its one NAME.pvd other than walls.pvd."""
    if (d / "pile.pvd").is_file():
        return d / "pile.pvd"
    found = sorted(p for p in d.glob("*.pvd") if p.name != "walls.pvd")
    return found[0] if len(found) == 1 else None


def default_png(d: Path) -> Path:
    """``rollsim render DIR``'s picture: pile.png for a pile, NAME-render.png beside another scene's own NAME.png."""
    pvd = series_file(d)
    return d / ("pile.png" if pvd is None or pvd.stem == "pile" else f"{pvd.stem}-render.png")


def walls_of(frame: Path) -> Path:
    """The walls' mesh written beside a grains' frame: walls.vtu beside final.vtu, frames/walls_K.vtu beside
    frames/NAME_K.vtu."""
    if frame.name == "final.vtu":
        return frame.with_name("walls.vtu")
    return frame.with_name("walls_" + frame.stem.rsplit("_", 1)[-1] + ".vtu")


def _frames(d: Path) -> list[tuple[float, Path]]:
    from .pilefile import pvd_frames

    pvd = series_file(d)
    if pvd is None:
        raise ConfigError("DIR", str(d), "an output directory of 'rollsim run' (one with a frame series NAME.pvd, "
                          f"e.g. pile.pvd; {listing(d)})")
    frames = pvd_frames(pvd)
    missing = [f for _, f in frames if not f.is_file()]
    if missing:
        raise ConfigError("DIR", str(d), f"an output directory whose pile.pvd frames exist "
                          f"({missing[0].relative_to(d)} is missing)")
    return frames


def render_output_dir(d: Path, *, out=None, frame=None, all_frames=False, color_by="height",
                      log=print) -> list[Path]:
    """``rollsim render DIR``: final.vtu (or one frame, or every frame) to PNG.  With every frame: one
    colour range for the whole series (the range over all frames, said in each title), and an animated
    ``pour.gif`` of the frames (Pillow, which matplotlib already needs); ``log`` says if it is skipped and why."""
    d = Path(d)
    if frame is None and not all_frames:  # the final state alone needs no series
        f = d / "final.vtu"
        if not f.is_file():
            raise ConfigError("DIR", str(d), f"an output directory of 'rollsim run' (one with final.vtu; "
                              f"{listing(d)})")
        p = Path(out) if out else default_png(d)
        render_pile(f, p, title="final state", color_by=color_by, walls=walls_of(f))
        return [p]
    frames = _frames(d)
    if all_frames:
        target = Path(out) if out else d / "renders"
        clim = color_range([f for _, f in frames], color_by)
        unit = "m/s" if color_by == "speed" else "m"
        log(f"colour range for every frame: {color_by} {clim[0]:.4g} .. {clim[1]:.4g} {unit} (the range over all "
            f"{len(frames)} frames)")
        paths = []
        for k, (t, f) in enumerate(frames):
            p = target / f"frame_{k:05d}.png"
            render_pile(f, p, title=f"t = {t:.3f} s ({color_by} {clim[0]:.3g} .. {clim[1]:.3g} {unit}, all frames)",
                        color_by=color_by, clim=clim, walls=walls_of(f))
            paths.append(p)
        try:
            from PIL import Image
        except ImportError:
            log("skipped pour.gif: Pillow is not installed (pip install pillow); the frames are written")
            return paths
        if len(paths) < 2:
            log("skipped pour.gif: one frame only (an animation needs two)")
            return paths
        gif = target / "pour.gif"
        images = [Image.open(p).convert("P", palette=Image.Palette.ADAPTIVE) for p in paths]
        with atomic_path(gif) as tmp:
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=100, loop=0)
        return paths + [gif]
    if not 0 <= frame < len(frames):
        raise ConfigError("--frame", frame, f"0 <= N < {len(frames)} (frames in {series_file(d).name})")
    t, f = frames[frame]
    p = Path(out) if out else default_png(d)
    render_pile(f, p, title=f"t = {t:.3f} s", color_by=color_by, walls=walls_of(f))
    return [p]
