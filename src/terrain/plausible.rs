//! Heights too large for their unit: a DSM in centimetres with no unit tag read as
//! metres makes every vegetation height 100 × too tall (Hv of metres where grass stands
//! centimetres), detectability collapses, and nothing else says so.
//!
//! The check costs nothing beyond the run: every cell's Hv goes into a fixed histogram
//! ([`HvHistogram`], log-spaced bins, the same size for any raster) as the cells are
//! summarised, and the site's median and 99th percentile are read from it afterwards.
//! At a cm-scale GSD (pixels of at most [`FINE_GSD_M`]), where the high-pass at σ ≈ 0.1 m
//! sees grass and mines, a site whose median cell has more than [`MEDIAN_LIMIT_M`] of
//! vegetation *and* whose 99th percentile exceeds [`P99_LIMIT_M`] is refused: at the
//! paper's sites (Table 1) the median is 0.5–13 cm and the 95th percentile 1.4–32 cm, so a
//! cm DSM read as metres lies past both limits even on bare ground, while a metre DSM
//! passes them unless most of the site is tall, sharp-edged cover (then `--z-unit m`
//! says so). At coarser pixels the high-pass (σ of a pixel or more) sees tree crowns and
//! walls metres tall, so heights tell nothing of their unit there and no check is made.

/// Pixels at most this size (metres) are a cm-scale GSD, where the check applies.
pub const FINE_GSD_M: f64 = 0.1;
/// Median cell Hv above this (metres) at a fine GSD is implausible...
pub const MEDIAN_LIMIT_M: f64 = 0.25;
/// ...together with a 99th percentile above this (metres).
pub const P99_LIMIT_M: f64 = 2.0;

/// Bins per decade of the histogram.
const PER_DECADE: f64 = 40.0;
/// The lowest bin's lower edge, metres (below it: the first bin).
const LOW_M: f64 = 1e-4;
/// Bins: 1e-4 m to 1e5 m.
const BINS: usize = 9 * PER_DECADE as usize;

/// Counts of cells' Hv on log-spaced bins (40 a decade, 6 % wide) from 0.1 mm to
/// 100 km; smaller values count in the first bin, larger in the last.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct HvHistogram {
    /// [`BINS`] counts (allocated at the first count: tiles carry one each).
    counts: Vec<u64>,
}

fn bin(v: f64) -> usize {
    if v <= LOW_M {
        return 0;
    }
    (((v / LOW_M).log10() * PER_DECADE) as usize).min(BINS - 1)
}

/// The upper edge of bin `i`, metres.
fn upper_edge(i: usize) -> f64 {
    LOW_M * 10f64.powf((i + 1) as f64 / PER_DECADE)
}

impl HvHistogram {
    /// Counts the finite values among `hv` (metres).
    pub fn add_all(&mut self, hv: &[f32]) {
        for &v in hv.iter().filter(|v| v.is_finite()) {
            if self.counts.is_empty() {
                self.counts = vec![0; BINS];
            }
            self.counts[bin(v as f64)] += 1;
        }
    }

    /// Adds another histogram's counts.
    pub fn merge(&mut self, other: &HvHistogram) {
        if self.counts.is_empty() {
            self.counts.clone_from(&other.counts);
            return;
        }
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
    }

    /// Cells counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// The `q` quantile, to the bin: the upper edge of the bin holding it (so at most
    /// 6 % above the value); `None` with no cell.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        let n = self.total();
        if n == 0 {
            return None;
        }
        let rank = ((q * n as f64).ceil() as u64).clamp(1, n);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(upper_edge(i));
            }
        }
        Some(upper_edge(BINS - 1))
    }
}

/// Heights found implausible for their unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Implausible {
    /// The site's median cell Hv, metres (to the bin).
    pub median_m: f64,
    /// Its 99th percentile, metres (to the bin).
    pub p99_m: f64,
    /// The unit the heights most likely are in (`cm` or `mm`), by the factor that
    /// brings the median under the limit.
    pub likely_unit: &'static str,
}

