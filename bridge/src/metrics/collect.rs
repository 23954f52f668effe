//! The Registry of one service: one collector that samples, at each scrape, the service's
//! counters ([`ServiceMetrics`]) and its published status, fault report and latest
//! telemetry. The names (OpenMetrics; a counter's samples end in `_total`):
//!
//! | metric | kind | labels | from |
//! |---|---|---|---|
//! | `bridge_link_frames_in`, `_frames_out` | counter | link, endpoint, role | the link's counters |
//! | `bridge_link_frames_dropped` | counter | link, endpoint, role, direction | in: the inbox full; out: not connected or the socket too slow |
//! | `bridge_link_malformed`, `bridge_link_connects` | counter | link, endpoint, role | the link's counters |
//! | `bridge_link_connected` | gauge | link, endpoint, role | the link's counters |
//! | `bridge_vehicle_frames_lost` | counter | sysid | status: `link.dropped` (sequence gaps) |
//! | `bridge_vehicle_refused` | counter | sysid, reason | status: `link.refused` |
//! | `bridge_vehicle_link_up`, `_lost`, `_armed` | gauge | sysid | status |
//! | `bridge_vehicle_heartbeat_age_seconds`, `_message_rate_hz`, `_rtt_seconds` | gauge | sysid | status (when known) |
//! | `bridge_gcs_refused` | counter | | status: `gcs_refused` |
//! | `bridge_mission_state` | gauge | state | status: 1 for the state now, 0 for the others |
//! | `bridge_control_rate_hz`, `bridge_control_paused` | gauge | | status |
//! | `bridge_alarms` | gauge | | the fault report: alarms raised now |
//! | `bridge_formation_error_meters` | gauge | sysid | the latest telemetry: a boat's error, the UAV's |e| |
//! | `bridge_recorder_dropped` | counter | | the recorder's queue full |
//! | `bridge_broker_connected` | gauge | | the broker's session is open |
//! | `bridge_broker_published` | counter | | publications handed to Zenoh |
//! | `bridge_broker_dropped` | counter | reason (`full`, `unconnected`, `lagged`) | the broker's counters |
//! | `bridge_broker_refused` | counter | reason | commands refused before the mission task |
//! | `bridge_broker_commands` | counter | outcome (`accepted`, `rejected`) | commands the mission task answered |
//! | `bridge_tick_lateness_seconds`, `bridge_tick_to_send_seconds` | histogram | | the control tick |

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, MetricEncoder};
use prometheus_client::metrics::exemplar::Exemplar;
use prometheus_client::metrics::MetricType;
use prometheus_client::registry::Registry;
use tokio::sync::watch;

use super::{Histogram, ServiceMetrics, BROKER_REFUSALS, TICK_BUCKETS_US};
use crate::model::{FaultReport, MissionState, Status};

/// The Content-Type of the text [`render`] writes.
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// The metrics of one service: its counters and what it published.
#[derive(Debug)]
struct ServiceCollector {
    metrics: Arc<ServiceMetrics>,
    status: watch::Receiver<Arc<Status>>,
    faults: watch::Receiver<Arc<FaultReport>>,
}

/// A Registry of the service's metrics (one per API router; nothing global).
pub fn registry(
    metrics: Arc<ServiceMetrics>,
    status: watch::Receiver<Arc<Status>>,
    faults: watch::Receiver<Arc<FaultReport>>,
) -> Registry {
    let mut r = Registry::default();
    r.register_collector(Box::new(ServiceCollector {
        metrics,
        status,
        faults,
    }));
    r
}

/// The registry's metrics in the OpenMetrics text format (ends with `# EOF`).
pub fn render(registry: &Registry) -> Result<String, std::fmt::Error> {
    let mut out = String::with_capacity(16 * 1024);
    prometheus_client::encoding::text::encode(&mut out, registry)?;
    Ok(out)
}

