#!/usr/bin/env bash
# The main job: the paper's simulation (embedded default scenario, three supporting arms) on the
# model plant; writes out/run.mcap, out/summary.json, the CSV series of the seed's Figures 9-14,
# and the figures themselves (out/figures/*.png, drawn by the Python package, which this script
# installs into .venv on first use). Extra arguments go to `coopgrasp run` (e.g. --plant rapier).
set -euo pipefail
cd "$(dirname "$0")/.."
out=out
prev=""
for a in "$@"; do
  if [ "$prev" = "--out" ]; then out="$a"; fi
  prev="$a"
done
status=0
cargo run --release -q -p coopgrasp-sim --bin coopgrasp -- run "$@" || status=$?
if [ ! -f "$out/run.mcap" ]; then exit "$status"; fi
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
if ! .venv/bin/python -c "import coopgrasp, matplotlib" 2>/dev/null; then
  .venv/bin/python -m pip install -q "maturin>=1.9.4,<2" numpy matplotlib
  (. .venv/bin/activate && maturin develop --release -q)
fi
echo "figures:"
.venv/bin/python -m coopgrasp plot "$out/run.mcap" --out "$out/figures"
exit "$status"
