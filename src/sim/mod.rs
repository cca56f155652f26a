//! A synthetic survey site: terrain, environments (dirt road, short grass, tall flower
//! patch, gravel), mines of several classes as raised objects, a detector's boxes and
//! named zones. Deterministic per seed; every pixel is a pure function of the seed and
//! its position, so the DSM can be produced strip by strip.
//!
//! The detector is simulated as the method assumes: each mine is found with probability
//! Recall(its true local foliar cover above its height), plus a few false positives.
//! [`site_files::write_site`] writes a site out ([`imagery`] its images).

pub mod imagery;
pub mod noise;
pub mod ortho;
pub mod site_files;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::model::RecallCurve;
use noise::value_noise;

/// Environment of a point on the site.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Environment {
    /// Bare dirt track.
    DirtRoad,
    /// Gravel pad.
    Gravel,
    /// Short grass (most of the site).
    ShortGrass,
    /// Tall flowers and herbs.
    FlowerPatch,
}

impl Environment {
    /// All environments, in a fixed order.
    pub const ALL: [Environment; 4] = [
        Environment::DirtRoad,
        Environment::Gravel,
        Environment::ShortGrass,
        Environment::FlowerPatch,
    ];

    /// Human name.
    pub fn name(self) -> &'static str {
        match self {
            Environment::DirtRoad => "dirt road",
            Environment::Gravel => "gravel",
            Environment::ShortGrass => "short grass",
            Environment::FlowerPatch => "flower patch",
        }
    }
}

/// A mine type: name, height and footprint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MineType {
    /// Class label.
    pub name: &'static str,
    /// Height above ground, metres.
    pub height_m: f64,
    /// Footprint length and width, metres (equal for round mines).
    pub size_m: (f64, f64),
    /// Round (true) or rectangular footprint.
    pub round: bool,
}

/// The mine types the simulator places (dimensions from public ordnance references).
pub const MINE_TYPES: [MineType; 4] = [
    MineType {
        name: "PFM-1",
        height_m: 0.02,
        size_m: (0.119, 0.064),
        round: false,
    },
    MineType {
        name: "PMA-3",
        height_m: 0.04,
        size_m: (0.103, 0.103),
        round: true,
    },
    MineType {
        name: "PMN-2",
        height_m: 0.054,
        size_m: (0.125, 0.125),
        round: true,
    },
    MineType {
        name: "PMA-2",
        height_m: 0.061,
        size_m: (0.068, 0.068),
        round: true,
    },
];

/// A placed mine, in site coordinates (metres from the top-left corner, y down).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mine {
    /// Identifier, `M001`…
    pub id: String,
    /// Index into [`MINE_TYPES`].
    pub kind: usize,
    /// Centre, metres east of the site's west edge.
    pub x_m: f64,
    /// Centre, metres south of the site's north edge.
    pub y_m: f64,
    /// Rotation of a rectangular footprint, radians.
    pub angle: f64,
    /// Where it lies.
    pub environment: Environment,
    /// True foliar cover above the mine's height in the 0.5 m square around it, percent.
    pub true_cover_pct: f64,
    /// Probability that the simulated detector finds it.
    pub p_detect: f64,
    /// Whether the simulated detector found it.
    pub detected: bool,
}

/// How the simulated detector finds mines in the field: `logit p = offset + slope ·
/// logit(Recall(true cover))`. Real detectors depart from their synthetic curve (blur,
/// light, SfM artefacts: paper Fig. 12, field recall ≈ 0.83 × predicted + 7 %), and by
/// site; the synthetic detector has offset 0 and slope 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FieldDetector {
    /// Shift on the logit scale (negative: below the curve).
    pub offset: f64,
    /// Slope on the logit scale (below 1: flatter than the curve).
    pub slope: f64,
}

impl FieldDetector {
    /// The detector exactly as its curve says.
    pub const SYNTHETIC: FieldDetector = FieldDetector {
        offset: 0.0,
        slope: 1.0,
    };

