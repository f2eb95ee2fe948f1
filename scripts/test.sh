#!/usr/bin/env bash
# Install what the tests need (Splash from Debian, a Python venv with sarracen) and run them.
# Safe to rerun: installs are skipped when already present.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
if ! command -v splash >/dev/null 2>&1; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq splash >/dev/null
fi
# OpenMPI and libclang (rsmpi's bindings) for the several-rank build (tests/ranks.rs)
if ! command -v mpirun >/dev/null 2>&1 || ! dpkg -s libopenmpi-dev libclang-dev >/dev/null 2>&1; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq openmpi-bin libopenmpi-dev libclang-dev >/dev/null
fi
if ! .venv-readers/bin/python -c "import sarracen, numpy" >/dev/null 2>&1; then
    python3 -m venv .venv-readers
    .venv-readers/bin/pip install -q 'sarracen==1.4.1' scikit-learn numpy
fi
cargo build --release --features mpi --target-dir target/mpi
SPH_MPI_BIN="$PWD/target/mpi/release/sph" cargo test --release
