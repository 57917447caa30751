"""Pictures of an executed trajectory: frames, a PNG and an animated GIF (Pillow).

Rendering needs an OpenGL context. MuJoCo picks its backend when it is first imported,
and pytorch-kinematics imports it (when installed) with ``torch_rwpo``: on a machine
without a display, set ``MUJOCO_GL=egl`` before importing torch_rwpo.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from torch_rwpo._checks import check_int
from torch_rwpo.runs.files import atomic_write
from torch_rwpo.sim._mujoco import require_mujoco
from torch_rwpo.sim.model import load_model
from torch_rwpo.sim.report import ExecutionReport

__all__ = ["render_frames", "save_gif", "save_png"]

_VIA_RGBA = np.array([0.9, 0.1, 0.1, 0.45], dtype=np.float32)
_PATH_RGBA = np.array([0.1, 0.3, 0.9, 1.0], dtype=np.float32)
_REFERENCE_RGBA = np.array([0.35, 0.35, 0.35, 1.0], dtype=np.float32)
_FLOOR_RGBA = np.array([0.72, 0.72, 0.7, 1.0], dtype=np.float32)
_FLOOR_HALF = 0.002  #: half thickness of the drawn floor, m
#: Camera distance per unit of the framed extent: a 45 degree view holds a sphere around
#: the bounding box (its diagonal / (2 sin 22.5 deg) = 1.31), with a small margin.
_FRAMING = 1.4
_MAX_SEGMENTS = 100
_CAMERA_KEYS = frozenset({"lookat", "distance", "azimuth", "elevation"})


def render_frames(report: ExecutionReport, times=None, *, width: int = 480, height: int = 360,
                  camera: dict | None = None) -> np.ndarray:
    """Images of the robot executing ``report``'s trajectory in its scene.

    Each image shows the executed configuration at a time, the via points as translucent
    red spheres of the pass radius (``report.thresholds.via_distance``), the reference
    end-effector path (grey) and the executed path so far (blue). Times after an
    instability show the last finite configuration. Shadows are off. The camera frames
    the robot (at the start and the rendered times), the paths and the via points; a
    scene without a plane of its own gets a grey floor under them, drawn only (it is no
    obstacle).

    Parameters
    ----------
    report : ExecutionReport
        An executed trajectory.
    times : array_like, optional
        ``(F,)`` seconds in ``[0, report.duration]``, F >= 1; the end of the trajectory by
        default.
    width, height : int
        Image size in pixels (at most the scene's offscreen buffer, 1280 x 960 for the
        built-in scenes).
    camera : dict, optional
        ``lookat`` (3,), ``distance``, ``azimuth``, ``elevation`` (deg) of a free camera;
        keys not given: ``lookat`` and ``distance`` frame the robot (above), ``azimuth``
        and ``elevation`` come from the scene (its ``visual/global``).
        Other keys are a ValueError.

    Returns
    -------
    numpy.ndarray
        ``(F, height, width, 3)`` uint8 RGB images.
    """
    mujoco = require_mujoco()
    if not isinstance(report, ExecutionReport):
        raise TypeError(f"report must be an ExecutionReport, got {type(report).__name__}")
    try:
        times = np.atleast_1d(np.asarray(report.duration if times is None else times, float))
    except (TypeError, ValueError) as err:
        raise TypeError(f"times must be numbers (seconds), got {times!r}") from err
    if times.ndim != 1 or times.size == 0:
        raise ValueError(f"times must have shape (F,) with F >= 1, got {times.shape}")
    duration = report.duration
    if not np.isfinite(times).all() or times.min() < 0 or times.max() > duration * (1 + 1e-9):
        raise ValueError(f"times must lie in [0, duration] = [0, {duration:g}] s, got "
                         f"{times.tolist()[:5]}")
    unknown = sorted(set(camera or {}) - _CAMERA_KEYS)
    if unknown:
        raise ValueError(f"camera has unknown keys {unknown}; use "
                         f"{', '.join(sorted(_CAMERA_KEYS))}")
    sim = load_model(report.scene, report.robot)
    model = sim.model
    steps = np.clip(np.round(times / sim.timestep).astype(int), 0, len(report.time) - 1)
    finite = np.isfinite(report.joint_path).all(-1) & np.isfinite(report.ee_path).all(-1)
    last_finite = np.maximum.accumulate(np.where(finite, np.arange(len(finite)), 0))
    data = mujoco.MjData(model)
    shown = last_finite[steps]
    lookat, extent, floor = _framing(mujoco, sim, data, report, [int(last_finite[0]), *shown])
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    cam.lookat[:], cam.distance = lookat, _FRAMING * extent
    for key, value in (camera or {}).items():
        setattr(cam, key, value)
    frames = []
    with mujoco.Renderer(model, height=check_int(height, "height", minimum=1),
                         width=check_int(width, "width", minimum=1)) as renderer:
        # software OpenGL (EGL without a GPU) renders shadows far slower than the rest
        # (docs/performance.md)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        for k in shown:
            data.qpos[:] = sim.qpos(report.joint_path[k])
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            _draw_overlays(mujoco, renderer.scene, report, int(k), floor)
            frames.append(renderer.render().copy())
    return np.stack(frames)


def _framing(mujoco, sim, data, report: ExecutionReport, steps) -> tuple:
    """Where the camera looks, how large the view is, and the floor to draw.

    The view holds the robot at ``steps`` (its bodies), the planned and executed
    end-effector paths and the via points:
    ``(lookat (3,), extent, floor)``, ``extent`` the diagonal of their bounding box and
    ``floor`` None when the scene has a plane of its own, else ``(centre (3,), half sizes
    (3,))`` of a thin slab under all of it (drawn only, never an obstacle).
    """
    model = sim.model
    robot = np.array(sorted(sim.link_of_body), dtype=int)
    points = [report.ee_reference, report.ee_path, np.reshape(report.via_points, (-1, 3))]
    for k in sorted(set(steps)):
        data.qpos[:] = sim.qpos(report.joint_path[k])
        mujoco.mj_kinematics(model, data)
        points.append(data.xpos[robot])
    plane = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    p = np.concatenate([np.asarray(x, float).reshape(-1, 3) for x in points])
    p = p[np.isfinite(p).all(-1)]
    lo, hi = p.min(0), p.max(0)
    floor = None
    if not plane.any():
        lo[2] = min(lo[2], 0.0)  # the robot's base plane, or below whatever hangs lower
        half = 0.75 * max(float(np.linalg.norm(hi[:2] - lo[:2])), 0.5)
        floor = (np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2] - _FLOOR_HALF]),
                 np.array([half, half, _FLOOR_HALF]))
    return (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)), 0.1), floor


def _draw_overlays(mujoco, scene, report: ExecutionReport, step: int, floor=None) -> None:
    """A floor (when the scene has none), the via point spheres, the reference path and
    the executed path up to ``step``."""

    def add():
        if scene.ngeom >= scene.maxgeom:
            return None
        scene.ngeom += 1
        return scene.geoms[scene.ngeom - 1]

    if floor is not None:
        geom = add()
        if geom is not None:
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX, floor[1], floor[0],
                                np.eye(3).ravel(), _FLOOR_RGBA)

    radius = report.thresholds.via_distance
    for p in report.via_points:
        geom = add()
        if geom is not None:
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, radius), p,
                                np.eye(3).ravel(), _VIA_RGBA)
    for path, end, rgba, width in ((report.ee_reference, len(report.time) - 1,
                                    _REFERENCE_RGBA, 2.0),
                                   (report.ee_path, step, _PATH_RGBA, 4.0)):
        idx = np.unique(np.linspace(0, end, min(end, _MAX_SEGMENTS) + 1).round().astype(int))
        for a, b in zip(idx[:-1], idx[1:], strict=True):
            geom = add()
            if geom is None:
                return
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                                np.eye(3).ravel(), rgba)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, path[a], path[b])


def save_png(report: ExecutionReport, path: str | Path, *, time: float | None = None,
             **kwargs) -> Path:
    """Write one frame (:func:`render_frames`) at ``time`` (s; the end by default) as PNG.

    The file is written atomically and never through a symbolic link
    (:func:`~torch_rwpo.runs.files.atomic_write`).

    Returns
    -------
    Path
        ``path``.
    """
    from PIL import Image

    path = Path(path)
    image = Image.fromarray(render_frames(report, time, **kwargs)[0])
    return atomic_write(path, lambda f: image.save(f, format="PNG"), fsync=False)


def save_gif(report: ExecutionReport, path: str | Path, *, n_frames: int = 40,
             **kwargs) -> Path:
    """Write an animated GIF of the execution, ``n_frames`` evenly in time, in real time.

    ``kwargs`` go to :func:`render_frames` (``width``, ``height``, ``camera``). The file is
    written atomically and never through a symbolic link
    (:func:`~torch_rwpo.runs.files.atomic_write`).

    Returns
    -------
    Path
        ``path``.
    """
    from PIL import Image

    check_int(n_frames, "n_frames", minimum=2)
    path = Path(path)
    times = np.linspace(0.0, report.duration, n_frames)
    images = [Image.fromarray(f) for f in render_frames(report, times, **kwargs)]
    frame_ms = round(1000 * report.duration / (n_frames - 1))
    return atomic_write(path, lambda f: images[0].save(
        f, format="GIF", save_all=True, append_images=images[1:], duration=max(frame_ms, 20),
        loop=0), fsync=False)