    /// The field detector of the site with this seed: slope 0.8 and an offset drawn
    /// uniformly from [−1.4, 0.2] (most sites below the curve, a few above; a uniform,
    /// not a normal, spread between sites).
    pub fn for_site(seed: u64) -> FieldDetector {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xF1E1_D0FF);
        FieldDetector {
            offset: rng.random_range(-1.4..0.2),
            slope: 0.8,
        }
    }

    /// The field probability of detection for a synthetic recall `p`.
    pub fn probability(&self, p: f64) -> f64 {
        if *self == FieldDetector::SYNTHETIC {
            return p;
        }
        let p = p.clamp(1e-6, 1.0 - 1e-6);
        let z = self.offset + self.slope * (p / (1.0 - p)).ln();
        1.0 / (1.0 + (-z).exp())
    }
}

/// A simulated detection box (site coordinates).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// Identifier, `D001`…
    pub id: String,
    /// Label.
    pub class: String,
    /// Confidence 0–1.
    pub score: f64,
    /// Box `(xmin, ymin, xmax, ymax)` in site metres (y down).
    pub bbox: (f64, f64, f64, f64),
    /// The mine it belongs to (None: false positive).
    pub mine: Option<String>,
}

/// A named zone polygon (site coordinates, closed ring).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Zone {
    /// Name.
    pub name: String,
    /// Exterior ring, site metres, first point repeated last.
    pub ring: Vec<(f64, f64)>,
}

/// A synthetic site.
#[derive(Debug, Clone)]
pub struct Site {
    /// Seed.
    pub seed: u64,
    /// Side length, metres.
    pub size_m: f64,
    /// Pixel size, metres.
    pub gsd_m: f64,
}

impl Site {
    /// Pixels per side.
    pub fn pixels(&self) -> usize {
        (self.size_m / self.gsd_m).round() as usize
    }

    /// The environment at a site position.
    pub fn environment(&self, x: f64, y: f64) -> Environment {
        let s = self.size_m;
        let wobble = 0.8 * (x / 6.0).sin() + 0.3 * (x / 2.3).cos();
        if (y - (0.35 * s + wobble)).abs() < 1.4 {
            return Environment::DirtRoad;
        }
        let (fx, fy) = (x - 0.7 * s, y - 0.72 * s);
        let edge = 0.18 * s * (0.85 + 0.3 * value_noise(self.seed ^ 0xF10, x, y, 2.5));
        if (fx * fx + fy * fy).sqrt() < edge {
            return Environment::FlowerPatch;
        }
        if x < 0.28 * s && y > 0.62 * s {
            return Environment::Gravel;
        }
        Environment::ShortGrass
    }

    /// Bare-ground elevation, metres: gentle slopes and undulation.
    pub fn ground(&self, x: f64, y: f64) -> f64 {
        let road_dip = if self.environment(x, y) == Environment::DirtRoad {
            -0.03
        } else {
            0.0
        };
        182.0 + 0.015 * x - 0.01 * y
            + 0.25 * (x / 9.0).sin() * (y / 13.0).cos()
            + 0.3 * value_noise(self.seed ^ 0x6E0, x, y, 6.0)
            + road_dip
    }

    /// True vegetation (or surface roughness) height above ground, metres.
    pub fn vegetation(&self, x: f64, y: f64) -> f64 {
        let seed = self.seed;
        let fine = value_noise(seed ^ 0x1, x, y, 0.025);
        let tuft = value_noise(seed ^ 0x2, x, y, 0.08);
        match self.environment(x, y) {
            Environment::DirtRoad => 0.008 * fine,
            Environment::Gravel => 0.012 * fine + 0.01 * tuft,
            Environment::ShortGrass => {
                // Tufts with bare soil between them: the part of a 6 cm noise field above
                // a threshold, scaled by a slowly varying vigour.
                let vigour = value_noise(seed ^ 0x3, x, y, 4.0);
                let amplitude = 0.03 + 0.12 * vigour * vigour;
                let tufts = value_noise(seed ^ 0x6, x, y, 0.06);
                let threshold = 0.62 - 0.25 * vigour;
                if tufts > threshold {
                    amplitude
                        * ((tufts - threshold) / (1.0 - threshold)).sqrt()
                        * (0.7 + 0.3 * fine)
                } else {
                    0.004 * fine
                }
            }
            Environment::FlowerPatch => {
                // Low herbs everywhere, with tall flower clumps where a fine noise field
                // passes a threshold that itself varies across the patch.
                let herbs = (0.05 * (0.55 * fine + 0.75 * tuft) - 0.012).max(0.0);
                let density = value_noise(seed ^ 0x4, x, y, 1.5);
                let stems = value_noise(seed ^ 0x5, x, y, 0.05);
                let threshold = 0.5 + 0.25 * density;
                if stems > threshold {
                    herbs.max(0.12 + 0.5 * (stems - threshold) + 0.1 * tuft)
                } else {
                    herbs
                }
            }
        }
    }

