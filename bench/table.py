"""Medians of bench/run's measurements, the targets' ratios and PASS/FAIL, as Markdown.

usage: table.py RESULTS.tsv "HV_MM FC_PP" "HV_MM FC_PP" LOAD REPS SAME_BITS OUT "HV_MM FC_PP"

The last three: `identical` when strips of 3 cells gave the default's bits on the
realistic DSM, the folder holding each case's stderr (`CASE.err`, where `--timings`
writes its stage table), and fast vs exact on the realistic DSM.
"""
import os
import re
import datetime
import platform
import statistics
import subprocess
import sys
from collections import defaultdict

res, acc_fast, acc_peer, load, reps, same_bits, out_dir, acc_real = sys.argv[1:9]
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
    """A table row; `ok` None for a figure without a target."""
    verdict = "—" if ok is None else "PASS" if ok else "FAIL"
    checks.append(f"| {name} | {fmt.format(value)} | {verdict} |")


r = wall("peer4k") / wall("cs4k")
check("numpy/scipy peer ÷ clearsight, 4000² (≥ 15×)", r, r >= 15)
r = wall("cs4k") / wall("floor4k")
check("clearsight ÷ GDAL read floor, 4000² (≤ 3×)", r, r <= 3)
r = wall("cs4k_sigma100") / wall("cs4k")
check("σ = 100 px ÷ σ = 50 px (≤ 1.2×)", r, r <= 1.2)
r = wall("cs8k") / wall("cs4k")
check("8000² ÷ 4000² (3.5×–4.5×)", r, 3.5 <= r <= 4.5)
if "cs_start" in med:
    # The same growth without what every run pays whatever its size (a 400² run).
    s = wall("cs_start")
    r = (wall("cs8k") - s) / (wall("cs4k") - s)
    check("8000² ÷ 4000², each less a 400² run (3.5×–4.5×)", r, 3.5 <= r <= 4.5)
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

# DSMs like a real survey's.
PX_4K, PX_1HA = 4000 * 4000, 40000 * 40000


def stages(case):
    """Stage -> (thread seconds, ns/px) from the case's last --timings table."""
    path = os.path.join(out_dir, case + ".err")
    found = {}
    if os.path.exists(path):
        for line in open(path):
            m = re.match(r"^([a-z][a-z ]*?)\s+([0-9.]+)\s+([0-9.]+)$", line.strip())
            if m and m.group(1) != "stage":
                found[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return found


if "rcs4k" in med:
    r = wall("rcs4k") / wall("rfloor4k")
    check("realistic 4000²: clearsight ÷ parallel read floor (≤ 1.3×)", r, r <= 1.3)
    if "cs_start" in med and "floor_start" in med:
        # Informative: the same ratio without each program's fixed start (a 400² run).
        r = (wall("rcs4k") - wall("cs_start")) / (wall("rfloor4k") - wall("floor_start"))
        check("realistic 4000², each less a 400² run: clearsight ÷ parallel read floor", r, None)
    st = stages("rcs4k")
    if "decode" in st:
        beyond = (cpu("rcs4k") - st["decode"][0]) * 1e9 / PX_4K
        check("realistic 4000²: CPU beyond decoding, ns/px (≤ 25)", beyond, beyond <= 25, "{:.1f}")
    hv, fc = map(float, acc_real.split())
    check("realistic 4000², fast vs exact: max Hv difference, mm (≤ 1)", hv, hv <= 1, "{:.4f}")
    check("realistic 4000², fast vs exact: max Fcover difference, points (≤ 0.2)", fc, fc <= 0.2, "{:.4f}")
    check("realistic 4000², strips of 3 cells give the default's bits", 1.0,
          same_bits == "identical", "{:.0f}" if same_bits == "identical" else "0")
if "rcs1ha" in med:
    check("1 ha at 0.25 cm (40000², realistic), wall s (≤ 60)", wall("rcs1ha"), wall("rcs1ha") <= 60)
    check("1 ha at 0.25 cm, peak RSS MB (≤ 256)", rss("rcs1ha"), rss("rcs1ha") <= 256, "{:.0f}")
    r = wall("rcs1ha") / (10 * wall("rfloor_tiles"))
    check("1 ha ÷ its parallel read floor (ten tiles decoded ten times)", r, None)

stage_lines = []
for case, px, label in [("rcs4k", PX_4K, "realistic 4000²"), ("rcs1ha", PX_1HA, "1 ha, 40000²")]:
    st = stages(case)
    if st:
        if not stage_lines:
            stage_lines = ["| stage | " + " | ".join(st) + " |", "|---|" + "---:|" * len(st)]
        stage_lines.append(f"| {label}, ns/px (thread time) | " + " | ".join(f"{v[1]:.1f}" for v in st.values()) + " |")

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
    "Thread time per stage (`clearsight detectability --timings`, summed over threads, "
    "per DSM pixel); the hash runs beside the others on a thread of its own:",
    "",
    *stage_lines,
    "",
    f"The numpy/scipy peer (`bench/peer.py`) differs from clearsight's exact path by "
    f"{ph} mm in Hv and {pf} points in Fcover at most.",
]
print("\n".join(out))
