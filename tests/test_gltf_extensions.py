"""glTF extensions: the material ones svo reads (KHR_materials_ior, KHR_materials_specular,
KHR_materials_emissive_strength) against the specification's formulas, a warning for one a file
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
