#!/usr/bin/env bash
# The library as others depend on it (run by scripts/test.sh):
# 1. `cargo publish --dry-run` of coopgrasp-core, coopgrasp-sim and coopgrasp: each packaged
#    crate builds on its own against the other two as packaged (skipped, with the reason, only
#    where crates.io cannot be reached);
# 2. `cargo doc --no-deps` without a warning (each crate page's example is a doctest, run by
#    `cargo test`);
# 3. the Python sdist (`maturin sdist`) builds and installs in a clean virtual environment;
# 4. `pip install .` from a fresh clone of the committed tree, in the same clean environment.
# After 3 and 4 the installed package imports and runs `check` outside the repository.
set -euo pipefail
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

echo "-- cargo publish --dry-run (coopgrasp-core, coopgrasp-sim, coopgrasp)"
# The index answers `cargo info` where it can be reached (this mirror has no search API).
if cargo info nalgebra@0.35 >/dev/null 2>"$work/search.err"; then
    # Cargo verifies each packaged crate against the others through a local overlay registry
    # whose crates it extracts into $CARGO_HOME/registry/src/ — and it reuses an extraction
    # that is already there, whatever it holds: a copy left by an earlier dry run from a
    # checkout at the same path was verified instead of this tree (an earlier session's core, without
    # `dynamics_terms`). None of these crates is on crates.io, so the copies are ours to remove.
    # And what it built from such a copy stays in the target directory (a registry crate is
    # never rebuilt for the same version): clean both crates' artifacts too.
    rm -rf "${CARGO_HOME:-$HOME/.cargo}"/registry/src/*/coopgrasp-core-* \
        "${CARGO_HOME:-$HOME/.cargo}"/registry/src/*/coopgrasp-sim-*
    cargo clean -q -p coopgrasp-core -p coopgrasp-sim
    cargo publish --dry-run --workspace --exclude coopgrasp-py --allow-dirty
else
    echo "SKIPPED: crates.io cannot be reached: $(tr '\n' ' ' <"$work/search.err")"
fi

echo "-- cargo doc --no-deps, warnings denied"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --workspace --exclude coopgrasp-py -q
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p coopgrasp-py -q

smoke() {
    # Outside the repository, so that nothing but the installed package can be imported.
    (cd "$work" && "$work/venv/bin/python" -c '
import coopgrasp as cg, pathlib
assert "site-packages" in pathlib.Path(cg.__file__).parts, cg.__file__
s = cg.Scenario.default()
assert s.check().ok
print("installed", cg.__file__, "- check of the default scenario: ok")
')
}

# Both builds share a target directory: the second rebuilds only the workspace's own crates.
export CARGO_TARGET_DIR="$PWD/target/packaging"
echo "-- maturin sdist, installed in a clean virtual environment"
python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --upgrade pip
.venv/bin/maturin sdist --out "$work/sdist" >/dev/null
"$work/venv/bin/python" -m pip install -q "$work"/sdist/coopgrasp-*.tar.gz
smoke

echo "-- pip install . from a fresh clone"
git clone -q . "$work/clone"
"$work/venv/bin/python" -m pip install -q --force-reinstall --no-deps "$work/clone"
smoke
