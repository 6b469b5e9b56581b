#!/bin/sh
# Regenerates reports/accuracy/ from the repository's root: runs (or
# resumes) the two study campaigns, measures the stability map into the
# same database, and writes both reports from the database alone.
set -e
gs="cargo run --release --"
$gs run campaigns/accuracy-hold.json --db accuracy.sqlite --jobs 2
$gs run campaigns/accuracy-reset.json --db accuracy.sqlite --jobs 2
$gs stability --db accuracy.sqlite --stiffness-scale 1,0.1,0.01
$gs report --db accuracy.sqlite --campaign accuracy-hold --out reports/accuracy/hold
$gs report --db accuracy.sqlite --campaign accuracy-reset --out reports/accuracy/reset
