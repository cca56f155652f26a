"""Medians of bench/run's measurements, the targets' ratios and PASS/FAIL, as Markdown.

usage: table.py RESULTS.tsv "HV_MM FC_PP" "HV_MM FC_PP" LOAD REPS
"""
import datetime
import platform
import statistics
import subprocess
import sys
from collections import defaultdict

res, acc_fast, acc_peer, load, reps = sys.argv[1:6]
runs = defaultdict(list)
for line in open(res):
    case, wall, user, sys_, rss = line.split()
    runs[case].append((float(wall), float(user) + float(sys_), int(rss) / 1024))
med = {c: tuple(statistics.median(r[i] for r in v) for i in range(3)) for c, v in runs.items()}
wall = lambda c: med[c][0]
cpu = lambda c: med[c][1]
rss = lambda c: med[c][2]

lines = ["| case | wall s | CPU s | CPU/wall | peak RSS MB |", "|---|---:|---:|---:|---:|"]
for c, (w, u, m) in med.items():
    lines.append(f"| {c} | {w:.2f} | {u:.2f} | {u / w:.2f} | {m:.0f} |")

checks = []


def check(name, value, ok, fmt="{:.2f}"):
    checks.append(f"| {name} | {fmt.format(value)} | {'PASS' if ok else 'FAIL'} |")


r = wall("peer4k") / wall("cs4k")
check("numpy/scipy peer ÷ clearsight, 4000² (≥ 15×)", r, r >= 15)
r = wall("cs4k") / wall("floor4k")
check("clearsight ÷ GDAL read floor, 4000² (≤ 3×)", r, r <= 3)
r = wall("cs4k_sigma100") / wall("cs4k")
check("σ = 100 px ÷ σ = 50 px (≤ 1.2×)", r, r <= 1.2)
r = wall("cs8k") / wall("cs4k")
check("8000² ÷ 4000² (3.5×–4.5×)", r, 3.5 <= r <= 4.5)
if "cs16k" in med:
    check("peak RSS 16000², MB (≤ 256)", rss("cs16k"), rss("cs16k") <= 256, "{:.0f}")
    r = rss("cs16k") / rss("cs4k")
    check("peak RSS 16000² ÷ 4000² (≤ 1.5×)", r, r <= 1.5)
for c in ["cs8k", "cs16k"]:
    if c in med:
        r = cpu(c) / wall(c)
        check(f"CPU/wall {c} (≥ 1.6)", r, r >= 1.6)
hv, fc = map(float, acc_fast.split())
check("fast vs exact: max Hv difference, mm (≤ 1)", hv, hv <= 1, "{:.4f}")
check("fast vs exact: max Fcover difference, points (≤ 0.2)", fc, fc <= 0.2, "{:.4f}")
r = wall("cs4k_4heights") / wall("cs4k")
check("4 heights ÷ 1 height (≤ 1.25×)", r, r <= 1.25)
check("report, 100 000 detections, 10 000 zones and truth, s (≤ 5)", wall("report100k"),
      wall("report100k") <= 5)
r = wall("report100k") / wall("report25k")
check("report 4× the inputs ÷ 1× (n log n: ≤ 5×)", r, r <= 5)

cpu_name = "unknown CPU"
try:
    for l in open("/proc/cpuinfo"):
        if l.startswith("model name"):
            cpu_name = l.split(":", 1)[1].strip()
            break
except OSError:
    pass
cores = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
ph, pf = acc_peer.split()
out = [
    f"Measured {datetime.date.today()} on {platform.node()} ({cpu_name}, {cores} cores), "
    f"{reps} alternating runs per case, medians; load average after the runs: {load}. "
    f"Rerun with `bench/run`.",
    "",
    *lines,
    "",
    "| target | measured | |",
    "|---|---:|---|",
    *checks,
    "",
    f"The numpy/scipy peer (`bench/peer.py`) differs from clearsight's exact path by "
    f"{ph} mm in Hv and {pf} points in Fcover at most.",
]
print("\n".join(out))
