#!/usr/bin/env bash
# Fuzzing (cargo-fuzz on nightly): builds the seed corpora from the shipped files and runs each
# target of fuzz/ for SECONDS (default 30; the test command uses 30, docs/reliability.md records
# the long runs). Any crash, panic, abort, leak past the memory limit or input slower than 10 s
# fails the script and leaves the input in fuzz/artifacts/<target>/.
#   ./scripts/fuzz.sh [SECONDS] [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(scenario_toml urdf mdh_rows force_distribution mcap_reader)

rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked

# Seeds: the shipped scenarios and robots, an exported paper arm, a short run's log.
corpus=fuzz/corpus
mkdir -p "$corpus"/{scenario_toml,urdf,mdh_rows,force_distribution,mcap_reader}
cp scenarios/*.toml tests/data/scenarios/*.toml "$corpus/scenario_toml/"
{ echo "base_link tool0"; cat scenarios/robots/ur5_robot.urdf; } >"$corpus/urdf/ur5"
{ echo "panda_link0 panda_hand_tcp"; cat scenarios/robots/panda.urdf; } >"$corpus/urdf/panda"
cargo build --release -q -p coopgrasp-sim --bin coopgrasp
./target/release/coopgrasp export urdf --robot robot1 --out "$corpus/urdf/paper_arm.body" >/dev/null
{ echo "world_base tool"; cat "$corpus/urdf/paper_arm.body"; } >"$corpus/urdf/paper_arm"
rm "$corpus/urdf/paper_arm.body"
seed_log="$(mktemp -d)"
./target/release/coopgrasp run --duration 0.05 --out "$seed_log" --reproducible >/dev/null
cp "$seed_log/run.mcap" "$corpus/mcap_reader/paper_50ms.mcap"
rm -rf "$seed_log"
python3 - "$corpus" <<'PY'
import random, sys, pathlib
corpus = pathlib.Path(sys.argv[1])
rng = random.Random(20261222)
for target, size in (("mdh_rows", 9 * 14 * 6 + 1 + 9 * 18), ("force_distribution", 600)):
    for k in range(8):
        (corpus / target / f"seed{k}").write_bytes(bytes(rng.randrange(256) for _ in range(size)))
PY

failed=()
for t in "${targets[@]}"; do
    echo "-- fuzz $t for ${seconds} s"
    if ! cargo +nightly fuzz run --fuzz-dir fuzz "$t" "$corpus/$t" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
        2>"fuzz/$t.log"; then
        failed+=("$t")
        tail -40 "fuzz/$t.log"
    fi
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "fuzz/$t.log" | tr '\n' ' '; echo
done
if [ ${#failed[@]} -gt 0 ]; then
    echo "fuzzing found failures in: ${failed[*]} (inputs in fuzz/artifacts/)"
    exit 1
fi
echo "fuzzing: no crash, panic, timeout or out-of-memory in ${targets[*]}"
