//! `bridge replay FILE.tlog`: a recorded mission's telemetry through the control loop again.
//!
//! The recording (`crate::recorder`) is the tlog (every frame in and out, stamped with the
//! service clock) and its control log (what the control loop was told: the mission, the
//! start of the run, formation changes, every tick with the failsafe's verdict, each with
//! the number of inbound frames ingested by then). The replay rebuilds the service's
//! registry from the inbound frames and drives the same [`ControlLoop`] as the live service
//! at the recorded tick times, so with the recorded profile it computes the recorded
//! commands bit for bit; with `--profile` it answers what the other law would have commanded
//! from the same telemetry (open loop: the vehicles did what the recorded commands made
//! them do).
//!
//! Outputs in `--out`: `replay.json` (the comparison, [`Report`]), `metrics.json` and the
//! plots of `bridge simulate` (`experiment`), `commands.csv` (per command: time, vehicle,
//! the recorded and the replayed values) and `commands.svg` (the copter's and the second
//! boat's commands, recorded against replayed).
//!
//! A rotated recording (`crate::recorder`, segments `bridge-<s>.tlog`, `bridge-<s>.1.tlog`,
//! ...) replays as a set: `bridge replay` of a segment replays it and every later segment
//! still on disk, in order, as one recording. From the first segment this is the whole
//! mission (to the byte, as without rotation); from a later one (the first segments deleted
//! by `max_total_mb`, or chosen) the replay starts from what that segment carries (the
//! mission, formation and run in force, a registry rebuilt from its frames and a controller
//! starting afresh), so its commands match the recorded ones only once the observers have
//! converged.
//!
//! Limits: a frame is taken as the bridge's own when it carries the bridge's system and
//! component id (`[gcs]`), so a pass-through GCS using the same ids would be misread; a
//! command the link dropped was never recorded and is not compared (counted as
//! `commands_unrecorded`).

use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use controller::metrics::{MetricsAccumulator, RunInfo};
use controller::Profile;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavlinkVersion, Message};
use serde::{Deserialize, Serialize};

use crate::clock::Clock;
use crate::config::Config;
use crate::control::{formation_config, ControlLoop, Freshness, Tick};
use crate::link::{codec, Decoder, Frame};
use crate::mission::plan::{fleet, roles_of};
use crate::recorder::{ControlEvent, Paths, Stamped};

/// `bridge replay` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording's .tlog (its .control.jsonl must be beside it).
    pub tlog: PathBuf,
    /// Replay with this controller profile instead of the recorded one.
    #[arg(long, value_parser = parse_profile)]
    pub profile: Option<Profile>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_profile(s: &str) -> Result<Profile, String> {
    serde_json::from_value(serde_json::Value::String(s.into()))
        .map_err(|_| format!("unknown profile {s:?} (paper, improved)"))
}

/// What a replay found (`replay.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The profile the mission was recorded with, and the one replayed.
    pub recorded_profile: Profile,
    pub replayed_profile: Profile,
    /// Ticks replayed, of which controller steps and pauses.
    pub ticks: u64,
    pub steps: u64,
    pub paused: u64,
    /// Commands computed by the replay and found in the recording, and of those the ones
    /// identical to the byte.
    pub commands_compared: u64,
    pub commands_identical: u64,
    /// Commands computed but absent from the recording (dropped by the link live).
    pub commands_unrecorded: u64,
    /// Inbound frames ingested.
    pub frames_in: u64,
    /// Segments of a rotated recording replayed (1 without rotation).
    #[serde(default)]
    pub segments: u64,
}

/// One frame of a tlog.
struct Entry {
    unix_us: u64,
    frame: Frame,
}

