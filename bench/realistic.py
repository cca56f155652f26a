"""A DSM as hard as a real survey's, for bench/run.

    python bench/realistic.py OUT.tif [--size 4000] [--gsd 0.0025] [--seed 1]

Unlike `clearsight simulate` (flat ground with separate vegetation patches), every
pixel here carries something: terrain with relief, continuous vegetation heights from
bare soil to 45 cm meadow with tufts at several scales, 3 mm photogrammetric noise, about
1 % nodata in holes of every size (shadows, water, failed matches) and a ragged nodata
collar along one edge. Written as photogrammetry suites write DSMs: Float32, DEFLATE,
512 × 512 tiles, nodata -9999, EPSG:32636. Deterministic for a seed.
"""

import argparse

import numpy as np
import rasterio
from rasterio.transform import from_origin


def smooth_noise(rng, shape, sigma_px):
    """Unit-variance Gaussian noise smoothed at `sigma_px` (periodic, through the FFT)."""
    white = rng.standard_normal(shape, dtype=np.float32)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    gain = np.exp(-2.0 * (np.pi * sigma_px) ** 2 * (fy**2 + fx**2)).astype(np.float32)
    f = np.fft.irfft2(np.fft.rfft2(white) * gain, s=shape).astype(np.float32)
    return f / f.std()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--size", type=int, default=4000)
    ap.add_argument("--gsd", type=float, default=0.0025)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    n, gsd = a.size, a.gsd
    rng = np.random.default_rng(a.seed)
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) * np.float32(gsd)

    # Terrain: a 2 % slope, swales of a few metres, 310 m above the datum.
    ground = 310.0 + 0.02 * x - 0.012 * y + 0.15 * smooth_noise(rng, (n, n), 1.5 / gsd)
    # Vegetation: meadow density (metres scale) times tufts (centimetres), continuous.
    meadow = np.clip(0.5 + 0.35 * smooth_noise(rng, (n, n), 0.6 / gsd), 0.0, 1.0)
    tufts = np.clip(0.5 + 0.3 * smooth_noise(rng, (n, n), 0.03 / gsd), 0.0, None)
    blades = np.clip(smooth_noise(rng, (n, n), 0.004 / gsd), 0.0, None)
    veg = 0.45 * meadow * tufts * (0.7 + 0.3 * blades)
    dsm = ground + veg + 0.003 * rng.standard_normal((n, n), dtype=np.float32)
    dsm = dsm.astype(np.float32)

    # Holes: about 1 % of pixels, from single pixels to blobs a few decimetres wide.
    blobs = smooth_noise(rng, (n, n), 0.05 / gsd)
    holes = blobs > np.quantile(blobs[:: 7, :: 7], 0.993)
    holes |= rng.random((n, n), dtype=np.float32) < 0.003
    # A ragged collar along the left edge, as where the flight's footprint ends.
    edge = (0.04 + 0.02 * smooth_noise(rng, (n, 1), 0.5 / gsd)) * n
    holes |= np.arange(n)[None, :] < edge
    dsm[holes] = -9999.0

    profile = dict(
        driver="GTiff", width=n, height=n, count=1, dtype="float32", nodata=-9999.0,
        crs="EPSG:32636", transform=from_origin(412000.0, 5598000.0, gsd, gsd),
        tiled=True, blockxsize=512, blockysize=512, compress="deflate",
    )
    with rasterio.open(a.out, "w", **profile) as ds:
        ds.write(dsm, 1)
    print(f"{a.out}: {n}² px, {holes.mean() * 100:.2f} % nodata, veg mean {veg.mean() * 100:.1f} cm")


if __name__ == "__main__":
    main()
