"""The ``svo`` command line."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from .errors import SvoError
from .render import OUTPUTS, RADIANCE_FILTERS, ConeOptions

EPILOG = """examples:
  svo info                                   the GPU adapter svo uses
  svo voxelize -o demo.png                   the built-in scene, as a picture
  svo voxelize bunny.obj -r 512 -o bunny.ply  a coloured point per voxel
  svo voxelize dragon.obj -r 1024 --mode thin -o dragon.binvox
  svo render -o cornell.png                  the built-in Cornell box, global illumination
  svo render scene.glb --output indirect_diffuse -o gi.exr --size 1920x1080
  svo render scene.glb --orbit --frames 0:4:24 -o turn.mp4   a turn around the scene (also .gif, f/%04d.png)
  svo render --mode voxels -o octree.png     the built-in scene's octree, ray-cast on the GPU
  svo render dragon.obj --mode voxels --levels 10 -o dragon.png --size 1024x768
  svo build dragon.obj --levels 12 --memory-limit 2GiB -o dragon.svo   out of core, tile by tile
  svo batch voxelize 'meshes/*.glb' -r 128 -o out/   many meshes on a Ray cluster
  svo bench voxelize                         speed against Open3D and trimesh
  svo bench octree                           the seed paper's octree build table
  svo bench render --levels 8                renderer passes; error and speed against Mitsuba 3
  svo bench view                             the viewer's frames/s, still, moving, accumulating (Xvfb)
  svo bench dynamic                          moving parts and lights: each update against a rebuild
  svo bench tiled --levels 11 12 13          out-of-core builds under a memory limit, and on Ray

Adapter choice: WGPU_BACKEND=vulkan, WGPU_ADAPTER_NAME=<substring of the adapter's name>."""


def _info(args) -> int:
    from . import _svo, device_info

    if args.file is not None:
        from .tiled import octree_info

        info = octree_info(args.file)
        lo, hi = info.bounds
        vec = lambda v: "(" + ", ".join(f"{float(c):.6g}" for c in v) + ")"  # noqa: E731
        print(f"{'file':>20}: {info.path} ({info.file_bytes / 2**20:.1f} MiB)")
        print(
            f"{'grid':>20}: {info.resolution}^3 ({info.levels} levels), origin {vec(info.origin)}, size {info.size:.6g}"
        )
        print(f"{'tiles':>20}: {len(info.tiles)} of 2^{info.tile_levels} voxels a side")
        print(f"{'occupied':>20}: {vec(lo)} .. {vec(hi)}")
        print(f"{'fragments':>20}: {info.fragments}")
        for level, (n, b) in enumerate(zip(info.level_nodes, info.memory_per_level)):
            print(f"{'level ' + str(level):>20}: {n} nodes, {b / 2**20:.1f} MiB loaded")
        return 0
    for key, value in device_info().items():
        print(f"{key:>20}: {value}")
    print(f"{'glTF extensions':>20}: {', '.join(_svo.GLTF_EXTENSIONS)}")
    return 0


def _voxelize(args) -> int:
    from . import demo_scene, load_mesh, voxelize
    from .progress import Progress

    out = Path(args.output)
    if args.mesh is None:
        mesh, name = demo_scene(), "built-in scene"
    else:
        mesh, name = load_mesh(args.mesh), args.mesh
    bar = Progress(f"voxelize {name} ({len(mesh)} triangles) at {args.resolution}^3")
    voxels = voxelize(mesh, args.resolution, mode=args.mode, origin=args.origin, size=args.size, progress=bar)
    bar.finish(f"{len(voxels)} voxels from {voxels.fragments} fragments")
    stages = ", ".join(f"{k} {v:.1f}" for k, v in voxels.timings.items())
    print(f"GPU ms: {stages}", file=sys.stderr)
    voxels.save(out)
    if args.preview:
        voxels.save(args.preview)
    print(out)
    return 0


