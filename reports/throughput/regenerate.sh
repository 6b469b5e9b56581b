#!/bin/sh
# Measured cost of single paper-scene jobs at the study's numerics (the
# figures of README.md here). Each runs one job on one core, checkpointed:
# an interrupted run resumes where it stopped when the command is run again.
set -e
command -v sqlite3 >/dev/null || { echo "needs the sqlite3 command-line tool (e.g. apt-get install sqlite3) for the CSV rows" >&2; exit 1; }
cd "$(dirname "$0")/../.."
cargo build --release
./target/release/grainsweep run campaigns/slow-20mm.json --db reports/throughput/slow-20mm.sqlite
./target/release/grainsweep run campaigns/paper-one-job.json --db reports/throughput/paper-one-job.sqlite
for db in slow-20mm paper-one-job; do
  sqlite3 -csv -header "reports/throughput/$db.sqlite" \
    "SELECT j.id, j.v0, j.travel, r.steps, r.wall_seconds, r.drag_mean,
            json_extract(r.summary_json, '$.awake_fraction') AS awake_fraction
     FROM jobs j JOIN results r ON r.job_id = j.id" > "reports/throughput/$db.csv"
done
