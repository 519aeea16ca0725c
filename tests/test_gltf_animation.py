"""glTF animations: a hand-made file with translation (LINEAR), rotation (LINEAR, slerp), scale
(STEP) and CUBICSPLINE channels, a node hierarchy, an animated light and camera, posed at many
times, against a reference written here from the glTF 2.0 specification in numpy."""

from __future__ import annotations

import base64
import json
import math

import numpy as np
import pytest
import trimesh

import svo

F32, U32 = 5126, 5125


class Gltf:
    """A minimal glTF 2.0 writer: one base64 buffer, accessors appended as they come."""

    def __init__(self):
        self.data = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "accessors": [], "bufferViews": [], "nodes": [], "meshes": []}

    def accessor(self, array, kind: str, component=F32, bounds=False) -> int:
        a = np.ascontiguousarray(array, np.float32 if component == F32 else np.uint32)
        while len(self.data) % 4:
            self.data.append(0)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.data), "byteLength": a.nbytes})
        self.data += a.tobytes()
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": component, "type": kind}
        acc["count"] = len(a) if kind != "SCALAR" else a.size
        if bounds:
            flat = a.reshape(len(a), -1)
            acc["min"], acc["max"] = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def mesh(self, m: trimesh.Trimesh) -> int:
        pos = self.accessor(m.vertices, "VEC3", bounds=True)
        idx = self.accessor(m.faces.reshape(-1), "SCALAR", U32)
        self.doc["meshes"].append({"primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]})
        return len(self.doc["meshes"]) - 1

    def node(self, **fields) -> int:
        self.doc["nodes"].append(fields)
        return len(self.doc["nodes"]) - 1

    def save(self, path) -> None:
        self.doc["buffers"] = [
            {
                "byteLength": len(self.data),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.data)).decode(),
            }
        ]
        path.write_text(json.dumps(self.doc))


# (node name, property, interpolation, times, values per key; CUBICSPLINE: in, value, out)
QUARTER = [0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)]  # 90 degrees about y
CHANNELS = [
    ("mover", "translation", "LINEAR", [0.0, 1.0, 2.0], [[-0.5, 0.2, 0.0], [0.5, 0.2, 0.0], [0.5, 0.8, 0.3]]),
    ("spinner", "rotation", "LINEAR", [0.0, 2.0], [[0.0, 0.0, 0.0, 1.0], QUARTER]),
    ("pulser", "scale", "STEP", [0.0, 0.5, 1.5], [[1.0, 1.0, 1.0], [1.5, 0.5, 1.0], [0.7, 0.7, 0.7]]),
    (
        "spline",
        "translation",
        "CUBICSPLINE",
        [0.0, 1.0, 2.5],
        [
            [0, 0, 0],
            [0.0, 0.3, -0.5],
            [1, 0, 0],
            [0, 2, 0],
            [0.6, 0.3, -0.5],
            [0, -1, 0],
            [0, 0, 0],
            [0.2, 0.9, -0.5],
            [0, 0, 0],
        ],
    ),
    ("arm", "rotation", "LINEAR", [0.5, 1.5], [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, math.sin(0.5), math.cos(0.5)]]),
    ("lamp", "translation", "LINEAR", [0.0, 2.0], [[0.0, 1.8, 0.0], [0.8, 1.8, 0.4]]),
    ("eye", "translation", "LINEAR", [0.0, 2.0], [[0.0, 1.0, 4.0], [1.0, 1.2, 4.0]]),
]
REST = {
    "floor": {},
    "mover": {"translation": [-0.5, 0.2, 0.0]},
    "spinner": {"translation": [0.0, 0.4, -0.5], "scale": [1.0, 0.5, 1.0]},
    "pulser": {"translation": [-0.5, 0.3, 0.5]},
    "spline": {"translation": [0.0, 0.3, -0.5]},
    "arm": {"translation": [0.6, 0.2, 0.6]},
    "child": {"translation": [0.3, 0.0, 0.0], "scale": [0.5, 0.5, 0.5]},
    "lamp": {"translation": [0.0, 1.8, 0.0]},
    "eye": {"translation": [0.0, 1.0, 4.0]},
}
PARENT = {"child": "arm"}


