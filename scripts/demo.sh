#!/usr/bin/env bash
# The main job. Until the cooperative simulation lands (issue 4) it runs the paper-arm demo.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p coopgrasp-sim --bin coopgrasp-demo