    /// Vegetation as photogrammetry reconstructs it: structure-from-motion closes gaps
    /// between leaves narrower than about two pixels ("blobs", paper §4.1), modelled as
    /// the maximum of [`Site::vegetation`] within one pixel of the point.
    pub fn reconstructed_vegetation(&self, x: f64, y: f64) -> f64 {
        let g = self.gsd_m;
        let mut top = 0.0f64;
        for dy in [-g, 0.0, g] {
            for dx in [-g, 0.0, g] {
                top = top.max(self.vegetation(x + dx, y + dy));
            }
        }
        top
    }

    /// Foliar cover above `height_m` in the 0.5 m square centred on a point, percent,
    /// sampled on the pixel grid.
    pub fn local_cover(&self, x: f64, y: f64, height_m: f64) -> f64 {
        let n = (0.5 / self.gsd_m).round().max(1.0) as usize;
        let mut above = 0;
        for j in 0..n {
            for i in 0..n {
                let px = x - 0.25 + (i as f64 + 0.5) * self.gsd_m;
                let py = y - 0.25 + (j as f64 + 0.5) * self.gsd_m;
                if self.vegetation(px, py) > height_m {
                    above += 1;
                }
            }
        }
        100.0 * above as f64 / (n * n) as f64
    }

    /// Places mines (about one per 12 m², at least a few in every environment) and
    /// simulates the detector with `curve`, exactly as the curve says.
    pub fn mines(&self, curve: &RecallCurve) -> Vec<Mine> {
        self.mines_with(curve, &FieldDetector::SYNTHETIC)
    }

