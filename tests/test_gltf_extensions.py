"""glTF extensions: the material ones svo reads (KHR_materials_ior, KHR_materials_specular,
KHR_materials_emissive_strength, KHR_texture_transform) against the specification, a warning for one a file
only uses, a named error for one it requires."""

import base64
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

import svo
from svo import _svo


def write_gltf(path, material, used=(), required=()):
    """One triangle with `material`, its buffer embedded."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    data = base64.b64encode(positions.tobytes()).decode()
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": 36, "uri": f"data:application/octet-stream;base64,{data}"}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}
        ],
        "materials": [material],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    if used:
        doc["extensionsUsed"] = list(used)
    if required:
        doc["extensionsRequired"] = list(required)
    path.write_text(json.dumps(doc))
    return path


def loaded_material(tmp_path, extensions):
    material = {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0]}, "extensions": extensions}
    path = write_gltf(tmp_path / "m.gltf", material, used=list(extensions))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return svo.load_scene(path).parts[0].material


def f0_share(ior=1.5, factor=1.0, color=(1.0, 1.0, 1.0)):
    """svo's `specular` from the specification's F0 = ((ior - 1) / (ior + 1))^2 x factor x colour."""
    return min(1.0, ((ior - 1) / (ior + 1)) ** 2 * factor * float(np.mean(color)) / 0.08)


@pytest.mark.parametrize(
    ("extensions", "expected"),
    [
        ({}, f0_share()),
        ({"KHR_materials_specular": {"specularFactor": 0.0}}, 0.0),
        ({"KHR_materials_ior": {"ior": 1.0}}, 0.0),
        ({"KHR_materials_ior": {"ior": 1.33}}, f0_share(1.33)),
        ({"KHR_materials_ior": {"ior": 2.5}}, 1.0),
        (
            {"KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1.0, 0.5, 0.0]}},
            f0_share(1.5, 0.5, (1.0, 0.5, 0.0)),
        ),
    ],
)
def test_specular_and_ior(tmp_path, extensions, expected):
    assert loaded_material(tmp_path, extensions).specular == pytest.approx(expected, rel=1e-5)


def test_emissive_strength(tmp_path):
    material = {
        "emissiveFactor": [1.0, 0.5, 0.25],
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}},
    }
    path = write_gltf(tmp_path / "e.gltf", material, used=["KHR_materials_emissive_strength"])
    assert svo.load_scene(path).parts[0].material.emissive == pytest.approx((4.0, 2.0, 1.0))


def test_an_extension_only_used_is_left_out_with_a_warning(tmp_path):
    material = {"extensions": {"EXT_fancy_paint": {"sparkle": 1}}}
    path = write_gltf(tmp_path / "u.gltf", material, used=["EXT_fancy_paint", "KHR_materials_ior"])
    with pytest.warns(UserWarning, match="EXT_fancy_paint") as seen:
        scene = svo.load_scene(path)
    assert len(seen) == 1 and len(scene.parts) == 1


@pytest.mark.parametrize("required", [["EXT_fancy_paint"], ["KHR_texture_transform", "EXT_other"]])
def test_a_required_extension_svo_does_not_read_is_refused(tmp_path, required):
    path = write_gltf(tmp_path / "r.gltf", {}, used=required, required=required)
    with pytest.raises(svo.FormatError) as e:
        svo.load_scene(path)
    assert all(name in str(e.value) for name in required) and "KHR_materials_ior" in str(e.value)


def test_the_extensions_are_listed(tmp_path):
    assert set(_svo.GLTF_EXTENSIONS) >= {"KHR_lights_punctual", "KHR_materials_specular", "KHR_materials_ior"}
    done = subprocess.run([sys.executable, "-m", "svo", "info"], capture_output=True, text=True)
    assert done.returncode == 0 and "KHR_materials_specular" in done.stdout


def textured_triangle(path, transform=None, uv_sets=((0.25, 0.5), (0.75, 0.5))):
    """A triangle whose corners all sit at one UV (TEXCOORD_0 at uv_sets[0], TEXCOORD_1 at
    uv_sets[1]) on a 2x1 base-colour texture, red on the left, blue on the right."""
    import io

    from PIL import Image

    png = io.BytesIO()
    Image.fromarray(np.array([[[255, 0, 0], [0, 0, 255]]], np.uint8)).save(png, format="PNG")
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    uvs = [np.array([uv] * 3, np.float32) for uv in uv_sets]
    blob = positions.tobytes() + b"".join(u.tobytes() for u in uvs)
    data = base64.b64encode(blob).decode()
    info = {"index": 0}
    if transform is not None:
        info["extensions"] = {"KHR_texture_transform": transform}
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_texture_transform"],
        "buffers": [{"byteLength": len(blob), "uri": f"data:application/octet-stream;base64,{data}"}],
        "bufferViews": [
            {"buffer": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 24},
            {"buffer": 0, "byteOffset": 60, "byteLength": 24},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"},
        ],
        "images": [{"uri": "data:image/png;base64," + base64.b64encode(png.getvalue()).decode()}],
        "samplers": [{"magFilter": 9728, "minFilter": 9728}],
        "textures": [{"source": 0, "sampler": 0}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": info}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1, "TEXCOORD_1": 2}, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("transform", "expected"),
    [
        (None, "red"),
        ({"offset": [0.5, 0.0]}, "blue"),
        ({"scale": [3.0, 1.0]}, "blue"),  # 0.75
        ({"rotation": np.pi, "offset": [1.0, 1.0]}, "blue"),  # (1 - u, 1 - v)
        ({"texCoord": 1}, "blue"),
        ({"texCoord": 1, "offset": [0.5, 0.0]}, "red"),  # 1.25 wraps to 0.25
    ],
)
def test_texture_transform(tmp_path, transform, expected):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = svo.load_scene(textured_triangle(tmp_path / "t.gltf", transform))
    # The texture is a per-pixel map: the albedo at the triangle's middle is the texel its UV reads.
    scene.camera = svo.Camera((0.3, 0.3, 2.0), (0.3, 0.3, 0.0), fov=20)
    albedo = svo.Renderer(scene, levels=4).render(16, 16, output="albedo")[8, 8]
    want = {"red": [1.0, 0.0, 0.0], "blue": [0.0, 0.0, 1.0]}[expected]
    np.testing.assert_allclose(albedo, want, atol=0.01)


def test_double_sided_as_the_file_says(tmp_path):
    """glTF's doubleSided (false by default): a single-sided surface is not seen from behind."""
    for flag, expected in ((None, False), (False, False), (True, True)):
        material = {} if flag is None else {"doubleSided": flag}
        path = write_gltf(tmp_path / f"d{flag}.gltf", material)
        assert svo.load_scene(path).parts[0].material.double_sided is expected
    # A square whose front faces away from the camera (-z), seen from +z.
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    away = svo.Mesh(v, [[0, 2, 1], [0, 3, 2]])
    seen = {}
    for double in (True, False):
        scene = svo.Scene().add_mesh(away, material=svo.Material((0.8, 0.2, 0.2), double_sided=double))
        scene.add_light(svo.Light("directional", 2.0, direction=(0.0, 0.0, -1.0)))
        scene.camera = svo.Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=40)
        seen[double] = svo.Renderer(scene, levels=4).render(32, 32, output="albedo")
    assert seen[True][16, 16, 0] > 0.5 and (seen[False] == 0).all()
    with pytest.raises(svo.ArgumentError, match="double_sided"):
        svo.Material(double_sided="no")
