#!/usr/bin/env bash
# The offline-RL baselines beside RL-LSTM (README, "engram for Python"): on each seed's 12
# recorded exploration episodes (`engram demo --seeds 10`), d3rlpy's DiscreteCQL, DiscreteBCQ
# and DQN (the last k = 1 and k = 4 events stacked), the PyTorch GRU example and the memoryless
# control, each evaluated live over 1,000 episodes on seed + 1000 (the demo's evaluation seed,
# never used for exploration or training) through the Python learner path.
#
#   bash examples/offline-rl/run.sh                 # seeds 1-10, then the table
#   SEEDS="1 2" ROWS="cql-k4 gru" bash examples/offline-rl/run.sh
#
# Environment: VIRTUAL_ENV (default .venv-torch) holds torch, d3rlpy, minari and engram's
# package (pip install torch d3rlpy './python[minari]': the extra brings minari's Arrow storage
# and pillow, which minari imports); DEMO (default out/offline-rl/demo: made
# with `engram demo --seeds 10` when missing); OUT (default out/offline-rl); STEPS (d3rlpy
# gradient steps, default 3000); GRU_ITERATIONS (default 20000); ENGRAM (default the release
# build in CARGO_TARGET_DIR or target/, with the Python learner plugin beside it). The live
# pipeline waits up to 5 min (not 10 s) for its nodes: the policy node imports torch and d3rlpy
# before it subscribes, which takes over a minute on a loaded machine.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
engram="${ENGRAM:-${CARGO_TARGET_DIR:-$root/target}/release/engram}"
out="${OUT:-out/offline-rl}"
demo="${DEMO:-$out/demo}"
seeds="${SEEDS:-1 2 3 4 5 6 7 8 9 10}"
rows="${ROWS:-memoryless gru cql-k1 cql-k4 bcq-k1 bcq-k4 dqn-k1 dqn-k4}"
export VIRTUAL_ENV="${VIRTUAL_ENV:-$root/.venv-torch}"
export PYTHONPATH="$root/examples/offline-rl:$root/examples/python-learner${PYTHONPATH:+:$PYTHONPATH}"
python="$VIRTUAL_ENV/bin/python"

[ -x "$engram" ] || cargo build --release -p engram -p engram-python-learner
[ -f "$demo/seed-1/exploration.mcap" ] || "$engram" demo --seeds 10 --out "$demo"

for seed in $seeds; do
  session="$demo/seed-$seed/exploration.mcap"
  dir="$out/seed-$seed"
  mkdir -p "$dir"
  d3=""
  for row in $rows; do case $row in cql-*|bcq-*|dqn-*) d3=1 ;; esac; done
  if [ -n "$d3" ] && [ ! -f "$dir/d3rlpy/dqn-k4/model.d3" ]; then
    "$python" examples/offline-rl/train_d3rlpy.py "$session" --out "$dir/d3rlpy" --seed "$seed" \
      --steps "${STEPS:-3000}" >"$dir/d3rlpy.log" 2>&1
  fi
  for row in $rows; do
    [ -f "$dir/$row/eval.json" ] && continue
    case $row in
      memoryless) learner=(--learner memoryless --learner-config /dev/null) ;;
      gru) learner=(--learner python:torch_gru:GruQ --iterations "${GRU_ITERATIONS:-20000}") ;;
      *) learner=(--learner python:d3rlpy_policy:D3rlpyPolicy
                  --learner-config "$dir/d3rlpy/$row/learner.conf"
                  --iterations 1 --augment 0 --estimate-copies 0) ;;
    esac
    # One training run per row (no restarts), as the README's figures were measured.
    "$engram" train "$session" "${learner[@]}" --seed "$seed" --starts 1 --no-unaugmented \
      --out "$dir/$row" >"$dir/$row.train.log" 2>&1
    "$engram" eval --policy "$dir/$row/policy.bundle" --episodes 1000 --seed $((seed + 1000)) \
      --set pipeline.peer_timeout_ms=300000 --json >"$dir/$row/eval.json.tmp" 2>"$dir/$row.eval.log"
    mv "$dir/$row/eval.json.tmp" "$dir/$row/eval.json"
    echo "seed $seed $row: $("$python" -c 'import json,sys; r=json.load(open(sys.argv[1])); print(r["correct"], "of", r["episodes"])' "$dir/$row/eval.json")"
  done
done
"$python" examples/offline-rl/table.py "$out"
