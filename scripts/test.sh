#!/usr/bin/env bash
# Install what the tests need (Splash from Debian, a Python venv with sarracen) and run them.
# Safe to rerun: installs are skipped when already present.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v splash >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq splash >/dev/null
fi
if ! .venv-readers/bin/python -c "import sarracen, numpy" >/dev/null 2>&1; then
    python3 -m venv .venv-readers
    .venv-readers/bin/pip install -q 'sarracen==1.4.1' scikit-learn numpy
fi
cargo test --release
