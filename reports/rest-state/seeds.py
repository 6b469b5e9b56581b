"""Paired seeds of campaigns/rest-state-seeds.json from its database:
the default model against plate_torque = static, per velocity (seeds.csv
and the table of README.md)."""
import csv, json, math, sqlite3, sys

db = sys.argv[1] if len(sys.argv) > 1 else "rest-state.sqlite"
con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
rows = con.execute(
    """SELECT j.config_json, j.v0, j.seed, r.drag_mean, r.roi_z_mean, r.roi_rho_mean,
              json_extract(r.summary_json, '$.awake_fraction'), r.wall_seconds
       FROM campaign_jobs c JOIN jobs j ON j.id = c.job_id JOIN results r ON r.job_id = j.id
       JOIN campaigns k ON k.id = c.campaign_id WHERE k.name = 'rest-state-seeds'"""
).fetchall()
runs = {}
for config, v0, seed, drag, z, rho, awake, wall in rows:
    torque = json.loads(config).get("model", {}).get("plate_torque", "off")
    runs[(v0, seed, torque)] = dict(drag=drag, z=z, rho=rho, awake=awake, wall=wall)


def stats(xs):
    n = len(xs)
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else float("nan")
    return m, sd, sd / math.sqrt(n)


out = csv.writer(open("reports/rest-state/seeds.csv", "w", newline=""))
out.writerow(["v0_mm_s", "seed", "drag_off_N", "drag_static_N", "roi_z_off", "roi_z_static",
              "roi_rho_off", "roi_rho_static", "awake_off", "awake_static", "wall_off_s", "wall_static_s"])
for v0 in sorted({k[0] for k in runs}):
    seeds = sorted(s for (v, s, t) in runs if v == v0 and t == "off" and (v, s, "static") in runs)
    for s in seeds:
        a, b = runs[(v0, s, "off")], runs[(v0, s, "static")]
        out.writerow([f"{v0 * 1e3:g}", s, a["drag"], b["drag"], a["z"], b["z"], a["rho"], b["rho"],
                      a["awake"], b["awake"], a["wall"], b["wall"]])
    print(f"V0 = {v0 * 1e3:g} mm/s, {len(seeds)} paired seeds")
    if len(seeds) < 2:
        continue
    for key, unit in [("drag", "N"), ("z", ""), ("rho", ""), ("awake", ""), ("wall", "s")]:
        off = [runs[(v0, s, "off")][key] for s in seeds]
        st = [runs[(v0, s, "static")][key] for s in seeds]
        d = [y - x for x, y in zip(off, st)]
        mo, so, eo = stats(off)
        ms, ss, es = stats(st)
        md, sdd, ed = stats(d)
        higher = sum(1 for x in d if x > 0)
        print(f"  {key:6s} off {mo:.4g} ± {eo:.2g} (sd {so:.2g})  static {ms:.4g} ± {es:.2g} (sd {ss:.2g})"
              f"  paired diff {md:+.3g} ± {ed:.2g} {unit} ({md / ed if ed else float('nan'):+.1f} SE; higher in {higher} of {len(d)})")
