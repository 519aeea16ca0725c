#!/usr/bin/env bash
# Installs what svo needs on Debian (run as root): Mesa's lavapipe Vulkan driver for machines
# without a GPU, Xvfb for the viewer's tests, then svo itself (the Rust extension is built by maturin) with its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    # Xvfb and xdotool run the viewer's tests (a virtual X display); winit loads the X libraries.
    apt-get install -y -qq --no-install-recommends mesa-vulkan-drivers libvulkan1 xvfb xdotool \
        libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0 >/dev/null
else
    echo "setup: not root or no apt-get; make sure a Vulkan driver is installed (mesa-vulkan-drivers)" >&2
fi
if ! command -v cargo >/dev/null; then
    echo "setup: svo builds a Rust extension: install a Rust toolchain (1.87 or newer) first" >&2
    exit 1
fi
# The test command lints with clippy and rustfmt.
if command -v rustup >/dev/null; then
    rustup component add clippy rustfmt >/dev/null 2>&1 || echo "setup: could not add clippy / rustfmt" >&2
fi
python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore ".[test]"