/// The frames of a tlog, in order (an unreadable tail is an error).
fn read_tlog(path: &Path) -> Result<Vec<Entry>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    let mut i = 0usize;
    while i < bytes.len() {
        // A recording cut short (the process killed) ends in a partial entry: the entries
        // before it are whole, and are replayed.
        let Some(stamp) = bytes.get(i..i + 8) else {
            tracing::warn!(path = %path.display(), byte = i, "partial last entry ignored");
            break;
        };
        let mut b = [0u8; 8];
        b.copy_from_slice(stamp);
        let unix_us = u64::from_be_bytes(b);
        let rest = &bytes[i + 8..];
        let len = match codec::layout(rest) {
            Ok(l) => l.len,
            Err(codec::LayoutError::Short) => {
                tracing::warn!(path = %path.display(), byte = i, "partial last entry ignored");
                break;
            }
            Err(e) => bail!("{}: no frame at byte {}: {e}", path.display(), i + 8),
        };
        let Some(raw) = rest.get(..len) else {
            tracing::warn!(path = %path.display(), byte = i, "partial last entry ignored");
            break;
        };
        let mut d = Decoder::new();
        d.push(raw);
        if let Some(frame) = d.next_frame() {
            out.push(Entry { unix_us, frame });
        }
        i += 8 + len;
    }
    Ok(out)
}

/// The control log and the frames of the recording of `tlog`: that segment and the later
/// ones on disk. The first segment's [`ControlEvent::Segment`] line (when it is a later
/// segment of a rotated recording) is replaced by the events it carries; the later segments'
/// header and segment lines are dropped (their events are already in force).
fn read_recording(tlog: &Path) -> Result<Recording> {
    let (base, first) = Paths::segment_of(tlog);
    let mut events = Vec::new();
    let mut entries = Vec::new();
    let mut segments = 0u64;
    for index in first..=u32::MAX {
        let paths = if index == first {
            Paths::of_tlog(tlog)
        } else {
            Paths::segment(&base, index)
        };
        if index != first && !paths.tlog.exists() {
            break;
        }
        for e in read_control_log(&paths.control)? {
            match e.event {
                ControlEvent::Segment { carried, .. } if index == first => {
                    events.extend(carried.into_iter().map(|event| Stamped { event, ..e }));
                }
                ControlEvent::Header { .. } | ControlEvent::Segment { .. } if index != first => {}
                _ => events.push(e),
            }
        }
        entries.extend(read_tlog(&paths.tlog)?);
        segments += 1;
    }
    Ok(Recording {
        events,
        entries,
        segments,
    })
}

/// A recording as read: its control log, its frames, the number of segments they came from.
struct Recording {
    events: Vec<Stamped>,
    entries: Vec<Entry>,
    segments: u64,
}

fn read_control_log(path: &Path) -> Result<Vec<Stamped>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut out = Vec::with_capacity(lines.len());
    for (n, l) in lines.iter().enumerate() {
        match serde_json::from_str(l) {
            Ok(e) => out.push(e),
            // The last line of a recording cut short may be partial.
            Err(_) if n + 1 == lines.len() && !text.ends_with('\n') => {
                tracing::warn!(path = %path.display(), "partial last line ignored");
            }
            Err(e) => return Err(e).with_context(|| format!("{}: line {}", path.display(), n + 1)),
        }
    }
    Ok(out)
}

fn is_setpoint(m: &MavMessage) -> bool {
    matches!(
        m,
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
            | MavMessage::SET_ATTITUDE_TARGET(_)
            | MavMessage::MANUAL_CONTROL(_)
    )
}

fn payload(m: &MavMessage) -> Vec<u8> {
    let mut buf = [0u8; 255];
    let n = m.ser(MavlinkVersion::V2, &mut buf);
    buf[..n].to_vec()
}

/// Three numbers of a setpoint, for `commands.csv`.
fn values(m: &MavMessage) -> [f64; 3] {
    match m {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => {
            let yaw_or_rate = if s.yaw_rate != 0.0 { s.yaw_rate } else { s.yaw };
            [f64::from(s.vx), f64::from(s.vy), f64::from(yaw_or_rate)]
        }
        MavMessage::SET_ATTITUDE_TARGET(a) => {
            let (q0, q1, q2, q3) = (a.q[0], a.q[1], a.q[2], a.q[3]);
            let roll = (2.0 * (q0 * q1 + q2 * q3)).atan2(1.0 - 2.0 * (q1 * q1 + q2 * q2));
            let pitch = (2.0 * (q0 * q2 - q3 * q1)).clamp(-1.0, 1.0).asin();
            [f64::from(roll), f64::from(pitch), f64::from(a.thrust)]
        }
        MavMessage::MANUAL_CONTROL(c) => [f64::from(c.x), f64::from(c.y), f64::from(c.r)],
        _ => [0.0; 3],
    }
}