def _build(args) -> int:
    from . import build_octree, load_mesh
    from .progress import Progress

    mesh = load_mesh(args.mesh)
    tiled = args.memory_limit is not None or args.tile_levels is not None
    how = f"tiles of 2^{args.tile_levels}" if args.tile_levels else f"memory limit {args.memory_limit}"
    bar = Progress(f"build {args.mesh} at {1 << args.levels}^3" + (f", {how}" if tiled else ""))
    kw = dict(mode=args.mode, progress=bar, out=args.output)
    if tiled:
        kw.update(tile_levels=args.tile_levels, memory_limit=args.memory_limit)
        if args.ray:
            from .distributed import build_octree as ray_build

            kw.pop("out")
            info = ray_build(mesh, args.levels, args.output, **kw, address=args.address)
        else:
            info = build_octree(mesh, args.levels, **kw)
        bar.finish(
            f"{info.level_nodes[-1]} leaves, {len(info.tiles)} tiles of 2^{info.tile_levels}, "
            f"{info.file_bytes / 2**20:.1f} MiB"
        )
    else:
        if args.ray:
            raise SvoError("--ray runs the tiles of a tiled build: give --memory-limit or --tile-levels")
        kw.pop("out")
        octree = build_octree(mesh, args.levels, **kw)
        octree.save(args.output)
        bar.finish(f"{octree.level_nodes[-1]} leaves, {octree.memory_bytes / 2**20:.1f} MiB on the GPU")
    print(args.output)
    return 0


def _batch(args) -> int:
    import glob

    from .distributed import voxelize_many
    from .progress import Progress

    paths = sorted(p for pattern in args.meshes for p in (glob.glob(pattern) or [pattern]))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    bar = Progress(f"voxelize {len(paths)} meshes at {args.resolution}^3 on Ray")
    results = voxelize_many(paths, args.resolution, mode=args.mode, progress=bar, address=args.address)
    failed = 0
    for path, r in zip(paths, results):
        if isinstance(r, SvoError):
            failed += 1
            print(f"svo: {r}", file=sys.stderr)
        else:
            r.save(out / (Path(path).stem + args.format))
    bar.finish(f"{len(paths) - failed} written to {out}, {failed} failed")
    return 1 if failed else 0


def _levels(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"levels must be a whole number, not {text!r}") from None
    if not 1 <= v <= 30:
        raise argparse.ArgumentTypeError(f"levels must be between 1 and 30, not {v}")
    return v


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 512x512, not {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"size must be positive, not {text!r}")
    return w, h


SCENE_SUFFIXES = (".gltf", ".glb", ".obj")


def _scene(path, sky=None, environment=None, rotation=0.0, sun=False):
    """The scene to render: a glTF / OBJ scene file, any other mesh file with a default light, or
    the built-in Cornell box, under the ``environment`` map (tinted by ``sky``; its sun taken out
    as a light where ``sun``) or the uniform ``sky`` (RGB radiance) if given; lights and camera
    defaulted where the file has none (said on stderr), except that a sky alone lights a scene."""
    from .mesh import load_mesh
    from .scene import Environment, Light, Scene, load_scene

    if path is None:
        scene, path = Scene.cornell_box(), "the Cornell box"
    elif Path(path).suffix.lower() in SCENE_SUFFIXES:
        scene = load_scene(path)
    else:
        scene = Scene().add_mesh(load_mesh(path))
    if environment is not None:
        scene.environment = Environment.load(environment, rotation=rotation, color=sky or (1.0, 1.0, 1.0), sun=sun)
    elif sun:
        from .errors import ArgumentError

        raise ArgumentError("--sun takes the sun out of an --environment map: give one")
    elif sky is not None:
        scene.environment = Environment(color=sky)
    if not scene.lights and scene.environment is None:
        print("the scene has no lights: adding a directional light of irradiance 3 from above", file=sys.stderr)
        scene.add_light(Light("directional", intensity=3.0, direction=(-0.3, -1.0, -0.45)))
    if scene.camera is None:
        print("the scene has no camera: looking at it from the front, above and right", file=sys.stderr)
        scene.camera = scene.default_camera()
    return scene, path


