#!/usr/bin/env bash
# The whole test suite: Rust unit and GPU tests, then the Python tests, on lavapipe unless
# WGPU_ADAPTER_NAME picks another adapter.
set -euo pipefail
cd "$(dirname "$0")/.."
# Only a runtime folder of our own is created and made private: a folder the caller names (even
# /tmp) is left as it is.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    export XDG_RUNTIME_DIR=/tmp/svo-runtime
    mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
fi
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}"
if [ -z "${WGPU_ADAPTER_NAME:-}" ]; then
    export WGPU_ADAPTER_NAME=llvmpipe SVO_EXPECT_ADAPTER=llvmpipe
fi
cargo test --release -p svo_core
python3 -m pytest -p no:cacheprovider tests
