import os

import svo


def test_device_info_names_the_adapter():
    info = svo.device_info()
    for key in ("name", "backend", "driver"):
        assert isinstance(info[key], str) and info[key], key
    assert info["backend"] == "vulkan"
    assert info["max_resolution"] >= 2048


# wgpu's DeviceType names, as device_info() reports them.
DEVICE_TYPES = ("DiscreteGpu", "IntegratedGpu", "VirtualGpu", "Cpu", "Other")


def test_ci_runs_on_the_expected_adapter():
    # scripts/test.sh (run by .ci/run) sets SVO_EXPECT_ADAPTER=llvmpipe unless WGPU_ADAPTER_NAME
    # picks another adapter: golden numbers and timings are tied to the adapter.
    expected = os.environ.get("SVO_EXPECT_ADAPTER")
    wanted = os.environ.get("WGPU_ADAPTER_NAME")
    if os.environ.get("CI"):
        assert expected or wanted, "under CI, SVO_EXPECT_ADAPTER or WGPU_ADAPTER_NAME must name the adapter"
    info = svo.device_info()
    assert info["device_type"] in DEVICE_TYPES, info
    assert info["backend"] == "vulkan", info
    # The adapter is the one asked for (the same case-insensitive substring match the device
    # selection uses), and the one the run expects.
    for name in (expected, wanted):
        if name:
            assert name.lower() in info["name"].lower(), (name, info)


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