def _eye_target(text: str):
    """EYE:TARGET as two comma-separated points."""
    try:
        eye, target = (tuple(float(v) for v in part.split(",")) for part in text.split(":"))
        if len(eye) != 3 or len(target) != 3:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected EX,EY,EZ:TX,TY,TZ, not {text!r}") from None
    return eye, target


def _view(args) -> int:
    from dataclasses import replace

    from .render import Renderer
    from .view import view

    scene, _ = _scene(args.mesh, args.sky, args.environment, args.environment_rotation, args.sun)
    camera = scene.camera
    if args.camera is not None:
        camera = replace(camera, eye=args.camera[0], target=args.camera[1])
    width, height = args.size
    view(
        Renderer(scene, levels=args.levels),
        width,
        height,
        camera=camera,
        output=args.output,
        frames=args.frames,
        screenshot=args.screenshot,
        spin=args.spin,
        moving=args.moving,
        overlay=args.overlay,
        samples=args.samples,
    )
    if args.screenshot is not None and args.frames is not None:
        print(args.screenshot)
    return 0


def _render(args) -> int:
    if args.mode == "voxels":
        return _render_voxels(args)
    from .io import save_image
    from .progress import Progress
    from .render import Renderer

    scene, name = _scene(args.mesh, args.sky, args.environment, args.environment_rotation, args.sun)
    bar = Progress(f"octree of {name} ({scene.triangle_count()} triangles), {args.levels} levels")
    cones = ConeOptions(diffuse_cones=args.cones)
    renderer = Renderer(scene, levels=args.levels, radiance_filter=args.filter, cones=cones, progress=bar)
    info = renderer.octree
    bar.finish(f"{info['level_nodes'][-1]} leaves, {info['memory_bytes'] / 2**20:.1f} MiB")
    width, height = args.size
    camera = scene.camera
    if args.eye is not None or args.target is not None or args.fov is not None:
        from dataclasses import replace

        changes = {k: v for k, v in (("eye", args.eye), ("target", args.target), ("fov", args.fov)) if v is not None}
        camera = replace(camera, **changes)
    if args.frames is not None or args.orbit:
        return _render_animation(args, renderer, camera)
    image = renderer.render(width, height, camera, output=args.output, supersample=args.supersample)
    stages = ", ".join(f"{k} {v:.1f}" for k, v in renderer.timings.items())
    print(f"render ms (GPU): {stages}", file=sys.stderr)
    if args.output == "normal":
        image = image * 0.5 + 0.5
    tone = "clip" if args.output in ("ao", "albedo", "normal") else "aces"
    out = save_image(image, args.image, tonemap_kind=tone, exposure=args.exposure)
    print(out)
    return 0


def _rgb(text: str) -> tuple[float, float, float]:
    try:
        r, g, b = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a colour must look like R,G,B (0.6,0.7,1.0), not {text!r}") from None
    if not all(math.isfinite(c) and c >= 0.0 for c in (r, g, b)):
        raise argparse.ArgumentTypeError(f"a colour's components must be finite and not negative, not {text!r}")
    return r, g, b


def _frames(text: str) -> tuple[float, float, float]:
    try:
        start, end, fps = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"frames must look like START:END:FPS (0:4:24), not {text!r}") from None
    return start, end, fps


def _render_animation(args, renderer, camera) -> int:
    from .animation import frame_times, render_animation
    from .progress import Progress

    animations = renderer.scene.animations
    if not args.orbit and not animations:
        print("svo: the scene has no animations: add --orbit to turn the camera around it", file=sys.stderr)
        return 2
    longest = max((d for _, d in animations), default=0.0)
    start, end, fps = args.frames or (0.0, longest or 4.0, 24.0)  # the animations' length, else 4 s
    times = frame_times(start, end, fps)
    width, height = args.size
    bar = Progress(f"{len(times)} frames of {width}x{height}")
    out = render_animation(
        renderer,
        args.image,
        times,
        width=width,
        height=height,
        camera=None if camera is renderer.scene.camera else camera,  # None: the posed camera
        pose=(lambda r, t: r.set_time(t)) if animations else None,
        orbit_period=end - start if args.orbit else None,
        output=args.output,
        exposure=args.exposure,
        progress=bar,
    )
    bar.finish(str(out))
    print(out)
    return 0


