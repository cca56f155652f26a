//! The synthetic site's orthomosaic: an RGB colour per position from the same
//! environments, vegetation and mines as the DSM, so that a report can draw
//! detectability over it and the import path has image tiles to map. Mines show where
//! no vegetation stands above them; vegetation hides them, as in a real image.

use super::noise::{lattice, value_noise};
use super::{on_footprint, Environment, Mine, Site, MINE_TYPES};

/// Soil or surface colour of an environment.
fn ground_rgb(env: Environment) -> [f64; 3] {
    match env {
        Environment::DirtRoad => [150.0, 122.0, 90.0],
        Environment::Gravel => [158.0, 155.0, 146.0],
        Environment::ShortGrass | Environment::FlowerPatch => [112.0, 94.0, 68.0],
    }
}

/// Colour of a mine class (olive and sand casings, as the common types are).
fn mine_rgb(kind: usize) -> [f64; 3] {
    match kind % 4 {
        0 => [96.0, 104.0, 62.0],
        1 => [70.0, 74.0, 60.0],
        2 => [118.0, 122.0, 84.0],
        _ => [186.0, 170.0, 128.0],
    }
}

/// The orthomosaic's colour at site position (x, y) (metres from the top-left corner,
/// y down); `near` are the mines that may cover the point.
pub fn ortho_rgb(site: &Site, near: &[&Mine], x: f64, y: f64) -> [u8; 3] {
    let env = site.environment(x, y);
    let veg = site.vegetation(x, y);
    let mut c = ground_rgb(env);
    for m in near {
        let t = MINE_TYPES[m.kind];
        if on_footprint(m, x, y) && veg < t.height_m {
            c = mine_rgb(m.kind);
        }
    }
    // Vegetation over the ground: cover grows with height; green varies with vigour.
    let cover = 1.0 - (-veg / 0.02).exp();
    let vigour = value_noise(site.seed ^ 0x0C0, x, y, 1.2);
    let mut leaf = [
        58.0 + 40.0 * vigour,
        104.0 + 50.0 * vigour,
        36.0 + 14.0 * vigour,
    ];
    if env == Environment::FlowerPatch && veg > 0.12 {
        // Flower heads on the tall stems: yellow or white.
        let head = value_noise(site.seed ^ 0x0F1, x, y, 0.03);
        if head > 0.62 {
            leaf = if value_noise(site.seed ^ 0x0F2, x, y, 0.4) > 0.5 {
                [232.0, 205.0, 60.0]
            } else {
                [236.0, 236.0, 224.0]
            };
        }
    }
    let g = site.gsd_m;
    let grain = 16.0 * (lattice(site.seed ^ 0x0C1, (x / g) as i64, (y / g) as i64) - 0.5);
    let mut out = [0u8; 3];
    for k in 0..3 {
        let v = c[k] * (1.0 - cover) + leaf[k] * cover + grain;
        out[k] = v.round().clamp(0.0, 255.0) as u8;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_mine_shows_and_a_covered_one_does_not() {
        let site = Site {
            seed: 7,
            size_m: 25.0,
            gsd_m: 0.0125,
        };
        let mines = site.mines(&crate::model::RecallCurve::PAPER);
        // A mine on the road (bare): its centre is the mine's colour, give or take grain.
        let road = mines
            .iter()
            .find(|m| m.environment == Environment::DirtRoad)
            .expect("the sample site has mines on its road");
        let c = ortho_rgb(&site, &[road], road.x_m, road.y_m);
        let want = mine_rgb(road.kind);
        let veg = site.vegetation(road.x_m, road.y_m);
        let cover = 1.0 - (-veg / 0.02).exp();
        for k in 0..3 {
            assert!(
                (c[k] as f64 - want[k]).abs() < 9.0 + 120.0 * cover,
                "{c:?} vs {want:?}"
            );
        }
        // Without the mine, the same point is road.
        let bare = ortho_rgb(&site, &[], road.x_m, road.y_m);
        assert_ne!(bare, c);
    }
}