type Labels = Vec<(&'static str, String)>;
type Fmt = Result<(), std::fmt::Error>;

/// No exemplars.
const NONE: Option<&Exemplar<Labels, u64>> = None;

fn get(c: &AtomicU64) -> u64 {
    c.load(Ordering::Relaxed)
}

/// A family of counters or gauges: its descriptor, then one sample per label set.
fn family<'a, V>(
    enc: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    kind: MetricType,
    samples: impl IntoIterator<Item = (Labels, V)>,
    mut write: impl FnMut(&mut MetricEncoder<'_>, &V) -> Fmt,
) -> Fmt
where
    V: 'a,
{
    let mut m = enc.encode_descriptor(name, help, None, kind)?;
    for (labels, v) in samples {
        let mut s = m.encode_family(&labels)?;
        write(&mut s, &v)?;
    }
    Ok(())
}

fn counters(
    enc: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    samples: impl IntoIterator<Item = (Labels, u64)>,
) -> Fmt {
    family(enc, name, help, MetricType::Counter, samples, |m, v| {
        m.encode_counter(v, NONE)
    })
}

fn gauges(
    enc: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    samples: impl IntoIterator<Item = (Labels, f64)>,
) -> Fmt {
    family(enc, name, help, MetricType::Gauge, samples, |m, v| {
        m.encode_gauge(v)
    })
}

fn counter(enc: &mut DescriptorEncoder, name: &str, help: &str, v: u64) -> Fmt {
    counters(enc, name, help, [(Labels::new(), v)])
}

fn gauge(enc: &mut DescriptorEncoder, name: &str, help: &str, v: f64) -> Fmt {
    gauges(enc, name, help, [(Labels::new(), v)])
}

fn histogram(enc: &mut DescriptorEncoder, name: &str, help: &str, h: &Histogram) -> Fmt {
    let (count, sum_us, own) = h.read();
    let mut buckets: Vec<(f64, u64)> = TICK_BUCKETS_US
        .iter()
        .map(|b| *b as f64 / 1e6)
        .zip(own)
        .collect();
    buckets.push((f64::INFINITY, own[TICK_BUCKETS_US.len()]));
    let mut m = enc.encode_descriptor(name, help, None, MetricType::Histogram)?;
    m.encode_histogram::<Labels>(sum_us as f64 / 1e6, count, &buckets, None)
}

fn state_name(s: MissionState) -> &'static str {
    match s {
        MissionState::Idle => "idle",
        MissionState::Preparing => "preparing",
        MissionState::Running => "running",
        MissionState::Holding => "holding",
        MissionState::Stopped => "stopped",
    }
}

const STATES: [MissionState; 5] = [
    MissionState::Idle,
    MissionState::Preparing,
    MissionState::Running,
    MissionState::Holding,
    MissionState::Stopped,
];

impl ServiceCollector {
    fn links(&self, enc: &mut DescriptorEncoder) -> Fmt {
        let links = &self.metrics.links;
        let labels = |l: &super::LinkMetrics| -> Labels {
            vec![
                ("link", l.index.to_string()),
                ("endpoint", l.endpoint.clone()),
                ("role", if l.gcs { "gcs" } else { "vehicle" }.to_string()),
            ]
        };
        let each = |f: fn(&crate::link::LinkCounters) -> u64| {
            links
                .iter()
                .map(move |l| (labels(l), f(&l.counters)))
                .collect::<Vec<_>>()
        };
        counters(
            enc,
            "bridge_link_frames_in",
            "MAVLink frames received on the link (admitted or not)",
            each(|c| get(&c.frames_in)),
        )?;
        counters(
            enc,
            "bridge_link_frames_out",
            "MAVLink frames written to the link",
            each(|c| get(&c.frames_out)),
        )?;
        let dropped = links.iter().flat_map(|l| {
            let c = &l.counters;
            let with = |dir: &str| {
                let mut x = labels(l);
                x.push(("direction", dir.to_string()));
                x
            };
            [
                (with("in"), get(&c.inbox_dropped)),
                (with("out"), get(&c.dropped_out)),
            ]
        });
        counters(
            enc,
            "bridge_link_frames_dropped",
            "Frames dropped: in, admitted but the service's queue was full; out, not connected \
             or the socket too slow",
            dropped.collect::<Vec<_>>(),
        )?;
        counters(
            enc,
            "bridge_link_malformed",
            "Bytes skipped and frames with a bad CRC or payload",
            each(|c| get(&c.malformed)),
        )?;
        counters(
            enc,
            "bridge_link_connects",
            "Times the link (re)connected",
            each(|c| get(&c.connects)),
        )?;
        gauges(
            enc,
            "bridge_link_connected",
            "1 while the link is connected",
            links
                .iter()
                .map(|l| (labels(l), f64::from(u8::from(l.counters.is_connected()))))
                .collect::<Vec<_>>(),
        )
    }

