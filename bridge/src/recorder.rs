//! Recording, as a task of its own so that no file write ever waits in the control path.
//!
//! Three files share one base name (`logs/bridge-<unix s>`):
//!
//! * `.tlog`: every MAVLink frame in and out (the standard telemetry log: an 8-byte
//!   big-endian timestamp in microseconds since the Unix epoch, then the raw frame, repeated;
//!   pymavlink's `mavutil.mavlink_connection("x.tlog")` reads it). The stamps are the
//!   service clock's (`service::clock`), so they are the exact times the service saw.
//! * `.csv`: the controller's state at each control step (`controller::record`'s columns:
//!   `t` is the mission time, boats from 1).
//! * `.control.jsonl`: what the control loop was told besides telemetry ([`ControlEvent`]),
//!   one JSON object per line; with the tlog, enough to replay the mission (`bridge replay`).
//!
//! The service hands records over a bounded channel ([`Recorder`]); when it is full a record
//! is dropped and counted rather than the service blocked. The task writes through 64 KiB
//! buffers, flushes every second and at the end.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use tokio::fs::File;
use tokio::io::{AsyncWriteExt, BufWriter};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use crate::config::Config;
use crate::handle::{FormationDef, MissionDef};
use crate::mission::plan::Roles;

/// Records the channel holds before the service drops them (about 10 s of a 5-vehicle
/// mission at 100 Hz).
const CAPACITY: usize = 1 << 15;

/// Frames in and out, counted, and records dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub frames_in: u64,
    pub frames_out: u64,
    /// Records the service could not hand over (channel full) or the task could not write.
    pub dropped: u64,
}

/// What the control loop was told, with when (service clock, us) and how many inbound
/// frames the service had ingested by then (so a replay applies it between the same two
/// frames).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Stamped {
    pub t_us: u64,
    pub frames_in: u64,
    #[serde(flatten)]
    pub event: ControlEvent,
}

/// One line of the control log.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum ControlEvent {
    /// The first line: the configuration, the roles and the Unix time of the service's start.
    Header {
        unix_start_us: u64,
        config: Box<Config>,
        roles: Roles,
    },
    /// A control loop was built for this mission and formation (a start, a new mission).
    Mission {
        mission: Box<MissionDef>,
        formation: FormationDef,
    },
    /// The run started (or resumed).
    Running { resume: bool },
    /// A live formation change.
    Formation { formation: FormationDef },
    /// A control tick; `stale` is the failsafe's verdict (the tick paused).
    Tick { stale: Option<String> },
}

enum Record {
    Frame {
        unix_us: u64,
        raw: Arc<Vec<u8>>,
        inbound: bool,
    },
    Row(Vec<u8>),
    Event(Stamped),
}

/// The paths of one recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paths {
    pub tlog: PathBuf,
    pub csv: PathBuf,
    pub control: PathBuf,
}

impl Paths {
    /// The files of base name `base` (no extension).
    pub fn of(base: &Path) -> Self {
        Self {
            tlog: base.with_extension("tlog"),
            csv: base.with_extension("csv"),
            control: base.with_extension("control.jsonl"),
        }
    }

    /// The files that belong to the tlog `tlog`.
    pub fn of_tlog(tlog: &Path) -> Self {
        Self::of(&tlog.with_extension(""))
    }
}

/// The service's side of the recorder.
pub struct Recorder {
    tx: mpsc::Sender<Record>,
    dropped: u64,
    paths: Paths,
    task: JoinHandle<Counts>,
}

impl Recorder {
    /// Creates the three files (the CSV with its header line `csv_header`) and starts the
    /// task.
    pub async fn create(base: &Path, csv_header: &[u8]) -> std::io::Result<Self> {
        let paths = Paths::of(base);
        if let Some(dir) = base.parent() {
            tokio::fs::create_dir_all(dir).await?;
        }
        let open = |p: &Path| {
            let p = p.to_path_buf();
            async move {
                Ok::<_, std::io::Error>(BufWriter::with_capacity(1 << 16, File::create(p).await?))
            }
        };
        let tlog = open(&paths.tlog).await?;
        let mut csv = open(&paths.csv).await?;
        csv.write_all(csv_header).await?;
        let control = open(&paths.control).await?;
        let (tx, rx) = mpsc::channel(CAPACITY);
        let task = tokio::spawn(write_loop(rx, tlog, csv, control));
        Ok(Self {
            tx,
            dropped: 0,
            paths,
            task,
        })
    }

    pub fn paths(&self) -> &Paths {
        &self.paths
    }

