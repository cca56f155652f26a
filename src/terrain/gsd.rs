//! Whether a DSM's pixel (its ground sampling distance, GSD) is fine enough for the
//! object heights asked of it.
//!
//! Fcover(Ho) counts the pixels whose vegetation height exceeds the object's height
//! Ho (paper §2.3), so the DSM has to resolve heights of the object's size, across and
//! up. A photogrammetric DSM's height noise is about one to three pixels (GSD), and an
//! anti-personnel mine is a few centimetres across, about its height or a few times it
//! (PFM-1: 2 cm tall, 6.4 cm wide). The paper flew 0.25 cm per pixel: its 2 cm object
//! spans 8 pixels, its 4 cm one 16, and it calls DSMs at tens of centimetres
//! unresolvable (§4.2). Hence, with `px = Ho / GSD` the object's height in pixels:
//!
//! - `px <` [`REFUSE_BELOW_PX`] (1: the pixel is coarser than the object is tall): the
//!   DSM's noise alone exceeds Ho, so Fcover(Ho) counts noise, not vegetation, and the
//!   map is meaningless; refused unless the user insists.
//! - `px <` [`WARN_BELOW_PX`] (4, half the paper's finest case): height noise is a
//!   quarter to three quarters of Ho, and cover near the object's height is uncertain;
//!   warned about with the figure.

/// Below this many pixels across the object's height the map is refused.
pub const REFUSE_BELOW_PX: f64 = 1.0;
/// Below this many pixels across the object's height the map is warned about.
pub const WARN_BELOW_PX: f64 = 4.0;

/// How one object height fares at a GSD.
#[derive(Debug, Clone, PartialEq)]
pub struct GsdNote {
    /// The class.
    pub class: String,
    /// Its height Ho, metres.
    pub height_m: f64,
    /// Ho over the pixel size: the object's height in pixels.
    pub px_across: f64,
    /// Whether the map is meaningless for it (`px_across <` [`REFUSE_BELOW_PX`]).
    pub meaningless: bool,
}

impl GsdNote {
    /// One sentence for a person, with the figures.
    pub fn sentence(&self, gsd_m: f64) -> String {
        let verdict = if self.meaningless {
            "coarser than the object is tall: the DSM's height noise (1–3 pixels) alone exceeds Ho, so its foliar cover counts noise, not vegetation"
        } else {
            "too coarse to be sure: the DSM's height noise (1–3 pixels) is a large part of Ho, so its foliar cover near the object's height is uncertain"
        };
        format!(
            "at {} per pixel, an object {} tall ({}) is {:.1} pixels tall (the paper's 0.25 cm makes a 2 cm object 8 pixels tall; below {} pixels the map is uncertain, below {} meaningless): {verdict}",
            cm(gsd_m),
            cm(self.height_m),
            self.class,
            self.px_across,
            WARN_BELOW_PX,
            REFUSE_BELOW_PX
        )
    }
}

/// Centimetres, to what a DSM's pixel means (two decimals at most).
fn cm(m: f64) -> String {
    format!("{} cm", crate::text::number(m * 100.0, 2))
}

/// The classes (name, height in metres) whose height spans fewer than
/// [`WARN_BELOW_PX`] pixels of `gsd_m`, with whether each is meaningless.
pub fn check<'a>(gsd_m: f64, classes: impl IntoIterator<Item = (&'a str, f64)>) -> Vec<GsdNote> {
    classes
        .into_iter()
        .filter_map(|(class, height_m)| {
            let px = height_m / gsd_m;
            // A relative tolerance: 2 cm at a pixel read as 0.019999999 m is 1 pixel.
            (px < WARN_BELOW_PX * (1.0 - 1e-9)).then(|| GsdNote {
                class: class.to_string(),
                height_m,
                px_across: px,
                meaningless: px < REFUSE_BELOW_PX * (1.0 - 1e-9),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_gsd_passes_and_odms_default_does_not() {
        let classes = [("PFM-1", 0.02), ("tall", 0.08)];
        assert!(check(0.0025, classes).is_empty(), "8 and 32 px");
        assert!(check(0.005, classes).is_empty(), "4 and 16 px");
        // ODM's default 5 cm: 0.4 px (refused) and 1.6 px (warned).
        let n = check(0.05, classes);
        assert_eq!(n.len(), 2);
        assert!(n[0].meaningless && (n[0].px_across - 0.4).abs() < 1e-12);
        assert!(!n[1].meaningless && (n[1].px_across - 1.6).abs() < 1e-12);
        let s = n[0].sentence(0.05);
        assert!(
            s.contains("5 cm per pixel") && s.contains("2 cm tall") && s.contains("0.4 pixels"),
            "{s}"
        );
    }

    #[test]
    fn one_pixel_exactly_is_uncertain_not_meaningless() {
        let n = check(0.019_999_999_999, [("a", 0.02)]);
        assert_eq!(n.len(), 1);
        assert!(!n[0].meaningless);
        let n = check(0.021, [("a", 0.02)]);
        assert!(n[0].meaningless);
    }

    #[test]
    fn centimetres_read_well() {
        assert_eq!(cm(0.05), "5 cm");
        assert_eq!(cm(0.0025), "0.25 cm");
        assert_eq!(cm(0.0125), "1.25 cm");
    }
}
