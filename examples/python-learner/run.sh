#!/usr/bin/env bash
# A Python learner end to end on the demo's 12 recorded episodes: record them, train the class
# offline through `engram train`, evaluate the bundle over 1,000 episodes (in-process) and 100
# live (the multi-process pipeline, the policy node embedding Python).
#
#   bash examples/python-learner/run.sh                    # tmaze_q:KLastQ (numpy)
#   bash examples/python-learner/run.sh torch_gru:GruQ     # PyTorch (pip install torch first)
#
# Environment: VIRTUAL_ENV (default: the repo's .venv from .ci/python-venv) must hold numpy
# (and torch for the GRU); ITERATIONS (default 20000); OUT (default out/python-learner).
set -euo pipefail
cd "$(dirname "$0")/../.."
class="${1:-tmaze_q:KLastQ}"
out="${OUT:-out/python-learner}"
export VIRTUAL_ENV="${VIRTUAL_ENV:-$PWD/.venv}"
export PYTHONPATH="$PWD/examples/python-learner${PYTHONPATH:+:$PYTHONPATH}"
# The binary and the plugin (libengram_python_learner.so) side by side in target/debug: the
# plugin is found next to the executable, like every plugin.
cargo build --quiet -p engram -p engram-python-learner
engram="${CARGO_TARGET_DIR:-target}/debug/engram"
"$engram" demo --iterations 2000 --eval-episodes 10 --out "$out/demo" >/dev/null
"$engram" train "$out/demo/exploration.mcap" --learner "python:$class" \
  --iterations "${ITERATIONS:-20000}" --out "$out/train"
"$engram" eval --policy "$out/train/policy.bundle" --episodes 1000 --in-process
"$engram" eval --policy "$out/train/policy.bundle" --episodes 100
