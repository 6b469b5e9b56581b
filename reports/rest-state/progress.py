"""Travel against wall time of two paper jobs run side by side, from the
progress lines `grainsweep run --progress-seconds S` printed for each
(the logs of the commands in README.md): paper-jobs.csv."""
import csv, datetime, re, sys

TOTAL = 2.201e11  # particle-steps of the job to the end of the ROI
TRAVEL_MM = 240.0


def curve(path):
    points = []
    for line in open(path):
        m = re.match(r"(\S+Z) campaign '[^']+': .* ([0-9.e+]+) particle-steps left", line)
        if m:
            t = datetime.datetime.strptime(m.group(1), "%Y-%m-%dT%H:%M:%SZ")
            points.append((t, TRAVEL_MM * (1 - float(m.group(2)) / TOTAL)))
    t0 = points[0][0]
    return [((t - t0).total_seconds() / 60, mm) for t, mm in points]


def at(c, minutes):
    for (t1, m1), (t2, m2) in zip(c, c[1:]):
        if t1 <= minutes <= t2:
            return m1 + (m2 - m1) * (minutes - t1) / (t2 - t1)
    return None


default, static = curve(sys.argv[1]), curve(sys.argv[2])
w = csv.writer(open("reports/rest-state/paper-jobs.csv", "w", newline=""))
w.writerow(["wall_min", "travel_mm_off", "travel_mm_static"])
for minutes in range(5, 600, 5):
    a, b = at(default, minutes), at(static, minutes)
    if a is None and b is None:
        break
    w.writerow([minutes, "" if a is None else f"{a:.1f}", "" if b is None else f"{b:.1f}"])
