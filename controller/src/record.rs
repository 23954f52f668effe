//! One row of the controller's per-step state, for every table that logs it: the offline
//! experiment's `timeseries.csv` and the live service's controller CSV.
//!
//! One column naming and one numbering of the boats: **USVs from 1, `usv1` is the leader**
//! (the paper's numbering; index 0 of `FormationMeasurement::usvs`).
//!
//! Columns, in order ([`Columns::names`]):
//!
//! * `t` (s): the controller's time (`FormationMeasurement::t`);
//! * per USV i = 1..n, `usv{i}_` + [`UsvRow::COLUMNS`]: `x`, `y`, `psi`, `u`, `v`, `r`
//!   (state), `p_d_x`, `p_d_y` (desired point), `e_p_x`, `e_p_y`, `e_p_norm` (position error,
//!   eq 19), `e_psi` (heading error), `dhat_p_x`, `dhat_p_y` (position-loop estimate),
//!   `dhat_v_u`, `dhat_v_v`, `dhat_v_r` (velocity/yaw-loop estimate), `tau_u`, `tau_v`,
//!   `tau_r` (force command), `v_d_u`, `v_d_v` (desired body velocity, eq 21), `psi_d`
//!   (desired heading), `speed_cmd`, `turn_rate_cmd` (speed-and-turn-rate output);
//! * with a UAV, `uav_` + each of [`UavRow::VECTORS`] + `_x`, `_y`, `_z` (altitude up): `p`,
//!   `v`, `target`, `e` (eq 30), `path` (evolution path Y, eq 34), `eps` (eq 35), `funnel`
//!   (p, eq 32), `z` (eq 36), `s` (eq 44), `rho_hat`, `c_hat`, `d_hat`, `force` (F, eq 45),
//!   `alpha_f` (eq 42); then `uav_clips`, `uav_reanchors` (counts);
//! * with the plant's truth (simulation only), `uav_true_rho_{x,y,z}`, `uav_true_c_{x,y,z}`.
//!
//! The truth columns exist only in a table made with `truth: true`: the live service has no
//! plant truth, so its table has no such columns rather than zeros or NaN.
//!
//! Use, the same in the experiment and the service:
//!
//! ```
//! # use controller::record::{Columns, StepRow};
//! # use controller::types::{FormationCommand, FormationMeasurement};
//! # use controller::status::FormationStatus;
//! # let (m, c, s) = (
//! #     FormationMeasurement { usvs: vec![Default::default(); 4], ..Default::default() },
//! #     FormationCommand { usvs: vec![Default::default(); 4], ..Default::default() },
//! #     FormationStatus { usvs: vec![Default::default(); 4], ..Default::default() },
//! # );
//! let columns = Columns { usvs: 4, uav: true, truth: false };
//! let mut out: Vec<u8> = Vec::new(); // a BufWriter<File> in practice
//! columns.write_header(&mut out)?;
//! let mut row = StepRow::new(columns); // once; reused for every step
//! // each step:
//! row.fill(&m, &c, &s, None);
//! row.write_csv(&mut out)?;
//! # Ok::<(), std::io::Error>(())
//! ```
//!
//! Writing a row allocates nothing: numbers go through `write!` into the caller's writer, in
//! Rust's shortest round-trip form (a value read back is the value written).

use std::io::{self, Write};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::experiment::{PlantTruth, Sample};
use crate::status::FormationStatus;
use crate::types::{FormationCommand, FormationMeasurement};

/// Which columns a table has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Columns {
    /// Number of USVs (the leader first).
    pub usvs: usize,
    /// Whether the UAV's columns are there.
    pub uav: bool,
    /// Whether the plant's truth columns are there (needs `uav`).
    pub truth: bool,
}

impl Columns {
    /// The columns a row holds.
    pub fn of(row: &StepRow) -> Self {
        Self {
            usvs: row.usvs.len(),
            uav: row.uav.is_some(),
            truth: row.uav.as_ref().is_some_and(|u| u.truth.is_some()),
        }
    }

