"""Largest differences between two cell rasters, band by band: prints `hv_mm fcover_pp`
(Hv in millimetres, the largest Fcover difference over the Fcover bands in points).
With --identical: prints `identical` when every band's bits are equal (NaN included),
else `different`."""
import sys

import numpy as np
import rasterio

if "--identical" in sys.argv:
    with rasterio.open(sys.argv[1]) as a, rasterio.open(sys.argv[2]) as b:
        x, y = a.read(), b.read()
    same = x.shape == y.shape and np.array_equal(x.view(np.uint32), y.view(np.uint32))
    print("identical" if same else "different")
    sys.exit(0)
with rasterio.open(sys.argv[1]) as a, rasterio.open(sys.argv[2]) as b:
    x = a.read(masked=True).astype(np.float64)
    y = b.read(masked=True).astype(np.float64)
assert x.shape == y.shape, (x.shape, y.shape)
d = np.abs(x - y)
hv = float(d[0].max()) * 1000 if d[0].count() else float("nan")
fc = max(float(d[i].max()) for i in range(1, x.shape[0], 2))
print(f"{hv:.4f} {fc:.4f}")
