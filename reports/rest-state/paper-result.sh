#!/bin/sh
# The rows of paper-result.csv: each paper job's result, from the databases
# of the two runs of README.md (default model first, then static).
set -e
echo "model,job_id,drag_mean_N,drag_std_N,roi_z_mean,roi_rho_mean,awake_fraction,neighbor_rebuilds,steps"
for pair in "off:$1" "static:$2"; do
  model=${pair%%:*} db=${pair#*:}
  sqlite3 -csv "file:$db?mode=ro" \
    "SELECT '$model', j.id, r.drag_mean, r.drag_std, r.roi_z_mean, r.roi_rho_mean,
            json_extract(r.summary_json, '\$.awake_fraction'), r.neighbor_rebuilds, r.steps
     FROM jobs j JOIN results r ON r.job_id = j.id"
done
