//! The vehicle registry: vehicles keyed by MAVLink system id, each with its latest telemetry
//! (HEARTBEAT mode and armed state, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
//! GPS_GLOBAL_ORIGIN, GPS_RAW_INT, EKF_STATUS_REPORT, EXTENDED_SYS_STATE, ATTITUDE,
//! SYS_STATUS, STATUSTEXT, COMMAND_ACK, PARAM_VALUE) and its link health (last heartbeat,
//! message rates, frames lost by sequence gaps).
//!
//! A position counts only when the vehicle has one: ArduPilot sends GLOBAL_POSITION_INT
//! with lat = lon = 0 before its GPS fix, a boat's altitude there is not its altitude, and its
//! EKF reports "constant position mode" until it uses GPS. So a vehicle is placed in the
//! mission plane by its LOCAL_POSITION_NED plus the horizontal position of its EKF origin
//! (GPS_GLOBAL_ORIGIN), only while its EKF (when it reports one) has an absolute horizontal
//! position; GLOBAL_POSITION_INT is a fallback only with a 3D GPS fix and never at (0, 0).
//! Heights are each vehicle's own: up from its EKF origin (the copter's take-off point, the
//! boats' water line), never from the differences of origin altitudes.
//!
//! Liveness ([`Vehicle::last_frame`]) is any decoded frame of the vehicle's own, not only its
//! heartbeats: a lossy link that drops three 1 Hz heartbeats in a row still carries tens of
//! position frames a second. Samples (LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE) keep
//! their own vehicle time (`vehicle_time::SampleTime`); one older than, or as old as, the
//! kept one (a duplicate, a frame overtaken on the way) is discarded, and every stamp feeds
//! the vehicle's `BootClock`, so the control loop can date a sample by the vehicle's clock
//! rather than by its arrival (`crate::vehicle_time`).
//!
//! Owned by the service task alone (no locks): frames go in through [`Registry::ingest`], the
//! control loop reads [`Registry::snapshot_usv`] / [`Registry::snapshot_uav`] once per tick.
//! Times are `tokio::time::Instant` (the service's one clock).
//!
//! * `vehicle.rs`: one [`Vehicle`], what each message tells of it, its samples and where it is.
//! * `counters.rs`: a link's health from the frames: sequence gaps, message rate.

mod counters;
mod vehicle;

pub use counters::{RateMeter, SequenceTracker};
pub use vehicle::{Ack, AttitudeSample, GlobalSample, LocalSample, Vehicle};

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::Message;
use nalgebra::{Vector2, Vector3};
use tokio::time::Instant;

use crate::geo::{ne_to_body, MissionPlane};
use crate::link::Frame;

/// All vehicles, and the mission plane.
#[derive(Debug, Default)]
pub struct Registry {
    pub vehicles: Vec<Vehicle>,
    by_sysid: HashMap<u8, usize>,
    pub plane: Option<MissionPlane>,
    /// Frames from systems that are not configured vehicles (GCSs, companions, strangers).
    pub foreign_frames: u64,
    /// Frames of a vehicle's system id from a component other than its autopilot (a
    /// camera, a gimbal, a GCS-type component): not applied.
    pub other_component_frames: u64,
    /// The instant our TIMESYNC requests' ts1 counts from (the service clock's start); none:
    /// answers are not read.
    pub timesync_epoch: Option<Instant>,
}

impl Registry {
    pub fn new(plane: Option<MissionPlane>) -> Self {
        Self {
            plane,
            ..Default::default()
        }
    }

    pub fn add(&mut self, v: Vehicle) {
        self.by_sysid.insert(v.sysid, self.vehicles.len());
        self.vehicles.push(v);
    }

    pub fn get(&self, sysid: u8) -> Option<&Vehicle> {
        self.by_sysid.get(&sysid).map(|&i| &self.vehicles[i])
    }

    pub fn get_mut(&mut self, sysid: u8) -> Option<&mut Vehicle> {
        self.by_sysid.get(&sysid).map(|&i| &mut self.vehicles[i])
    }