def _render_voxels(args) -> int:
    from . import build_octree, demo_scene, load_mesh
    from .io import save_image
    from .progress import Progress

    if args.mesh is None:
        mesh, name = demo_scene(), "built-in scene"
    else:
        mesh, name = load_mesh(args.mesh), args.mesh
    bar = Progress(f"octree of {name} ({len(mesh)} triangles), {args.levels} levels")
    octree = build_octree(mesh, args.levels, mode=args.voxelization, progress=bar)
    bar.finish(f"{octree.level_nodes[-1]} leaves, {octree.node_count} nodes, {octree.memory_bytes / 2**20:.1f} MiB")
    stages = ", ".join(f"{k} {v:.1f}" for k, v in octree.timings.items())
    print(f"build ms: {stages}", file=sys.stderr)
    width, height = args.size
    given = {k: v for k, v in (("eye", args.eye), ("target", args.target), ("fov", args.fov)) if v is not None}
    image = octree.render(width, height, dataclasses.replace(octree.default_camera(), **given))
    out = save_image(image, args.image, tonemap_kind="clip")
    print(out)
    return 0


def _bench(args) -> int:
    from . import bench

    return bench.main(args)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="svo",
        description="GPU sparse voxelization with the hardware rasterizer "
        "(wgpu / Vulkan; Mesa lavapipe without a GPU).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True)
    i = sub.add_parser(
        "info",
        help="print the GPU adapter and its limits, or what a tiled .svo file holds",
        description="Print the GPU adapter svo uses and its limits; given a tiled .svo file (svo build "
        "--memory-limit), print its grid, tiles and nodes per level, read from its header and index alone.",
    )
    i.add_argument("file", nargs="?", help="a tiled .svo file")
    i.set_defaults(run=_info)

    v = sub.add_parser(
        "voxelize",
        help="voxelize a mesh file (or the built-in scene)",
        description="Voxelize a mesh (OBJ, PLY, STL, OFF, glTF, GLB) into a sparse voxel set on the GPU.",
    )
    v.add_argument("mesh", nargs="?", help="mesh file; omitted: the built-in scene")
    v.add_argument("-r", "--resolution", type=int, default=256, help="voxels along each axis of the grid (default 256)")
    v.add_argument(
        "-m",
        "--mode",
        choices=("conservative", "thin"),
        default="conservative",
        help="conservative: every voxel a triangle touches (default); thin: the voxels whose centre lines "
        "a triangle crosses (a watertight shell for closed meshes, about 40%% fewer voxels)",
    )
    v.add_argument(
        "-o",
        "--output",
        default="voxels.png",
        help="output: .npz (arrays), .ply (points), .binvox or .png (picture)",
    )
    v.add_argument("--preview", help="also write a PNG picture here")
    v.add_argument(
        "--origin", type=float, nargs=3, metavar=("X", "Y", "Z"), help="grid corner (default: from the mesh)"
    )
    v.add_argument("--size", type=float, help="grid cube edge (default: the mesh's bounding cube plus 1.5 voxels)")
    v.set_defaults(run=_voxelize)

    o = sub.add_parser(
        "build",
        help="build a mesh's sparse voxel octree into a .svo file (in core, or tiled under a memory limit)",
        description="Build the sparse voxel octree of a mesh on the GPU and write it to a .svo file. With "
        "--memory-limit (or --tile-levels) the grid is built tile by tile, each tile's subtree streamed to the "
        "file, so grids far larger than the device (8192^3 and beyond) fit; --ray runs the tiles on a Ray "
        "cluster (RAY_ADDRESS or --address; a local one otherwise) and writes the same file.",
    )
    o.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, glTF, GLB)")
    o.add_argument("--levels", type=_levels, default=9, help="octree levels: 2^LEVELS voxels a side (default 9)")
    o.add_argument("-m", "--mode", choices=("conservative", "thin"), default="conservative", help="voxelization")
    o.add_argument("--memory-limit", metavar="SIZE", help="build in tiles whose build fits SIZE (e.g. 4GiB, 512MB)")
    o.add_argument("--tile-levels", type=_levels, metavar="K", help="build in tiles of 2^K voxels a side")
    o.add_argument("--ray", action="store_true", help="run the tiles as Ray tasks")
    o.add_argument("--address", help="the Ray cluster's address (default: RAY_ADDRESS, else a local cluster)")
    o.add_argument("-o", "--output", default="octree.svo", help="the .svo file (default octree.svo)")
    o.set_defaults(run=_build)

    bt = sub.add_parser(
        "batch",
        help="voxelize many mesh files on a Ray cluster",
        description="Voxelize every mesh file matching the patterns, as Ray tasks (RAY_ADDRESS or --address; a "
        "local cluster otherwise), each on its own grid; a file that fails is reported and the rest go on (exit "
        "code 1 if any failed).",
    )
    bt.add_argument("task", choices=("voxelize",), help="what to do with each mesh")
    bt.add_argument("meshes", nargs="+", help="mesh files or glob patterns, e.g. 'meshes/*.glb'")
    bt.add_argument("-r", "--resolution", type=int, default=128, help="voxels a side (default 128)")
    bt.add_argument("-m", "--mode", choices=("conservative", "thin"), default="conservative", help="voxelization")
    bt.add_argument("-o", "--output", default="voxels", help="folder for the results (default voxels/)")
    bt.add_argument("--format", choices=(".npz", ".ply", ".binvox"), default=".npz", help="file type (default .npz)")
    bt.add_argument("--address", help="the Ray cluster's address")
    bt.set_defaults(run=_batch)

    r = sub.add_parser(
        "render",
        help="render a scene with voxel cone traced global illumination",
        description="Voxelize a scene into a sparse voxel octree on the GPU, inject its lights' direct light "
        "(shadow maps), MIP-map the radiance and render a frame by cone tracing (Crassin et al. 2011): direct "
        "light with shadows, indirect diffuse light, indirect specular light and ambient occlusion, as linear "
        "radiance. --mode voxels instead ray-casts the octree's leaves (primary rays through the node pool, "
        "shaded by their colour and normal) of a mesh or the built-in voxel demo scene.",
    )
    r.add_argument(
        "mesh",
        metavar="SCENE",
        nargs="?",
        help="glTF / GLB / OBJ scene, or any mesh file (a default light is added); omitted: the Cornell box",
    )
    r.add_argument(
        "-o",
        dest="image",
        default="render.png",
        help="output image: .png (tone-mapped sRGB), .exr or .npy (linear radiance); default render.png",
    )
    r.add_argument(
        "--output",
        choices=OUTPUTS,
        default="color",
        help="which image of the frame (default color: direct + indirect diffuse + indirect specular)",
    )
    r.add_argument(
        "--mode",
        choices=("gi", "voxels"),
        default="gi",
        help="gi: voxel cone traced global illumination (default); voxels: ray-cast the octree's leaves",
    )
    r.add_argument("--levels", type=int, default=8, help="octree levels: 2^levels voxels a side (default 8)")
    r.add_argument(
        "--cones",
        type=int,
        default=ConeOptions.diffuse_cones,
        help=f"diffuse cones per indirect sample, 1 to 32 (default {ConeOptions.diffuse_cones})",
    )
    r.add_argument(
        "--filter",
        choices=RADIANCE_FILTERS,
        default=RADIANCE_FILTERS[0],
        help="how radiance is pre-integrated for the cones: lobe (default; a linear lobe per voxel), "
        "axes (six directional pools, Crassin et al.) or isotropic (one pool)",
    )
    r.add_argument("--exposure", type=float, default=1.0, help="exposure before the PNG tone map (default 1)")
    r.add_argument(
        "--supersample",
        type=int,
        default=1,
        choices=range(1, 5),
        metavar="K",
        help="K x K samples per pixel, averaged: anti-aliased edges for up to K^2 the frame's time (1-4, default 1)",
    )
    r.add_argument("--size", type=_size, default=(512, 512), help="image WIDTHxHEIGHT (default 512x512)")
    r.add_argument(
        "--voxelization",
        choices=("conservative", "thin"),
        default="conservative",
        help="voxelization mode of the octree's leaves (default conservative)",
    )
    r.add_argument("--eye", type=float, nargs=3, metavar=("X", "Y", "Z"), help="camera position (default: outside)")
    r.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"), help="point looked at (default: centre)")
    r.add_argument("--fov", type=float, help="vertical field of view in degrees (default 40)")
    r.add_argument(
        "--sky",
        type=_rgb,
        metavar="R,G,B",
        help="a uniform sky of this linear radiance (with --environment: its tint): the background, and "
        "light wherever the scene is open (a scene it lights gets no default light); default: black",
    )
    r.add_argument(
        "--environment",
        metavar="SKY.hdr",
        help="an equirectangular HDR sky (.hdr or .exr, linear; top row up, left column along -z): the "
        "background and the light from beyond the scene, as --sky",
    )
    r.add_argument(
        "--environment-rotation",
        type=float,
        default=0.0,
        metavar="DEG",
        help="turn the --environment sky by DEG degrees about +y (default 0)",
    )
    r.add_argument(
        "--sun",
        action="store_true",
        help="take the --environment map's sun (its brightest spot) out as a directional light with shadows: "
        "sharper shadows and less noise than the cones gathering it",
    )
    r.add_argument(
        "--frames",
        type=_frames,
        metavar="START:END:FPS",
        help="render an animation from START to END seconds at FPS frames a second, playing the scene's "
        "glTF animations and/or turning the camera (--orbit); default: the animations' length, else 4 s, at "
        "24 fps; -o names a .mp4, a .gif or a PNG sequence such as frames/%%04d.png",
    )
    r.add_argument(
        "--orbit", action="store_true", help="turn the camera once around its target over the animation's frames"
    )
    r.set_defaults(run=_render)

    w = sub.add_parser(
        "view",
        help="show a scene in a window, rendered with voxel cone traced global illumination",
        description="Open a window on a scene (or the built-in Cornell box) and render it by voxel cone tracing "
        "as the view moves: left drag orbits, middle or shift + left drag pans, right drag looks around, the "
        "wheel zooms, W/S A/D Q/E fly, F resets the view, C steps through the scene's cameras, keys 1-8 pick "
        "the output (color, direct, indirect diffuse, indirect specular, ao, albedo, normal, and the octree's "
        "voxels at the level [ and ] choose), a left drag with L held moves the selected light, - and = build "
        "the octree one level coarser or finer, H shows and hides the panel (frame and pass times, memory, "
        "and controls for the output, lights, animations, cones, filter and levels), P writes a screenshot, "
        "Space plays and pauses the scene's animations and the arrow keys step them, Esc closes. While the "
        "view moves, frames are rendered at half size with a wider indirect step. Needs a display (DISPLAY "
        "or WAYLAND_DISPLAY); without one, use svo render.",
    )
    w.add_argument("mesh", metavar="SCENE", nargs="?", help="glTF / GLB / OBJ scene or mesh; omitted: the Cornell box")
    w.add_argument("--size", type=_size, default=(1280, 720), help="window WIDTHxHEIGHT (default 1280x720)")
    w.add_argument("--levels", type=int, default=8, help="octree levels (default 8)")
    w.add_argument(
        "--output",
        choices=(*OUTPUTS, "voxels"),
        default="color",
        help="the output shown first (default color; voxels: the octree's nodes ray-cast, [ and ] their level)",
    )
    w.add_argument("--camera", type=_eye_target, metavar="EYE:TARGET", help="the first view, e.g. 0,1,4:0,1,0")
    w.add_argument("--frames", type=int, help="present this many frames, then close (scripted runs)")
    w.add_argument(
        "--screenshot",
        help="where the P key writes a screenshot (and, with --frames, the last frame): a .png of what the window "
        "shows or an .exr of the output's linear values (default svo-view.png)",
    )
    w.add_argument(
        "--spin", type=float, default=0.0, help="turn the view this many degrees before each frame (a scripted orbit)"
    )
    w.add_argument(
        "--moving",
        action="store_true",
        help="count --spin's turns as a drag's: frames rendered as while the view moves (half size, twice the "
        "indirect step), to time them",
    )
    w.add_argument("--sky", type=_rgb, metavar="R,G,B", help="a uniform sky of this radiance")
    w.add_argument("--environment", metavar="HDR", help="an equirectangular .hdr / .exr sky")
    w.add_argument("--environment-rotation", type=float, default=0.0, help="the sky's turn about +y, degrees")
    w.add_argument("--sun", action="store_true", help="the --environment map's sun as a directional light")
    w.add_argument(
        "--overlay",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show the overlay panel (frame and pass times, memory, output, animations, lights; H toggles it) "
        "at the start (default: in interactive runs, not with --frames)",
    )
    w.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="once the view rests, accumulate jittered frames toward N samples a pixel, a square k x k up to 64 "
        "(the image of render --supersample k; default: 16, and 1 with --frames)",
    )
    w.set_defaults(run=_view)

    b = sub.add_parser("bench", help="benchmarks against peer libraries", description="Benchmarks (see BENCHMARKS.md).")
    b.add_argument(
        "what",
        choices=("voxelize", "octree", "batch", "render", "view", "dynamic", "tiled"),
        help="what to benchmark",
    )
    b.add_argument(
        "--data", default=None, help="folder with the shared meshes (default: ../shared/data beside the repo)"
    )
    b.add_argument(
        "--meshes",
        nargs="*",
        default=None,
        help="mesh or scene names: bunny dragon sponza; render: cornell sponza helmet (default: all)",
    )
    b.add_argument(
        "--resolutions",
        type=int,
        nargs="*",
        default=None,
        help="voxelize: grid resolutions (default 128 512 1024); batch: the first (default 64)",
    )
    b.add_argument("--levels", type=int, nargs="*", default=[9, 10], help="octree: levels (default 9 10)")
    b.add_argument("--modes", nargs="*", default=["conservative", "thin"], choices=("conservative", "thin"))
    b.add_argument("--repeats", type=int, default=3, help="runs per measurement; the median is reported")
    b.add_argument("--no-peers", action="store_true", help="skip Open3D and trimesh")
    b.add_argument("--no-reference", action="store_true", help="skip the exact CPU reference check")
    b.add_argument("--reference-max", type=int, default=512, help="largest resolution checked against the reference")
    b.add_argument("--trimesh-max", type=int, default=512, help="largest resolution run with trimesh (it is slow)")
    b.add_argument("--markdown", help="also write the table as Markdown to this file")
    b.add_argument(
        "--quality-size", type=int, nargs="*", default=[128, 512], help="render: image sizes of the Mitsuba comparison"
    )
    b.add_argument("--reference-spp", type=int, default=1024, help="render: Mitsuba reference samples per pixel")
    b.add_argument("--memory-limit", default="4GiB", help="tiled: the builds' memory limit (default 4GiB)")
    b.add_argument("--in-core-max", type=int, default=11, help="tiled: largest levels also built in core (default 11)")
    b.add_argument("--ray-levels", type=int, default=12, help="tiled: the levels also built on Ray (default 12)")
    b.add_argument("--ray-workers", type=int, nargs="*", default=[1, 2], help="tiled: Ray worker counts (default 1 2)")
    b.add_argument("--batch-files", type=int, default=24, help="tiled: files in the Ray batch table (default 24)")
    b.add_argument("--batch-meshes", type=int, default=1000, help="batch: meshes in the dataset (default 1000)")
    b.set_defaults(run=_bench)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except SvoError as e:
        print(f"svo: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("svo: interrupted", file=sys.stderr)
        return 130