/// The name of value `k` of [`values`] for vehicle `id`'s commands.
fn value_name(
    roles: &crate::mission::plan::Roles,
    m: &crate::model::MissionDef,
    id: u8,
    k: usize,
) -> String {
    use crate::model::{UavActuation, UsvActuation};
    let names: [&str; 3] = if roles.is_uav(id) {
        match m.uav_actuation {
            UavActuation::Attitude => ["roll (rad)", "pitch (rad)", "thrust (0..1)"],
            UavActuation::Velocity => ["v_north (m/s)", "v_east (m/s)", "yaw (rad)"],
        }
    } else {
        match m.usv_actuation {
            UsvActuation::Velocity => [
                "forward speed (m/s)",
                "vy (m/s)",
                "turn rate or yaw (rad/s, rad)",
            ],
            UsvActuation::Force => ["tau_u (+-1000)", "tau_v (+-1000)", "tau_r (+-1000)"],
        }
    };
    names.get(k).copied().unwrap_or("").to_string()
}

/// Replays the recording of `tlog`; `observe` sees every controller step. Writes
/// `commands.csv` into `out` when given.
pub fn replay(
    tlog: &Path,
    profile: Option<Profile>,
    commands_csv: Option<&Path>,
    mut observe: impl FnMut(&controller::experiment::Sample<'_>),
) -> Result<Report> {
    replay_traced(
        tlog,
        read_recording(tlog)?,
        profile,
        commands_csv,
        &mut observe,
        &mut |_, _, _, _| {},
    )
}

/// [`replay`] of the control log `events`, with `trace` seeing every compared command:
/// (t_s, vehicle, recorded, replayed).
fn replay_traced(
    tlog: &Path,
    recording: Recording,
    profile: Option<Profile>,
    commands_csv: Option<&Path>,
    observe: &mut dyn FnMut(&controller::experiment::Sample<'_>),
    trace: &mut dyn FnMut(f64, u8, &MavMessage, &MavMessage),
) -> Result<Report> {
    let Recording {
        events,
        entries,
        segments,
    } = recording;
    let events = &events[..];
    let Some(Stamped {
        frames_in: frames_before,
        event:
            ControlEvent::Header {
                unix_start_us,
                config,
                ..
            },
        ..
    }) = events.first()
    else {
        bail!("{}: no header line", Paths::of_tlog(tlog).control.display());
    };
    let frames_before = *frames_before;
    let cfg: Config = (**config).clone();
    let clock = Clock::replaying(*unix_start_us);
    let ours = (u32::from(cfg.gcs.sysid), cfg.gcs.component);
    let mut inbound = Vec::new();
    let mut recorded: HashMap<(u64, u8), MavMessage> = HashMap::new();
    for e in entries {
        let from_us = (e.frame.header.system_id, e.frame.header.component_id) == ours;
        if !from_us {
            inbound.push(e);
            continue;
        }
        if let Some(m) = e.frame.message.filter(is_setpoint) {
            if let Some(t) = m.target_system_id() {
                recorded.insert((e.unix_us, t), m);
            }
        }
    }
    let mission0 = cfg.mission.clone();
    let (mut registry, _) = fleet(&cfg, &mission0, &[]);
    registry.timesync_epoch = Some(clock.at_us(0));
    let mut control: Option<ControlLoop> = None;
    let mut recorded_profile = mission0.profile;
    let mut next_in = 0usize;
    let mut out = Vec::new();
    let mut csv = match commands_csv {
        Some(p) => {
            let mut w = std::io::BufWriter::new(
                std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
            );
            writeln!(
                w,
                "t_s,sysid,message,rec_0,rec_1,rec_2,replay_0,replay_1,replay_2"
            )?;
            Some(w)
        }
        None => None,
    };
    let mut report = Report {
        recorded_profile,
        replayed_profile: profile.unwrap_or(recorded_profile),
        ticks: 0,
        steps: 0,
        paused: 0,
        commands_compared: 0,
        commands_identical: 0,
        commands_unrecorded: 0,
        frames_in: 0,
        segments,
    };
    for ev in &events[1..] {
        // The frames the service had ingested before this event, at their own times.
        // A later segment's tlog starts after `frames_before` inbound frames.
        while next_in as u64 + frames_before < ev.frames_in {
            let Some(e) = inbound.get(next_in) else {
                bail!(
                    "the control log expects {} inbound frames, the tlog has {}",
                    ev.frames_in.saturating_sub(frames_before),
                    inbound.len()
                );
            };
            if let Some(at) = clock.from_unix_us(e.unix_us) {
                registry.ingest(&e.frame, at);
            }
            next_in += 1;
        }
        let now = clock.at_us(ev.t_us);
        match &ev.event {
            ControlEvent::Header { .. } => bail!("a second header line"),
            ControlEvent::Segment { .. } => bail!("a segment line out of place"),
            ControlEvent::Mission { mission, formation } => {
                recorded_profile = mission.profile;
                let mut m = (**mission).clone();
                if let Some(p) = profile {
                    m.profile = p;
                }
                let roles = roles_of(&cfg, &m);
                control = Some(
                    ControlLoop::new(&cfg, &m, formation, roles)
                        .map_err(anyhow::Error::msg)
                        .context("the recorded mission")?,
                );
            }
            ControlEvent::Running { resume } => {
                if let Some(c) = control.as_mut() {
                    c.enter_running(*resume, &registry);
                }
            }
            ControlEvent::Formation { formation } => {
                if let Some(c) = control.as_mut() {
                    c.set_formation(formation).map_err(anyhow::Error::msg)?;
                }
            }
            ControlEvent::Left { sysid } => {
                if let Some(c) = control.as_mut() {
                    c.leave(*sysid);
                }
            }
            ControlEvent::Rejoined { sysid, at } => {
                if let Some(c) = control.as_mut() {
                    c.rejoin_at(*sysid, *at).map_err(anyhow::Error::msg)?;
                }
            }
            ControlEvent::Tick { stale, unheard } => {
                let Some(c) = control.as_mut() else {
                    bail!("a tick before any mission");
                };
                report.ticks += 1;
                out.clear();
                let fresh = Freshness {
                    pause: stale.clone(),
                    unheard: unheard.clone(),
                };
                let tick = c.tick(now, clock.boot_ms(now), &registry, &fresh, &mut out);
                match tick {
                    Tick::Stepped => {
                        report.steps += 1;
                        observe(&c.sample());
                    }
                    Tick::Paused => report.paused += 1,
                    Tick::Skipped(_) => {}
                }
                let stamp = clock.unix_us(now);
                for (id, msg) in &out {
                    let Some(rec) = recorded.get(&(stamp, *id)) else {
                        report.commands_unrecorded += 1;
                        continue;
                    };
                    report.commands_compared += 1;
                    if payload(rec) == payload(msg) {
                        report.commands_identical += 1;
                    }
                    trace(clock.t_s(now), *id, rec, msg);
                    if let Some(w) = csv.as_mut() {
                        let (r, p) = (values(rec), values(msg));
                        writeln!(
                            w,
                            "{},{id},{},{},{},{},{},{},{}",
                            clock.t_s(now),
                            msg.message_name(),
                            r[0],
                            r[1],
                            r[2],
                            p[0],
                            p[1],
                            p[2]
                        )?;
                    }
                }
            }
        }
    }
    if let Some(mut w) = csv {
        w.flush()?;
    }
    report.recorded_profile = recorded_profile;
    report.replayed_profile = profile.unwrap_or(recorded_profile);
    report.frames_in = next_in as u64;
    Ok(report)
}

/// The number of controller ticks in a control log (for the plots' buffers).
fn tick_count(events: &[Stamped]) -> usize {
    events
        .iter()
        .filter(|e| matches!(e.event, ControlEvent::Tick { .. }))
        .count()
}

/// The mission and formation of the recording's last mission line, and its configuration.
fn last_mission(
    events: &[Stamped],
) -> Result<(Config, crate::model::MissionDef, crate::model::FormationDef)> {
    let mut cfg = None;
    let mut mission = None;
    for e in events {
        match &e.event {
            ControlEvent::Header { config, .. } => cfg = Some((**config).clone()),
            ControlEvent::Mission {
                mission: m,
                formation,
            } => mission = Some(((**m).clone(), formation.clone())),
            _ => {}
        }
    }
    match (cfg, mission) {
        (Some(c), Some((m, f))) => Ok((c, m, f)),
        _ => bail!("the control log has no header or no mission"),
    }
}

/// One value `k` of vehicle `id`'s commands over the replay, recorded and replayed.
struct Trace {
    id: u8,
    k: usize,
    recorded: Vec<(f64, f64)>,
    replayed: Vec<(f64, f64)>,
}

/// Entry point of `bridge replay`.
pub fn main(args: &ReplayArgs) -> Result<Report> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let recording = read_recording(&args.tlog)?;
    let (cfg, mut mission, formation) = last_mission(&recording.events)?;
    if let Some(p) = args.profile {
        mission.profile = p;
    }
    let fc = formation_config(&cfg, &mission, &formation)
        .map_err(|e| anyhow::anyhow!("the recorded mission: {e}"))?;
    let dt = 1.0 / mission.control_rate_hz;
    let steps = tick_count(&recording.events);
    let info = RunInfo::new("replay", &fc, dt, steps as f64 * dt, None);
    let mut acc = MetricsAccumulator::new(info);
    let mut plots = experiment::plots::PlotRecorder::new(fc.offsets.len(), steps.max(1));
    let roles = roles_of(&cfg, &mission);
    // The traces of commands.svg: the copter's roll, pitch and thrust (or velocity), the
    // second boat's forward speed (or tau_u) and turn rate (or tau_r).
    let mut traces: Vec<Trace> = Vec::new();
    let follower = roles.usvs.get(1).copied();
    for (id, k) in roles
        .uav
        .iter()
        .flat_map(|&u| (0..3).map(move |k| (u, k)))
        .chain(follower.iter().flat_map(|&f| [0, 2].map(move |k| (f, k))))
    {
        traces.push(Trace {
            id,
            k,
            recorded: Vec::new(),
            replayed: Vec::new(),
        });
    }
    let report = replay_traced(
        &args.tlog,
        recording,
        args.profile,
        Some(&args.out.join("commands.csv")),
        &mut |s| {
            acc.push(s);
            plots.push(s);
        },
        &mut |t, id, rec, msg| {
            let (r, p) = (values(rec), values(msg));
            for tr in traces.iter_mut().filter(|tr| tr.id == id) {
                tr.recorded.push((t, r[tr.k]));
                tr.replayed.push((t, p[tr.k]));
            }
        },
    )?;
    let metrics = acc.finish();
    std::fs::write(
        args.out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)?,
    )?;
    std::fs::write(
        args.out.join("replay.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    let title = format!(
        "replay of {} ({:?} law)",
        args.tlog.display(),
        report.replayed_profile
    );
    plots.render(&args.out, &title, &fc.reference)?;
    let panels: Vec<experiment::plots::Compared> = traces
        .into_iter()
        .map(|tr| experiment::plots::Compared {
            caption: format!(
                "vehicle {}: {}",
                tr.id,
                value_name(&roles, &mission, tr.id, tr.k)
            ),
            y_desc: value_name(&roles, &mission, tr.id, tr.k),
            recorded: tr.recorded,
            replayed: tr.replayed,
        })
        .collect();
    experiment::plots::compare(
        &args.out.join("commands.svg"),
        &format!(
            "commands, recorded ({:?} law) and replayed",
            report.recorded_profile
        ),
        &format!("{:?} law, replayed", report.replayed_profile),
        &panels,
    )?;
    Ok(report)
}
