"""``svo bench voxelize|octree|batch|render|view|dynamic|tiled``: svo against its peers in one run (see
BENCHMARKS.md). :mod:`.build` has the voxelization and octree tables, :mod:`.render` the
renderer's, :mod:`.view` the viewer's frames per second, :mod:`.dynamic` the dynamic scenes'
updates against full rebuilds."""

from __future__ import annotations

from pathlib import Path


def main(args) -> int:
    """Runs the benchmark ``args.what`` names, prints its Markdown table and writes it to
    ``args.markdown`` where given."""
    import svo

    if args.what == "render":
        from .render import run as run_render

        table = run_render(args)
    elif args.what == "tiled":
        from .tiled import run as run_tiled

        table = run_tiled(args)
    elif args.what == "batch":
        from .batch import run as run_batch

        table = run_batch(args)
    elif args.what == "view":
        from .view import run as run_view

        table = run_view(args)
    elif args.what == "dynamic":
        from .dynamic import run as run_dynamic

        table = run_dynamic(args)
    else:
        from .build import markdown, octree_markdown, run, run_octree

        if args.what == "octree":
            table = octree_markdown(run_octree(args), svo.device_info())
        else:
            table = markdown(run(args), svo.device_info())
    print(table)
    if args.markdown:
        Path(args.markdown).write_text(table)
    return 0