    /// As [`Site::mines`], with a detector whose field recall departs from its curve.
    pub fn mines_with(&self, curve: &RecallCurve, field: &FieldDetector) -> Vec<Mine> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x4D49_4E45);
        let target = ((self.size_m * self.size_m) / 12.0).round().max(8.0) as usize;
        let mut mines: Vec<Mine> = Vec::with_capacity(target);
        let mut per_env = [0usize; 4];
        let margin = 0.5;
        let mut attempts = 0;
        while mines.len() < target && attempts < target * 200 {
            attempts += 1;
            let x = rng.random_range(margin..self.size_m - margin);
            let y = rng.random_range(margin..self.size_m - margin);
            let env = self.environment(x, y);
            let e = Environment::ALL.iter().position(|&v| v == env).unwrap_or(0);
            // Keep each environment represented: past a share, refuse more short grass.
            if env == Environment::ShortGrass && per_env[e] * 2 > target {
                continue;
            }
            if mines.iter().any(|m| (m.x_m - x).hypot(m.y_m - y) < 0.6) {
                continue;
            }
            per_env[e] += 1;
            let kind = rng.random_range(0..MINE_TYPES.len());
            let angle = rng.random_range(0.0..std::f64::consts::PI);
            let cover = self.local_cover(x, y, MINE_TYPES[kind].height_m);
            let p = field.probability(curve.recall(cover));
            let detected = rng.random::<f64>() < p;
            mines.push(Mine {
                id: format!("M{:03}", mines.len() + 1),
                kind,
                x_m: x,
                y_m: y,
                angle,
                environment: env,
                true_cover_pct: cover,
                p_detect: p,
                detected,
            });
        }
        mines
    }

    /// The simulated detector's boxes: one per detected mine (a tight box, slightly
    /// jittered; 3 % mislabelled), plus about one false positive per 200 m².
    pub fn detections(&self, mines: &[Mine]) -> Vec<Detection> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x0DE7);
        let mut out = Vec::new();
        for m in mines.iter().filter(|m| m.detected) {
            let t = MINE_TYPES[m.kind];
            let (hx, hy) = footprint_half_extent(&t, m.angle);
            let j = |rng: &mut ChaCha8Rng| rng.random_range(-0.01..0.01);
            let bbox = (
                m.x_m - hx + j(&mut rng),
                m.y_m - hy + j(&mut rng),
                m.x_m + hx + j(&mut rng),
                m.y_m + hy + j(&mut rng),
            );
            let class = if rng.random::<f64>() < 0.03 {
                MINE_TYPES[(m.kind + 1) % MINE_TYPES.len()].name
            } else {
                t.name
            };
            let score = (0.35 + 0.6 * m.p_detect * rng.random_range(0.7..1.0)).min(0.99);
            out.push(Detection {
                id: String::new(),
                class: class.to_string(),
                score,
                bbox,
                mine: Some(m.id.clone()),
            });
        }
        let n_fp = ((self.size_m * self.size_m) / 200.0).round() as usize;
        for _ in 0..n_fp {
            let x = rng.random_range(0.3..self.size_m - 0.3);
            let y = rng.random_range(0.3..self.size_m - 0.3);
            let t = MINE_TYPES[rng.random_range(0..MINE_TYPES.len())];
            let h = 0.5 * t.size_m.0;
            let score = rng.random_range(0.2..0.6);
            out.push(Detection {
                id: String::new(),
                class: t.name.to_string(),
                score,
                bbox: (x - h, y - h, x + h, y + h),
                mine: None,
            });
        }
        for (i, d) in out.iter_mut().enumerate() {
            d.id = format!("D{:03}", i + 1);
        }
        out
    }

    /// Named zones covering the environments.
    pub fn zones(&self) -> Vec<Zone> {
        let s = self.size_m;
        let rect = |name: &str, x0: f64, y0: f64, x1: f64, y1: f64| Zone {
            name: name.to_string(),
            ring: vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
        };
        let (cx, cy, r) = (0.7 * s, 0.72 * s, 0.22 * s);
        let mut flower: Vec<(f64, f64)> = (0..12)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 12.0;
                (
                    (cx + r * a.cos()).clamp(0.0, s),
                    (cy + r * a.sin()).clamp(0.0, s),
                )
            })
            .collect();
        flower.push(flower[0]);
        vec![
            rect("North field", 0.0, 0.0, s, 0.35 * s - 2.0),
            rect("Road corridor", 0.0, 0.35 * s - 2.0, s, 0.35 * s + 2.0),
            rect("Gravel pad", 0.0, 0.62 * s, 0.28 * s, s),
            Zone {
                name: "Flower patch".into(),
                ring: flower,
            },
            rect("East meadow", 0.45 * s, 0.35 * s + 2.0, s, 0.5 * s),
        ]
    }
}

/// Half extents of a footprint's axis-aligned bounding box.
pub fn footprint_half_extent(t: &MineType, angle: f64) -> (f64, f64) {
    if t.round {
        return (0.5 * t.size_m.0, 0.5 * t.size_m.0);
    }
    let (l, w) = (0.5 * t.size_m.0, 0.5 * t.size_m.1);
    let (c, s) = (angle.cos().abs(), angle.sin().abs());
    (l * c + w * s, l * s + w * c)
}

