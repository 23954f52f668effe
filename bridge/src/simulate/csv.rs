//! `timeseries.csv`: one row per control step, every vehicle's state, errors, funnel bounds,
//! estimates and commands, with a header.
//!
//! Columns (USVs numbered from 1 as in the paper; `usv1` is the leader):
//!
//! * `t` (s);
//! * per USV i: `usv{i}_x`, `_y`, `_psi`, `_u`, `_v`, `_r` (state), `_p_d_x`, `_p_d_y` (desired
//!   point), `_e_p_x`, `_e_p_y`, `_e_p_norm` (position error), `_e_psi` (heading error),
//!   `_dhat_p_x`, `_dhat_p_y` (position-loop estimate), `_dhat_v_u`, `_dhat_v_v`, `_dhat_v_r`
//!   (velocity/yaw-loop estimate), `_tau_u`, `_tau_v`, `_tau_r` (applied force command);
//! * UAV, each with `_x`, `_y`, `_z` (altitude up): `uav_p`, `uav_v`, `uav_target`, `uav_e`,
//!   `uav_path` (evolution path Y), `uav_eps`, `uav_funnel` (p), `uav_z` (transformed error),
//!   `uav_s`, `uav_rho_hat`, `uav_c_hat`, `uav_d_hat`, `uav_force` (F), `uav_true_rho`,
//!   `uav_true_c` (the plant's fault).
//!
//! Rows are written with `write!` into a `BufWriter`: nothing is allocated per row.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use controller::experiment::Sample;
use nalgebra::{Vector2, Vector3};

const USV_COLUMNS: [&str; 20] = [
    "x", "y", "psi", "u", "v", "r", "p_d_x", "p_d_y", "e_p_x", "e_p_y", "e_p_norm", "e_psi",
    "dhat_p_x", "dhat_p_y", "dhat_v_u", "dhat_v_v", "dhat_v_r", "tau_u", "tau_v", "tau_r",
];

const UAV_VECTORS: [&str; 15] = [
    "p", "v", "target", "e", "path", "eps", "funnel", "z", "s", "rho_hat", "c_hat", "d_hat",
    "force", "true_rho", "true_c",
];

/// The header's column names for `n_usv` USVs, in order.
pub fn columns(n_usv: usize) -> Vec<String> {
    let mut cols = vec!["t".to_string()];
    for i in 1..=n_usv {
        cols.extend(USV_COLUMNS.iter().map(|c| format!("usv{i}_{c}")));
    }
    for v in UAV_VECTORS {
        cols.extend(["x", "y", "z"].iter().map(|a| format!("uav_{v}_{a}")));
    }
    cols
}

/// Streams the rows of one run to `timeseries.csv`.
pub struct TimeseriesWriter {
    out: BufWriter<File>,
    n_usv: usize,
    rows: u64,
}

impl TimeseriesWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, n_usv: usize) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, File::create(path)?);
        writeln!(out, "{}", columns(n_usv).join(","))?;
        Ok(Self {
            out,
            n_usv,
            rows: 0,
        })
    }

    /// Writes one row. A sample with a different number of USVs than the header is an error.
    pub fn write(&mut self, s: &Sample<'_>) -> io::Result<()> {
        let m = s.measurement;
        let c = s.command;
        let st = s.status;
        if m.usvs.len() != self.n_usv || c.usvs.len() != self.n_usv || st.usvs.len() != self.n_usv {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "sample has a different number of USVs than the CSV header",
            ));
        }
        let w = &mut self.out;
        write!(w, "{}", m.t)?;
        for ((um, uc), us) in m.usvs.iter().zip(&c.usvs).zip(&st.usvs) {
            v3(w, &um.eta)?;
            v3(w, &um.nu)?;
            v2(w, &us.p_d)?;
            v2(w, &us.e_p)?;
            write!(w, ",{},{}", us.e_p.norm(), us.e_psi)?;
            v2(w, &us.d_hat_p)?;
            v3(w, &us.d_hat_v)?;
            v3(w, &uc.tau)?;
        }
        let u = &st.uav;
        v3(w, &m.uav.p)?;
        v3(w, &m.uav.v)?;
        for x in [
            &u.target, &u.e, &u.path, &u.eps, &u.funnel, &u.z, &u.s, &u.rho_hat, &u.c_hat, &u.d_hat,
        ] {
            v3(w, x)?;
        }
        v3(w, &c.uav.force)?;
        v3(w, &s.truth.uav_rho)?;
        v3(w, &s.truth.uav_bias)?;
        writeln!(w)?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes the file.
    pub fn finish(mut self) -> io::Result<u64> {
        self.out.flush()?;
        Ok(self.rows)
    }
}

fn v2(w: &mut impl Write, v: &Vector2<f64>) -> io::Result<()> {
    write!(w, ",{},{}", v.x, v.y)
}

fn v3(w: &mut impl Write, v: &Vector3<f64>) -> io::Result<()> {
    write!(w, ",{},{},{}", v.x, v.y, v.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_counts() {
        let c = columns(4);
        assert_eq!(c.len(), 1 + 4 * 20 + 15 * 3);
        assert!(c.contains(&"usv2_e_p_x".to_string()));
        assert!(c.contains(&"uav_e_z".to_string()));
    }
}
