"""Seeing the arm: offscreen MuJoCo renders of a run, as a frame strip (PNG) and a GIF.

MuJoCo renders headless through EGL (or OSMesa, chosen with ``MUJOCO_GL``; importing
``pneumarm`` defaults it to EGL when unset). The desired path is drawn as small red spheres, the tool's actual trace as
blue ones. Where no GL context can be made, :func:`render_run` returns the reason instead of
raising, so everything else of a reproduction still runs and the report says so; an error
after the context exists is a bug and propagates.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pneumarm.description import Description


class NoOffscreenGL(RuntimeError):
    """No GL context could be made for offscreen rendering."""


def _add_spheres(scene, points: np.ndarray, rgba, radius: float) -> None:
    import mujoco

    for p in points:
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                            np.array([radius, 0.0, 0.0]), np.asarray(p, dtype=float),
                            np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
        scene.ngeom += 1


def frames(desc: Description, angles: np.ndarray, path: np.ndarray, tool: np.ndarray,
           times: list[int], size: tuple[int, int] = (300, 300)) -> list[np.ndarray]:
    """RGB images (H, W, 3) of the plant arm at the periods ``times`` of ``angles`` (K, n), with
    the desired ``path`` and the ``tool`` trace up to each time (both (K, 3), m)."""
    import mujoco

    from pneumarm.plants import mujoco_model
    model = mujoco_model(desc)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (np.asarray(model.stat.center) + path.mean(axis=0)) / 2
    camera.distance, camera.azimuth, camera.elevation = 2.2 * model.stat.extent, 135.0, -15.0
    height, width = size
    out = []
    try:
        renderer = mujoco.Renderer(model, height, width, max_geom=2000)
    except Exception as exc:  # noqa: BLE001 - making the GL context is the one step whose failure means no GL
        raise NoOffscreenGL(f"{type(exc).__name__}: {exc}") from None
    with renderer:
        for k in times:
            data.qpos[:] = angles[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            _add_spheres(renderer.scene, path[:: max(1, len(path) // 300)], (0.9, 0.1, 0.1, 1.0), 0.004)
            trace = tool[: k + 1]
            _add_spheres(renderer.scene, trace[:: max(1, len(trace) // 300)], (0.1, 0.3, 0.9, 1.0), 0.003)
            out.append(renderer.render().copy())
    return out


def render_run(desc: Description, angles: np.ndarray, path: np.ndarray, tool: np.ndarray,
               out: Path, count: int = 6) -> dict:
    """Writes ``arm_strip.png`` (``count`` frames side by side) and ``arm.gif`` (one frame
    per 0.5 s of the run, played at twice real time) into ``out``; returns the two paths and the
    strip's frame times (s), or ``{"error": reason}`` when rendering is impossible."""
    from PIL import Image

    from pneumarm.results import atomic

    period = desc.control.period
    strip_times = np.linspace(0, len(angles) - 1, count).astype(int).tolist()
    gif_times = list(range(0, len(angles), max(1, round(0.5 / period))))
    times = sorted(set(strip_times + gif_times))
    try:
        images = frames(desc, angles, path, tool, times)
    except NoOffscreenGL as exc:   # only the GL context's failure; a bug while rendering raises
        return {"error": f"no offscreen GL ({os.environ.get('MUJOCO_GL')}): {exc}"}
    by_time = dict(zip(times, images))
    out.mkdir(parents=True, exist_ok=True)
    strip = np.concatenate([by_time[t] for t in strip_times], axis=1)
    with atomic(out / "arm_strip.png") as tmp:
        Image.fromarray(strip).save(tmp)
    gif = [Image.fromarray(by_time[t]) for t in gif_times]
    with atomic(out / "arm.gif") as tmp:
        gif[0].save(tmp, save_all=True, append_images=gif[1:], duration=250, loop=0)
    return {"strip": out / "arm_strip.png", "gif": out / "arm.gif", "strip_times_s": [t * period for t in strip_times]}
