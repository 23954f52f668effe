//! Recording, as a task of its own so that no file write ever waits in the control path.
//!
//! Three files share one base name (`logs/bridge-<unix s>`):
//!
//! * `.tlog`: every MAVLink frame in and out (the standard telemetry log: an 8-byte
//!   big-endian timestamp in microseconds since the Unix epoch, then the raw frame, repeated;
//!   pymavlink's `mavutil.mavlink_connection("x.tlog")` reads it). The stamps are the
//!   service clock's (`crate::clock`), so they are the exact times the service saw.
//! * `.csv`: the controller's state at each control step (`controller::record`'s columns:
//!   `t` is the mission time, boats from 1).
//! * `.control.jsonl`: what the control loop was told besides telemetry ([`ControlEvent`]),
//!   one JSON object per line; with the tlog, enough to replay the mission (`bridge replay`).
//!
//! The service hands records over a bounded channel ([`Recorder`]); when it is full a record
//! is dropped and counted rather than the service blocked (also on a shared atomic,
//! [`Recorder::drops`], which the metrics read). The task writes through 64 KiB
//! buffers, flushes every second and at the end.
//!
//! Rotation ([`Rotation`], `[recording] max_file_mb`, `rotate_s`, `max_total_mb`): a
//! recording is a sequence of segments, the first named by the base (`bridge-<s>.tlog`), the
//! next ones `bridge-<s>.1.tlog`, `bridge-<s>.2.tlog`, ... (with their .csv and
//! .control.jsonl). The three files move on together, between two records, when one of them
//! has grown past `max_file_mb` or the segment is `rotate_s` old; then the oldest segments of
//! this recording are deleted until all of them together fit in `max_total_mb` (the segment
//! being written is never deleted). Every segment stands alone: its CSV starts with the
//! header line, its control log with the header (stamped with the inbound frames of the
//! segments before it) and a [`ControlEvent::Segment`] line carrying what the control loop
//! had been told (the mission and formation in force, the run started or not), so that
//! `bridge replay` can start from any segment ([`crate::replay`]).

use std::collections::VecDeque;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio::fs::File;
use tokio::io::{AsyncWriteExt, BufWriter};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use crate::config::{Config, RecordingConfig};
use crate::control::Freshness;
use crate::mission::plan::Roles;
use crate::model::{FormationDef, MissionDef};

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
    /// Segments written (1 without rotation) and segments deleted to keep `max_total_mb`.
    pub segments: u64,
    pub deleted: u64,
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
    /// A boat (lost) left the formation; the others go on.
    Left { sysid: u8 },
    /// A boat back in the formation from the offset `at` (the formation's axes), to its slot.
    Rejoined { sysid: u8, at: [f64; 2] },
    /// A control tick and the failsafe's verdict: `stale`, the tick paused; `unheard`, the
    /// boats the others went on without.
    Tick {
        stale: Option<String>,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        unheard: Vec<u8>,
    },
    /// The second line of segment `index` (from 1) of a rotated recording: the events
    /// before it that are still in force (the last mission with the formation since, and
    /// the last start of the run after it), for a replay that starts here.
    Segment {
        index: u32,
        carried: Vec<ControlEvent>,
    },
}

impl ControlEvent {
    /// The record of a control tick with the failsafe's verdict `fresh`.
    pub fn tick(fresh: Freshness) -> Self {
        Self::Tick {
            stale: fresh.pause,
            unheard: fresh.unheard,
        }
    }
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

/// The paths of one recording (of one segment of it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paths {
    pub tlog: PathBuf,
    pub csv: PathBuf,
    pub control: PathBuf,
}

