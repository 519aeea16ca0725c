#!/usr/bin/env bash
# The whole test suite: formatting and lints, the Rust unit and GPU tests and examples, the
# extension's stubs, then the Python tests, on lavapipe unless WGPU_ADAPTER_NAME picks another
# adapter.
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
# Style and lints first: they fail in seconds.
cargo fmt --all --check
ruff check python tests scripts
ruff format --check python tests scripts
cargo clippy --release --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps -p svo_core
# The Rust tests (unit, GPU against CPU references, doc examples), then each example run.
cargo test --release -p svo_core
out="${SVO_TEST_OUTPUT:-tests/output}"
mkdir -p "$out"
cargo run --release -q -p svo_core --example voxelize
cargo run --release -q -p svo_core --example octree
cargo run --release -q -p svo_core --example render -- "$out/example_render.png"
# The extension's type stubs against the extension itself, then the Python tests.
python3 -m mypy.stubtest svo._svo
python3 -m pytest -p no:cacheprovider tests
