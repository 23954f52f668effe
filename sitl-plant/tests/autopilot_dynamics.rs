//! The autopilot double's behaviour in the dynamics, over real sockets against a lock-step
//! plant: guided velocity moves the vehicles the commanded way, targets time out like
//! ArduPilot's (velocity and attitude after the copter's GUID_TIMEOUT, 3 s), the `force`
//! profile drives the hull directly,
//! GUID_OPTIONS changes how SET_ATTITUDE_TARGET thrust is read, injected faults show in the
//! motion and in SYS_STATUS.

mod common;

use std::time::Duration;

use common::{advance_s, lockstep_plant, Client};
use mavlink::dialects::ardupilotmega::{
    AttitudeTargetTypemask, MavCmd, MavFrame, MavMessage, MavParamType, MavResult,
    MavSysStatusSensor, PositionTargetTypemask, MANUAL_CONTROL_DATA, PARAM_SET_DATA,
    SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::Vector3;
use sitl_plant::autopilot::axes::euler_to_quaternion;
use sitl_plant::autopilot::{PlantHandle, VehicleStatus};

const T: Duration = Duration::from_secs(3);

async fn status(plant: &PlantHandle, v: usize) -> VehicleStatus {
    plant.status().await.expect("status")[v]
}

async fn ok(c: &mut Client, cmd: MavCmd, p: [f32; 7]) {
    let ack = c.command(cmd, p).await.expect("ack");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED, "{cmd:?}");
}

fn velocity(target: u8, mask: u16, vx: f32, vy: f32, vz: f32, yaw: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx,
        vy,
        vz,
        yaw,
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: target,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

fn attitude(target: u8, roll: f64, pitch: f64, yaw: f64, thrust: f32) -> MavMessage {
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        q: euler_to_quaternion(roll, pitch, yaw).map(|c| c as f32),
        thrust,
        target_system: target,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
        ..Default::default()
    })
}

/// Streams `msg` at 10 Hz of simulated time for `seconds`.
async fn stream(plant: &PlantHandle, c: &mut Client, msg: &MavMessage, seconds: f64) {
    let n = (seconds * 10.0).round() as usize;
    for _ in 0..n {
        c.send(msg).await;
        // Messages of one connection are handled in order: once this ACK is back, the
        // setpoint has been taken, so the run is deterministic.
        c.sync().await;
        advance_s(plant, 0.1).await;
    }
}

