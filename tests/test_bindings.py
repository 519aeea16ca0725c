"""The bindings are thin: the core reads svo's Python objects by attribute and makes every value
check once (the dataclasses ask it), so a bad value gets the same error wherever it enters, and a
wrong type is an ArgumentError naming the argument."""

import dataclasses

import numpy as np
import pytest

import svo
from svo import _svo


def test_dataclasses_and_the_renderer_refuse_a_value_with_the_same_message():
    good = svo.Light("spot", intensity=2.0, position=(0, 1, 0), inner_cone=0.2, outer_cone=0.4)
    # A light that slipped past the dataclass (frozen dataclasses can be forced) is refused by the
    # renderer with the message the dataclass gives.
    bad = dataclasses.replace(good)
    object.__setattr__(bad, "inner_cone", 0.6)
    with pytest.raises(svo.ArgumentError) as at_creation:
        svo.Light("spot", intensity=2.0, position=(0, 1, 0), inner_cone=0.6, outer_cone=0.4)
    with pytest.raises(svo.ArgumentError) as in_core:
        _svo.check_light(bad)
    assert str(at_creation.value) == str(in_core.value) and "inner_cone" in str(in_core.value)
    renderer = svo.Renderer(svo.Scene.cornell_box(mesh=None), levels=4, shadow_size=128)
    before = renderer.render(16, 16)
    with pytest.raises(svo.ArgumentError, match="inner_cone"):
        renderer.set_lights([bad])
    # Refused: the renderer still renders the lights it had.
    np.testing.assert_array_equal(renderer.render(16, 16), before)


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: svo.Material(metallic=1.5), "metallic"),
        (lambda: svo.Material(base_color=(0.5, -0.1, 0.5)), "colours"),
        (lambda: svo.Material(emissive=(np.nan, 0, 0)), "finite"),
        (lambda: svo.Light("torch"), "light kind"),
        (lambda: svo.Light(intensity=-1.0), "intensity"),
        (lambda: svo.Light(direction=(0, 0, 0)), "direction"),
        (lambda: svo.Light(range=np.inf), "finite"),
        (lambda: svo.Camera((0, 0, 0), (0, 0, 0)), "eye and target"),
        (lambda: svo.Camera((0, 0, 5), (0, 0, 0), up=(0, 0, 1)), "parallel"),
        (lambda: svo.Camera((0, 0, 5), (0, 0, 0), fov=180.0), "fov"),
        (lambda: svo.Scene().add_mesh(svo.demo_scene(), transform=np.full((4, 4), np.nan)), "transform"),
    ],
)
def test_each_value_is_checked_by_the_core(make, words):
    with pytest.raises(svo.ArgumentError, match=words):
        make()


def test_wrong_types_name_the_argument():
    scene = svo.Scene.cornell_box(mesh=None)
    with pytest.raises(svo.ArgumentError, match="renderer options"):
        svo.Renderer(scene, levels=4.5)
    with pytest.raises(svo.ArgumentError, match="cones"):
        svo.Renderer(scene, cones={"diffuse_cones": 6})
    renderer = svo.Renderer(scene, levels=4, shadow_size=128)
    with pytest.raises(svo.ArgumentError, match="svo.Light"):
        renderer.set_lights([(0, (1, 1, 1))])
    with pytest.raises(svo.ArgumentError, match="camera"):
        _svo.check_camera(object())
    with pytest.raises(svo.ArgumentError, match="mesh"):
        _svo.voxelize(object(), 8, "thin")


def test_every_python_default_is_the_cores():
    """The Python signatures take their defaults from the core's RenderOptions::default(): none
    is written again (a hard-coded number in one of them fails here)."""
    import inspect

    defaults = dict(_svo.RENDER_DEFAULTS)
    cones = {f.name: f.default for f in dataclasses.fields(svo.ConeOptions)}
    renderer = inspect.signature(svo.Renderer.__init__).parameters
    render = inspect.signature(svo.render).parameters
    options = {"levels", "shadow_size", "radiance_filter", "bounces", "origin", "size"}
    assert set(cones) | options == set(defaults)
    for name, value in cones.items():
        assert value == defaults[name], name
    for name in options:
        assert renderer[name].default == defaults[name], name
    assert render["levels"].default == defaults["levels"]


def test_bad_types_at_the_python_front_are_argument_errors():
    mesh = svo.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0.3]], [[0, 1, 2]])
    with pytest.raises(svo.ArgumentError, match="origin"):
        svo.voxelize(mesh, 8, origin="here")
    with pytest.raises(svo.ArgumentError, match="size"):
        svo.voxelize(mesh, 8, size="big")
    octree = svo.build_octree(mesh, 3)
    with pytest.raises(svo.ArgumentError, match="points"):
        octree.sample([["a", "b", "c"]])
    with pytest.raises(svo.ArgumentError, match="lod"):
        octree.sample(np.zeros((1, 3)), lod="fine")
    renderer = svo.Renderer(svo.Scene.cornell_box(mesh=None), levels=4, shadow_size=128)
    with pytest.raises(svo.ArgumentError, match="list"):
        renderer.set_lights(svo.Light())
    for bad in ({"fragment_limit": "64"}, {"fragment_limit": -1}, {"trace": 1}, {"shader_patch": 3}):
        with pytest.raises(svo.ArgumentError, match="setting"):
            with svo.override_settings(**bad):
                pass