    /// Number of columns.
    pub fn len(&self) -> usize {
        let uav = if self.uav {
            3 * UavRow::VECTORS.len() + UavRow::COUNTS.len()
        } else {
            0
        };
        let truth = if self.uav && self.truth {
            3 * UavTruthRow::VECTORS.len()
        } else {
            0
        };
        1 + self.usvs * UsvRow::COLUMNS.len() + uav + truth
    }

    /// Always false: there is the time column.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The column names, in order (see the module's documentation).
    pub fn names(&self) -> Vec<String> {
        let mut cols = Vec::with_capacity(self.len());
        cols.push("t".to_string());
        for i in 1..=self.usvs {
            cols.extend(UsvRow::COLUMNS.iter().map(|c| format!("usv{i}_{c}")));
        }
        if self.uav {
            for v in UavRow::VECTORS {
                cols.extend(AXES.iter().map(|a| format!("uav_{v}_{a}")));
            }
            cols.extend(UavRow::COUNTS.iter().map(|c| format!("uav_{c}")));
            if self.truth {
                for v in UavTruthRow::VECTORS {
                    cols.extend(AXES.iter().map(|a| format!("uav_{v}_{a}")));
                }
            }
        }
        cols
    }

    /// Writes the header line (names joined by commas, then a newline).
    pub fn write_header<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        writeln!(w, "{}", self.names().join(","))
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// One USV's columns (the fields are named as the columns, without `usv{i}_`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvRow {
    pub x: f64,
    pub y: f64,
    pub psi: f64,
    pub u: f64,
    pub v: f64,
    pub r: f64,
    pub p_d_x: f64,
    pub p_d_y: f64,
    pub e_p_x: f64,
    pub e_p_y: f64,
    pub e_p_norm: f64,
    pub e_psi: f64,
    pub dhat_p_x: f64,
    pub dhat_p_y: f64,
    pub dhat_v_u: f64,
    pub dhat_v_v: f64,
    pub dhat_v_r: f64,
    pub tau_u: f64,
    pub tau_v: f64,
    pub tau_r: f64,
    pub v_d_u: f64,
    pub v_d_v: f64,
    pub psi_d: f64,
    pub speed_cmd: f64,
    pub turn_rate_cmd: f64,
}

impl UsvRow {
    /// The column suffixes, in the order of [`UsvRow::values`].
    pub const COLUMNS: [&'static str; 25] = [
        "x",
        "y",
        "psi",
        "u",
        "v",
        "r",
        "p_d_x",
        "p_d_y",
        "e_p_x",
        "e_p_y",
        "e_p_norm",
        "e_psi",
        "dhat_p_x",
        "dhat_p_y",
        "dhat_v_u",
        "dhat_v_v",
        "dhat_v_r",
        "tau_u",
        "tau_v",
        "tau_r",
        "v_d_u",
        "v_d_v",
        "psi_d",
        "speed_cmd",
        "turn_rate_cmd",
    ];

    /// The values in the order of [`UsvRow::COLUMNS`].
    pub fn values(&self) -> [f64; 25] {
        [
            self.x,
            self.y,
            self.psi,
            self.u,
            self.v,
            self.r,
            self.p_d_x,
            self.p_d_y,
            self.e_p_x,
            self.e_p_y,
            self.e_p_norm,
            self.e_psi,
            self.dhat_p_x,
            self.dhat_p_y,
            self.dhat_v_u,
            self.dhat_v_v,
            self.dhat_v_r,
            self.tau_u,
            self.tau_v,
            self.tau_r,
            self.v_d_u,
            self.v_d_v,
            self.psi_d,
            self.speed_cmd,
            self.turn_rate_cmd,
        ]
    }
}

/// The UAV's columns: 3-vectors [x, y, z] (altitude up) and two counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UavRow {
    pub p: [f64; 3],
    pub v: [f64; 3],
    pub target: [f64; 3],
    pub e: [f64; 3],
    pub path: [f64; 3],
    pub eps: [f64; 3],
    pub funnel: [f64; 3],
    pub z: [f64; 3],
    pub s: [f64; 3],
    pub rho_hat: [f64; 3],
    pub c_hat: [f64; 3],
    pub d_hat: [f64; 3],
    pub force: [f64; 3],
    pub alpha_f: [f64; 3],
    /// Guard clips since the start (funnel violations).
    pub clips: u64,
    /// Re-anchorings of the funnel since the start (improved profile).
    pub reanchors: u64,
    /// The plant's fault, when the plant is simulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<UavTruthRow>,
}

