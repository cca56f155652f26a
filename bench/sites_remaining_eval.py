"""Scores bench/sites_remaining: every test zone's interval of the number remaining
against the reference items in it that the detector did not find, per environment, for
the team's calibration, the default (Table 1) one and the map as it is. Pure Python.

usage: sites_remaining_eval.py OUT TRAIN TEST SIZE GSD MODE [pooled]
(with `pooled`, each site's `pooled/` report, from --pooled, is scored too)
"""
import os
import sys

from coverage_eval import inside, load


LABELS = {"field": "team's calibration", "pooled": "team's, density pooled", "table1": "Table 1 default", "map": "map as is"}


def main():
    out, n_train, n_test, size, gsd, mode = sys.argv[1:7]
    n_train, n_test = int(n_train), int(n_test)
    pooled = sys.argv[7:8] == ["pooled"]
    HOWS = ["field"] + (["pooled"] if pooled else []) + ["table1", "map"]
    rows = {}
    for s in range(41 + n_train, 41 + n_train + n_test):
        d = os.path.join(out, "sites", str(s))
        zones = load(os.path.join(d, "sim", "zones.geojson"))["features"]
        for how in HOWS:
            summary = load(os.path.join(d, how, "summary.json"))
            truth = load(os.path.join(d, how, "truth.geojson"))["features"]
            missed = [t for t in truth if t["properties"]["status"] == "used" and not t["properties"]["found"]]
            # Truth features are written in WGS84; the zones' sim file is in the site's
            # CRS, so the zones are taken from the report's zones.geojson (WGS84 too).
            rep_zones = {z["properties"]["id"]: z for z in load(os.path.join(d, how, "zones.geojson"))["features"]}
            figures = {z["id"]: z for z in summary["zones"]}
            for z in zones:
                zid, name = z["properties"]["id"], z["properties"]["name"]
                f, g = figures.get(zid), rep_zones.get(zid)
                if f is None or g is None:
                    continue
                ring = g["geometry"]["coordinates"][0][0]
                left = sum(1 for t in missed if inside(ring, *t["geometry"]["coordinates"]))
                r = f["estimate"]["remaining"]
                for key in (name, "**all zones**") + (("**nothing found**",) if f["estimate"]["n_found"] == 0 else ()):
                    row = rows.setdefault(key, {h: dict(zones=0, held=0, below=0, expected=0.0, truth=0) for h in HOWS})[how]
                    row["zones"] += 1
                    row["truth"] += left
                    if r["interval_95"] is None:
                        row["held"] += 1
                        continue
                    lo, hi = r["interval_95"]
                    row["held"] += lo <= left <= hi
                    row["below"] += left > hi
                    row["expected"] += r["expected"]
    print(f"`bench/sites_remaining --train {n_train} --test {n_test} --size-m {size} --gsd {gsd}"
          f"{' --departure' if mode == 'departure' else ''}{' --pooled' if pooled else ''}`: the simulator's "
          f"{'--field-departure mode' if mode == 'departure' else 'default mode (false positives, its own field recall)'}; "
          f"{n_test} test sites of {size} m at {gsd} m; each zone's 95 % interval of the number remaining "
          "against its reference items the detector did not find (truth above the interval in brackets).")
    if pooled:
        opts = open(os.path.join(out, "pooled-options.txt")).read().strip()
        print(f"With `--pooled`, the density pooled over the test sites' zones by `clearsight programme` (`{opts}`).")
    print()
    print("| zones | n | " + " | ".join(f"{LABELS[h]}: holds | expected ÷ true" for h in HOWS) + " |")
    print("|---|---:|" + "---:|---:|" * len(HOWS))
    order = sorted(k for k in rows if not k.startswith("**")) + [k for k in ("**nothing found**", "**all zones**") if k in rows]
    for k in order:
        cells = []
        for h in HOWS:
            r = rows[k][h]
            held = f"{100.0 * r['held'] / r['zones']:.1f} % ({r['below']})" if r["zones"] else "—"
            ratio = f"{r['expected'] / r['truth']:.2f}" if r["truth"] else "—"
            cells += [held, ratio]
        print(f"| {k} | {rows[k]['field']['zones']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