/// Whether a site point lies on a mine's footprint.
pub fn on_footprint(m: &Mine, x: f64, y: f64) -> bool {
    let t = MINE_TYPES[m.kind];
    let (dx, dy) = (x - m.x_m, y - m.y_m);
    if t.round {
        return dx.hypot(dy) <= 0.5 * t.size_m.0;
    }
    let (c, s) = (m.angle.cos(), m.angle.sin());
    let (u, v) = (dx * c + dy * s, -dx * s + dy * c);
    u.abs() <= 0.5 * t.size_m.0 && v.abs() <= 0.5 * t.size_m.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn site_has_every_environment_and_plausible_heights() {
        let site = Site {
            seed: 1,
            size_m: 40.0,
            gsd_m: 0.02,
        };
        let mut seen = std::collections::HashSet::new();
        let mut flower_max: f64 = 0.0;
        let mut road_max: f64 = 0.0;
        for j in 0..200 {
            for i in 0..200 {
                let (x, y) = (i as f64 * 0.2, j as f64 * 0.2);
                let e = site.environment(x, y);
                seen.insert(e);
                let v = site.vegetation(x, y);
                assert!(v >= 0.0);
                match e {
                    Environment::FlowerPatch => flower_max = flower_max.max(v),
                    Environment::DirtRoad => road_max = road_max.max(v),
                    _ => {}
                }
            }
        }
        assert_eq!(seen.len(), 4);
        assert!(flower_max > 0.2, "{flower_max}");
        assert!(road_max < 0.01);
    }

    #[test]
    fn mines_follow_recall_and_are_deterministic() {
        let site = Site {
            seed: 4,
            size_m: 30.0,
            gsd_m: 0.02,
        };
        let a = site.mines(&RecallCurve::PAPER);
        assert_eq!(a, site.mines(&RecallCurve::PAPER));
        assert!(a.len() >= 60);
        for m in &a {
            assert!((m.p_detect - RecallCurve::PAPER.recall(m.true_cover_pct)).abs() < 1e-12);
        }
        let envs: std::collections::HashSet<_> = a.iter().map(|m| m.environment).collect();
        assert_eq!(envs.len(), 4);
        let d = site.detections(&a);
        assert_eq!(
            d.iter().filter(|d| d.mine.is_some()).count(),
            a.iter().filter(|m| m.detected).count()
        );
    }

    #[test]
    fn field_detectors_depart_from_the_curve_by_site() {
        assert_eq!(FieldDetector::SYNTHETIC.probability(0.37), 0.37);
        let a = FieldDetector::for_site(1);
        assert_eq!(a, FieldDetector::for_site(1));
        assert!((-1.4..0.2).contains(&a.offset) && a.slope == 0.8);
        let offsets: Vec<f64> = (0..200)
            .map(|s| FieldDetector::for_site(s).offset)
            .collect();
        let mean = offsets.iter().sum::<f64>() / 200.0;
        assert!((mean + 0.6).abs() < 0.1, "{mean}");
        // By hand: logit 0.9 = 2.1972; −0.6 + 0.8 · 2.1972 = 1.1578 → 0.7609.
        let d = FieldDetector {
            offset: -0.6,
            slope: 0.8,
        };
        assert!((d.probability(0.9) - 0.7609).abs() < 1e-4);
        let site = Site {
            seed: 4,
            size_m: 20.0,
            gsd_m: 0.02,
        };
        let m = site.mines_with(&RecallCurve::PAPER, &d);
        for x in &m {
            let synthetic = RecallCurve::PAPER.recall(x.true_cover_pct);
            assert!((x.p_detect - d.probability(synthetic)).abs() < 1e-12);
        }
    }

    #[test]
    fn footprints_match_their_boxes() {
        let m = Mine {
            id: "M".into(),
            kind: 0,
            x_m: 1.0,
            y_m: 1.0,
            angle: 0.5,
            environment: Environment::Gravel,
            true_cover_pct: 0.0,
            p_detect: 1.0,
            detected: true,
        };
        let (hx, hy) = footprint_half_extent(&MINE_TYPES[0], 0.5);
        assert!(on_footprint(&m, 1.0, 1.0));
        assert!(!on_footprint(&m, 1.0 + hx + 0.001, 1.0));
        assert!(!on_footprint(&m, 1.0, 1.0 - hy - 0.001));
    }
}
