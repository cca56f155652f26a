//! Where inputs lie relative to the raster when they miss it: the gap between two
//! bounding boxes as a distance and a compass direction, and whether the inputs would
//! overlap with their axes swapped (latitude and longitude given the wrong way round).
//! Pure: the caller reads the files and reprojects.

/// An axis-aligned box `(xmin, ymin, xmax, ymax)` in a projected CRS (x east, y north).
pub type Bounds = (f64, f64, f64, f64);

/// The box around `points`; `None` when there is no finite point.
pub fn bounds_of(points: impl IntoIterator<Item = (f64, f64)>) -> Option<Bounds> {
    let mut b = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
        }
    }
    b.0.is_finite().then_some(b)
}

/// Whether two boxes share any ground (touching edges count).
pub fn overlaps(a: Bounds, b: Bounds) -> bool {
    a.0 <= b.2 && b.0 <= a.2 && a.1 <= b.3 && b.1 <= a.3
}

/// Where a box lies relative to a reference box when they do not overlap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    /// Shortest distance between the two boxes, in ground metres.
    pub distance_m: f64,
    /// Compass direction from the reference's centre to the box's centre, one of the
    /// eight (`north`, `north-east`, …).
    pub direction: &'static str,
}

/// The eight-point compass direction of the vector `(dx, dy)` (x east, y north).
pub fn compass(dx: f64, dy: f64) -> &'static str {
    const NAMES: [&str; 8] = [
        "east",
        "north-east",
        "north",
        "north-west",
        "west",
        "south-west",
        "south",
        "south-east",
    ];
    let angle = dy.atan2(dx).to_degrees().rem_euclid(360.0);
    NAMES[((angle + 22.5) / 45.0) as usize % 8]
}

/// Where `other` lies relative to `reference` (both in one CRS of `metres_per_unit`
/// ground metres per unit); `None` when they overlap.
pub fn offset(reference: Bounds, other: Bounds, metres_per_unit: f64) -> Option<Offset> {
    if overlaps(reference, other) {
        return None;
    }
    let gap = |lo_a: f64, hi_a: f64, lo_b: f64, hi_b: f64| (lo_b - hi_a).max(lo_a - hi_b).max(0.0);
    let gx = gap(reference.0, reference.2, other.0, other.2);
    let gy = gap(reference.1, reference.3, other.1, other.3);
    let centre = |b: Bounds| ((b.0 + b.2) / 2.0, (b.1 + b.3) / 2.0);
    let (rc, oc) = (centre(reference), centre(other));
    Some(Offset {
        distance_m: gx.hypot(gy) * metres_per_unit,
        direction: compass(oc.0 - rc.0, oc.1 - rc.1),
    })
}

/// A distance for a person: metres below 1 km, kilometres above, 3 significant figures.
pub fn distance_text(m: f64) -> String {
    if m < 1000.0 {
        format!("{:.0} m", m.max(1.0))
    } else if m < 100_000.0 {
        format!("{:.1} km", m / 1000.0)
    } else {
        format!("{:.0} km", m / 1000.0)
    }
}

/// "12.3 km south-west of the raster" for `what` (e.g. "the zones") missing the raster.
pub fn describe(what: &str, o: &Offset) -> String {
    format!(
        "{what} lie {} {} of the raster (their nearest edge to its nearest edge)",
        distance_text(o.distance_m),
        o.direction
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compass_points() {
        assert_eq!(compass(1.0, 0.0), "east");
        assert_eq!(compass(1.0, 1.0), "north-east");
        assert_eq!(compass(0.0, 5.0), "north");
        assert_eq!(compass(-3.0, 0.1), "west");
        assert_eq!(compass(-1.0, -1.0), "south-west");
        assert_eq!(compass(0.0, -2.0), "south");
        assert_eq!(compass(2.0, -2.1), "south-east");
    }

    #[test]
    fn a_box_off_to_the_south_west_is_measured_edge_to_edge() {
        let raster = (1000.0, 1000.0, 1100.0, 1100.0);
        let zones = (700.0, 600.0, 900.0, 700.0);
        let o = offset(raster, zones, 1.0).unwrap();
        // 100 m west and 300 m south of the raster's south-west corner.
        assert!((o.distance_m - 100f64.hypot(300.0)).abs() < 1e-9);
        assert_eq!(o.direction, "south-west");
        // Feet: the same gap in ground metres.
        let f = offset(raster, zones, 0.3048).unwrap();
        assert!((f.distance_m - 0.3048 * 100f64.hypot(300.0)).abs() < 1e-9);
        assert_eq!(
            describe("the zones", &o),
            "the zones lie 316 m south-west of the raster (their nearest edge to its nearest edge)"
        );
    }

    #[test]
    fn overlapping_boxes_have_no_offset() {
        let a = (0.0, 0.0, 10.0, 10.0);
        assert!(offset(a, (5.0, 5.0, 20.0, 20.0), 1.0).is_none());
        assert!(offset(a, (10.0, 0.0, 12.0, 1.0), 1.0).is_none(), "touching");
        let north = offset(a, (2.0, 40.0, 4.0, 50.0), 1.0).unwrap();
        assert_eq!((north.distance_m, north.direction), (30.0, "north"));
    }

    #[test]
    fn bounds_skip_non_finite_points() {
        assert_eq!(
            bounds_of([(1.0, 2.0), (f64::NAN, 0.0), (-1.0, 5.0)]),
            Some((-1.0, 2.0, 1.0, 5.0))
        );
        assert_eq!(bounds_of([]), None);
    }

    #[test]
    fn distances_read_well() {
        assert_eq!(distance_text(12.4), "12 m");
        assert_eq!(distance_text(12_345.0), "12.3 km");
        assert_eq!(distance_text(1_234_567.0), "1235 km");
    }
}
