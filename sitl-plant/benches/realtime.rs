//! Real-time load of the plant binary: the paper's 5 vehicles (4 boats + the copter) and 100
//! boats at 200 Hz physics, each for 10 s of wall time at speed-up 1, without clients and
//! with MAVLink clients streaming telemetry. Reports the plant process's CPU use as a
//! fraction of one core (utime + stime from /proc over the window) and the simulated time it
//! kept (from SYSTEM_TIME.time_boot_ms) against wall time.
//!
//! `cargo bench -p sitl-plant --bench realtime` (`-- --secs N` to change the window).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, COMMAND_LONG_DATA};
use mavlink::{MavHeader, MavlinkVersion};
use sitl_plant::autopilot::link::FrameReader;
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

struct Scenario {
    name: &'static str,
    usvs: usize,
    uav: bool,
    /// Instances that get a client, and the messages (id, Hz) each client requests.
    clients: usize,
    streams: &'static [(u32, f64)],
}

fn cpu_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

fn free_base(count: usize) -> u16 {
    for attempt in 0..200u32 {
        let base = 20_000 + ((std::process::id() * 7919 + attempt * 1543) % 30_000) as u16;
        let ok = (0..count)
            .all(|i| std::net::TcpListener::bind(("127.0.0.1", base + 10 * i as u16)).is_ok());
        if ok {
            return base;
        }
    }
    panic!("no free port block");
}

async fn command(stream: &mut TcpStream, target: u8, seq: u8, cmd: MavCmd, p1: f32, p2: f32) {
    let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p1,
        param2: p2,
        command: cmd,
        target_system: target,
        target_component: 1,
        ..Default::default()
    });
    let header = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: seq,
    };
    let mut buf = Vec::new();
    mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, header, &msg).expect("encode");
    stream.write_all(&buf).await.expect("write");
}

/// One client: requests its streams, then counts messages and tracks the latest boot time.
async fn client(
    port: u16,
    target: u8,
    streams: &'static [(u32, f64)],
    until: Instant,
) -> (u64, Option<(Instant, u32)>, Option<(Instant, u32)>) {
    let mut s = None;
    for _ in 0..100 {
        if let Ok(c) = TcpStream::connect(("127.0.0.1", port)).await {
            s = Some(c);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut s = s.expect("connect");
    let _ = s.set_nodelay(true);
    let mut seq = 0u8;
    for &(id, hz) in streams.iter().chain([(2u32, 1.0)].iter()) {
        command(
            &mut s,
            target,
            seq,
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            id as f32,
            (1e6 / hz) as f32,
        )
        .await;
        seq = seq.wrapping_add(1);
    }
    let (rd, _wr) = s.into_split();
    let mut r = FrameReader::new(rd, None);
    let mut n = 0u64;
    let mut first = None;
    let mut last = None;
    loop {
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            break;
        }
        match tokio::time::timeout(left, r.next()).await {
            Ok(Ok(m)) => {
                n += 1;
                if let MavMessage::SYSTEM_TIME(t) = m.message {
                    let now = (Instant::now(), t.time_boot_ms);
                    first.get_or_insert(now);
                    last = Some(now);
                }
            }
            _ => break,
        }
    }
    (n, first, last)
}

fn spawn(bin: &str, sc: &Scenario, base: u16) -> Child {
    let mut cmd = Command::new(bin);
    cmd.args([
        "--usvs",
        &sc.usvs.to_string(),
        "--base-port",
        &base.to_string(),
        "--ready-after",
        "0",
    ]);
    cmd.arg(if sc.uav { "--uav" } else { "--no-uav" });
    cmd.env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    cmd.spawn().expect("spawn plant")
}

async fn run(bin: &str, sc: &Scenario, secs: f64) {
    let count = sc.usvs + usize::from(sc.uav);
    let base = free_base(count);
    let mut child = spawn(bin, sc, base);
    let pid = child.id();
    // Let it bind and settle.
    tokio::time::sleep(Duration::from_millis(700)).await;
    let clients = sc.clients.min(count).max(1);
    let start = Instant::now() + Duration::from_millis(500);
    let until = start + Duration::from_secs_f64(secs);
    let mut tasks = Vec::new();
    for v in 0..clients {
        let streams: &'static [(u32, f64)] = if v < sc.clients { sc.streams } else { &[] };
        tasks.push(tokio::spawn(client(
            base + 10 * v as u16,
            (v + 1) as u8,
            streams,
            until,
        )));
    }
    tokio::time::sleep_until(start.into()).await;
    let c0 = cpu_ticks(pid).unwrap_or(0);
    let w0 = Instant::now();
    tokio::time::sleep_until(until.into()).await;
    let c1 = cpu_ticks(pid).unwrap_or(0);
    let wall = w0.elapsed().as_secs_f64();
    let mut msgs = 0;
    let mut ratio = None;
    for t in tasks {
        let (n, first, last) = t.await.expect("client");
        msgs += n;
        if let (Some((i0, b0)), Some((i1, b1))) = (first, last) {
            let w = i1.duration_since(i0).as_secs_f64();
            if w > 1.0 && ratio.is_none() {
                ratio = Some(f64::from(b1 - b0) / 1000.0 / w);
            }
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    let tck = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let cpu = (c1 - c0) as f64 / tck / wall;
    println!(
        "{:<44} cpu {:>6.1}% of one core   sim/wall {:>5}   msgs received {:>7} ({:.0}/s)",
        sc.name,
        cpu * 100.0,
        ratio.map_or("n/a".to_owned(), |r| format!("{r:.3}")),
        msgs,
        msgs as f64 / wall
    );
}

fn main() {
    let mut secs = 10.0;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--secs") {
        if let Some(v) = args.get(i + 1).and_then(|v| v.parse().ok()) {
            secs = v;
        }
    }
    let bin = env!("CARGO_BIN_EXE_sitl-plant");
    let telemetry: &'static [(u32, f64)] = &[(32, 50.0), (30, 50.0), (33, 10.0), (1, 1.0)];
    let scenarios = [
        Scenario {
            name: "paper fleet (4 USV + UAV), no telemetry",
            usvs: 4,
            uav: true,
            clients: 0,
            streams: &[],
        },
        Scenario {
            name: "paper fleet, 1 client/vehicle, 50 Hz pos+att",
            usvs: 4,
            uav: true,
            clients: 5,
            streams: telemetry,
        },
        Scenario {
            name: "100 boats, no telemetry",
            usvs: 100,
            uav: false,
            clients: 0,
            streams: &[],
        },
        Scenario {
            name: "100 boats, 1 client/boat, 10 Hz pos",
            usvs: 100,
            uav: false,
            clients: 100,
            streams: &[(32, 10.0)],
        },
    ];
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    println!("sitl-plant at 200 Hz physics, speed-up 1, {secs} s of wall time each ({bin})");
    for sc in &scenarios {
        rt.block_on(run(bin, sc, secs));
    }
}
