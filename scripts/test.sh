#!/usr/bin/env bash
# The whole test suite (Rust and Python). Installs what it needs: the no_std target, QEMU
# (Debian's qemu-system-arm, for the embedded example under scripts/embedded.py), and a
# virtual environment in .venv with maturin, numpy, pytest, Pinocchio, example-robot-data, cvxpy,
# the sweep extra (Dask, pandas, pyarrow), and the third-party MCAP checker pymcap-cli and
# foxglove-sdk (whose layout types check the shipped Foxglove layout), and hypothesis; then the
# packaging checks (scripts/packaging-check.sh) and 30 s of each fuzz target (scripts/fuzz.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Rust: workspace tests"
cargo test --workspace --exclude coopgrasp-py

echo "== Rust: no_std build of coopgrasp-core"
rustup target add thumbv7em-none-eabihf
cargo build -p coopgrasp-core --no-default-features --features libm --target thumbv7em-none-eabihf

echo "== Embedded: the core on a Cortex-M4F and a Cortex-M7 under QEMU (scripts/embedded.py)"
if ! command -v qemu-system-arm >/dev/null; then
    # Debian's qemu-system-arm (QEMU 7.2); without root or a package mirror the check is
    # skipped with the reason printed by scripts/embedded.py.
    if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
        apt-get install -y -q --no-install-recommends qemu-system-arm >/dev/null \
            || { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends qemu-system-arm >/dev/null; } \
            || echo "could not install qemu-system-arm"
    fi
fi
python3 scripts/embedded.py

echo "== Rust: benchmarks compile"
cargo bench --no-run

echo "== Python: environment"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "maturin>=1.9.4,<2" numpy pytest pin example-robot-data cvxpy mcap jsonschema matplotlib mypy pandas "dask[distributed]" pyarrow pymcap-cli foxglove-sdk hypothesis
VIRTUAL_ENV="$PWD/.venv" .venv/bin/maturin develop --release -q

echo "== CLI used by the Python log tests"
cargo build --release -p coopgrasp-sim --bin coopgrasp

echo "== Python: tests"
.venv/bin/python -m pytest -q tests/python

echo "== Packaging: cargo publish --dry-run, cargo doc, the sdist and pip install . in a clean venv"
./scripts/packaging-check.sh

echo "== Fuzzing: each cargo-fuzz target of fuzz/ for 30 s (nightly; installs cargo-fuzz)"
./scripts/fuzz.sh 30