impl UavRow {
    /// The vectors' column stems, in the order of [`UavRow::vectors`].
    pub const VECTORS: [&'static str; 14] = [
        "p", "v", "target", "e", "path", "eps", "funnel", "z", "s", "rho_hat", "c_hat", "d_hat",
        "force", "alpha_f",
    ];
    /// The counts' columns, after the vectors.
    pub const COUNTS: [&'static str; 2] = ["clips", "reanchors"];

    /// The vectors in the order of [`UavRow::VECTORS`].
    pub fn vectors(&self) -> [&[f64; 3]; 14] {
        [
            &self.p,
            &self.v,
            &self.target,
            &self.e,
            &self.path,
            &self.eps,
            &self.funnel,
            &self.z,
            &self.s,
            &self.rho_hat,
            &self.c_hat,
            &self.d_hat,
            &self.force,
            &self.alpha_f,
        ]
    }
}

/// The fault the simulated plant applies to the UAV ([`PlantTruth`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UavTruthRow {
    /// Actuator efficiency rho per axis.
    pub true_rho: [f64; 3],
    /// Actuator bias c per axis (N).
    pub true_c: [f64; 3],
}

impl UavTruthRow {
    /// The vectors' column stems.
    pub const VECTORS: [&'static str; 2] = ["true_rho", "true_c"];
}

impl From<&PlantTruth> for UavTruthRow {
    fn from(t: &PlantTruth) -> Self {
        Self {
            true_rho: v3(&t.uav_rho),
            true_c: v3(&t.uav_bias),
        }
    }
}

/// The controller's state of one step: measurement, command, status and, in simulation, the
/// plant's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StepRow {
    /// The controller's time (s).
    pub t: f64,
    /// The USVs in formation order: `usvs[0]` is `usv1`, the leader.
    pub usvs: Vec<UsvRow>,
    /// The UAV, when the table has one.
    pub uav: Option<UavRow>,
}

impl StepRow {
    /// A row of zeros with the given columns, to be [`fill`](Self::fill)ed at every step.
    pub fn new(columns: Columns) -> Self {
        Self {
            t: 0.0,
            usvs: vec![UsvRow::default(); columns.usvs],
            uav: columns.uav.then(|| UavRow {
                truth: columns.truth.then(UavTruthRow::default),
                ..UavRow::default()
            }),
        }
    }

    /// The row of an experiment's sample (the UAV and the truth included).
    pub fn from_sample(s: &Sample<'_>) -> Self {
        let mut row = Self::new(Columns {
            usvs: s.measurement.usvs.len(),
            uav: true,
            truth: true,
        });
        row.fill_from_sample(s);
        row
    }

    /// [`fill`](Self::fill) from an experiment's sample.
    pub fn fill_from_sample(&mut self, s: &Sample<'_>) {
        self.fill(s.measurement, s.command, s.status, Some(&s.truth));
    }

