import os

import svo


def test_device_info_names_the_adapter():
    info = svo.device_info()
    for key in ("name", "backend", "driver"):
        assert isinstance(info[key], str) and info[key], key
    assert info["backend"] == "vulkan"
    assert info["max_resolution"] >= 2048


def test_ci_runs_on_the_expected_adapter():
    # .ci/run sets SVO_EXPECT_ADAPTER=llvmpipe: golden numbers and timings are tied to it.
    expected = os.environ.get("SVO_EXPECT_ADAPTER")
    info = svo.device_info()
    if expected:
        assert expected.lower() in info["name"].lower(), info
    else:
        assert info["name"]


def test_errors_form_one_hierarchy():
    assert issubclass(svo.MeshError, svo.SvoError) and issubclass(svo.MeshError, ValueError)
    assert issubclass(svo.ArgumentError, ValueError)
    assert issubclass(svo.FormatError, ValueError)
    assert issubclass(svo.FileError, OSError)
    assert issubclass(svo.OutOfMemoryError, MemoryError)
    assert issubclass(svo.DeviceError, svo.SvoError)


def test_no_matching_adapter_is_a_device_error():
    import subprocess
    import sys

    code = "import svo\ntry:\n    svo.device_info()\nexcept svo.DeviceError as e:\n    print('DeviceError:', e)\n"
    env = dict(os.environ, WGPU_ADAPTER_NAME="no-such-adapter-anywhere")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "DeviceError:" in out.stdout and "WGPU_ADAPTER_NAME" in out.stdout
