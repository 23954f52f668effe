//! The geodetic plane ArduPilot uses: flat earth around an origin.
//!
//! ArduPilot converts between locations and local metres with `LOCATION_SCALING_FACTOR`
//! (1e-7 degree of latitude = 0.011131884502145034 m) and scales longitude by
//! cos(latitude of the origin). Using the same approximation on both sides of the link makes
//! GLOBAL_POSITION_INT minus LOCAL_POSITION_NED equal GPS_GLOBAL_ORIGIN to the integer
//! rounding (about 1 cm), as on ArduPilot.
//!
//! * [`Geo`]: a point in degrees and metres above mean sea level.
//! * [`GlobalInt`]: the same in MAVLink's integer units (degE7, mm).
//! * [`GeoPlane`]: local NED (m) around an origin, to and from either.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Metres per 1e-7 degree of latitude (ArduPilot's `LOCATION_SCALING_FACTOR`).
pub const LOCATION_SCALING_FACTOR: f64 = 0.011_131_884_502_145_034;

/// A geodetic point: latitude and longitude in degrees, altitude above mean sea level in
/// metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geo {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl Default for Geo {
    /// ArduPilot SITL's default location (CMAC, Canberra).
    fn default() -> Self {
        Self {
            lat_deg: -35.363_261,
            lon_deg: 149.165_230,
            alt_m: 584.0,
        }
    }
}

impl Geo {
    /// From MAVLink's integer units (degE7, mm).
    pub fn from_int(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Self {
        Self {
            lat_deg: f64::from(lat_e7) * 1e-7,
            lon_deg: f64::from(lon_e7) * 1e-7,
            alt_m: f64::from(alt_mm) * 1e-3,
        }
    }
}

/// A global position in MAVLink's integer units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GlobalInt {
    /// Latitude (degE7).
    pub lat: i32,
    /// Longitude (degE7).
    pub lon: i32,
    /// Altitude above mean sea level (mm).
    pub alt_mm: i32,
}

/// Local NED (x north, y east, z down, metres) around a geodetic origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPlane {
    origin: Geo,
    /// cos(latitude of the origin), kept off zero so that the poles do not divide by it.
    lon_scale: f64,
}

impl GeoPlane {
    /// The plane whose NED (0, 0, 0) is `origin`.
    pub fn new(origin: Geo) -> Self {
        Self {
            origin,
            lon_scale: origin.lat_deg.to_radians().cos().max(0.01),
        }
    }

    /// The geodetic origin.
    pub fn origin(&self) -> Geo {
        self.origin
    }

    /// A geodetic point in the plane, NED (m).
    pub fn to_ned(&self, g: &Geo) -> Vector3<f64> {
        let dlat_e7 = (g.lat_deg - self.origin.lat_deg) * 1e7;
        let dlon_e7 = (g.lon_deg - self.origin.lon_deg) * 1e7;
        Vector3::new(
            dlat_e7 * LOCATION_SCALING_FACTOR,
            dlon_e7 * LOCATION_SCALING_FACTOR * self.lon_scale,
            -(g.alt_m - self.origin.alt_m),
        )
    }

    /// A NED point (m) back to geodetic.
    pub fn to_geo(&self, ned: &Vector3<f64>) -> Geo {
        Geo {
            lat_deg: self.origin.lat_deg + ned.x / LOCATION_SCALING_FACTOR * 1e-7,
            lon_deg: self.origin.lon_deg
                + ned.y / (LOCATION_SCALING_FACTOR * self.lon_scale) * 1e-7,
            alt_m: self.origin.alt_m - ned.z,
        }
    }

    /// A NED point (m) as MAVLink integers, rounded to the nearest unit.
    pub fn to_global_int(&self, ned: &Vector3<f64>) -> GlobalInt {
        let lat = self.origin.lat_deg * 1e7 + ned.x / LOCATION_SCALING_FACTOR;
        let lon = self.origin.lon_deg * 1e7 + ned.y / (LOCATION_SCALING_FACTOR * self.lon_scale);
        GlobalInt {
            lat: lat.round() as i32,
            lon: lon.round() as i32,
            alt_mm: ((self.origin.alt_m - ned.z) * 1000.0).round() as i32,
        }
    }

    /// MAVLink integers in the plane, NED (m).
    pub fn global_int_to_ned(&self, g: &GlobalInt) -> Vector3<f64> {
        let dlat = f64::from(g.lat) - self.origin.lat_deg * 1e7;
        let dlon = f64::from(g.lon) - self.origin.lon_deg * 1e7;
        Vector3::new(
            dlat * LOCATION_SCALING_FACTOR,
            dlon * LOCATION_SCALING_FACTOR * self.lon_scale,
            -(f64::from(g.alt_mm) / 1000.0 - self.origin.alt_m),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CMAC: Geo = Geo {
        lat_deg: -35.363_261,
        lon_deg: 149.165_230,
        alt_m: 584.0,
    };

    #[test]
    fn geodetic_round_trip_and_scale() {
        let f = GeoPlane::new(CMAC);
        assert!(f.to_ned(&CMAC).norm() < 1e-9);
        let p = Vector3::new(12.5, -7.25, -5.0);
        let back = f.to_ned(&f.to_geo(&p));
        assert!((back - p).norm() < 1e-6, "{back}");
        // One microdegree of latitude is about 11 cm everywhere.
        let g = Geo {
            lat_deg: CMAC.lat_deg + 1e-6,
            ..CMAC
        };
        assert!((f.to_ned(&g).x - 0.111_318_845).abs() < 1e-6);
        // Longitude shrinks with cos(latitude).
        let g = Geo {
            lon_deg: CMAC.lon_deg + 1e-6,
            ..CMAC
        };
        let expect = 0.111_318_845 * CMAC.lat_deg.to_radians().cos();
        assert!((f.to_ned(&g).y - expect).abs() < 1e-6);
        // Up is negative z.
        let g = Geo {
            alt_m: CMAC.alt_m + 5.0,
            ..CMAC
        };
        assert!((f.to_ned(&g).z + 5.0).abs() < 1e-9);
    }

    #[test]
    fn integer_units() {
        let g = Geo::from_int(-353_632_610, 1_491_652_300, 584_000);
        assert!((g.lat_deg - CMAC.lat_deg).abs() < 1e-9);
        assert!((g.lon_deg - CMAC.lon_deg).abs() < 1e-9);
        assert!((g.alt_m - 584.0).abs() < 1e-9);
        assert_eq!(Geo::default(), CMAC);
    }

    #[test]
    fn integer_round_trip_agrees_with_the_float_path() {
        let f = GeoPlane::new(CMAC);
        let p = Vector3::new(12.5, -7.25, -3.0);
        let g = f.to_global_int(&p);
        let back = f.global_int_to_ned(&g);
        assert!((back - p).norm() < 0.02, "{back}");
        // 1 m north is about 89.8 units of 1e-7 degree.
        let north = f.to_global_int(&Vector3::new(1.0, 0.0, 0.0));
        let zero = f.to_global_int(&Vector3::zeros());
        assert_eq!(north.lat - zero.lat, 90);
        assert_eq!(zero.alt_mm, 584_000);
        // The integer and the degree paths agree to the rounding.
        let via_deg = f.to_ned(&Geo::from_int(g.lat, g.lon, g.alt_mm));
        assert!((via_deg - back).norm() < 1e-6, "{via_deg} {back}");
    }
}
