"""Scores the test sites of bench/coverage: every zone's figures against the true number
of mines in it, per environment. Pure Python (no third-party packages).

usage: coverage_eval.py OUT TRAIN TEST SIZE GSD
"""
import json
import math
import os
import sys


def inside(ring, x, y):
    """Even-odd ray cast (zones are simple polygons; a mine on an edge is improbable)."""
    odd = False
    n = len(ring)
    for i in range(n):
        (ax, ay), (bx, by) = ring[i], ring[(i + 1) % n]
        if (ay > y) != (by > y) and x < ax + (y - ay) / (by - ay) * (bx - ax):
            odd = not odd
    return odd


def nb_quantile(r, p, q):
    """Smallest k with P(NegBin(r, p) <= k) >= q, failures before the r-th success."""
    if p >= 1.0:
        return 0
    pmf = p ** r
    cdf = 0.0
    k = 0
    while True:
        cdf += pmf
        if cdf >= q:
            return k
        pmf *= (k + r) / (k + 1) * (1.0 - p)
        k += 1
        if k > 10_000_000:
            return k


def load(path):
    with open(path) as f:
        return json.load(f)


ENV = {
    "North field": "short grass (north)",
    "East meadow": "short grass (east)",
    "Road corridor": "dirt road",
    "Gravel pad": "gravel",
    "Flower patch": "flower patch",
}


def main():
    out, n_train, n_test, size, gsd = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
    rows = {}
    for i in range(1, n_test + 1):
        d = os.path.join(out, "test", str(2000 + i))
        summary = load(os.path.join(d, "report", "summary.json"))
        mines = load(os.path.join(d, "sim", "truth.geojson"))["features"]
        zones = load(os.path.join(d, "sim", "zones.geojson"))["features"]
        figures = {z["id"]: z for z in summary["zones"]}
        for z in zones:
            zid, name = z["properties"]["id"], z["properties"]["name"]
            ring = z["geometry"]["coordinates"][0]
            members = [m for m in mines if inside(ring, *m["geometry"]["coordinates"])]
            truth = len(members)
            f = figures.get(zid)
            if f is None:
                continue
            e = f["estimate"]
            cal = e["calibrated"]
            n = e["n_found"]
            r = rows.setdefault(ENV.get(name, name), dict(zones=0, held=0, total=0.0, truth=0,
                                                          width=0.0, oracle_width=0.0, widths=0,
                                                          bound_held=0, per_area=0.0, per_area_known=0, oracle_held=0))
            r["zones"] += 1
            r["truth"] += truth
            lo, hi = cal["interval_95"]
            r["held"] += lo <= truth <= hi
            r["total"] += cal["expected_total"]
            ub = e["upper_bound"]
            r["bound_held"] += ub is not None and truth <= ub["count"]
            if e["per_area_expected_total"] is not None:
                r["per_area"] += e["per_area_expected_total"]
                r["per_area_known"] += truth
            if members:
                p = sum(m["properties"]["p_detect"] for m in members) / len(members)
                olo = n + nb_quantile(n + 1, p, 0.025)
                ohi = n + nb_quantile(n + 1, p, 0.975)
                r["oracle_held"] += olo <= truth <= ohi
                r["width"] += hi - lo
                r["oracle_width"] += ohi - olo
                r["widths"] += 1
    cal_txt = open(os.path.join(out, "calibrate.txt")).read().splitlines()
    chosen = next((l for l in cal_txt if l.startswith("chosen:")), "chosen: ?")
    print(f"Measured with `bench/coverage --train {n_train} --test {n_test} --size-m {size} --gsd {gsd}`: "
          f"{n_train} training sites (calibrated with `calibrate --field`), {n_test} test sites of {size} m at {gsd} m, "
          f"every test zone's figures against the true number of mines in it. Calibration {chosen.split(':')[1].strip()}.")
    print()
    print("| environment | zones | calibrated 95 % interval holds the count | calibrated total ÷ true total | interval width ÷ oracle's | oracle interval holds | uncalibrated 95 % bound holds | uncalibrated n/D̄ ÷ true |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    tot = dict(zones=0, held=0, total=0.0, truth=0, width=0.0, oracle_width=0.0, bound_held=0, per_area=0.0, per_area_known=0, oracle_held=0, widths=0)
    for env in sorted(rows):
        r = rows[env]
        for k in tot:
            tot[k] += r[k]
        print(row(env, r))
    print(row("**all**", tot))


def row(name, r):
    pct = lambda a, b: f"{100.0 * a / b:.1f} %" if b else "—"
    ratio = lambda a, b: f"{a / b:.3f}" if b else "—"
    return (f"| {name} | {r['zones']} | {pct(r['held'], r['zones'])} | {ratio(r['total'], r['truth'])} | "
            f"{ratio(r['width'], r['oracle_width'])} | {pct(r['oracle_held'], r['widths'])} | {pct(r['bound_held'], r['zones'])} | "
            f"{ratio(r['per_area'], r['per_area_known'])} |")


if __name__ == "__main__":
    main()