    /// Applies a frame received on a vehicle link at `now`. Returns the vehicle's sysid when
    /// it belongs to a configured vehicle and comes from its autopilot component
    /// (MAV_COMP_ID_AUTOPILOT1); other components' frames are counted, not applied.
    pub fn ingest(&mut self, frame: &Frame, now: Instant) -> Option<u8> {
        let sysid = u8::try_from(frame.header.system_id).ok()?;
        let Some(&i) = self.by_sysid.get(&sysid) else {
            self.foreign_frames += 1;
            return None;
        };
        // Only the autopilot's telemetry drives control (the link admitted the frame for
        // its system id; `crate::link::admit`).
        if frame.header.component_id != ardupilot::AUTOPILOT_COMPONENT {
            self.other_component_frames += 1;
            return None;
        }
        let plane_ref = self.plane;
        let v = &mut self.vehicles[i];
        v.seq.observe(
            frame.header.system_id,
            frame.header.component_id,
            frame.header.sequence,
        );
        v.rate.tick(now);
        if let Some(msg) = &frame.message {
            v.last_frame = Some(now);
            *v.arrivals.entry(msg.message_id()).or_default() += 1;
            v.apply(msg, now, plane_ref.as_ref());
            if let (MavMessage::TIMESYNC(t), Some(epoch)) = (msg, self.timesync_epoch) {
                if let Err(e) = v
                    .round_trip
                    .observe(t, v.our_sysid, epoch, now, &v.boot_clock)
                {
                    tracing::trace!(sysid, error = %e, "TIMESYNC not counted");
                }
            }
        }
        // With no configured origin, the first EKF origin (GPS_GLOBAL_ORIGIN) of any vehicle,
        // or failing that its first global position with a fix, is the mission origin.
        if self.plane.is_none() {
            let v = &self.vehicles[i];
            let origin = match &frame.message {
                Some(MavMessage::GPS_GLOBAL_ORIGIN(_)) => v.gps_origin,
                Some(MavMessage::GLOBAL_POSITION_INT(_)) if v.has_fix() && v.gps_fix.is_some() => {
                    v.global.map(|g| g.geo)
                }
                _ => None,
            };
            if let Some(o) = origin {
                self.plane = Some(MissionPlane::new(o));
                tracing::info!(
                    sysid,
                    lat = o.lat_deg,
                    lon = o.lon_deg,
                    "mission origin set"
                );
            }
        }
        Some(sysid)
    }

    /// The controller's view of USV `sysid`: eta, nu, ground velocity (acceleration left
    /// zero; the service filters it).
    pub fn snapshot_usv(&self, sysid: u8) -> Option<controller::types::UsvMeasurement> {
        let v = self.get(sysid)?;
        let (p, vel) = v.position_ned(self.plane.as_ref())?;
        let att = v.attitude?;
        let vel_ne = Vector2::new(vel.x, vel.y);
        // Only ground velocity is measured: nu = R1(psi)^T v_ground (the current included).
        let body = ne_to_body(att.yaw, &vel_ne);
        Some(controller::types::UsvMeasurement {
            eta: Vector3::new(p.x, p.y, att.yaw),
            nu: Vector3::new(body.x, body.y, att.yaw_rate),
            vel_ne,
            acc_ne: Vector2::zeros(),
        })
    }

