"""Scenes: glTF / OBJ loading (materials, emission, lights, cameras), bad scene files, and image
files written for people (PNG) and tools (EXR)."""

import json
import struct

import numpy as np
import pytest

import svo
from conftest import DATA


def write_gltf(path, extra):
    """A one-triangle glTF with an embedded buffer and the given top-level additions."""
    import base64

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "materials": [
            {
                "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1], "metallicFactor": 0.25},
                "emissiveFactor": [1.0, 0.5, 0.0],
            }
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}
        ],
        "bufferViews": [{"buffer": 0, "byteLength": len(pos)}],
        "buffers": [
            {"byteLength": len(pos), "uri": "data:application/octet-stream;base64," + base64.b64encode(pos).decode()}
        ],
    }
    for key, value in extra.items():
        if key == "nodes":
            doc["nodes"] += value
            doc["scenes"][0]["nodes"] += list(range(1, 1 + len(value)))
        else:
            doc[key] = value
    path.write_text(json.dumps(doc))
    return path


def test_gltf_materials_lights_and_camera(tmp_path):
    spot = {"innerConeAngle": 0.2, "outerConeAngle": 0.5}
    lights = {
        "KHR_lights_punctual": {
            "lights": [
                {"type": "spot", "color": [1, 0.5, 0.25], "intensity": 4.0, "spot": spot},
                {"type": "directional", "intensity": 2.0},
            ]
        }
    }
    nodes = [
        {"translation": [0, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"extensions": {"KHR_lights_punctual": {"light": 1}}, "rotation": [-0.7071068, 0, 0, 0.7071068]},
        {"camera": 0, "translation": [0, 0, 5]},
        {"camera": 1, "translation": [3, 0, 0], "rotation": [0, 0.7071068, 0, 0.7071068]},
    ]
    path = write_gltf(
        tmp_path / "s.gltf",
        {
            "extensionsUsed": ["KHR_lights_punctual"],
            "extensions": lights,
            "nodes": nodes,
            "cameras": [
                {"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}},
                {"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}},
            ],
        },
    )
    scene = svo.load_scene(path)
    assert len(scene.parts) == 1 and len(scene.parts[0].mesh) == 1
    m = scene.parts[0].material
    np.testing.assert_allclose(m.base_color, (0.2, 0.4, 0.6), rtol=1e-6)
    assert m.metallic == 0.25 and m.roughness == 1.0
    np.testing.assert_allclose(m.emissive, (1.0, 0.5, 0.0))
    spot, sun = sorted(scene.lights, key=lambda li: li.kind, reverse=True)
    assert spot.kind == "spot" and spot.intensity == pytest.approx(4.0)
    np.testing.assert_allclose(spot.color, (1, 0.5, 0.25), rtol=1e-6)
    np.testing.assert_allclose(spot.position, (0, 2, 0), atol=1e-6)
    np.testing.assert_allclose(spot.direction, (0, 0, -1), atol=1e-6)
    assert (spot.inner_cone, spot.outer_cone) == pytest.approx((0.2, 0.5))
    # Rotated -90 degrees about x: the sun's -z points down.
    np.testing.assert_allclose(sun.direction, (0, -1, 0), atol=1e-5)
    np.testing.assert_allclose(scene.camera.eye, (0, 0, 5), atol=1e-6)
    np.testing.assert_allclose(scene.camera.target, (0, 0, 4), atol=1e-6)
    assert scene.camera.fov == pytest.approx(np.degrees(0.7), rel=1e-5)
    # Every camera, in the file's order: the second turned 90 degrees about +y looks along -x.
    assert len(scene.cameras) == 2 and scene.cameras[0] == scene.camera
    np.testing.assert_allclose(scene.cameras[1].eye, (3, 0, 0), atol=1e-6)
    np.testing.assert_allclose(scene.cameras[1].target, (2, 0, 0), atol=1e-5)
    assert scene.cameras[1].fov == pytest.approx(np.degrees(0.5), rel=1e-5)


def test_emissive_strength_sample_glows():
    scene = svo.load_scene(DATA / "gltf" / "EmissiveStrengthTest" / "EmissiveStrengthTest.glb")
    peak = max(max(p.material.emissive) for p in scene.parts)
    assert peak > 1.0  # KHR_materials_emissive_strength multiplies the factor
    img = svo.Renderer(scene, levels=5).render(48, 32, output="direct")
    assert img.max() > 1.0


def test_gltf_material_maps_are_the_files_images():
    """The damaged helmet's factors are all 1 and its five textures carry the values: svo keeps
    them as per-pixel maps, the images trimesh reads from the file (JPEG decoders round a few
    texels differently: within 6 levels, 0.1 on average)."""
    import trimesh

    path = DATA / "gltf" / "DamagedHelmet" / "DamagedHelmet.glb"
    (mesh,) = trimesh.load(path).geometry.values()
    theirs = mesh.visual.material
    (part,) = svo.load_scene(path).parts
    m = part.material
    assert (m.metallic, m.roughness, max(m.emissive)) == (1.0, 1.0, 1.0)
    pairs = [
        (m.base_color_texture, theirs.baseColorTexture),
        (m.metallic_roughness_texture, theirs.metallicRoughnessTexture),
        (m.normal_texture, theirs.normalTexture),
        (m.occlusion_texture, theirs.occlusionTexture),
        (m.emissive_texture, theirs.emissiveTexture),
    ]
    for ours, image in pairs:
        assert ours is not None
        diff = np.abs(ours.image[..., :3].astype(np.int16) - np.asarray(image.convert("RGB"), np.int16))
        assert diff.max() <= 6 and diff.mean() < 0.1, (diff.max(), diff.mean())
    # The normal map has tangents: MikkTSpace's, unit length, w = +-1 (zero where it found none
    # for a degenerate corner: the renderer derives those frames).
    t = part.mesh.tangents
    assert t is not None
    length = np.linalg.norm(t[:, :3], axis=1)
    assert np.allclose(length[length > 0], 1.0, atol=1e-3) and (length == 0).mean() < 1e-3
    assert set(np.unique(t[:, 3])) <= {-1.0, 1.0}


def test_obj_scene_keeps_emission():
    scene = svo.load_scene(DATA / "cornell-box" / "CornellBox-Original.obj")
    assert len(scene.parts) >= 6
    assert max(max(p.material.emissive) for p in scene.parts) > 1.0
    # Colours are uint8: compare as integers (2 x 200 would wrap around in uint8).
    red = [
        p for p in scene.parts if p.mesh.colors is not None and int(p.mesh.colors[0, 0]) > 2 * int(p.mesh.colors[0, 1])
    ]
    assert red, "the left wall's Kd should make a red part"


def test_bad_scene_files(tmp_path):
    with pytest.raises(svo.FileError):
        svo.load_scene(tmp_path / "missing.glb")
    bad = tmp_path / "bad.gltf"
    bad.write_text("{ not json")
    with pytest.raises(svo.FormatError):
        svo.load_scene(bad)
    future = {"extensionsUsed": ["EXT_future"], "extensionsRequired": ["EXT_future"]}
    required = write_gltf(tmp_path / "req.gltf", future)
    with pytest.raises(svo.FormatError, match="EXT_future"):
        svo.load_scene(required)
    with pytest.raises(svo.FormatError):
        svo.load_scene(tmp_path / "scene.fbx")
    missing_texture = tmp_path / "tex.obj"
    (tmp_path / "tex.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd nowhere.png\n")
    missing_texture.write_text("mtllib tex.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n")
    with pytest.raises(svo.FileError, match="nowhere.png"):  # a missing texture is named
        svo.load_scene(missing_texture)


def test_textured_gltf_with_bad_indices_is_refused(tmp_path):
    """A primitive whose indices point past its vertices is refused with a clear error, also where
    its material has the textures whose means are taken over its triangles (no panic)."""
    import base64
    import io

    from PIL import Image

    png = io.BytesIO()
    Image.new("RGB", (2, 2), (255, 128, 0)).save(png, format="PNG")
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    uv = np.zeros((3, 2), np.float32).tobytes()
    idx = np.array([0, 1, 7], np.uint32).tobytes()
    blob = pos + uv + idx
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [
            {
                "pbrMetallicRoughness": {"metallicRoughnessTexture": {"index": 0}},
                "emissiveFactor": [1, 1, 1],
                "emissiveTexture": {"index": 0},
            }
        ],
        "textures": [{"source": 0}],
        "images": [{"uri": "data:image/png;base64," + base64.b64encode(png.getvalue()).decode()}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": 3, "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
            {"buffer": 0, "byteOffset": len(pos), "byteLength": len(uv)},
            {"buffer": 0, "byteOffset": len(pos) + len(uv), "byteLength": len(idx)},
        ],
        "buffers": [
            {"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}
        ],
    }
    path = tmp_path / "bad_indices.gltf"
    path.write_text(json.dumps(doc))
    with pytest.raises(svo.SvoError, match="7"):
        svo.load_scene(path)


def test_save_image_formats(tmp_path):
    img = np.zeros((4, 6, 3), np.float32)
    img[0, 0] = (0.5, 2.0, 100.0)
    exr = svo.save_image(img, tmp_path / "a.exr")
    head = exr.read_bytes()[:4]
    assert struct.unpack("<I", head)[0] == 20000630  # the OpenEXR magic number
    np.testing.assert_array_equal(np.load(svo.save_image(img, tmp_path / "a.npy")), img)
    from imaging import read_png

    png = read_png(svo.save_image(img, tmp_path / "a.png"))
    assert png.shape == (4, 6, 3) and png[0, 0, 2] == 255 and 128 < png[0, 0, 1] < 255 and png[1, 1].max() == 0
    with pytest.raises(svo.ArgumentError):
        svo.save_image(img, tmp_path / "a.png", tonemap_kind="gamma")


def test_default_camera_stands_inside_an_enclosed_scene():
    """A closed room (its walls facing inwards) is seen from inside, a quarter of the way up from
    its floor and looking along its longer side; a closed box (facing outwards) and an open one
    are seen from outside."""

    def box(lo, hi, inward):
        import trimesh.creation as tc

        m = tc.box(extents=np.subtract(hi, lo))
        m.apply_translation(np.add(lo, hi) / 2)
        faces = m.faces[:, ::-1] if inward else m.faces
        return svo.Mesh(m.vertices, faces)

    room = svo.Scene().add_mesh(box((-4, 0, -2), (4, 3, 2), inward=True))
    cam = room.default_camera()
    np.testing.assert_allclose(cam.eye, (0, 0.75, 0), atol=1e-6)
    np.testing.assert_allclose(np.subtract(cam.target, cam.eye), (1, 0, 0), atol=1e-6)
    solid = svo.Scene().add_mesh(box((-4, 0, -2), (4, 3, 2), inward=False)).default_camera()
    assert np.linalg.norm(solid.eye) > 8
    open_box = svo.Scene.cornell_box(mesh=None)
    open_box.camera = None
    assert open_box.default_camera().eye[2] > 1.0  # from the open front, outside
