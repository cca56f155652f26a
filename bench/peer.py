"""The numpy/scipy route to the same cell raster, as a competent user would write it.

rasterio reads the whole DSM; the high-pass is a normalized convolution with
scipy.ndimage.gaussian_filter (reflect borders, truncate=4, as clearsight's exact path);
Hv and Fcover come from a reshape into cells (vectorised). Writes a GeoTIFF with the same
bands as `clearsight detectability` (hv_m, fcover_pct, detectability per height).

usage: peer.py DSM OUT.tif --sigma-m 0.125 --cell-m 0.5 --height-m 0.04 [--height-m ...]
"""
import argparse

import numpy as np
import rasterio
from scipy.ndimage import gaussian_filter

K, X0 = -0.132379, 35.80863


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dsm")
    ap.add_argument("out")
    ap.add_argument("--sigma-m", type=float, default=0.125)
    ap.add_argument("--cell-m", type=float, default=0.5)
    ap.add_argument("--quantile", type=float, default=0.99)
    ap.add_argument("--min-valid", type=float, default=0.5)
    ap.add_argument("--height-m", type=float, action="append")
    a = ap.parse_args()
    with rasterio.open(a.dsm) as src:
        dsm = src.read(1, masked=True)
        profile, transform = src.profile, src.transform
    pixel = transform.a
    valid = ~np.ma.getmaskarray(dsm)
    dsm = dsm.filled(0).astype(np.float64)
    sigma = a.sigma_m / pixel
    num = gaussian_filter(dsm * valid, sigma, mode="reflect", truncate=4.0)
    den = gaussian_filter(valid.astype(np.float64), sigma, mode="reflect", truncate=4.0)
    veg = np.where(valid, dsm - num / np.where(den > 0, den, 1), np.nan)
    del num, den, dsm

    b = int(round(a.cell_m / pixel))
    h, w = veg.shape
    ch, cw = -(-h // b), -(-w // b)
    padded = np.full((ch * b, cw * b), np.nan)
    padded[:h, :w] = veg
    blocks = padded.reshape(ch, b, cw, b).swapaxes(1, 2).reshape(ch, cw, b * b)
    n_valid = np.count_nonzero(~np.isnan(blocks), axis=2)
    ok = n_valid >= max(1, int(np.ceil(a.min_valid * b * b)))
    if n_valid.min() == b * b:
        hv = np.quantile(blocks, a.quantile, axis=2)
    else:
        hv = np.nanquantile(blocks, a.quantile, axis=2)
    bands = [np.where(ok, hv, np.nan)]
    for ho in a.height_m or [0.02, 0.04, 0.06, 0.08]:
        cover = 100.0 * np.count_nonzero(blocks > ho, axis=2) / np.maximum(n_valid, 1)
        cover = np.where(ok, cover, np.nan)
        bands += [cover, 1 - 1 / (1 + np.exp(K * (cover - X0)))]

    profile.update(width=cw, height=ch, count=len(bands), dtype="float32", nodata=-9999,
                   transform=transform * transform.scale(b, b), tiled=True,
                   blockxsize=256, blockysize=256, compress="deflate")
    with rasterio.open(a.out, "w", **profile) as dst:
        for i, band in enumerate(bands, 1):
            dst.write(np.where(np.isnan(band), -9999, band).astype(np.float32), i)


if __name__ == "__main__":
    main()