    /// Overwrites the row with one step's state, keeping its columns: the UAV's part only if
    /// the row has one, the truth only if the row has truth columns (`None` then leaves the
    /// previous values). A step with a different number of USVs resizes the row (the only case
    /// that allocates); a vehicle missing from `command` or `status` reads as zeros.
    pub fn fill(
        &mut self,
        m: &FormationMeasurement,
        c: &FormationCommand,
        st: &FormationStatus,
        truth: Option<&PlantTruth>,
    ) {
        self.t = m.t;
        self.usvs.resize(m.usvs.len(), UsvRow::default());
        for (i, (row, um)) in self.usvs.iter_mut().zip(&m.usvs).enumerate() {
            let uc = c.usvs.get(i).copied().unwrap_or_default();
            let us = st.usvs.get(i).copied().unwrap_or_default();
            *row = UsvRow {
                x: um.eta.x,
                y: um.eta.y,
                psi: um.eta.z,
                u: um.nu.x,
                v: um.nu.y,
                r: um.nu.z,
                p_d_x: us.p_d.x,
                p_d_y: us.p_d.y,
                e_p_x: us.e_p.x,
                e_p_y: us.e_p.y,
                e_p_norm: us.e_p.norm(),
                e_psi: us.e_psi,
                dhat_p_x: us.d_hat_p.x,
                dhat_p_y: us.d_hat_p.y,
                dhat_v_u: us.d_hat_v.x,
                dhat_v_v: us.d_hat_v.y,
                dhat_v_r: us.d_hat_v.z,
                tau_u: uc.tau.x,
                tau_v: uc.tau.y,
                tau_r: uc.tau.z,
                v_d_u: uc.v_body.x,
                v_d_v: uc.v_body.y,
                psi_d: uc.psi_d,
                speed_cmd: uc.speed,
                turn_rate_cmd: uc.turn_rate,
            };
        }
        if let Some(row) = self.uav.as_mut() {
            let u = &st.uav;
            let truth = match (row.truth, truth) {
                (Some(_), Some(t)) => Some(UavTruthRow::from(t)),
                (kept, _) => kept,
            };
            *row = UavRow {
                p: v3(&m.uav.p),
                v: v3(&m.uav.v),
                target: v3(&u.target),
                e: v3(&u.e),
                path: v3(&u.path),
                eps: v3(&u.eps),
                funnel: v3(&u.funnel),
                z: v3(&u.z),
                s: v3(&u.s),
                rho_hat: v3(&u.rho_hat),
                c_hat: v3(&u.c_hat),
                d_hat: v3(&u.d_hat),
                force: v3(&c.uav.force),
                alpha_f: v3(&c.uav.velocity),
                clips: u.clips,
                reanchors: u.reanchors,
                truth,
            };
        }
    }

