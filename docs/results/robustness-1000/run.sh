#!/bin/bash
# Issue 29's matrix: `eval robustness --trials 1000`, one invocation per cell (controller x
# condition x push kind), resumable across sessions: a cell whose CSV is in this folder is
# skipped. Run from the repository root, on a machine with nothing else timed on it (the trials
# are deterministic per seed, so `nice` does not change a figure, only how long it takes):
#
#   cargo build --release -p eval && cp target/release/eval /tmp/eval-matrix
#   nohup docs/results/robustness-1000/run.sh > /tmp/matrix.log 2>&1 &
#
# About 5 to 12 minutes a cell on 2 cores (the learned policies fall early and are quicker);
# 72 cells. Commit the CSVs as they come: a session's disk is not kept.
set -u
cd "$(dirname "$0")/../../.."
RESULTS=docs/results/robustness-1000
EVAL=${EVAL:-/tmp/eval-matrix}
# Controllers outermost, in the order CONTROLLERS names them (the learned policies first by
# default: their cells do not go stale while the model-based controller is still being tuned).
for ctrl in ${CONTROLLERS:-learned learned-no-est mpc}; do
  for cond in hard ideal latency-5ms friction-low payload sensors; do
    for push in paper handle turning double; do
      cell=$ctrl-$cond-$push
      [ -f "$RESULTS/$cell.csv" ] && continue
      out=/tmp/robustness-1000/$cell
      mkdir -p "$out"
      echo "$(date -u +%FT%TZ) start $cell"
      if nice -n 19 "$EVAL" robustness --trials 1000 --controllers "$ctrl" --conditions "$cond" \
          --pushes "$push" --output "$out" > "$out/stdout.log" 2> "$out/stderr.log"; then
        cp "$out/robustness.csv" "$RESULTS/$cell.csv"
        grep '^robustness ' "$out/stdout.log"
      else
        echo "FAILED $cell (see $out/stderr.log)"
      fi
    done
  done
done
echo "$(date -u +%FT%TZ) done"
