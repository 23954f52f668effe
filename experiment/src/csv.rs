//! `timeseries.csv`: one row per control step, with a header, in the columns of
//! `controller::record` (the live service's controller CSV uses the same row type).
//!
//! The table has every USV (`usv1` = the leader, `usv1_x` ... `usv1_turn_rate_cmd`, then
//! `usv2_...`), the UAV (`uav_p_x` ... `uav_alpha_f_z`, `uav_clips`, `uav_reanchors`) and the
//! plant's truth (`uav_true_rho_{x,y,z}`, `uav_true_c_{x,y,z}`): `controller::record` lists
//! them with their meaning.
//!
//! One [`StepRow`] is refilled at every step and written into a `BufWriter`: nothing is
//! allocated per row.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use controller::experiment::Sample;
use controller::record::{Columns, StepRow};

/// The columns of an experiment's table of `n_usv` USVs.
pub fn columns(n_usv: usize) -> Columns {
    Columns {
        usvs: n_usv,
        uav: true,
        truth: true,
    }
}

/// Streams the rows of one run to `timeseries.csv`.
pub struct TimeseriesWriter {
    out: BufWriter<File>,
    row: StepRow,
    rows: u64,
}

impl TimeseriesWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, n_usv: usize) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, File::create(path)?);
        let cols = columns(n_usv);
        cols.write_header(&mut out)?;
        Ok(Self {
            out,
            row: StepRow::new(cols),
            rows: 0,
        })
    }

    /// Writes one row. A sample with a different number of USVs than the header is an error.
    pub fn write(&mut self, s: &Sample<'_>) -> io::Result<()> {
        let n = self.row.usvs.len();
        if s.measurement.usvs.len() != n || s.command.usvs.len() != n || s.status.usvs.len() != n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "sample has a different number of USVs than the CSV header",
            ));
        }
        self.row.fill_from_sample(s);
        self.row.write_csv(&mut self.out)?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes the file; the number of rows written.
    pub fn finish(mut self) -> io::Result<u64> {
        self.out.flush()?;
        Ok(self.rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_counts() {
        let c = columns(4).names();
        assert_eq!(c.len(), 1 + 4 * 25 + 14 * 3 + 2 + 2 * 3);
        assert!(c.contains(&"usv2_e_p_x".to_string()));
        assert!(c.contains(&"uav_e_z".to_string()));
        assert!(c.contains(&"uav_true_rho_x".to_string()));
    }
}