/// `base` with `.ext` appended (not replacing a dotted suffix such as a segment number).
fn with_suffix(base: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(base.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

impl Paths {
    /// The files of base name `base` (no extension).
    pub fn of(base: &Path) -> Self {
        Self {
            tlog: with_suffix(base, "tlog"),
            csv: with_suffix(base, "csv"),
            control: with_suffix(base, "control.jsonl"),
        }
    }

    /// The files that belong to the tlog `tlog`.
    pub fn of_tlog(tlog: &Path) -> Self {
        Self::of(&Self::base_of(tlog))
    }

    /// The base name of the tlog `tlog` (its name without `.tlog`).
    fn base_of(tlog: &Path) -> PathBuf {
        match tlog.to_str().and_then(|s| s.strip_suffix(".tlog")) {
            Some(base) => PathBuf::from(base),
            None => tlog.with_extension(""),
        }
    }

    /// The files of segment `index` of the recording of base name `base` (0: the base).
    pub fn segment(base: &Path, index: u32) -> Self {
        if index == 0 {
            Self::of(base)
        } else {
            Self::of(&with_suffix(base, &index.to_string()))
        }
    }

    /// The recording's base name and the segment number of the tlog `tlog`.
    pub fn segment_of(tlog: &Path) -> (PathBuf, u32) {
        let base = Self::base_of(tlog);
        let split = base.to_str().and_then(|s| {
            let (root, n) = s.rsplit_once('.')?;
            let index = n.parse::<u32>().ok().filter(|i| *i > 0)?;
            Some((PathBuf::from(root), index))
        });
        split.unwrap_or((base, 0))
    }

    /// The files, deleted (a missing one is not an error).
    fn remove(&self) -> std::io::Result<()> {
        for p in [&self.tlog, &self.csv, &self.control] {
            match std::fs::remove_file(p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
                _ => {}
            }
        }
        Ok(())
    }
}

/// When a recording moves on to its next segment, and how much of it is kept (none: no
/// limit).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rotation {
    pub max_file_bytes: Option<u64>,
    pub max_age: Option<Duration>,
    pub max_total_bytes: Option<u64>,
}

impl Rotation {
    /// The rotation of `[recording]` (validated positive by `Config::validate`).
    pub fn of(cfg: &RecordingConfig) -> Self {
        let bytes = |mb: f64| (mb * 1e6).max(1.0) as u64;
        Self {
            max_file_bytes: cfg.max_file_mb.map(bytes),
            max_age: cfg
                .rotate_s
                .and_then(|s| Duration::try_from_secs_f64(s).ok()),
            max_total_bytes: cfg.max_total_mb.map(bytes),
        }
    }
}

/// The service's side of the recorder.
pub struct Recorder {
    tx: mpsc::Sender<Record>,
    dropped: u64,
    /// Every record dropped, by the service or the task, as it happens.
    drops: Arc<AtomicU64>,
    paths: Paths,
    task: JoinHandle<Counts>,
}

impl Recorder {
    /// Creates the three files of the first segment (the CSV with its header line
    /// `csv_header`) and starts the task.
    pub async fn create(
        base: &Path,
        csv_header: &[u8],
        rotation: Rotation,
    ) -> std::io::Result<Self> {
        if let Some(dir) = base.parent() {
            tokio::fs::create_dir_all(dir).await?;
        }
        let segment = Segment::create(base, 0, csv_header).await?;
        let paths = segment.paths.clone();
        let drops = Arc::new(AtomicU64::new(0));
        let writer = Writer {
            drops: drops.clone(),
            base: base.to_path_buf(),
            csv_header: csv_header.to_vec(),
            rotation,
            segment,
            closed: VecDeque::new(),
            carry: Carry::default(),
            counts: Counts {
                segments: 1,
                ..Counts::default()
            },
            failed: false,
        };
        let (tx, rx) = mpsc::channel(CAPACITY);
        let task = tokio::spawn(writer.run(rx));
        Ok(Self {
            tx,
            dropped: 0,
            drops,
            paths,
            task,
        })
    }

    /// The count of records dropped so far, live (the metrics read it).
    pub fn drops(&self) -> Arc<AtomicU64> {
        self.drops.clone()
    }

    /// The first segment's files.
    pub fn paths(&self) -> &Paths {
        &self.paths
    }

    fn put(&mut self, r: Record) {
        if self.tx.try_send(r).is_err() {
            self.dropped += 1;
            self.drops.fetch_add(1, Ordering::Relaxed);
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

/// The open files of one segment and the bytes written to each.
struct Segment {
    paths: Paths,
    files: [BufWriter<File>; 3],
    bytes: [u64; 3],
    opened: Instant,
}

const TLOG: usize = 0;
const CSV: usize = 1;
const CONTROL: usize = 2;

impl Segment {
    async fn create(base: &Path, index: u32, csv_header: &[u8]) -> std::io::Result<Self> {
        let paths = Paths::segment(base, index);
        let open = |p: &Path| {
            let p = p.to_path_buf();
            async move {
                Ok::<_, std::io::Error>(BufWriter::with_capacity(1 << 16, File::create(p).await?))
            }
        };
        let mut s = Self {
            files: [
                open(&paths.tlog).await?,
                open(&paths.csv).await?,
                open(&paths.control).await?,
            ],
            paths,
            bytes: [0; 3],
            opened: Instant::now(),
        };
        s.write(CSV, csv_header).await?;
        Ok(s)
    }

    async fn write(&mut self, file: usize, bytes: &[u8]) -> std::io::Result<()> {
        self.files[file].write_all(bytes).await?;
        self.bytes[file] += bytes.len() as u64;
        Ok(())
    }

    async fn line(&mut self, e: &Stamped) -> std::io::Result<()> {
        let mut line = serde_json::to_string(e).map_err(std::io::Error::other)?;
        line.push('\n');
        self.write(CONTROL, line.as_bytes()).await
    }

    async fn flush(&mut self) {
        for out in &mut self.files {
            if let Err(e) = out.flush().await {
                tracing::error!(error = %e, "recording flush failed");
            }
        }
    }

    fn total(&self) -> u64 {
        self.bytes.iter().sum()
    }
}

/// The control-log state a new segment starts with.
#[derive(Default)]
struct Carry {
    header: Option<Stamped>,
    mission: Option<(Box<MissionDef>, FormationDef)>,
    running: Option<bool>,
    t_us: u64,
}

impl Carry {
    fn see(&mut self, e: &Stamped) {
        self.t_us = e.t_us;
        match &e.event {
            ControlEvent::Header { .. } => self.header = Some(e.clone()),
            ControlEvent::Mission { mission, formation } => {
                self.mission = Some((mission.clone(), formation.clone()));
                self.running = None;
            }
            ControlEvent::Formation { formation } => {
                if let Some((_, f)) = self.mission.as_mut() {
                    *f = formation.clone();
                }
            }
            ControlEvent::Running { resume } => self.running = Some(*resume),
            // A later segment's controller starts with every boat in the formation.
            ControlEvent::Tick { .. }
            | ControlEvent::Segment { .. }
            | ControlEvent::Left { .. }
            | ControlEvent::Rejoined { .. } => {}
        }
    }

    /// The first two lines of segment `index`, whose tlog starts after `frames_in` inbound
    /// frames.
    fn lines(&self, index: u32, frames_in: u64) -> Vec<Stamped> {
        let Some(header) = &self.header else {
            return Vec::new();
        };
        let mut carried = Vec::new();
        if let Some((mission, formation)) = &self.mission {
            carried.push(ControlEvent::Mission {
                mission: mission.clone(),
                formation: formation.clone(),
            });
            if let Some(resume) = self.running {
                carried.push(ControlEvent::Running { resume });
            }
        }
        vec![
            Stamped {
                frames_in,
                ..header.clone()
            },
            Stamped {
                t_us: self.t_us,
                frames_in,
                event: ControlEvent::Segment { index, carried },
            },
        ]
    }
}

/// The task's side: the segment being written and the ones before it still on disk.
struct Writer {
    base: PathBuf,
    csv_header: Vec<u8>,
    rotation: Rotation,
    segment: Segment,
    /// Closed segments still kept, oldest first, with their sizes.
    closed: VecDeque<(Paths, u64)>,
    carry: Carry,
    counts: Counts,
    failed: bool,
    /// The recorder's live count of drops.
    drops: Arc<AtomicU64>,
}

impl Writer {
    async fn run(mut self, mut rx: mpsc::Receiver<Record>) -> Counts {
        let mut flush = tokio::time::interval(Duration::from_secs(1));
        flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            let r = tokio::select! {
                r = rx.recv() => match r {
                    Some(r) => r,
                    None => break,
                },
                _ = flush.tick() => {
                    self.segment.flush().await;
                    continue;
                }
            };
            if self.failed {
                self.counts.dropped += 1;
                self.drops.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let written = match self.rotate_if_due().await {
                Ok(()) => self.write(&r).await,
                Err(e) => Err(e),
            };
            if let Err(e) = written {
                tracing::error!(error = %e, "recording write failed; recording stops");
                self.failed = true;
                self.counts.dropped += 1;
                self.drops.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.segment.flush().await;
        self.counts
    }

    async fn write(&mut self, r: &Record) -> std::io::Result<()> {
        match r {
            Record::Frame {
                unix_us,
                raw,
                inbound,
            } => {
                let mut entry = Vec::with_capacity(8 + raw.len());
                entry.extend_from_slice(&unix_us.to_be_bytes());
                entry.extend_from_slice(raw);
                self.segment.write(TLOG, &entry).await?;
                if *inbound {
                    self.counts.frames_in += 1;
                } else {
                    self.counts.frames_out += 1;
                }
                Ok(())
            }
            Record::Row(line) => self.segment.write(CSV, line).await,
            Record::Event(e) => {
                self.carry.see(e);
                self.segment.line(e).await
            }
        }
    }

    fn due(&self) -> bool {
        let r = &self.rotation;
        let full = r
            .max_file_bytes
            .is_some_and(|max| self.segment.bytes.iter().any(|b| *b >= max));
        let old = r
            .max_age
            .is_some_and(|age| self.segment.opened.elapsed() >= age);
        // A segment without its header line yet cannot stand alone.
        (full || old) && self.carry.header.is_some()
    }

    /// Closes the segment and opens the next one when it is due, then deletes the oldest
    /// segments beyond `max_total_bytes`.
    async fn rotate_if_due(&mut self) -> std::io::Result<()> {
        if !self.due() {
            return Ok(());
        }
        let index = u32::try_from(self.counts.segments).unwrap_or(u32::MAX);
        let mut next = Segment::create(&self.base, index, &self.csv_header).await?;
        for line in self.carry.lines(index, self.counts.frames_in) {
            next.line(&line).await?;
        }
        let mut old = std::mem::replace(&mut self.segment, next);
        old.flush().await;
        self.closed.push_back((old.paths.clone(), old.total()));
        self.counts.segments += 1;
        tracing::info!(tlog = %self.segment.paths.tlog.display(), "recording: next segment");
        if let Some(max) = self.rotation.max_total_bytes {
            let mut total: u64 =
                self.segment.total() + self.closed.iter().map(|(_, b)| b).sum::<u64>();
            while total > max {
                let Some((paths, bytes)) = self.closed.pop_front() else {
                    break;
                };
                if let Err(e) = paths.remove() {
                    tracing::error!(error = %e, tlog = %paths.tlog.display(), "recording: segment not deleted");
                }
                self.counts.deleted += 1;
                total -= bytes;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn tlog_layout_is_timestamp_then_frame_and_the_logs_are_lines() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("a");
        let mut r = Recorder::create(&base, b"t,x\n", Rotation::default())
            .await
            .unwrap();
        r.frame(1_700_000_000_000_001, Arc::new(vec![0xFD, 1, 2, 3]), true);
        r.frame(1_700_000_000_000_002, Arc::new(vec![0xFE, 9]), false);
        r.row(b"0.5,1.25\n".to_vec());
        r.event(Stamped {
            t_us: 7,
            frames_in: 1,
            event: ControlEvent::tick(Freshness::fresh()),
        });
        let paths = r.paths().clone();
        let counts = r.close().await;
        assert_eq!(
            counts,
            Counts {
                frames_in: 1,
                frames_out: 1,
                dropped: 0,
                segments: 1,
                deleted: 0,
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
        assert!(matches!(back.event, ControlEvent::Tick { stale: None, .. }));
        assert_eq!(paths, Paths::of_tlog(&paths.tlog));
    }

    /// A tick's verdict round trips through its line: the boats gone on without are named
    /// (a replay steps the same way), and a line of a recording without them reads as none.
    #[test]
    fn a_ticks_unheard_boats_are_recorded_and_old_lines_still_read() {
        let fresh = Freshness {
            pause: None,
            unheard: vec![2],
        };
        let line = serde_json::to_string(&ControlEvent::tick(fresh)).unwrap();
        assert_eq!(line, r#"{"event":"tick","stale":null,"unheard":[2]}"#);
        let back: ControlEvent = serde_json::from_str(&line).unwrap();
        assert!(matches!(back, ControlEvent::Tick { stale: None, unheard } if unheard == [2]));
        let old: ControlEvent =
            serde_json::from_str(r#"{"event":"tick","stale":"vehicle 2: position 0.61 s old"}"#)
                .unwrap();
        assert!(
            matches!(old, ControlEvent::Tick { stale: Some(_), unheard } if unheard.is_empty())
        );
        let fresh = serde_json::to_string(&ControlEvent::tick(Freshness::fresh())).unwrap();
        assert_eq!(fresh, r#"{"event":"tick","stale":null}"#);
    }
}
