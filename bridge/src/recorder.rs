//! Recording: every MAVLink frame in and out to a `.tlog` (the standard telemetry log:
//! an 8-byte big-endian timestamp in microseconds since the Unix epoch, then the raw frame,
//! repeated; pymavlink's `mavutil.mavlink_connection("x.tlog")` reads it), and the
//! controller's state at each control tick to a CSV next to it.
//!
//! Writes go through 64 KiB buffers and are flushed every second by the service and at
//! shutdown; the tlog timestamp is wall-clock time (what log tools expect), the only place the
//! service reads the system clock.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Frames in and out, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub frames_in: u64,
    pub frames_out: u64,
}

/// The .tlog writer.
pub struct Tlog {
    path: PathBuf,
    out: BufWriter<File>,
    pub counts: Counts,
    failed: bool,
}

/// Microseconds since the Unix epoch, now.
pub fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

impl Tlog {
    pub fn create(path: &Path) -> io::Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(64 * 1024, File::create(path)?),
            counts: Counts::default(),
            failed: false,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one frame; `inbound` says which way it went (for the counts only).
    pub fn write(&mut self, raw: &[u8], inbound: bool) {
        if self.failed {
            return;
        }
        let r = self
            .out
            .write_all(&unix_us().to_be_bytes())
            .and_then(|()| self.out.write_all(raw));
        match r {
            Ok(()) => {
                if inbound {
                    self.counts.frames_in += 1;
                } else {
                    self.counts.frames_out += 1;
                }
            }
            Err(e) => {
                tracing::error!(path = %self.path.display(), error = %e, "tlog write failed; recording stops");
                self.failed = true;
            }
        }
    }

    pub fn flush(&mut self) {
        if let Err(e) = self.out.flush() {
            tracing::error!(path = %self.path.display(), error = %e, "tlog flush failed");
        }
    }
}

/// The controller CSV writer: a header line, then one row per tick.
pub struct Csv {
    out: BufWriter<File>,
    failed: bool,
}

impl Csv {
    pub fn create(path: &Path, header: &[String]) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(64 * 1024, File::create(path)?);
        writeln!(out, "{}", header.join(","))?;
        Ok(Self { out, failed: false })
    }

    pub fn row(&mut self, values: &[f64]) {
        if self.failed {
            return;
        }
        let mut line = String::with_capacity(values.len() * 10);
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&format!("{v:.6}"));
        }
        line.push('\n');
        if self.out.write_all(line.as_bytes()).is_err() {
            self.failed = true;
        }
    }

    pub fn flush(&mut self) {
        let _ = self.out.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tlog_layout_is_timestamp_then_frame() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.tlog");
        let mut t = Tlog::create(&path).unwrap();
        t.write(&[0xFD, 1, 2, 3], true);
        t.write(&[0xFE, 9], false);
        t.flush();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes.len(), 8 + 4 + 8 + 2);
        let ts = u64::from_be_bytes(bytes[..8].try_into().unwrap());
        assert!(ts > 1_600_000_000_000_000);
        assert_eq!(&bytes[8..12], &[0xFD, 1, 2, 3]);
        assert_eq!(
            t.counts,
            Counts {
                frames_in: 1,
                frames_out: 1
            }
        );
        let mut c = Csv::create(&dir.path().join("a.csv"), &["t".into(), "x".into()]).unwrap();
        c.row(&[0.5, 1.25]);
        c.flush();
        let text = std::fs::read_to_string(dir.path().join("a.csv")).unwrap();
        assert_eq!(text, "t,x\n0.500000,1.250000\n");
    }
}
