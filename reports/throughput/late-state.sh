#!/bin/sh
# The engine on a paper job's state at 108 mm of travel, where the intruder
# has packed the grains ahead of it (5144 of 16 343 listed pairs touch; at
# the start of the travel the network has 633 contacts): each build given
# runs STEPS steps from the job's newest checkpoint, in turn, ROUNDS times,
# on THREADS threads, and prints the wall time and the stage times per step.
#
#   sh reports/throughput/late-state.sh DB STEPS THREADS ROUNDS BUILD...
#
# DB holds the job of campaigns/paper-one-job.json with a checkpoint: run
# `grainsweep run campaigns/paper-one-job.json --db DB` and stop it with
# Ctrl-C once it is past the travel wanted (about 25 min for 108 mm on two
# cores); a row's build is named with the step of the checkpoint it ran
# from (BUILD@STEP), the rows without a step are from step 12 546 000
# (108.4 mm). `sim --resume` only reads DB.
set -e
db=$1 steps=$2 threads=$3 rounds=$4
shift 4
job=180dd05fd5b2489d
for r in $(seq "$rounds"); do
  for build in "$@"; do
    "$build" sim --job $job --db "$db" --resume --steps "$steps" --threads "$threads" --json 2>/dev/null |
      python3 -c "
import json, sys
d = json.load(sys.stdin); s = d['stage_seconds']; n = $steps
print('$build', $threads, $r, f\"{d['wall_seconds'] / n * 1e6:.1f}\",
      *(f'{s[k] / n * 1e6:.1f}' for k in ['predict', 'neighbors', 'forces', 'kick', 'observe']), sep=',')"
  done
done
