"""Largest differences between two cell rasters, band by band: prints `hv_mm fcover_pp`
(Hv in millimetres, the largest Fcover difference over the Fcover bands in points)."""
import sys

import numpy as np
import rasterio

with rasterio.open(sys.argv[1]) as a, rasterio.open(sys.argv[2]) as b:
    x = a.read(masked=True).astype(np.float64)
    y = b.read(masked=True).astype(np.float64)
assert x.shape == y.shape, (x.shape, y.shape)
d = np.abs(x - y)
hv = float(d[0].max()) * 1000 if d[0].count() else float("nan")
fc = max(float(d[i].max()) for i in range(1, x.shape[0], 2))
print(f"{hv:.4f} {fc:.4f}")
