#!/usr/bin/env python3
"""Interrupt stress test: SIGINT or SIGTERM at seeded random moments of clearsight's
writing commands, under a CPU load, and after each: the exit status is 130 or 143 (or
0 when the run finished first), no temporary file is left, and the earlier outputs are
byte-identical to what they were.

    bench/interrupts.py [--runs 200] [--seed 1] [--binary target/release/clearsight]

Not a test of the suite (it depends on timing by design); a script to rerun. Prints one
line per failure and a table of outcomes per command; exits 1 on any failure.
"""

import argparse
import hashlib
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def digests(folder: Path) -> dict:
    """SHA-256 of every output under `folder` (a batch's own records in .batch/, its logs
    and status, are not outputs)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and ".batch" not in p.relative_to(folder).parts:
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def catches(pid: int, sig: int) -> bool:
    """Whether the process has a handler for `sig` (its SigCgt mask in /proc)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    except OSError:
        pass
    return False


def load(n: int) -> list:
    """n busy processes (a CPU load like a shared machine's)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--binary", default="target/release/clearsight")
    ap.add_argument("--load", type=int, default=2, help="busy processes beside the runs")
    a = ap.parse_args()
    cs = str(Path(a.binary).resolve())
    # Fixed times: a run that finishes just before its signal rewrites the same bytes.
    os.environ["SOURCE_DATE_EPOCH"] = "1700000000"
    rng = random.Random(a.seed)
    work = Path(tempfile.mkdtemp(prefix="clearsight-interrupts-"))
    site = work / "site"
    subprocess.run([cs, "-q", "simulate", "--seed", "3", "--size-m", "12", "--gsd", "0.01",
                    "--imagery", "-o", str(site)], check=True)
    f = lambda n: str(site / n)
    commands = {
        "simulate": (work / "sim", lambda o: [cs, "-q", "--force", "simulate", "--seed", "4",
                                              "--size-m", "12", "--gsd", "0.01", "--imagery",
                                              "-o", str(o)]),
        "detectability": (work / "det", lambda o: [cs, "-q", "--force", "detectability",
                                                   f("dsm.tif"), "--vegetation-height",
                                                   str(o / "veg.tif"), "-o", str(o / "d.tif")]),
        "report": (work / "rep", lambda o: [cs, "-q", "--force", "report", "--dsm", f("dsm.tif"),
                                            "--yolo", f("tiles/labels"), "--images",
                                            f("tiles/images"), "--ortho", f("ortho.tif"),
                                            "--zones", f("zones.geojson"), "--truth",
                                            f("truth.geojson"), "--bagit", "-o", str(o)]),
        # Two sites; the batch's records are removed before each run (see `fresh`) so
        # that every run reports its sites again rather than skipping them.
        "batch": (work / "batch", lambda o: [cs, "-q", "--force", "batch", str(work / "sites.csv"),
                                             "--jobs", "2", "-o", str(o)]),
        "programme": (work / "prog", lambda o: [cs, "-q", "--force", "programme",
                                                str(work / "batch"), "-o", str(o)]),
        "forecast": (work / "fc", lambda o: [cs, "-q", "--force", "forecast", f("dsm.tif"),
                                             "--growth", "0.3cm/day", "--days", "7,14,30",
                                             "--cut-to", "3cm", "--zones", f("zones.geojson"),
                                             "-o", str(o)]),
    }
    (work / "sites.csv").write_text(
        "name,dsm,detections,zones,truth\n"
        "a,site/dsm.tif,site/detections.geojson,site/zones.geojson,site/truth.geojson\n"
        "b,site/dsm.tif,site/detections.geojson,,site/truth.geojson\n")

    def fresh(name: str, out: Path) -> None:
        if name == "batch":
            for r in (out / ".batch" / "sites").glob("*.json"):
                r.unlink()

    # Earlier outputs, and how long each command takes when left alone.
    full = {}
    for name, (out, cmd) in commands.items():
        out.mkdir(parents=True, exist_ok=True)
        fresh(name, out)
        t = time.monotonic()
        subprocess.run(cmd(out), check=True)
        full[name] = time.monotonic() - t
    before = {name: digests(out) for name, (out, _) in commands.items()}
    busy = load(a.load)
    failures = []
    table = {name: {"130": 0, "143": 0, "finished": 0, "early": 0, "other": 0} for name in commands}
    try:
        for i in range(a.runs):
            name = rng.choice(sorted(commands))
            out, cmd = commands[name]
            sig = rng.choice([signal.SIGINT, signal.SIGTERM])
            delay = rng.uniform(0.0, 1.1 * full[name])
            fresh(name, out)
            p = subprocess.Popen(cmd(out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            time.sleep(delay)
            # Before main() installs its handler (the dynamic loader is still mapping
            # GDAL's libraries) the signal's default action ends the process: nothing
            # has been opened or written yet. Counted apart; the file checks still apply.
            early = p.poll() is None and not catches(p.pid, sig)
            p.send_signal(sig)
            _, err = p.communicate()
            code = p.returncode
            leftovers = [str(x) for x in out.rglob("*partial*")]
            now = digests(out)
            if code == 0:
                table[name]["finished"] += 1
                before[name] = now  # a finished run may replace the outputs (same bytes)
            elif code == 128 + sig:
                table[name][str(code)] += 1
            elif early and code == -sig:
                table[name]["early"] += 1
            else:
                table[name]["other"] += 1
                failures.append(f"run {i}: {name} {sig.name} at {delay:.2f} s: exit {code}: "
                                f"{err.decode(errors='replace').strip()[-300:]}")
            if leftovers:
                failures.append(f"run {i}: {name}: temporary files left: {leftovers}")
            if code != 0 and now != before[name]:
                changed = sorted(k for k in set(now) | set(before[name])
                                 if now.get(k) != before[name].get(k))
                failures.append(f"run {i}: {name} {sig.name} at {delay:.2f} s: outputs changed: {changed}")
    finally:
        for b in busy:
            b.kill()
    print(f"{a.runs} interrupts (seed {a.seed}, {a.load} busy processes), uninterrupted run times: "
          + ", ".join(f"{k} {v:.1f} s" for k, v in full.items()))
    print("| command | exit 130 (SIGINT) | exit 143 (SIGTERM) | finished first | before main (killed, nothing written) | other |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, t in table.items():
        print(f"| {name} | {t['130']} | {t['143']} | {t['finished']} | {t['early']} | {t['other']} |")
    for fl in failures:
        print("FAIL", fl)
    print("all interrupts clean" if not failures else f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
