//! The API's request bodies: any bytes through `bridge::api::json::parse` into each request
//! type (mission, formation, simulated faults and disturbances) and what parses through
//! `bridge::validate` with the default limits.
//!
//! The first byte picks the type, the rest is the body. Checked: no panic; a definition the
//! validator accepts survives a JSON round trip unchanged (what the API echoes back is what
//! was accepted).

#![no_main]

use bridge::api::json::parse;
use bridge::model::{FormationDef, MissionDef, SimDisturbances, SimFaults};
use bridge::validate::{self, Limits};
use libfuzzer_sys::fuzz_target;
use serde::de::DeserializeOwned;
use serde::Serialize;

fn round_trip<T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug>(v: &T) {
    let text = serde_json::to_vec(v).expect("a parsed request serialises");
    let back: T = parse(&text).unwrap_or_else(|e| panic!("{e:?} on {}", String::from_utf8_lossy(&text)));
    assert_eq!(&back, v);
}

fuzz_target!(|data: &[u8]| {
    let Some((which, body)) = data.split_first() else {
        return;
    };
    let limits = Limits::default();
    let usvs = usize::from(which >> 4) % 6;
    match which % 4 {
        0 => {
            if let Ok(m) = parse::<MissionDef>(body) {
                if validate::mission(&m, &limits).is_ok() {
                    round_trip(&m);
                }
            }
        }
        1 => {
            if let Ok(f) = parse::<FormationDef>(body) {
                if validate::formation(&f, usvs, &limits).is_ok() {
                    round_trip(&f);
                }
            }
        }
        2 => {
            if let Ok(f) = parse::<SimFaults>(body) {
                if validate::sim_faults(&f, usvs, true, &limits).is_ok() {
                    round_trip(&f);
                }
            }
        }
        _ => {
            if let Ok(d) = parse::<SimDisturbances>(body) {
                if validate::sim_disturbances(&d, &limits).is_ok() {
                    round_trip(&d);
                }
            }
        }
    }
});
