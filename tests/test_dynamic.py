"""Dynamic scenes: parts that move, come and go between frames over a static octree built once.
Each update must give what a new renderer of the final scene gives (on the same grid), the
moving part's shadow and colour bleeding must follow it and leave nothing behind, refused calls
change nothing, and long runs keep their memory flat."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_memory import resident_mib

import svo

LEVELS = 5
GRID = dict(origin=(-1.1, -0.1, -1.1), size=2.2)  # the Cornell box's room, fixed for every renderer
SIZE = 40
# Radiance is rgba16float and tiles land in another order from run to run: frames of the same
# octree differ by a step of it (about 5e-4 at these values), a few where rounding compounds.
TOLERANCE = 2e-3


def sphere(radius: float, subdivisions: int = 2) -> svo.Mesh:
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return svo.Mesh(np.asarray(s.vertices, np.float32), np.asarray(s.faces, np.uint32))


def at(x: float, y: float, z: float, scale: float = 1.0) -> np.ndarray:
    t = np.diag([scale, scale, scale, 1.0])
    t[:3, 3] = (x, y, z)
    return t


RED = svo.Material.diffuse((0.9, 0.1, 0.1))
BLUE = svo.Material.diffuse((0.1, 0.2, 0.9))


def room_with_ball(x: float = -0.4) -> svo.Scene:
    scene = svo.Scene.cornell_box(mesh=None)
    scene.add_mesh(sphere(0.2), at(x, 0.35, 0.2), RED, dynamic=True, name="ball")
    return scene


def renderer(scene: svo.Scene) -> svo.Renderer:
    return svo.Renderer(scene, levels=LEVELS, shadow_size=128, **GRID)


def assert_same_as_new(r: svo.Renderer) -> None:
    fresh = renderer(r.scene)
    assert r.octree["level_nodes"] == fresh.octree["level_nodes"]
    # An updated octree keeps room for about as many dynamic tiles again, an eighth more and
    # 1024 tiles (140 bytes each: node words and a brick), so that its static tiles stay put.
    a, b = sorted([r.octree["memory_bytes"], fresh.octree["memory_bytes"]])
    assert b <= 3 * a + 1024 * 140
    got, want = r.render_all(SIZE, SIZE), fresh.render_all(SIZE, SIZE)
    for name in ("color", "direct", "indirect_diffuse", "ao"):
        worst = float(np.abs(got[name] - want[name]).max())
        assert worst <= TOLERANCE, f"{name}: largest difference {worst}"


OPS = st.one_of(
    st.tuples(st.just("move"), st.floats(-0.7, 0.7), st.floats(0.25, 1.5), st.floats(-0.7, 0.7)),
    st.tuples(st.just("add"), st.floats(-0.7, 0.7), st.floats(0.25, 1.5), st.floats(-0.7, 0.7)),
    st.tuples(st.just("remove"), st.just(0.0), st.just(0.0), st.just(0.0)),
)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(OPS, min_size=1, max_size=4))
def test_any_sequence_of_updates_gives_a_new_renderers_result(ops):
    r = renderer(room_with_ball())
    added = 0
    for op, x, y, z in ops:
        dynamic = [name for name, moves in r.parts if moves]
        if op == "move" and dynamic:
            r.set_transform(dynamic[-1], at(x, y, z))
        elif op == "add":
            r.add_part(sphere(0.12, 1), at(x, y, z), BLUE, name=f"extra{added}")
            added += 1
        elif op == "remove" and dynamic:
            r.remove_part(dynamic[0])
        if len(r.parts) % 2:  # some updates run on their own, some only with the frame
            r.update()
    assert [p.name or f"part{i}" for i, p in enumerate(r.scene.parts)] == [n for n, _ in r.parts]
    assert_same_as_new(r)


def floor_pixel(x: float, z: float) -> tuple[int, int]:
    """The pixel of floor point (x, 0, z) under TOP (looking straight down, up = -z)."""
    t = math.tan(math.radians(TOP.fov) / 2) * TOP.eye[1]
    return int((1 + z / t) / 2 * SIZE), int((1 + x / t) / 2 * SIZE)


TOP = svo.Camera(eye=(0.0, 1.9, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=70.0)


def test_shadow_and_bleeding_follow_the_part_and_leave_nothing_behind():
    """A red ball over the white floor, lit from the front: its shadow falls behind it (-z)
    and its red light bleeds onto the floor around it. Moved from the left to the right, both
    follow it, and the floor it left is as a renderer made with the ball on the right sees it."""
    left, right = -0.45, 0.45
    light = [svo.Light("point", intensity=5.0, position=(0.0, 1.2, 1.0))]
    r = renderer(room_with_ball(left).with_lights(light))

    def floor(r, x):
        """Direct light in the shadow's place behind the ball at x, and the red surplus of the
        indirect light beside the ball; and the whole frame."""
        frame = r.render_all(SIZE, SIZE, TOP)
        shadow = frame["direct"][floor_pixel(1.2 * x, -0.45)].mean()
        glow = frame["indirect_diffuse"][floor_pixel(x, 0.45)]
        return shadow, glow[0] - glow[1], frame["color"]

    shadow_l, red_l, _ = floor(r, left)
    shadow_r, red_r, _ = floor(r, right)
    r.set_transform("ball", at(right, 0.35, 0.2))
    moved_shadow_l, moved_red_l, frame = floor(r, left)
    moved_shadow_r, moved_red_r, _ = floor(r, right)
    # The shadow is where the ball is (the left wall is red: compare each side with itself).
    assert shadow_l < 0.5 * moved_shadow_l, (shadow_l, moved_shadow_l)
    assert moved_shadow_r < 0.5 * shadow_r, (moved_shadow_r, shadow_r)
    assert red_l > moved_red_l + 1e-2, (red_l, moved_red_l)
    assert moved_red_r > red_r + 1e-2, (moved_red_r, red_r)
    # Nothing left behind: the left floor, and the whole frame, as a new renderer sees them.
    fresh = renderer(r.scene)
    fresh_shadow_l, fresh_red_l, fresh_frame = floor(fresh, left)
    assert abs(moved_shadow_l - fresh_shadow_l) <= TOLERANCE
    assert abs(moved_red_l - fresh_red_l) <= TOLERANCE
    assert float(np.abs(frame - fresh_frame).max()) <= TOLERANCE


@pytest.fixture(scope="module")
def moving():
    return renderer(room_with_ball())


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda r: r.set_transform("ball", np.full((4, 4), np.nan)), "finite"),
        (lambda r: r.set_transform("ball", np.diag([1.0, 0.0, 1.0, 1.0])), "invertible"),
        (lambda r: r.set_transform("ball", np.ones((3, 4))), "4x4"),
        (lambda r: r.set_transform("ball", [[1, 0], [0, 1]]), "4x4"),
        (lambda r: r.set_transform("nothing", np.eye(4)), "no part"),
        (lambda r: r.set_transform(17, np.eye(4)), "no part"),
        (lambda r: r.set_transform("part0", np.eye(4)), "dynamic=True"),
        (lambda r: r.set_transform(2.5, np.eye(4)), "part"),
        (lambda r: r.remove_part("part1"), "static"),
        (lambda r: r.remove_part("nothing"), "no part"),
        (lambda r: r.add_part(sphere(0.1, 1), np.eye(4), RED, name="ball"), "named"),
        (lambda r: r.add_part("a sphere", np.eye(4), RED), "svo.Mesh"),
        (lambda r: r.add_part(sphere(0.1, 1), np.diag([0.0, 0.0, 0.0, 1.0]), RED), "invertible"),
    ],
)
def test_bad_updates_are_refused_and_change_nothing(moving, call, message):
    before = moving.render(SIZE, SIZE)
    parts, transforms = moving.parts, [p.transform.copy() for p in moving.scene.parts]
    with pytest.raises(svo.ArgumentError, match=message):
        call(moving)
    assert moving.parts == parts
    assert all(np.array_equal(p.transform, t) for p, t in zip(moving.scene.parts, transforms, strict=True))
    assert np.array_equal(moving.render(SIZE, SIZE), before)


def test_a_static_scene_can_take_parts_later():
    """A renderer made without dynamic parts voxelizes its static parts again once, on the first
    part added, and then updates as any other."""
    r = renderer(svo.Scene.cornell_box(mesh=None))
    r.add_part(sphere(0.2), at(0.2, 0.4, 0.0), RED, name="late")
    r.update()
    assert "static_octree" in r.update_timings
    r.set_transform("late", at(-0.2, 0.5, 0.1))
    r.update()
    assert "static_octree" not in r.update_timings
    assert_same_as_new(r)


def test_many_updates_keep_memory_and_gpu_objects_flat():
    """500 updates in a row after 20 to warm up: resident memory grows by under 8 MiB and no
    GPU object is left behind (the octree is updated in place, its pools recycled)."""
    r = renderer(room_with_ball())

    def step(i):
        r.set_transform("ball", at(0.5 * math.sin(i / 7), 0.35, 0.2))
        r.update()

    for i in range(20):
        step(i)
    gc.collect()
    objects, before = svo.gpu_objects(), resident_mib()
    for i in range(20, 520):
        step(i)
    gc.collect()
    assert resident_mib() - before < 8.0
    assert svo.gpu_objects() == objects


def test_gltf_parts_are_named_by_their_nodes(tmp_path):
    """glTF node names address the loaded parts; names that repeat get a suffix."""
    scene = trimesh.Scene()
    box = trimesh.creation.box()
    scene.add_geometry(box, node_name="crate", geom_name="box")
    scene.add_geometry(
        box, node_name="ball", geom_name="ball", transform=trimesh.transformations.translation_matrix([3, 0, 0])
    )
    path = tmp_path / "named.glb"
    scene.export(path)
    loaded = svo.load_scene(path)
    assert sorted(p.name for p in loaded.parts) == ["ball", "crate"]
    loaded.add_light(svo.Light("directional", intensity=2.0))
    loaded.add_mesh(sphere(0.3), at(0, 2, 0), RED, dynamic=True, name="moving")
    r = svo.Renderer(loaded, levels=4, shadow_size=64)
    assert [n for n, _ in r.parts] == [p.name for p in loaded.parts]
    with pytest.raises(svo.ArgumentError, match="static"):
        r.set_transform("crate", at(0, 1, 0))
    r.set_transform("moving", at(1, 2, 0))


def test_the_callers_scene_is_left_as_it_was():
    """The renderer poses its own copy of the scene: the one it was given keeps its parts."""
    scene = room_with_ball()
    before, count = scene.parts[-1].transform.copy(), len(scene.parts)
    r = renderer(scene)
    r.set_transform("ball", at(0.3, 0.5, 0.0))
    r.add_part(sphere(0.1, 1), at(0.0, 1.0, 0.0), RED, name="extra")
    assert np.array_equal(scene.parts[-1].transform, before) and len(scene.parts) == count
    assert np.array_equal(r.scene.parts[-2].transform, at(0.3, 0.5, 0.0))
    assert [p.name for p in r.scene.parts[-2:]] == ["ball", "extra"]