    /// Writes the row as one CSV line (newline included) in the order of
    /// [`Columns::of`]`(self).names()`. Allocates nothing.
    pub fn write_csv<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        write!(w, "{}", self.t)?;
        for u in &self.usvs {
            for v in u.values() {
                write!(w, ",{v}")?;
            }
        }
        if let Some(u) = &self.uav {
            for v in u.vectors() {
                write!(w, ",{},{},{}", v[0], v[1], v[2])?;
            }
            write!(w, ",{},{}", u.clips, u.reanchors)?;
            if let Some(t) = &u.truth {
                for v in [&t.true_rho, &t.true_c] {
                    write!(w, ",{},{},{}", v[0], v[1], v[2])?;
                }
            }
        }
        writeln!(w)
    }
}

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::{UavStatus, UsvStatus};
    use crate::types::{UavCommand, UavMeasurement, UsvCommand, UsvMeasurement};
    use nalgebra::Vector2;

    fn step(n: usize) -> (FormationMeasurement, FormationCommand, FormationStatus) {
        let m = FormationMeasurement {
            t: 1.25,
            usvs: (0..n)
                .map(|i| UsvMeasurement {
                    eta: Vector3::new(i as f64, 2.0, 0.5),
                    nu: Vector3::new(1.0, 0.0, -0.1),
                    ..Default::default()
                })
                .collect(),
            uav: UavMeasurement {
                p: Vector3::new(1.0, 2.0, 10.0),
                ..Default::default()
            },
        };
        let c = FormationCommand {
            usvs: vec![
                UsvCommand {
                    tau: Vector3::new(5.0, 0.0, 1.0),
                    v_body: Vector2::new(0.5, 0.0),
                    ..Default::default()
                };
                n
            ],
            uav: UavCommand {
                force: Vector3::new(0.0, 0.0, 9.81),
                velocity: Vector3::new(0.1, 0.2, 0.3),
            },
        };
        let st = FormationStatus {
            usvs: vec![
                UsvStatus {
                    e_p: Vector2::new(3.0, 4.0),
                    ..Default::default()
                };
                n
            ],
            uav: UavStatus {
                clips: 2,
                ..Default::default()
            },
        };
        (m, c, st)
    }

    #[test]
    fn names_number_the_boats_from_one() {
        let c = Columns {
            usvs: 4,
            uav: true,
            truth: true,
        };
        let names = c.names();
        assert_eq!(names.len(), c.len());
        assert_eq!(names.len(), 1 + 4 * 25 + 14 * 3 + 2 + 2 * 3);
        assert_eq!(names[0], "t");
        assert_eq!(names[1], "usv1_x");
        assert!(names.contains(&"usv4_e_p_norm".to_string()));
        assert!(!names.iter().any(|n| n.starts_with("usv0_")));
        assert_eq!(names.last().map(String::as_str), Some("uav_true_c_z"));
        let service = Columns {
            usvs: 2,
            uav: false,
            truth: false,
        };
        assert_eq!(service.names().len(), 1 + 2 * 25);
    }

    #[test]
    fn a_row_has_as_many_fields_as_its_header() {
        let (m, c, st) = step(4);
        for (uav, truth) in [(true, true), (true, false), (false, false)] {
            let cols = Columns {
                usvs: 4,
                uav,
                truth,
            };
            let mut row = StepRow::new(cols);
            row.fill(&m, &c, &st, Some(&PlantTruth::default()));
            assert_eq!(Columns::of(&row), cols);
            let mut out = Vec::new();
            row.write_csv(&mut out).unwrap();
            let line = String::from_utf8(out).unwrap();
            let fields: Vec<&str> = line.trim_end().split(',').collect();
            assert_eq!(fields.len(), cols.len(), "{cols:?}");
            assert!(fields.iter().all(|f| f.parse::<f64>().is_ok()), "{line}");
            let names = cols.names();
            let at = |n: &str| fields[names.iter().position(|c| c == n).unwrap()];
            assert_eq!(at("t"), "1.25");
            assert_eq!(at("usv2_x"), "1");
            assert_eq!(at("usv1_e_p_norm"), "5");
            assert_eq!(at("usv3_v_d_u"), "0.5");
            if uav {
                assert_eq!(at("uav_p_z"), "10");
                assert_eq!(at("uav_alpha_f_y"), "0.2");
                assert_eq!(at("uav_clips"), "2");
            }
        }
    }

    #[test]
    fn serde_field_names_are_the_column_names() {
        let row = StepRow::new(Columns {
            usvs: 1,
            uav: true,
            truth: true,
        });
        let v = serde_json::to_value(&row).unwrap();
        let usv = v["usvs"][0].as_object().unwrap();
        assert_eq!(usv.len(), UsvRow::COLUMNS.len());
        assert!(UsvRow::COLUMNS.iter().all(|c| usv.contains_key(*c)));
        let uav = v["uav"].as_object().unwrap();
        for c in UavRow::VECTORS.iter().chain(&UavRow::COUNTS) {
            assert!(uav.contains_key(*c), "{c}");
        }
        let truth = uav["truth"].as_object().unwrap();
        assert!(UavTruthRow::VECTORS.iter().all(|c| truth.contains_key(*c)));
        let back: StepRow = serde_json::from_value(v).unwrap();
        assert_eq!(back, row);
    }

    #[test]
    fn fill_keeps_the_columns_and_sample_matches() {
        let (m, c, st) = step(3);
        let mut row = StepRow::new(Columns {
            usvs: 3,
            uav: false,
            truth: false,
        });
        row.fill(&m, &c, &st, Some(&PlantTruth::default()));
        assert!(row.uav.is_none());
        let truth = PlantTruth {
            uav_rho: Vector3::new(0.8, 1.0, 1.0),
            uav_bias: Vector3::zeros(),
        };
        let s = Sample {
            measurement: &m,
            command: &c,
            status: &st,
            truth,
        };
        let full = StepRow::from_sample(&s);
        assert_eq!(
            full.uav.and_then(|u| u.truth).map(|t| t.true_rho),
            Some([0.8, 1.0, 1.0])
        );
        assert_eq!(full.usvs, row.usvs);
    }
}
