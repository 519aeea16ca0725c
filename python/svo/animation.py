"""Animations out of a :class:`svo.Renderer`: a frame per time step, its dynamic parts posed by a
callback and its camera on an orbit where asked, written as a video (``.mp4`` through imageio's
ffmpeg plugin), an animated ``.gif`` (Pillow) or a numbered PNG sequence (``frames/%04d.png``)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ._args import number as _number
from .errors import ArgumentError, FileError
from .scene import Camera

VIDEO_SUFFIXES = (".mp4", ".gif")


def orbit(camera: Camera, t: float, period: float) -> Camera:
    """``camera`` turned about the vertical axis through its target by 360 degrees per ``period``
    seconds at time ``t`` (its height and distance kept)."""
    eye, target = np.asarray(camera.eye, np.float64), np.asarray(camera.target, np.float64)
    a = 2 * math.pi * t / period
    d = eye - target
    c, s = math.cos(a), math.sin(a)
    turned = np.array([c * d[0] + s * d[2], d[1], -s * d[0] + c * d[2]])
    return Camera(tuple(target + turned), camera.target, camera.up, camera.fov)


def frame_times(start: float, end: float, fps: float) -> np.ndarray:
    """The frame times from ``start`` up to (not including) ``end`` at ``fps`` frames a second."""
    start, end, fps = _number(start, "start"), _number(end, "end"), _number(fps, "fps")
    if not (fps > 0 and end > start):
        raise ArgumentError(f"frames need end > start and fps > 0, not {start}:{end}:{fps}")
    n = int(math.ceil((end - start) * fps - 1e-9))
    return start + np.arange(n) / fps


class _Writer:
    """Frames (uint8 sRGB) to the file kind ``path`` names."""

    def __init__(self, path: str | os.PathLike, fps: float):
        self.path, self.fps, self.frames = str(path), fps, []
        suffix = Path(self.path).suffix.lower()
        self.sequence = "%" in self.path
        if self.sequence:
            if suffix != ".png":
                raise ArgumentError(f"a frame sequence is numbered PNGs (frames/%04d.png), not {self.path!r}")
            try:
                self.path % 0
            except (TypeError, ValueError):
                raise ArgumentError(f"{self.path!r}: number the frames with one %d field, as frames/%04d.png") from None
            Path(self.path % 0).parent.mkdir(parents=True, exist_ok=True)
        elif suffix not in VIDEO_SUFFIXES:
            raise ArgumentError(
                f"animations are written as {', '.join(VIDEO_SUFFIXES)} or a PNG sequence (frames/%04d.png), "
                f"not {self.path!r}"
            )
        self.video = None
        if suffix == ".mp4" and not self.sequence:
            try:
                import imageio.v2 as imageio
            except ImportError:
                raise ArgumentError("writing .mp4 needs imageio and imageio-ffmpeg: pip install 'svo[video]'") from None
            try:
                self.video = imageio.get_writer(self.path, fps=fps, macro_block_size=1, quality=8)
            except OSError as e:
                raise FileError(f"cannot write {self.path}: {e}") from None

    def add(self, index: int, rgb: np.ndarray) -> None:
        if self.sequence:
            from . import _svo

            _svo.write_png(np.ascontiguousarray(rgb), self.path % index)
        elif self.video is not None:
            self.video.append_data(rgb)
        else:
            self.frames.append(rgb)

    def close(self) -> Path:
        if self.video is not None:
            self.video.close()
        elif self.frames:
            try:
                from PIL import Image
            except ImportError:
                raise ArgumentError("writing .gif needs Pillow: pip install 'svo[video]'") from None
            images = [Image.fromarray(f) for f in self.frames]
            try:
                images[0].save(
                    self.path, save_all=True, append_images=images[1:], duration=round(1000 / self.fps), loop=0
                )
            except OSError as e:
                raise FileError(f"cannot write {self.path}: {e}") from None
        return Path(self.path)


def render_animation(
    renderer,
    path: str | os.PathLike,
    times,
    *,
    width: int = 512,
    height: int = 512,
    pose: Callable[[object, float], None] | None = None,
    camera: Camera | None = None,
    orbit_period: float | None = None,
    output: str = "color",
    exposure: float = 1.0,
    progress: Callable[[str, float], None] | None = None,
) -> Path:
    """Renders a frame of ``renderer`` at each of ``times`` (seconds; :func:`frame_times` makes
    them) and writes them to ``path`` (``.mp4``, ``.gif`` or ``frames/%04d.png``) at the rate the
    times are spaced by. Before each frame ``pose(renderer, t)`` may move the renderer's dynamic
    parts, set its lights or pose its animations (``lambda r, t: r.set_time(t)``); the camera is
    ``camera`` (default: the scene's as posed, so an animated camera moves), turned once per
    ``orbit_period`` seconds around its target where that is given. Returns the path."""
    from .io import tonemap
    from .preview import srgb

    times = np.asarray(times, np.float64)
    if times.ndim != 1 or len(times) == 0 or not np.all(np.isfinite(times)):
        raise ArgumentError("times must be a non-empty list of finite seconds")
    if orbit_period is not None and not _number(orbit_period, "orbit_period") > 0:
        raise ArgumentError(f"orbit_period must be positive seconds, not {orbit_period}")
    fps = 1.0 / float(np.median(np.diff(times))) if len(times) > 1 else 24.0
    writer = _Writer(path, fps)
    tone = "clip" if output in ("ao", "albedo", "normal") else "aces"
    # A scene without a camera gets one framing it, once; a scene's own camera may be animated.
    fixed = camera or (None if renderer.scene.camera is not None else renderer.scene.default_camera())
    for i, t in enumerate(times):
        if pose is not None:
            pose(renderer, float(t))
        base = fixed or renderer.scene.camera
        cam = orbit(base, float(t - times[0]), orbit_period) if orbit_period else base
        image = renderer.render(width, height, cam, output=output)
        if output == "normal":
            image = image * 0.5 + 0.5
        writer.add(i, srgb(tonemap(image, tone, exposure)))
        if progress is not None:
            progress("frames", (i + 1) / len(times))
    return writer.close()


__all__ = ["frame_times", "orbit", "render_animation"]
