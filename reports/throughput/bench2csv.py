"""`grainsweep bench --json` on stdin as CSV rows (bench-*.csv) for the
build named by the first argument; the peer's figures as rows too. Where
the run measured how far apart the cores were (before and after the
figures), each row ends with those four figures."""
import json, sys

build = sys.argv[1]
d = json.load(sys.stdin)
cores = d.get("cores")
def core_figures(when):
    c = (cores or {}).get(when) or {}
    return [f"{c['round_trip_ns']:.0f}", f"{c['handoff_us']:.1f}"] if c else ["", ""]
tail = core_figures("before") + core_figures("after") if cores else []
if len(sys.argv) < 3 or sys.argv[2] != "--no-header":
    print("build,row,law,grains,threads,steps,p_steps_per_s_median,range_low,range_high,"
          "ns_predict,ns_neighbors,ns_forces,ns_kick,ns_observe"
          + (",round_trip_ns_before,handoff_us_before,round_trip_ns_after,handoff_us_after" if cores else ""))
for r in d["throughput"]:
    s = r["stage_ns_per_particle_step"]
    lo, hi = r["particle_steps_per_second_range"]
    print(build, r["scene"], r["law"], r["grains"], r["threads"], r["steps"],
          f"{r['particle_steps_per_second']:.3e}", f"{lo:.3e}", f"{hi:.3e}",
          *(f"{s[k]:.2f}" for k in ["predict", "neighbors", "forces", "kick", "observe"]), *tail, sep=",")
p = d.get("peer")
if p:
    for threads, key in [(1, "one_rank"), (2, "two_ranks")]:
        print(build, "lammps", "hooke", "", threads, p["steps"], f"{p[key]:.3e}", "", "", "", "", "", "", "", *tail, sep=",")
