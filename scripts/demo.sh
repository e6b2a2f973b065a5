#!/usr/bin/env bash
# The main job: the paper's simulation (embedded default scenario, three supporting arms) on the
# model plant; writes out/summary.json and the CSV series of the seed's Figures 9-14.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p coopgrasp-sim --bin coopgrasp -- run "$@"
