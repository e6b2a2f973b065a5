#!/usr/bin/env bash
# Builds and runs Pinocchio's native C++ benchmark (benches/pinocchio) against the headers and
# libraries of the `pin` wheel in .venv (created by scripts/test.sh; adds cmeel-eigen for the
# Eigen headers), on the UR5 (the goal of issue 2) with the same state as `cargo bench --bench robot_model`.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q pin example-robot-data cmeel-eigen cmeel-urdfdom-headers
prefix=$(ls -d .venv/lib/python3*/site-packages/cmeel.prefix | head -1)
mkdir -p target/pinocchio
g++ -O3 -DNDEBUG -std=c++17 benches/pinocchio/pinocchio_bench.cpp -o target/pinocchio/bench \
  -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" -I"$prefix/include/urdfdom" -L"$prefix/lib" \
  -lpinocchio_default -lpinocchio_parsers -lurdfdom_model -Wl,-rpath,"$PWD/$prefix/lib" \
  -DPINOCCHIO_WITH_URDFDOM -DBOOST_ALL_NO_LIB -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
robots="$prefix/share/example-robot-data/robots"
target/pinocchio/bench "$robots/ur_description/urdf/ur5_robot.urdf" tool0 ur5