    /// The controller's view of the UAV (altitude up).
    pub fn snapshot_uav(&self, sysid: u8) -> Option<controller::types::UavMeasurement> {
        let v = self.get(sysid)?;
        let (p, vel) = v.position_ned(self.plane.as_ref())?;
        let yaw = v.yaw()?;
        Some(controller::types::UavMeasurement {
            p: crate::geo::ned_to_up(&p),
            v: crate::geo::ned_to_up(&vel),
            yaw,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Geo;
    use crate::link::codec::{encode, Decoder};
    use crate::model::VehicleKind;
    use crate::vehicle_time::SampleTime;
    use mavlink::dialects::ardupilotmega::{EkfStatusFlags, GpsFixType, MavModeFlag};
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavState, MavType, GLOBAL_POSITION_INT_DATA, GPS_GLOBAL_ORIGIN_DATA,
        HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    };
    use mavlink::{MavHeader, MavlinkVersion};
    use tokio::time::Duration;

    fn frame(sys: u8, seq: u8, msg: MavMessage) -> Frame {
        let raw = encode(
            MavlinkVersion::V2,
            MavHeader {
                system_id: u32::from(sys),
                component_id: 1,
                sequence: seq,
            },
            &msg,
        )
        .unwrap();
        let mut d = Decoder::new();
        d.push(&raw);
        d.next_frame().unwrap()
    }

    #[tokio::test(start_paused = true)]
    async fn vehicle_state_origin_and_staleness() {
        let origin = Geo::from_int(-353_632_610, 1_491_652_300, 584_000);
        let mut reg = Registry::new(Some(MissionPlane::new(origin)));
        reg.add(Vehicle::new(
            2,
            VehicleKind::Usv,
            Some(1),
            0,
            "tcpout://x:1".into(),
        ));
        let now = Instant::now();
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 15,
            mavtype: MavType::MAV_TYPE_SURFACE_BOAT,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        assert_eq!(reg.ingest(&frame(2, 0, hb), now), Some(2));
        assert_eq!(
            reg.ingest(&frame(9, 0, MavMessage::HEARTBEAT(Default::default())), now),
            None
        );
        let v = reg.get(2).unwrap();
        assert_eq!((v.custom_mode, v.armed), (Some(15), true));
        assert!(v
            .staleness(now, Duration::from_secs(3))
            .unwrap()
            .contains("position"));
        // The vehicle's EKF origin is 1 m north, 2 m east of the mission origin.
        let f = MissionPlane::new(origin);
        let o = f.to_geo(&Vector3::new(1.0, 2.0, 0.0));
        let og = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: (o.lat_deg * 1e7).round() as i32,
            longitude: (o.lon_deg * 1e7).round() as i32,
            altitude: (o.alt_m * 1e3).round() as i32,
            time_usec: 0,
        });
        reg.ingest(&frame(2, 1, og), now);
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 3.0,
            y: -1.0,
            z: 0.0,
            vx: 0.5,
            ..Default::default()
        });
        reg.ingest(&frame(2, 3, lp), now);
        let v = reg.get(2).unwrap();
        assert_eq!(v.seq.dropped, 1);
        let (p, vel) = v.position_ned(reg.plane.as_ref()).unwrap();
        assert!((p - Vector3::new(4.0, 1.0, 0.0)).norm() < 0.02, "{p}");
        assert_eq!(vel.x, 0.5);
        assert!(v.staleness(now, Duration::from_secs(3)).is_none());
        tokio::time::advance(Duration::from_millis(3100)).await;
        let later = Instant::now();
        let why = reg
            .get(2)
            .unwrap()
            .staleness(later, Duration::from_secs(3))
            .unwrap();
        assert!(why.contains("heartbeat stale"), "{why}");
    }

    fn global(lat: i32, lon: i32, alt: i32) -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            lat,
            lon,
            alt,
            ..Default::default()
        })
    }

    fn gps(fix: GpsFixType) -> MavMessage {
        MavMessage::GPS_RAW_INT(mavlink::dialects::ardupilotmega::GPS_RAW_INT_DATA {
            fix_type: fix,
            ..Default::default()
        })
    }

    #[tokio::test(start_paused = true)]
    async fn the_position_is_dated_by_the_message_it_is_read_from() {
        let origin = Geo::from_int(-353_632_610, 1_491_652_300, 584_000);
        let mut reg = Registry::new(Some(MissionPlane::new(origin)));
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let t0 = Instant::now();
        let mut g = global(-353_632_610, 1_491_652_300, 584_000);
        if let MavMessage::GLOBAL_POSITION_INT(d) = &mut g {
            d.time_boot_ms = 1_000;
        }
        reg.ingest(&frame(1, 0, g), t0);
        // 100 ms later: too far apart to estimate the local origin from the pair.
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1_100,
            x: 3.0,
            ..Default::default()
        });
        reg.ingest(&frame(1, 1, lp), t0 + Duration::from_millis(100));
        let (v, f) = (reg.get(1).unwrap(), reg.plane.as_ref());
        // The local origin unknown: the position is GLOBAL_POSITION_INT's, and so its time.
        let (p, _) = v.position_ned(f).unwrap();
        assert!(p.x.abs() < 0.02, "{p}");
        assert_eq!(v.position_time(f).map(|t| t.boot_ms), Some(1_000));
        let og = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: -353_632_610,
            longitude: 1_491_652_300,
            altitude: 584_000,
            time_usec: 0,
        });
        reg.ingest(&frame(1, 2, og), t0 + Duration::from_millis(110));
        let (v, f) = (reg.get(1).unwrap(), reg.plane.as_ref());
        let (p, _) = v.position_ned(f).unwrap();
        assert!((p.x - 3.0).abs() < 0.02, "{p}");
        assert_eq!(v.position_time(f).map(|t| t.boot_ms), Some(1_100));
        assert_eq!(v.position_time(None), None);
    }

    #[tokio::test(start_paused = true)]
    async fn the_first_fix_sets_the_origin_and_global_minus_local_estimates_it() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let now = Instant::now();
        reg.ingest(&frame(1, 0, gps(GpsFixType::GPS_FIX_TYPE_3D_FIX)), now);
        reg.ingest(
            &frame(1, 1, global(-353_632_610, 1_491_652_300, 584_000)),
            now,
        );
        assert!(reg.plane.is_some());
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 2.0,
            y: 3.0,
            z: -1.5,
            ..Default::default()
        });
        reg.ingest(&frame(1, 2, lp), now);
        let v = reg.get(1).unwrap();
        let (p, _) = v.position_ned(reg.plane.as_ref()).unwrap();
        // The vehicle is at the origin; its local NED says (2, 3): origin at (-2, -3).
        // Its height is its own (1.5 m above its origin), whatever the global altitude.
        assert!(p.xy().norm() < 1e-6, "{p}");
        assert_eq!(p.z, -1.5);
        assert_eq!(v.height(), Some(1.5));
        let m = reg.snapshot_usv(1);
        assert!(m.is_none(), "no attitude yet");
    }

    #[tokio::test(start_paused = true)]
    async fn no_position_before_the_fix() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Uav, None, 0, "x".into()));
        let now = Instant::now();
        // ArduPilot before its GPS fix: lat = lon = 0 (alt 0 on the copter).
        reg.ingest(&frame(1, 0, global(0, 0, 0)), now);
        assert!(reg.plane.is_none(), "lat = lon = 0 is not a fix");
        assert!(reg.get(1).unwrap().global.is_none());
        // A position, but the GPS says no fix: no origin from it.
        reg.ingest(&frame(1, 1, gps(GpsFixType::GPS_FIX_TYPE_NO_FIX)), now);
        reg.ingest(
            &frame(1, 2, global(-353_632_610, 1_491_652_300, 584_000)),
            now,
        );
        assert!(reg.plane.is_none());
        // The EKF origin sets the mission plane; the EKF in constant position mode (not yet
        // using GPS) still gives no position.
        let og = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: -353_632_610,
            longitude: 1_491_652_300,
            altitude: 584_000,
            time_usec: 0,
        });
        reg.ingest(&frame(1, 3, og), now);
        assert!(reg.plane.is_some());
        reg.ingest(&frame(1, 4, gps(GpsFixType::GPS_FIX_TYPE_3D_FIX)), now);
        let ekf = |flags| {
            MavMessage::EKF_STATUS_REPORT(
                mavlink::dialects::ardupilotmega::EKF_STATUS_REPORT_DATA {
                    flags,
                    ..Default::default()
                },
            )
        };
        reg.ingest(
            &frame(
                1,
                5,
                ekf(EkfStatusFlags::EKF_ATTITUDE | EkfStatusFlags::EKF_CONST_POS_MODE),
            ),
            now,
        );
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 1.0,
            ..Default::default()
        });
        reg.ingest(&frame(1, 6, lp.clone()), now);
        let v = reg.get(1).unwrap();
        assert!(v.position_ned(reg.plane.as_ref()).is_none());
        assert!(v.last_position.is_none(), "not a position sample");
        reg.ingest(
            &frame(
                1,
                7,
                ekf(EkfStatusFlags::EKF_ATTITUDE | EkfStatusFlags::EKF_POS_HORIZ_ABS),
            ),
            now,
        );
        reg.ingest(&frame(1, 8, lp), now);
        let v = reg.get(1).unwrap();
        let (p, _) = v.position_ned(reg.plane.as_ref()).unwrap();
        assert!((p.x - 1.0).abs() < 1e-6 && p.z == 0.0, "{p}");
        assert!(v.last_position.is_some());
    }

    #[tokio::test(start_paused = true)]
    async fn chunked_statustext_is_reassembled_and_prearm_kept() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let now = Instant::now();
        let text = |s: &str, id: u16, chunk_seq: u8| {
            MavMessage::STATUSTEXT(mavlink::dialects::ardupilotmega::STATUSTEXT_DATA {
                severity: mavlink::dialects::ardupilotmega::MavSeverity::MAV_SEVERITY_INFO,
                text: s.into(),
                id,
                chunk_seq,
            })
        };
        // As Rover sends it: 50 characters, then the rest, under one id.
        let long = "Requested rate for message ID 32 too fast. Increase SCHED_LOOP_RATE";
        reg.ingest(&frame(1, 0, text(&long[..50], 1, 0)), now);
        assert!(reg.get(1).unwrap().last_text.is_none());
        reg.ingest(&frame(1, 1, text(&long[50..], 1, 1)), now);
        assert_eq!(reg.get(1).unwrap().text_since(now), Some(long));
        reg.ingest(
            &frame(1, 2, text("PreArm: Need Position Estimate", 0, 0)),
            now,
        );
        reg.ingest(&frame(1, 3, text("AHRS: EKF3 active", 0, 0)), now);
        let v = reg.get(1).unwrap();
        assert_eq!(v.text_since(now), Some("AHRS: EKF3 active"));
        assert_eq!(v.prearm_since(now), Some("PreArm: Need Position Estimate"));
    }
    #[tokio::test(start_paused = true)]
    async fn any_frame_is_liveness_and_older_samples_are_discarded() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let t0 = Instant::now();
        let local = |ms: u32, x: f32| {
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                x,
                ..Default::default()
            })
        };
        assert!(reg
            .get(1)
            .unwrap()
            .silence(t0, Duration::from_secs(3))
            .is_some());
        reg.ingest(&frame(1, 0, local(10_000, 1.0)), t0);
        let v = reg.get(1).unwrap();
        assert_eq!(v.last_frame, Some(t0));
        assert!(v.last_heartbeat.is_none(), "no heartbeat, yet alive");
        assert_eq!(
            v.silence(t0 + Duration::from_secs(3), Duration::from_secs(3)),
            None
        );
        assert!(v
            .silence(t0 + Duration::from_millis(3_100), Duration::from_secs(3))
            .unwrap()
            .contains("no frame for 3.1 s"));
        // Overtaken on the way (older) and duplicated (the same time): discarded; the boot
        // clock still learns from them.
        let t1 = t0 + Duration::from_millis(30);
        reg.ingest(&frame(1, 1, local(9_990, 2.0)), t1);
        reg.ingest(&frame(1, 2, local(10_000, 3.0)), t1);
        let v = reg.get(1).unwrap();
        assert_eq!(v.local.unwrap().p.x, 1.0);
        assert_eq!(v.local.unwrap().at, t0);
        assert_eq!(v.last_frame, Some(t1));
        reg.ingest(&frame(1, 3, local(10_020, 4.0)), t1);
        let v = reg.get(1).unwrap();
        assert_eq!(v.local.unwrap().p.x, 4.0);
        assert_eq!(
            v.local_time,
            Some(SampleTime {
                boot_ms: 10_020,
                arrival: t1
            })
        );
        assert_eq!(v.boot_clock.instant(10_000), Some(t0));
    }
}