/// Checks cells' Hv at pixels of `pixel_m`: `Some` when they are implausible for
/// metres (see the module's rule).
pub fn check(hv: &HvHistogram, pixel_m: f64) -> Option<Implausible> {
    if pixel_m > FINE_GSD_M {
        return None;
    }
    let (median_m, p99_m) = (hv.quantile(0.5)?, hv.quantile(0.99)?);
    (median_m > MEDIAN_LIMIT_M && p99_m > P99_LIMIT_M).then(|| Implausible {
        median_m,
        p99_m,
        likely_unit: if median_m / 100.0 > MEDIAN_LIMIT_M {
            "mm"
        } else {
            "cm"
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_a_bin_of_the_sorted_values() {
        let values: Vec<f32> = (1..=1000).map(|i| i as f32 * 0.001).collect();
        let mut h = HvHistogram::default();
        h.add_all(&values);
        h.add_all(&[f32::NAN]);
        assert_eq!(h.total(), 1000);
        // Sorted by hand: the 500th value is 0.5 m, the 990th 0.99 m.
        for (q, want) in [(0.5, 0.5), (0.99, 0.99), (1.0, 1.0), (0.0, 0.001)] {
            let got = h.quantile(q).unwrap();
            assert!(got >= want && got <= want * 1.06, "q {q}: {got} for {want}");
        }
        let mut twice = h.clone();
        twice.merge(&h);
        assert_eq!(twice.total(), 2000);
        assert_eq!(twice.quantile(0.5), h.quantile(0.5));
        assert_eq!(HvHistogram::default().quantile(0.5), None);
    }

    #[test]
    fn centimetres_read_as_metres_are_caught_at_a_fine_gsd_only() {
        // Table 1's dirt site: Hv mean 0.74 cm, p95 2.02 cm; as cm read as metres.
        let metres: Vec<f32> = (0..1000)
            .map(|i| 0.001 + 0.03 * (i as f32 / 999.0).powi(3))
            .collect();
        let cm_as_m: Vec<f32> = metres.iter().map(|v| v * 100.0).collect();
        let (mut m, mut c) = (HvHistogram::default(), HvHistogram::default());
        m.add_all(&metres);
        c.add_all(&cm_as_m);
        assert_eq!(check(&m, 0.0125), None);
        let found = check(&c, 0.0125).expect("refused");
        assert_eq!(found.likely_unit, "cm");
        assert!(found.p99_m > 2.0 && found.median_m > 0.25, "{found:?}");
        // Grass ten times as tall (median 4.8 cm, p99 30 cm, as Table 1's flower field)
        // passes; in millimetres read as metres, centimetres would still leave its
        // median over the limit, so millimetres are named. (Dirt in millimetres reads
        // as grass in centimetres would: there the commoner unit, cm, is named.)
        let grass: Vec<f32> = metres.iter().map(|v| v * 10.0).collect();
        let mut g = HvHistogram::default();
        g.add_all(&grass);
        assert_eq!(check(&g, 0.0125), None);
        let mut mm = HvHistogram::default();
        mm.add_all(&grass.iter().map(|v| v * 1000.0).collect::<Vec<_>>());
        assert_eq!(check(&mm, 0.0125).unwrap().likely_unit, "mm");
        // At 0.25 m pixels heights say nothing of their unit.
        assert_eq!(check(&c, 0.25), None);
        // Trees over a tenth of a grass site: p99 over 2 m, median centimetres.
        let mut trees = metres.clone();
        trees.extend(std::iter::repeat_n(6.0f32, 100));
        let mut t = HvHistogram::default();
        t.add_all(&trees);
        assert!(t.quantile(0.99).unwrap() > 2.0);
        assert_eq!(check(&t, 0.0125), None);
    }
}
