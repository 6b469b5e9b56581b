#!/bin/sh
# Measured cost of single paper-scene jobs at the study's numerics, and who
# is awake along the travel (the figures of README.md here). Each campaign
# is one job, which takes the machine's idle cores (campaign/cores.rs),
# checkpointed: an interrupted run resumes where it stopped when the
# command is run again.
set -e
command -v sqlite3 >/dev/null || { echo "needs the sqlite3 command-line tool (e.g. apt-get install sqlite3) for the CSV rows" >&2; exit 1; }
command -v python3 >/dev/null || { echo "needs python3 for the census CSV" >&2; exit 1; }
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
# Who is awake over the first 30 mm (the active-set part of bench; the other
# rows of bench are cut to a few steps).
./target/release/grainsweep bench --repeats 1 --compare-mm 0.1 --paper-travel-mm 30 \
  --segment-mm 5 --paper-steps 10 --paper-driven-steps 10 --driven-steps 10 --json \
  > reports/throughput/awake-census.json
python3 - <<'PY'
import csv, json
d = json.load(open("reports/throughput/awake-census.json"))
with open("reports/throughput/awake-census.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["travel_from_mm", "travel_to_mm", "awake_percent", "wall_seconds",
                "sliding_at_end", "held_spinning_at_end", "held_rim_speed_median_m_s",
                "held_still_at_end", "reach_behind_mm", "reach_ahead_mm"])
    for s in d["active_set"]["segments"]:
        c = s["awake_at_end"]
        w.writerow([f"{s['travel'][0]*1e3:.2f}", f"{s['travel'][1]*1e3:.2f}",
                    f"{100*s['awake_fraction']:.2f}", f"{s['wall_seconds']:.1f}",
                    c["sliding"], c["held_spinning"], f"{c['held_rim_speed_median']:.2e}",
                    c["held_still"], f"{c['reach'][0]*1e3:.1f}", f"{c['reach'][1]*1e3:.1f}"])
PY
rm reports/throughput/awake-census.json
