//! Flat-earth conversion between the simulator's local NED frame and WGS-84 coordinates.
//!
//! The local frame's origin is pinned to a configurable geodetic home; positions within a
//! few kilometres are mapped with the equirectangular (flat-earth) approximation on the
//! WGS-84 equatorial radius. PX4's map projection is azimuthal equidistant on a 6371 km
//! sphere: within a few kilometres the two differ by about 0.1 % of the offset (1 m at
//! 1 km). This is a MAVLink-boundary helper, not a geodesy library.

use nalgebra::Vector3;

/// Equatorial radius of WGS-84, m.
pub const EARTH_RADIUS_M: f64 = 6_378_137.0;

/// Geodetic point: latitude and longitude in degrees, altitude above mean sea level in metres.
/// As a config table every key is optional, defaulting to PX4 SITL's home ([`Default`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_amsl_m: f64,
}

impl Geodetic {
    /// Whether the point is on the globe and away from the poles (where flat earth breaks).
    pub fn is_valid(&self) -> bool {
        self.lat_deg.is_finite()
            && self.lon_deg.is_finite()
            && self.alt_amsl_m.is_finite()
            && self.lat_deg.abs() <= 85.0
            && self.lon_deg.abs() <= 180.0
    }

    /// The geodetic point of a local NED position relative to this origin.
    pub fn offset_ned(&self, pos_ned: &Vector3<f64>) -> Geodetic {
        let lat0 = self.lat_deg.to_radians();
        let dlat = pos_ned.x / EARTH_RADIUS_M;
        let dlon = pos_ned.y / (EARTH_RADIUS_M * lat0.cos());
        Geodetic {
            lat_deg: self.lat_deg + dlat.to_degrees(),
            lon_deg: self.lon_deg + dlon.to_degrees(),
            alt_amsl_m: self.alt_amsl_m - pos_ned.z,
        }
    }

    /// The local NED position of `p` relative to this origin (the inverse of
    /// [`Geodetic::offset_ned`]).
    pub fn ned_of(&self, p: &Geodetic) -> Vector3<f64> {
        let lat0 = self.lat_deg.to_radians();
        Vector3::new(
            (p.lat_deg - self.lat_deg).to_radians() * EARTH_RADIUS_M,
            // The shorter way round (across the antimeridian too).
            ((p.lon_deg - self.lon_deg + 540.0).rem_euclid(360.0) - 180.0).to_radians()
                * EARTH_RADIUS_M
                * lat0.cos(),
            self.alt_amsl_m - p.alt_amsl_m,
        )
    }

    /// Latitude in 1e-7 degrees, as MAVLink carries it.
    pub fn lat_e7(&self) -> i32 {
        (self.lat_deg * 1e7).round() as i32
    }

    /// Longitude in 1e-7 degrees.
    pub fn lon_e7(&self) -> i32 {
        (self.lon_deg * 1e7).round() as i32
    }

    /// Altitude AMSL in millimetres.
    pub fn alt_mm(&self) -> i32 {
        (self.alt_amsl_m * 1e3).round() as i32
    }
}

impl Default for Geodetic {
    /// PX4 SITL's default home (Zurich, Irchel park).
    fn default() -> Self {
        Self { lat_deg: 47.397_742, lon_deg: 8.545_594, alt_amsl_m: 488.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hundred_metres_north_and_east() {
        let home = Geodetic::default();
        let p = home.offset_ned(&Vector3::new(100.0, 100.0, -10.0));
        // 100 m of latitude is 100 / R rad ≈ 8.983e-4 deg everywhere.
        assert!((p.lat_deg - home.lat_deg - 8.983_15e-4).abs() < 1e-8);
        // Longitude degrees shrink with cos(lat).
        let expect = (100.0 / (EARTH_RADIUS_M * home.lat_deg.to_radians().cos())).to_degrees();
        assert!((p.lon_deg - home.lon_deg - expect).abs() < 1e-12);
        assert_eq!(p.alt_mm(), 498_000);
        let back = home.ned_of(&p);
        assert!((back - Vector3::new(100.0, 100.0, -10.0)).norm() < 1e-6, "{back}");
        // Across the antimeridian: 0.002° of longitude, not 359.998°.
        let fiji = Geodetic { lat_deg: -17.0, lon_deg: 179.999, alt_amsl_m: 0.0 };
        let east = fiji.ned_of(&Geodetic { lon_deg: -179.999, ..fiji });
        assert!(east.y > 0.0 && east.y < 300.0, "{east}");
        assert!(home.is_valid());
        assert!(!Geodetic { lat_deg: 89.0, ..home }.is_valid());
    }
}