    fn vehicles(&self, enc: &mut DescriptorEncoder, s: &Status) -> Fmt {
        let id = |sysid: u8| -> Labels { vec![("sysid", sysid.to_string())] };
        let v = &s.vehicles;
        counters(
            enc,
            "bridge_vehicle_frames_lost",
            "Frames lost on the vehicle's link, from sequence gaps (status link.dropped)",
            v.iter().map(|x| (id(x.sysid), x.link.dropped)),
        )?;
        let refused = v.iter().flat_map(|x| {
            let r = &x.link.refused;
            [
                ("foreign", r.foreign),
                ("oversize", r.oversize),
                ("unsigned", r.unsigned),
                ("v1", r.v1),
                ("bad_signature", r.bad_signature),
                ("replayed", r.replayed),
            ]
            .map(|(reason, n)| {
                let mut l = id(x.sysid);
                l.push(("reason", reason.to_string()));
                (l, n)
            })
        });
        counters(
            enc,
            "bridge_vehicle_refused",
            "Frames the vehicle's link refused, by reason (status link.refused)",
            refused.collect::<Vec<_>>(),
        )?;
        let flag = |b: bool| f64::from(u8::from(b));
        gauges(
            enc,
            "bridge_vehicle_link_up",
            "1 while the vehicle's link is connected, heard and not lost",
            v.iter().map(|x| {
                let up = x.link.connected && !x.link.lost && x.link.heartbeat_age_s.is_some();
                (id(x.sysid), flag(up))
            }),
        )?;
        gauges(
            enc,
            "bridge_vehicle_lost",
            "1 while the failsafe counts the vehicle lost",
            v.iter().map(|x| (id(x.sysid), flag(x.link.lost))),
        )?;
        gauges(
            enc,
            "bridge_vehicle_armed",
            "1 while the vehicle is armed",
            v.iter().map(|x| (id(x.sysid), flag(x.armed))),
        )?;
        gauges(
            enc,
            "bridge_vehicle_heartbeat_age_seconds",
            "Seconds since the vehicle's last HEARTBEAT",
            v.iter()
                .filter_map(|x| Some((id(x.sysid), x.link.heartbeat_age_s?))),
        )?;
        gauges(
            enc,
            "bridge_vehicle_message_rate_hz",
            "Messages per second from the vehicle",
            v.iter().map(|x| (id(x.sysid), x.link.message_rate_hz)),
        )?;
        gauges(
            enc,
            "bridge_vehicle_rtt_seconds",
            "The link's round trip from TIMESYNC",
            v.iter()
                .filter_map(|x| Some((id(x.sysid), x.link.rtt_ms? * 1e-3))),
        )
    }

    fn mission(&self, enc: &mut DescriptorEncoder, s: &Status) -> Fmt {
        counter(
            enc,
            "bridge_gcs_refused",
            "Pass-through frames refused: they would change a vehicle and their GCS may not \
             command (status gcs_refused)",
            s.gcs_refused,
        )?;
        gauges(
            enc,
            "bridge_mission_state",
            "1 for the mission's state now, 0 for the others",
            STATES.map(|st| {
                (
                    vec![("state", state_name(st).to_string())],
                    f64::from(u8::from(st == s.state)),
                )
            }),
        )?;
        gauge(
            enc,
            "bridge_control_rate_hz",
            "Control ticks per second over the last second while running",
            s.control_rate_hz,
        )?;
        gauge(
            enc,
            "bridge_control_paused",
            "1 while the control loop is paused (a stale sample): neutral commands",
            f64::from(u8::from(s.paused.is_some())),
        )?;
        gauge(
            enc,
            "bridge_alarms",
            "Alarms raised now (GET /faults)",
            self.faults.borrow().alarms.len() as f64,
        )?;
        let errors = self
            .metrics
            .latest_telemetry()
            .map(|t| {
                let mut e: Vec<(Labels, f64)> = t
                    .usvs
                    .iter()
                    .map(|u| (vec![("sysid", u.sysid.to_string())], u.error_m))
                    .collect();
                if let Some(u) = &t.uav {
                    let n = u.error.iter().map(|x| x * x).sum::<f64>().sqrt();
                    e.push((vec![("sysid", u.sysid.to_string())], n));
                }
                e
            })
            .unwrap_or_default();
        gauges(
            enc,
            "bridge_formation_error_meters",
            "Each vehicle's formation error in the latest telemetry (a boat's to its slot, \
             the UAV's |e|)",
            errors,
        )
    }

