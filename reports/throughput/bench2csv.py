"""`grainsweep bench --json` on stdin as CSV rows (bench-*.csv) for the
build named by the first argument; the peer's figures as rows too."""
import json, sys

build = sys.argv[1]
d = json.load(sys.stdin)
if len(sys.argv) < 3 or sys.argv[2] != "--no-header":
    print("build,row,law,grains,threads,steps,p_steps_per_s_median,range_low,range_high,"
          "ns_predict,ns_neighbors,ns_forces,ns_kick,ns_observe")
for r in d["throughput"]:
    s = r["stage_ns_per_particle_step"]
    lo, hi = r["particle_steps_per_second_range"]
    print(build, r["scene"], r["law"], r["grains"], r["threads"], r["steps"],
          f"{r['particle_steps_per_second']:.3e}", f"{lo:.3e}", f"{hi:.3e}",
          *(f"{s[k]:.2f}" for k in ["predict", "neighbors", "forces", "kick", "observe"]), sep=",")
p = d.get("peer")
if p:
    for threads, key in [(1, "one_rank"), (2, "two_ranks")]:
        print(build, "lammps", "hooke", "", threads, p["steps"], f"{p[key]:.3e}", "", "", "", "", "", "", "", sep=",")
