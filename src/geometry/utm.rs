//! The UTM zone of a place, to propose a metric CRS for a raster in degrees: WGS84 /
//! UTM's EPSG code (326zz north of the equator, 327zz south) for a longitude and
//! latitude, with the standard exceptions of south-west Norway (zone 32V) and Svalbard
//! (31X, 33X, 35X, 37X). Pure.

/// A UTM zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtmZone {
    /// Zone number, 1–60.
    pub number: u32,
    /// North of the equator.
    pub north: bool,
}

impl UtmZone {
    /// The zone holding longitude `lon` and latitude `lat` (degrees); `None` for a
    /// point that is not a longitude/latitude, or lies beyond UTM's 84° N / 80° S.
    pub fn at(lon: f64, lat: f64) -> Option<Self> {
        if !((-180.0..=180.0).contains(&lon) && (-80.0..=84.0).contains(&lat)) {
            return None;
        }
        let mut number = (((lon + 180.0) / 6.0).floor() as u32).min(59) + 1;
        if (56.0..64.0).contains(&lat) && (3.0..12.0).contains(&lon) {
            number = 32;
        }
        if (72.0..=84.0).contains(&lat) && (0.0..42.0).contains(&lon) {
            number = match lon {
                l if l < 9.0 => 31,
                l if l < 21.0 => 33,
                l if l < 33.0 => 35,
                _ => 37,
            };
        }
        Some(UtmZone {
            number,
            north: lat >= 0.0,
        })
    }

    /// Its WGS84 / UTM EPSG code.
    pub fn epsg(&self) -> u32 {
        if self.north {
            32600 + self.number
        } else {
            32700 + self.number
        }
    }

    /// `32N`, `17S`.
    pub fn label(&self) -> String {
        format!("{}{}", self.number, if self.north { 'N' } else { 'S' })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn epsg(lon: f64, lat: f64) -> u32 {
        UtmZone::at(lon, lat).unwrap().epsg()
    }

    #[test]
    fn zones_of_known_places() {
        // Kyiv (36N), Kharkiv just east of 36° E (37N), central Germany at 10° E (32N),
        // Bogotá (18N), Lima (18S).
        assert_eq!(epsg(30.5, 50.45), 32636);
        assert_eq!(epsg(36.25, 49.99), 32637);
        assert_eq!(epsg(10.0, 50.5), 32632);
        assert_eq!(epsg(-74.1, 4.7), 32618);
        assert_eq!(epsg(-77.0, -12.05), 32718);
        assert_eq!(UtmZone::at(-77.0, -12.05).unwrap().label(), "18S");
    }

    #[test]
    fn zone_edges_and_the_antimeridian() {
        assert_eq!(epsg(-180.0, 10.0), 32601);
        assert_eq!(epsg(180.0, 10.0), 32660);
        assert_eq!(epsg(5.999_999, 0.0), 32631);
        assert_eq!(epsg(6.0, 0.0), 32632);
        assert_eq!(epsg(6.0, -0.000_001), 32732);
    }

    #[test]
    fn norway_and_svalbard_exceptions() {
        assert_eq!(epsg(5.3, 60.4), 32632, "Bergen lies in 32V");
        assert_eq!(epsg(15.6, 78.2), 32633, "Longyearbyen lies in 33X");
        assert_eq!(epsg(8.0, 79.0), 32631);
        assert_eq!(epsg(40.0, 80.0), 32637);
    }

    #[test]
    fn not_a_place_in_utm() {
        assert_eq!(UtmZone::at(500_000.0, 5_600_000.0), None);
        assert_eq!(UtmZone::at(10.0, 85.0), None);
        assert_eq!(UtmZone::at(f64::NAN, 0.0), None);
    }
}