/// A copter in GUIDED, armed, hovering at `alt` m.
async fn airborne_copter(plant: &PlantHandle, c: &mut Client, v: usize, alt: f32) {
    ok(
        c,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await;
    ok(
        c,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await;
    ok(
        c,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt],
    )
    .await;
    advance_s(plant, 8.0).await;
    let s = status(plant, v).await;
    assert!(
        (s.position.z - f64::from(alt)).abs() < 0.3 && s.velocity.norm() < 0.3,
        "hovering after takeoff: {:?}",
        s.position
    );
}

#[tokio::test]
async fn boat_velocity_target_moves_it_and_times_out_after_3_s() {
    let plant = lockstep_plant(1, false, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    ok(
        &mut c,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await;
    ok(
        &mut c,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await;
    let p0 = status(&plant, 0).await.position;
    // Velocity only (0x0DC7): 1 m/s east. The boat turns east and drives.
    let east = velocity(1, 0x0DC7, 0.0, 1.0, 0.0, 0.0);
    stream(&plant, &mut c, &east, 15.0).await;
    let s = status(&plant, 0).await;
    assert!(
        s.position.y - p0.y > 6.0,
        "moved east: {:?}",
        s.position - p0
    );
    assert!(
        (s.velocity.y - 1.0).abs() < 0.25,
        "at about 1 m/s east: {:?}",
        s.velocity
    );
    // Stop sending. Still going 2.5 s later, stopped a few seconds after the 3 s time-out.
    advance_s(&plant, 2.5).await;
    let s = status(&plant, 0).await;
    assert!(
        s.velocity.norm() > 0.6,
        "target still in force: {:?}",
        s.velocity
    );
    advance_s(&plant, 6.5).await;
    let s = status(&plant, 0).await;
    assert!(
        s.velocity.norm() < 0.2,
        "stopped after the time-out: {:?}",
        s.velocity
    );
    // Velocity + yaw (0x09E7) with vx < 0: reverse along the heading.
    let reverse = velocity(1, 0x09E7, -0.5, 0.0, 0.0, std::f32::consts::FRAC_PI_2);
    stream(&plant, &mut c, &reverse, 8.0).await;
    let s = status(&plant, 0).await;
    assert!(
        s.velocity.y < -0.3,
        "reversing west while facing east: {:?}",
        s.velocity
    );
    assert!((s.yaw.sin() - 1.0).abs() < 0.05, "facing east: {}", s.yaw);
    plant.shutdown().await;
}

#[tokio::test]
async fn boat_force_profile_drives_the_hull_directly() {
    let plant = lockstep_plant(1, false, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    // MANUAL (0) is the boot mode; arm, then full surge: tau_u = 100 N.
    ok(
        &mut c,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await;
    let full = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
        x: 1000,
        y: 0,
        z: 0,
        r: 0,
        target: 1,
        ..Default::default()
    });
    stream(&plant, &mut c, &full, 0.5).await;
    let tau = plant
        .with_plant(|p| p.world.usvs[0].tau)
        .await
        .expect("tau");
    assert_eq!(tau, Vector3::new(100.0, 0.0, 0.0));
    // Half sway, quarter yaw.
    let mixed = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
        x: 0,
        y: 500,
        r: -250,
        target: 1,
        ..Default::default()
    });
    stream(&plant, &mut c, &mixed, 0.2).await;
    let tau = plant
        .with_plant(|p| p.world.usvs[0].tau)
        .await
        .expect("tau");
    assert_eq!(tau, Vector3::new(0.0, 40.0, -7.5));
    // Time-out (3 s, like RC_OVERRIDE_TIME): forces go to zero.
    advance_s(&plant, 3.2).await;
    let tau = plant
        .with_plant(|p| p.world.usvs[0].tau)
        .await
        .expect("tau");
    assert_eq!(tau, Vector3::zeros());
    plant.shutdown().await;
}

#[tokio::test]
async fn copter_velocity_moves_it_and_stops_3_s_after_the_last_setpoint() {
    let plant = lockstep_plant(0, true, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    airborne_copter(&plant, &mut c, 0, 5.0).await;
    let p0 = status(&plant, 0).await.position;
    // Velocity (0x0DC7): 2 m/s north, 0.5 m/s up (NED vz = -0.5).
    let north = velocity(1, 0x0DC7, 2.0, 0.0, -0.5, 0.0);
    stream(&plant, &mut c, &north, 5.0).await;
    let s = status(&plant, 0).await;
    assert!(s.position.x - p0.x > 6.0, "north: {:?}", s.position - p0);
    assert!(s.position.z - p0.z > 1.5, "up: {:?}", s.position - p0);
    assert!((s.velocity.x - 2.0).abs() < 0.3, "{:?}", s.velocity);
    advance_s(&plant, 2.5).await;
    assert!(
        status(&plant, 0).await.velocity.x > 1.5,
        "still in force at 2.5 s"
    );
    advance_s(&plant, 4.0).await;
    let s = status(&plant, 0).await;
    assert!(
        s.velocity.norm() < 0.3,
        "stopped after the time-out: {:?}",
        s.velocity
    );
    // 0x09E7 ignores vz, so ArduCopter ignores the whole velocity: it stays put.
    let p1 = s.position;
    let ignored = velocity(1, 0x09E7, 2.0, 0.0, 0.0, 0.0);
    stream(&plant, &mut c, &ignored, 3.0).await;
    let s = status(&plant, 0).await;
    assert!(
        (s.position - p1).norm() < 1.5,
        "0x09E7 rejected: {:?}",
        s.position - p1
    );
    plant.shutdown().await;
}

#[tokio::test]
async fn copter_attitude_target_times_out_after_guid_timeout_into_level_holding_altitude() {
    let plant = lockstep_plant(0, true, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    airborne_copter(&plant, &mut c, 0, 8.0).await;
    // One attitude target: nose down 0.2 rad, thrust 0.5 = hold altitude (climb-rate reading).
    c.send(&attitude(1, 0.0, -0.2, 0.0, 0.5)).await;
    c.sync().await;
    let pitch_now = || async {
        plant
            .with_plant(|p| {
                p.world
                    .uav
                    .as_ref()
                    .map(|u| (u.state.attitude.y, u.state.v.z))
            })
            .await
            .expect("state")
            .expect("uav")
    };
    advance_s(&plant, 2.6).await;
    let (pitch, _) = pitch_now().await;
    assert!(
        (pitch + 0.2).abs() < 0.02,
        "still as asked before GUID_TIMEOUT (3 s): {pitch}"
    );
    advance_s(&plant, 1.5).await;
    let (pitch, climb) = pitch_now().await;
    assert!(pitch.abs() < 0.02, "levelled after the time-out: {pitch}");
    assert!(climb.abs() < 0.5, "holding altitude: {climb}");
    plant.shutdown().await;
}

#[tokio::test]
async fn guid_options_thrust_reading_and_an_efficiency_fault_that_makes_it_sink() {
    let plant = lockstep_plant(0, true, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    // GUID_OPTIONS bit 3: thrust as thrust, confirmed by PARAM_VALUE.
    c.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 8.0,
        target_system: 1,
        target_component: 1,
        param_id: "GUID_OPTIONS".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_INT32,
    }))
    .await;
    let value = c
        .wait_for(T, |m| match m {
            MavMessage::PARAM_VALUE(p) if p.param_id.to_str() == Ok("GUID_OPTIONS") => {
                Some(p.param_value)
            }
            _ => None,
        })
        .await
        .expect("PARAM_VALUE");
    assert_eq!(value, 8.0);
    airborne_copter(&plant, &mut c, 0, 10.0).await;
    // Level, thrust 0.5 of 19.6 N = the 1 kg airframe's weight: hovers.
    let hover = attitude(1, 0.0, 0.0, 0.0, 0.5);
    stream(&plant, &mut c, &hover, 2.0).await;
    let climb = status(&plant, 0).await.velocity.z;
    assert!(climb.abs() < 0.15, "hover thrust holds: {climb}");
    // Inject rho_z = 0.7 now: the same command no longer holds it up.
    plant
        .with_plant(|p| {
            if let Some(uav) = p.world.uav.as_mut() {
                let t = p.world.t;
                uav.faults.efficiency = sitl_plant::Fault::new(Vector3::new(1.0, 1.0, 0.7), t);
            }
        })
        .await
        .expect("inject");
    let z0 = status(&plant, 0).await.position.z;
    stream(&plant, &mut c, &hover, 1.0).await;
    let s = status(&plant, 0).await;
    assert!(s.velocity.z < -2.0, "sinking: {}", s.velocity.z);
    assert!(
        z0 - s.position.z > 1.0,
        "lost altitude: {}",
        z0 - s.position.z
    );
    // SYS_STATUS tells the truth about the motors.
    ok(
        &mut c,
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await;
    let health = c
        .wait_for(T, |m| match m {
            MavMessage::SYS_STATUS(s) => Some(s.onboard_control_sensors_health),
            _ => None,
        })
        .await
        .expect("SYS_STATUS");
    assert!(!health.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS));
    plant.shutdown().await;
}

#[tokio::test]
async fn climb_rate_reading_of_thrust_by_default() {
    let plant = lockstep_plant(0, true, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    airborne_copter(&plant, &mut c, 0, 5.0).await;
    // thrust 1.0 = climb at WPNAV_SPEED_UP (2.5 m/s) without GUID_OPTIONS.
    stream(&plant, &mut c, &attitude(1, 0.0, 0.0, 0.0, 1.0), 3.0).await;
    let climb = status(&plant, 0).await.velocity.z;
    assert!((climb - 2.5).abs() < 0.3, "climb rate demand: {climb}");
    plant.shutdown().await;
}

/// The same messages at the same simulated times give the same run.
#[tokio::test]
async fn lockstep_runs_are_deterministic() {
    async fn run() -> sitl_plant::World {
        let plant = lockstep_plant(2, true, 0.5).await;
        let mut boat = Client::connect(plant.tcp_ports()[1], 2).await;
        let mut copter = Client::connect(plant.tcp_ports()[2], 3).await;
        advance_s(&plant, 1.0).await;
        ok(
            &mut boat,
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await;
        ok(
            &mut boat,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await;
        airborne_copter(&plant, &mut copter, 2, 4.0).await;
        let v = velocity(2, 0x0DC7, 0.7, 0.7, 0.0, 0.0);
        stream(&plant, &mut boat, &v, 3.0).await;
        let w = velocity(3, 0x0DC7, -1.0, 0.5, 0.0, 0.0);
        stream(&plant, &mut copter, &w, 2.0).await;
        let world = plant.with_plant(|p| p.world.clone()).await.expect("world");
        plant.shutdown().await;
        world
    }
    let a = run().await;
    let b = run().await;
    assert_eq!(a, b);
    assert!(a.usvs[1].state.eta.x > 1.5, "the boat moved");
}