    fn put(&mut self, r: Record) {
        if self.tx.try_send(r).is_err() {
            self.dropped += 1;
            if self.dropped.is_power_of_two() {
                tracing::warn!(dropped = self.dropped, "recorder behind: records dropped");
            }
        }
    }

    /// A frame in (`inbound`) or out, stamped `unix_us`.
    pub fn frame(&mut self, unix_us: u64, raw: Arc<Vec<u8>>, inbound: bool) {
        self.put(Record::Frame {
            unix_us,
            raw,
            inbound,
        });
    }

    /// One CSV line (its newline included).
    pub fn row(&mut self, line: Vec<u8>) {
        self.put(Record::Row(line));
    }

    /// One control-log line.
    pub fn event(&mut self, e: Stamped) {
        self.put(Record::Event(e));
    }

    /// Writes what is queued, flushes, closes; the counts.
    pub async fn close(self) -> Counts {
        drop(self.tx);
        let mut counts = self.task.await.unwrap_or_default();
        counts.dropped += self.dropped;
        counts
    }
}

async fn write_loop(
    mut rx: mpsc::Receiver<Record>,
    mut tlog: BufWriter<File>,
    mut csv: BufWriter<File>,
    mut control: BufWriter<File>,
) -> Counts {
    let mut counts = Counts::default();
    let mut failed = false;
    let mut flush = tokio::time::interval(std::time::Duration::from_secs(1));
    flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        let r = tokio::select! {
            r = rx.recv() => match r {
                Some(r) => r,
                None => break,
            },
            _ = flush.tick() => {
                for out in [&mut tlog, &mut csv, &mut control] {
                    if let Err(e) = out.flush().await {
                        tracing::error!(error = %e, "recording flush failed");
                    }
                }
                continue;
            }
        };
        if failed {
            counts.dropped += 1;
            continue;
        }
        let written = match &r {
            Record::Frame {
                unix_us,
                raw,
                inbound,
            } => {
                let w = async {
                    tlog.write_all(&unix_us.to_be_bytes()).await?;
                    tlog.write_all(raw).await
                }
                .await;
                if w.is_ok() {
                    if *inbound {
                        counts.frames_in += 1;
                    } else {
                        counts.frames_out += 1;
                    }
                }
                w
            }
            Record::Row(line) => csv.write_all(line).await,
            Record::Event(e) => match serde_json::to_string(e) {
                Ok(mut line) => {
                    line.push('\n');
                    control.write_all(line.as_bytes()).await
                }
                Err(e) => Err(std::io::Error::other(e)),
            },
        };
        if let Err(e) = written {
            tracing::error!(error = %e, "recording write failed; recording stops");
            failed = true;
            counts.dropped += 1;
        }
    }
    for out in [&mut tlog, &mut csv, &mut control] {
        if let Err(e) = out.flush().await {
            tracing::error!(error = %e, "recording flush failed");
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn tlog_layout_is_timestamp_then_frame_and_the_logs_are_lines() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("a");
        let mut r = Recorder::create(&base, b"t,x\n").await.unwrap();
        r.frame(1_700_000_000_000_001, Arc::new(vec![0xFD, 1, 2, 3]), true);
        r.frame(1_700_000_000_000_002, Arc::new(vec![0xFE, 9]), false);
        r.row(b"0.5,1.25\n".to_vec());
        r.event(Stamped {
            t_us: 7,
            frames_in: 1,
            event: ControlEvent::Tick { stale: None },
        });
        let paths = r.paths().clone();
        let counts = r.close().await;
        assert_eq!(
            counts,
            Counts {
                frames_in: 1,
                frames_out: 1,
                dropped: 0
            }
        );
        let bytes = std::fs::read(&paths.tlog).unwrap();
        assert_eq!(bytes.len(), 8 + 4 + 8 + 2);
        let ts = u64::from_be_bytes(bytes[..8].try_into().unwrap());
        assert_eq!(ts, 1_700_000_000_000_001);
        assert_eq!(&bytes[8..12], &[0xFD, 1, 2, 3]);
        let text = std::fs::read_to_string(&paths.csv).unwrap();
        assert_eq!(text, "t,x\n0.5,1.25\n");
        let log = std::fs::read_to_string(&paths.control).unwrap();
        let back: Stamped = serde_json::from_str(log.trim()).unwrap();
        assert!(matches!(back.event, ControlEvent::Tick { stale: None }));
        assert_eq!(paths, Paths::of_tlog(&paths.tlog));
    }
}
