"""The interactive viewer: :func:`view` shows a renderer's frames in a window (X11, or XWayland)."""

from __future__ import annotations

import os

from .errors import ArgumentError
from .render import OUTPUTS, Renderer
from .scene import Camera, Scene

VIEW_OUTPUTS = (*OUTPUTS, "voxels")  # the renderer's outputs, then the octree's nodes ray-cast


def view(
    scene: Scene | Renderer | None = None,
    width: int = 1280,
    height: int = 720,
    *,
    camera: Camera | None = None,
    levels: int = 8,
    output: str = "color",
    frames: int | None = None,
    screenshot: str | os.PathLike | None = None,
    spin: float = 0.0,
    moving: bool = False,
    overlay: bool | None = None,
    samples: int | None = None,
) -> None:
    """Shows ``scene`` (an :class:`svo.Scene`, a built :class:`svo.Renderer`, or None: the
    Cornell box) in a ``width`` x ``height`` window, rendered by voxel cone tracing, until the
    window closes; the GIL is released meanwhile. Left drag orbits about the target, middle (or
    shift + left) drag pans, right drag looks around, the wheel zooms; W/S, A/D and Q/E fly
    forward and back, left and right, down and up (a twentieth of the distance to the target a
    press); F resets the view, C steps through a loaded scene's cameras, keys 1-8 show the outputs
    (color, direct, indirect_diffuse, indirect_specular, ao, albedo, normal, and ``voxels``: the
    octree's nodes ray-cast, at the level [ and ] choose, coarser and finer), P writes a
    screenshot, Space plays and pauses the scene's animations and the arrow keys step them by
    1/24 s, H shows and hides the overlay, a left drag with L held moves the selected light (a
    point or spot light in the view's plane through it, a directional one turns; it follows the
    cursor where a light pass is quick, else it moves when the drag ends), - and = build the
    octree one level coarser or finer, Esc closes. While the view moves, frames are rendered at
    half the window's size with twice the indirect step. The title shows the frame time; the
    overlay panel (egui) the GPU time of each pass, the octree's and the maps' memory and the
    adapter, with controls for the output, the animations' time, the lights (place, direction,
    intensity) and the renderer's settings (diffuse cones, cone step, indirect step, specular
    cone, radiance filter, bounces, octree levels: as :meth:`Renderer.set_options`, which a
    given renderer keeps after the window closes). ``overlay``: show the panel at the start
    (default: in interactive runs, not in scripted ones, so that their screenshot is the frame).
    ``samples``: once the view rests, frames accumulate toward this many samples a pixel, a
    square k x k (1 to 64): k x k frames, each jittered to its own cell of a k x k grid over the
    pixel, average to ``render(..., supersample=k)``'s image (default: 16 in interactive runs; 1
    in scripted ones, whose frames are then ``svo render``'s).
    ``screenshot``: where P writes (default ``svo-view.png``): a ``.png`` of what the window
    shows, or an ``.exr`` of the output's linear values. ``frames``: present that many frames and
    close, writing the last to ``screenshot``; ``spin``: turn the view that many degrees about its
    target before each frame (a scripted orbit, so that every frame is rendered; the frames'
    mean time goes to stderr); ``moving``: the spin's turns count as a drag's, so its frames are
    rendered as while the view moves (half size, twice the indirect step). Without a display
    (``DISPLAY``, ``WAYLAND_DISPLAY``) it raises :class:`svo.DeviceError`."""
    if output not in VIEW_OUTPUTS:
        raise ArgumentError(f"output must be one of {', '.join(VIEW_OUTPUTS)}, not {output!r}")
    if frames is not None and (isinstance(frames, bool) or not isinstance(frames, int) or frames < 1):
        raise ArgumentError(f"frames must be a positive integer, not {frames!r}")
    if screenshot is not None and os.path.splitext(os.fspath(screenshot))[1].lower() not in (".png", ".exr"):
        raise ArgumentError(f"a screenshot is a .png (as shown) or an .exr (linear values), not {screenshot!r}")
    renderer = scene if isinstance(scene, Renderer) else Renderer(scene or Scene.cornell_box(), levels=levels)
    cam = camera or renderer.scene.camera or renderer.scene.default_camera()
    path = None if screenshot is None else os.fspath(screenshot)
    if not isinstance(spin, (int, float)) or isinstance(spin, bool) or spin != spin or abs(spin) > 360:
        raise ArgumentError(f"spin must be degrees a frame in [-360, 360], not {spin!r}")
    if not isinstance(moving, bool):
        raise ArgumentError(f"moving must be True or False, not {moving!r}")
    if overlay is not None and not isinstance(overlay, bool):
        raise ArgumentError(f"overlay must be True, False or None, not {overlay!r}")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int) or samples < 1):
        raise ArgumentError(f"samples must be a square number from 1 to 64 (k x k jittered frames), not {samples!r}")
    try:
        renderer._inner.view(int(width), int(height), cam, frames, path, output, float(spin), moving, overlay, samples)
    finally:
        renderer._take_options()  # the panel and keys may have changed them
