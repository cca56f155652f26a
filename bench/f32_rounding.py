"""Rounding of the recursive Gaussian in f32 against f64, one pass along a row.

    bench/.venv/bin/python bench/f32_rounding.py

Deriche's filter (the coefficients of src/terrain/fast_gaussian.rs) runs over a seeded
row of 3000 heights (a random walk of 1 cm steps plus up to 40 cm of vegetation, 5 %
nodata) at altitude 0 m and 300 m, for sigma 50 and 100 px, in float32 and float64;
the normalized blur (values over mask) is compared away from the row's ends. Prints
the largest difference in mm: the case for subtracting a reference elevation before
filtering in f32.
"""
import numpy as np

DERICHE = [(1.680, -3.735, 1.783, 0.6318), (-0.6803, 0.2598, 1.723, 1.997)]


def filt(x, sigma, dt):
    n = len(x)
    y = np.zeros(n, dt)
    for ar, ai, b, w in DERICHE:
        m = np.exp(-b / sigma)
        zr, zi = dt(m * np.cos(w / sigma)), dt(m * np.sin(w / sigma))
        ar, ai = dt(ar), dt(ai)
        sr = si = dt(0)
        fw = np.zeros(n, dt)
        for k in range(n):
            sr, si = x[k] + zr * sr - zi * si, zr * si + zi * sr
            fw[k] = ar * sr - ai * si
        sr = si = dt(0)
        bw = np.zeros(n, dt)
        for k in range(n - 2, -1, -1):
            tr, ti = x[k + 1] + sr, si
            sr, si = zr * tr - zi * ti, zr * ti + zi * tr
            bw[k] = ar * sr - ai * si
        y += fw + bw
    return y


rng = np.random.default_rng(1)
print("sigma_px altitude_m relief_m max_diff_mm")
for sigma in (50, 100):
    for base in (0.0, 300.0):
        n = 3000
        x = base + np.cumsum(rng.normal(0, 0.01, n)) + rng.uniform(0, 0.4, n)
        m = (rng.uniform(size=n) > 0.05).astype(float)
        b64 = filt(x * m, sigma, np.float64) / filt(m, sigma, np.float64)
        v32 = filt((x * m).astype(np.float32), sigma, np.float32)
        m32 = filt(m.astype(np.float32), sigma, np.float32)
        b32 = v32.astype(np.float64) / m32.astype(np.float64)
        inner = slice(400, n - 400)
        d = 1000 * np.abs(b64 - b32)[inner].max()
        print(f"{sigma} {base:.0f} {np.ptp(x):.2f} {d:.5f}")