@pytest.fixture(scope="module")
def animated(tmp_path_factory):
    g = Gltf()
    floor = g.mesh(trimesh.creation.box(extents=(2.0, 0.05, 2.0)))
    box = g.mesh(trimesh.creation.box(extents=(0.2, 0.2, 0.2)))
    ids = {}
    for name, rest in REST.items():
        fields = {"name": name, **rest}
        if name in ("floor",):
            fields["mesh"] = floor
        elif name not in ("lamp", "eye", "arm"):
            fields["mesh"] = box
        ids[name] = g.node(**fields)
    g.doc["nodes"][ids["arm"]]["children"] = [ids["child"]]
    g.doc["nodes"][ids["lamp"]]["extensions"] = {"KHR_lights_punctual": {"light": 0}}
    g.doc["nodes"][ids["eye"]]["camera"] = 0
    g.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 4.0}]}}
    g.doc["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}}]
    g.doc["scenes"] = [{"nodes": [i for n, i in ids.items() if n not in PARENT]}]
    g.doc["scene"] = 0
    samplers, channels = [], []
    for name, prop, interp, times, values in CHANNELS:
        kind = "VEC4" if prop == "rotation" else "VEC3"
        t = g.accessor(np.array(times), "SCALAR", bounds=True)
        v = g.accessor(np.array(values), kind)
        samplers.append({"input": t, "output": v, "interpolation": interp})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": ids[name], "path": prop}})
    weights_t = g.accessor(np.array([0.0, 9.0]), "SCALAR", bounds=True)
    weights_v = g.accessor(np.array([0.0, 1.0]), "SCALAR")
    g.doc["animations"] = [
        {"name": "dance", "samplers": samplers, "channels": channels},
        {
            "name": "morph",  # morph-target weights are not animated: this clip is left out
            "samplers": [{"input": weights_t, "output": weights_v}],
            "channels": [{"sampler": 0, "target": {"node": ids["floor"], "path": "weights"}}],
        },
    ]
    path = tmp_path_factory.mktemp("gltf") / "dance.gltf"
    g.save(path)
    return path


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def slerp(a, b, s) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = float(a @ b)
    if d < 0:
        b, d = -b, -d
    theta = math.acos(min(d, 1.0))
    if theta < 1e-9:
        return a
    return (math.sin((1 - s) * theta) * a + math.sin(s * theta) * b) / math.sin(theta)


def reference_value(interp, prop, times, values, t) -> np.ndarray:
    """The glTF 2.0 specification's sampler (Appendix C), written out independently (on the
    file's float32 keyframes)."""
    v, times = f32(values), list(f32(times))
    keys = v[1::3] if interp == "CUBICSPLINE" else v
    if t <= times[0]:
        return keys[0]
    if t >= times[-1]:
        return keys[-1]
    k = max(i for i, x in enumerate(times) if x <= t)
    t0, t1 = times[k], times[k + 1]
    s = (t - t0) / (t1 - t0)
    if interp == "STEP":
        return keys[k]
    if interp == "LINEAR":
        return slerp(keys[k], keys[k + 1], s) if prop == "rotation" else (1 - s) * keys[k] + s * keys[k + 1]
    d = t1 - t0
    p0, m0, p1, m1 = v[3 * k + 1], v[3 * k + 2] * d, v[3 * (k + 1) + 1], v[3 * (k + 1)] * d
    return (
        (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * m1
    )


def f32(values) -> np.ndarray:
    """``values`` as the file stores them (float32), in float64."""
    return np.asarray(values, np.float32).astype(np.float64)


def reference_world(name, t) -> np.ndarray:
    rest = REST[name]
    trs = {
        "translation": f32(rest.get("translation", [0, 0, 0])),
        "rotation": f32(rest.get("rotation", [0, 0, 0, 1])),
        "scale": f32(rest.get("scale", [1, 1, 1])),
    }
    for node, prop, interp, times, values in CHANNELS:
        if node == name:
            trs[prop] = reference_value(interp, prop, times, values, t)
    q = trs["rotation"] / np.linalg.norm(trs["rotation"])
    m = np.eye(4)
    m[:3, :3] = quat_matrix(q) * trs["scale"]
    m[:3, 3] = trs["translation"]
    return reference_world(PARENT[name], t) @ m if name in PARENT else m


TIMES = [-0.5, 0.0, 0.3, 0.5, 0.75, 1.0, 1.2, 1.9, 2.5, 4.0]


@pytest.fixture(scope="module")
def renderer(animated):
    scene = svo.load_scene(animated)
    return svo.Renderer(scene, levels=4, shadow_size=64, origin=(-1.5, -0.5, -1.5), size=3.0)


def test_clips_are_listed_with_their_durations(animated):
    scene = svo.load_scene(animated)
    assert scene.animations == [("dance", 2.5)]
    moving = {p.name for p in scene.parts if p.dynamic}
    assert moving == {"mover", "spinner", "pulser", "spline", "child"}
    assert not next(p for p in scene.parts if p.name == "floor").dynamic


@pytest.mark.parametrize("t", TIMES)
def test_poses_match_the_specification(renderer, t):
    renderer.set_time(t)
    pose = renderer._inner.pose()
    for name in ("mover", "spinner", "pulser", "spline", "child"):
        got = np.asarray(pose["transforms"][name])
        np.testing.assert_allclose(got, reference_world(name, t), atol=1e-9, err_msg=f"{name} at {t}")
        part = next(p for p in renderer.scene.parts if p.name == name)
        np.testing.assert_array_equal(part.transform, got)
    lamp = reference_world("lamp", t)[:3, 3]
    np.testing.assert_allclose(renderer.scene.lights[0].position, lamp, atol=1e-6)
    eye = reference_world("eye", t)[:3, 3]
    np.testing.assert_allclose(renderer.scene.camera.eye, eye, atol=1e-6)
    np.testing.assert_allclose(np.subtract(renderer.scene.camera.target, eye), [0, 0, -1], atol=1e-6)


def test_a_posed_frame_is_a_new_renderers(renderer):
    """Posed at a time, the renderer's octree and frame are those of a renderer made from the
    scene in that pose."""
    renderer.set_time(1.2)
    frame = renderer.render(32, 32)
    fresh = svo.Renderer(renderer.scene, levels=4, shadow_size=64, origin=(-1.5, -0.5, -1.5), size=3.0)
    assert renderer.octree["level_nodes"] == fresh.octree["level_nodes"]
    assert float(np.abs(frame - fresh.render(32, 32)).max()) <= 2e-3


def test_bad_times_are_refused_and_change_nothing(renderer):
    renderer.set_time(0.3)
    before = renderer._inner.pose()
    for bad in (float("nan"), float("inf"), "soon"):
        with pytest.raises(svo.ArgumentError):
            renderer.set_time(bad)
    assert renderer._inner.pose() == before


def test_the_cli_plays_the_animation(animated, tmp_path):
    import subprocess
    import sys

    from PIL import Image

    out = tmp_path / "dance.gif"
    cmd = [sys.executable, "-m", "svo", "render", str(animated), "--frames", "0:2.5:2", "--size", "24x24"]
    done = subprocess.run(cmd + ["--levels", "4", "-o", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert Image.open(out).n_frames == 5