    fn broker(&self, enc: &mut DescriptorEncoder) -> Fmt {
        let b = &self.metrics.broker;
        gauge(
            enc,
            "bridge_broker_connected",
            "1 while the broker's session with the router is open",
            f64::from(u8::from(b.connected.load(Ordering::Relaxed))),
        )?;
        counter(
            enc,
            "bridge_broker_published",
            "Publications handed to the broker",
            get(&b.published),
        )?;
        let reason = |r: &str| vec![("reason", r.to_string())];
        counters(
            enc,
            "bridge_broker_dropped",
            "Publications dropped: full (its queue), unconnected (before the router was \
             reached), lagged (telemetry the broker fell behind on)",
            [
                (reason("full"), get(&b.dropped_full)),
                (reason("unconnected"), get(&b.dropped_unconnected)),
                (reason("lagged"), get(&b.dropped_lagged)),
            ],
        )?;
        counters(
            enc,
            "bridge_broker_refused",
            "Broker commands refused before the mission task (authentication, replay)",
            BROKER_REFUSALS
                .iter()
                .zip(&b.refused)
                .map(|(r, c)| (reason(r), get(c))),
        )?;
        let outcome = |o: &str| vec![("outcome", o.to_string())];
        counters(
            enc,
            "bridge_broker_commands",
            "Authenticated broker commands the mission task answered",
            [
                (outcome("accepted"), get(&b.accepted)),
                (outcome("rejected"), get(&b.rejected)),
            ],
        )
    }
}

impl Collector for ServiceCollector {
    fn encode(&self, mut enc: DescriptorEncoder) -> Fmt {
        let status = self.status.borrow().clone();
        self.links(&mut enc)?;
        self.vehicles(&mut enc, &status)?;
        self.mission(&mut enc, &status)?;
        counter(
            &mut enc,
            "bridge_recorder_dropped",
            "Records the recorder dropped (its queue full)",
            get(&self.metrics.recorder_dropped),
        )?;
        self.broker(&mut enc)?;
        histogram(
            &mut enc,
            "bridge_tick_lateness_seconds",
            "Each control tick's start after its schedule",
            &self.metrics.tick_lateness,
        )?;
        histogram(
            &mut enc,
            "bridge_tick_to_send_seconds",
            "Each control tick's start until its last command was handed to its link",
            &self.metrics.tick_to_send,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_service_renders_every_family_and_ends_with_eof() {
        let status = Status::idle(false);
        let status = watch::channel(Arc::new(status)).1;
        let faults = watch::channel(Arc::new(FaultReport::default())).1;
        let m = Arc::new(ServiceMetrics::default());
        m.tick_lateness.observe(30);
        m.broker.refuse(4);
        let text = render(&registry(m, status, faults)).unwrap();
        assert!(text.ends_with("# EOF\n"), "{text}");
        for line in [
            "bridge_mission_state{state=\"idle\"} 1",
            "bridge_mission_state{state=\"running\"} 0",
            "bridge_broker_refused_total{reason=\"replayed\"} 1",
            "bridge_tick_lateness_seconds_count 1",
            "# TYPE bridge_tick_to_send_seconds histogram",
            "bridge_recorder_dropped_total 0",
        ] {
            assert!(text.contains(line), "{line} not in\n{text}");
        }
        // Each bucket's bound is its microseconds exactly (no float noise in `le`), and the
        // 30 us observation is in the 50 us bucket and above, not below.
        let buckets: Vec<(f64, u64)> = text
            .lines()
            .filter_map(|l| l.strip_prefix("bridge_tick_lateness_seconds_bucket{le=\""))
            .filter_map(|l| l.split_once("\"} "))
            .filter(|(le, _)| *le != "+Inf")
            .map(|(le, n)| (le.parse().expect("le"), n.parse().expect("count")))
            .collect();
        let want: Vec<f64> = TICK_BUCKETS_US.iter().map(|b| *b as f64 / 1e6).collect();
        assert_eq!(buckets.iter().map(|b| b.0).collect::<Vec<_>>(), want);
        assert!(!text.contains("99999"), "float noise in a bound:\n{text}");
        for (le, n) in &buckets {
            assert_eq!(*n, u64::from(*le >= 30e-6), "bucket {le}");
        }
    }
}
