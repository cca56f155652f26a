"""Deterministic reporter inputs at scale: N detections (Points), zone polygons on a grid
and truth items over a square site, GeoJSON in EPSG:32636 with a legacy `crs` member.

usage: gen_report.py OUT_DIR X0 Y0 SIDE_M N_DET N_ZONES N_TRUTH
"""
import json
import math
import os
import sys

import numpy as np

out, x0, y0, side = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
n_det, n_zones, n_truth = map(int, sys.argv[5:8])
rng = np.random.default_rng(4)
crs = {"type": "name", "properties": {"name": "EPSG:32636"}}
classes = ["PFM-1", "PMA-3", "PMN-2", "PMA-2"]
os.makedirs(out, exist_ok=True)


def write(name, feats):
    with open(os.path.join(out, name), "w") as f:
        json.dump({"type": "FeatureCollection", "crs": crs, "features": feats}, f)


def point(x, y, props):
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Point", "coordinates": [round(x, 3), round(y, 3)]}}


# x0, y0: top-left corner; the site spans x0..x0+side, y0-side..y0.
xs, ys = x0 + rng.random(n_det) * side, y0 - rng.random(n_det) * side
write("detections.geojson", [
    point(x, y, {"id": f"D{i}", "class": classes[i % 4], "score": round(0.3 + 0.7 * s, 3)})
    for i, (x, y, s) in enumerate(zip(xs, ys, rng.random(n_det)))])

k = int(math.sqrt(n_zones))
step = side / k
zones = []
for r in range(k):
    for c in range(k):
        ax, ay = x0 + c * step, y0 - r * step
        ring = [[ax, ay], [ax + step, ay], [ax + step, ay - step], [ax, ay - step], [ax, ay]]
        zones.append({"type": "Feature", "properties": {"id": f"Z{r}-{c}", "name": f"Zone {r}-{c}"},
                      "geometry": {"type": "Polygon", "coordinates": [ring]}})
write("zones.geojson", zones)

# Truth: half of them at a detection (found), half elsewhere.
truth = []
for i in range(n_truth):
    if i % 2 == 0:
        j = int(rng.integers(n_det))
        x, y = xs[j] + rng.normal(0, 0.05), ys[j] + rng.normal(0, 0.05)
    else:
        x, y = x0 + rng.random() * side, y0 - rng.random() * side
    truth.append(point(x, y, {"id": f"T{i}", "class": classes[i % 4]}))
write("truth.geojson", truth)
