//! Tests of the HTTP/WebSocket API's route layer, every route: success, each kind of bad input,
//! missing and wrong tokens, and that a refused call changed nothing (the GET before and after
//! are equal and no request reached the service).
//!
//! The router is driven with a real [`BridgeHandle`] whose request channel is served by the
//! test itself: the test plays the mission task, records exactly which requests arrived,
//! checks them as the mission task's commands do (the routes only parse), answers with a
//! scripted verdict and, on success, publishes the new state the way the service does. Its `/sim` requests go through a real [`SimFront`] (the one check) to the
//! test's stand-in for the built-in plant, which records them likewise.

use std::collections::VecDeque;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{header, Method, Request as HttpRequest, StatusCode};
use axum::Router;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tokio::sync::{broadcast, mpsc, watch};
use tower::ServiceExt;

use bridge::api::{self, ApiConfig, Limits};
use bridge::model::*;
use bridge::service::{BridgeHandle, Call};
use bridge::sim::{Applied, SimFleet, SimFront, Simulator};
use bridge::validate;

const TOKEN: &str = "test-token-0123456789";

fn square() -> FormationDef {
    FormationDef {
        usv_offsets: vec![[5.0, 5.0], [5.0, -5.0], [-5.0, -5.0], [-5.0, 5.0]],
        uav_offset: [0.0, 0.0],
        altitude: 10.0,
        axes: Default::default(),
        min_separation_m: 2.0,
    }
}

fn circle() -> MissionDef {
    MissionDef {
        reference: ReferenceDef::Circle {
            centre: [0.0, 0.0],
            radius: 20.0,
            omega: 0.05,
            phase: 0.0,
        },
        profile: controller::Profile::Improved,
        usv_actuation: UsvActuation::Velocity,
        uav_actuation: UavActuation::Attitude,
        control_rate_hz: 50.0,
        telemetry_rate_hz: 20.0,
        saturation: true,
    }
}

fn status(simulated: bool) -> Status {
    Status {
        state: MissionState::Idle,
        reason: None,
        since_s: 0.0,
        t_s: 1.5,
        vehicles: vec![VehicleStatus {
            sysid: 1,
            kind: VehicleKind::Usv,
            index: Some(0),
            mode: "HOLD".into(),
            custom_mode: 4,
            armed: false,
            link: LinkHealth {
                endpoint: "tcp:127.0.0.1:5760".into(),
                connected: true,
                heartbeat_age_s: Some(0.2),
                ..LinkHealth::default()
            },
            position_ned: Some([1.0, 2.0, 0.0]),
            yaw: Some(0.1),
            velocity_ned: None,
        }],
        control_rate_hz: 50.0,
        paused: None,
        simulated,
        pending: Vec::new(),
        gcs_refused: 0,
        formation: Default::default(),
    }
}

type Verdicts = Arc<Mutex<VecDeque<Result<(), RequestError>>>>;

/// The test's stand-in for the built-in plant: records every request that reached it and
/// answers the next scripted verdict.
struct StandInPlant {
    log: Arc<Mutex<Vec<SimRequest>>>,
    verdicts: Verdicts,
}

impl Simulator for StandInPlant {
    fn apply(&self, request: SimRequest) -> Applied<'_> {
        self.log.lock().unwrap().push(request);
        let verdict = self.verdicts.lock().unwrap().pop_front().unwrap_or(Ok(()));
        Box::pin(async move { verdict })
    }
}

/// The check of the mission task's commands (`service::cmd`, the one check of a request):
/// the same rules, for the 4 boats of `square()` and the default limits.
fn check(request: &Request) -> Result<(), RequestError> {
    let limits = Limits::default();
    match request {
        Request::SetFormation(f) => validate::formation(f, 4, &limits)?,
        Request::SetMission(m) => validate::mission(m, &limits)?,
        _ => {}
    }
    Ok(())
}

/// The test's stand-in for the mission task.
struct Harness {
    app: Router,
    handle: BridgeHandle,
    /// Every request that reached the "service", in order.
    log: Arc<Mutex<Vec<Request>>>,
    /// The requests it accepted, in order.
    accepted: Arc<Mutex<Vec<Request>>>,
    /// Every request that reached the "plant", in order.
    sim_log: Arc<Mutex<Vec<SimRequest>>>,
    /// Verdicts to answer with (the service's and the plant's), in order; `Ok(())` when
    /// empty.
    verdicts: Verdicts,
    _status: watch::Sender<Arc<Status>>,
    _faults: watch::Sender<Arc<FaultReport>>,
}

impl Harness {
    fn new(simulated: bool) -> Self {
        let (req_tx, mut req_rx) = mpsc::channel::<Call>(16);
        let (status_tx, status_rx) = watch::channel(Arc::new(status(simulated)));
        let (mission_tx, mission_rx) = watch::channel(Arc::new(circle()));
        let (formation_tx, formation_rx) = watch::channel(Arc::new(square()));
        let (faults_tx, faults_rx) = watch::channel(Arc::new(FaultReport {
            uav: UavFaults {
                rho_hat: [1.0, 1.0, 0.91],
                c_hat: [0.0, 0.0, -0.06],
                d_hat: [0.0, 0.0, -0.1],
                c_plus_d_hat: [0.0, 0.0, -0.16],
                rho_threshold: 0.95,
                bias_threshold: 1.0,
                identifiable: true,
            },
            usvs: vec![],
            alarms: vec![Alarm {
                id: "uav.efficiency.z".into(),
                message: "efficiency below 0.95 on z since 12.3 s".into(),
                since_s: 12.3,
            }],
        }));
        let (telemetry, _) = broadcast::channel(64);
        let log = Arc::new(Mutex::new(Vec::new()));
        let accepted = Arc::new(Mutex::new(Vec::new()));
        let sim_log = Arc::new(Mutex::new(Vec::new()));
        let verdicts: Verdicts = Arc::new(Mutex::new(VecDeque::new()));
        // The fleet of `square()` (4 boats), with the copter; the vehicles of `status()`.
        let fleet = SimFleet {
            usvs: 4,
            uav: true,
            sysids: vec![1],
        };
        let plant = StandInPlant {
            log: sim_log.clone(),
            verdicts: verdicts.clone(),
        };
        let handle = BridgeHandle {
            requests: req_tx,
            status: status_rx,
            mission: mission_rx,
            formation: formation_rx,
            faults: faults_rx,
            telemetry,
            sim: simulated.then(|| SimFront::new(fleet, Limits::default(), Arc::new(plant))),
            metrics: Arc::default(),
            unix_start_us: 0,
        };
        let (log2, accepted2, verdicts2) = (log.clone(), accepted.clone(), verdicts.clone());
        tokio::spawn(async move {
            while let Some((request, reply)) = req_rx.recv().await {
                log2.lock().unwrap().push(request.clone());
                let verdict = check(&request)
                    .and_then(|()| verdicts2.lock().unwrap().pop_front().unwrap_or(Ok(())));
                if verdict.is_ok() {
                    accepted2.lock().unwrap().push(request.clone());
                    match request {
                        Request::SetFormation(f) => {
                            formation_tx.send_replace(Arc::new(f));
                        }
                        Request::SetMission(m) => {
                            mission_tx.send_replace(Arc::new(m));
                        }
                        _ => {}
                    }
                }
                let _ = reply.send(verdict);
            }
        });
        let cfg = ApiConfig {
            token: Some(TOKEN.into()),
            ..ApiConfig::default()
        };
        Self {
            app: api::router(handle.clone(), cfg),
            handle,
            log,
            accepted,
            sim_log,
            verdicts,
            _status: status_tx,
            _faults: faults_tx,
        }
    }

    fn requests(&self) -> Vec<Request> {
        self.log.lock().unwrap().clone()
    }

    fn accepted(&self) -> Vec<Request> {
        self.accepted.lock().unwrap().clone()
    }

    fn sim_requests(&self) -> Vec<SimRequest> {
        self.sim_log.lock().unwrap().clone()
    }

    fn refuse_next(&self, verdict: RequestError) {
        self.verdicts.lock().unwrap().push_back(Err(verdict));
    }

    async fn call(&self, method: Method, path: &str, auth: Auth, body: Option<&str>) -> Reply {
        // What a browser on the default bind address sends; the router checks it.
        let mut req = HttpRequest::builder()
            .method(method)
            .uri(path)
            .header(header::HOST, "127.0.0.1:8080");
        match auth {
            Auth::Good => req = req.header(header::AUTHORIZATION, format!("Bearer {TOKEN}")),
            Auth::Wrong => req = req.header(header::AUTHORIZATION, "Bearer not-the-token"),
            Auth::Basic => req = req.header(header::AUTHORIZATION, format!("Basic {TOKEN}")),
            Auth::None => {}
        }
        if body.is_some() {
            req = req.header(header::CONTENT_TYPE, "application/json");
        }
        let req = req
            .body(body.map_or_else(Body::empty, |b| Body::from(b.to_owned())))
            .unwrap();
        let resp = tokio::time::timeout(Duration::from_secs(10), self.app.clone().oneshot(req))
            .await
            .expect("the route answers")
            .unwrap();
        let status = resp.status();
        let headers = resp.headers().clone();
        let bytes = resp.into_body().collect().await.unwrap().to_bytes();
        let json = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
        Reply {
            status,
            json,
            headers,
            text: String::from_utf8_lossy(&bytes).into_owned(),
        }
    }

    async fn get(&self, path: &str) -> Value {
        let r = self.call(Method::GET, path, Auth::None, None).await;
        assert_eq!(r.status, StatusCode::OK, "GET {path}: {}", r.text);
        r.json
    }
}

#[derive(Clone, Copy, Debug)]
enum Auth {
    Good,
    Wrong,
    Basic,
    None,
}

#[derive(Debug)]
struct Reply {
    status: StatusCode,
    json: Value,
    headers: axum::http::HeaderMap,
    text: String,
}

impl Reply {
    fn field(&self) -> Option<&str> {
        self.json.get("field").and_then(Value::as_str)
    }

    fn assert_error(&self, status: StatusCode, field: Option<&str>, what: &str) {
        assert_eq!(self.status, status, "{what}: {}", self.text);
        assert!(
            self.json.get("error").and_then(Value::as_str).is_some(),
            "{what}: error body {}",
            self.text
        );
        if let Some(f) = field {
            assert_eq!(self.field(), Some(f), "{what}: {}", self.text);
        }
    }
}

/// Calls `method path` with `body`, expects the error, and checks that nothing changed: the
/// state is as before and the service accepted nothing, nor did anything reach the plant.
/// Only a body that parses reaches the service at all (a 422 of the command's check): a
/// malformed one, a wrong token, a body over the limit never do.
#[allow(clippy::too_many_arguments)]
async fn refused(
    h: &Harness,
    method: Method,
    path: &str,
    watch_path: &str,
    auth: Auth,
    body: &str,
    status: StatusCode,
    field: Option<&str>,
) {
    let before = h.get(watch_path).await;
    let sent = (
        h.requests().len(),
        h.accepted().len(),
        h.sim_requests().len(),
    );
    let r = h.call(method.clone(), path, auth, Some(body)).await;
    let what = format!("{method} {path} {body}");
    r.assert_error(status, field, &what);
    assert_eq!(h.get(watch_path).await, before, "{what}: state changed");
    assert_eq!(
        h.accepted().len(),
        sent.1,
        "{what}: the service accepted a request"
    );
    if status != StatusCode::UNPROCESSABLE_ENTITY {
        assert_eq!(
            h.requests().len(),
            sent.0,
            "{what}: a request reached the service"
        );
    }
    assert_eq!(
        h.sim_requests().len(),
        sent.2,
        "{what}: a request reached the plant"
    );
}

// ---------------------------------------------------------------- reads, docs, dashboard

#[tokio::test]
async fn get_status_returns_the_snapshot() {
    let h = Harness::new(true);
    let v = h.get("/api/v1/status").await;
    let s: Status = serde_json::from_value(v).unwrap();
    assert_eq!(s, status(true));
}

#[tokio::test]
async fn get_faults_shows_the_sum_and_the_alarms() {
    let h = Harness::new(true);
    let v = h.get("/api/v1/faults").await;
    assert_eq!(v["uav"]["c_plus_d_hat"][2], json!(-0.16));
    assert_eq!(v["uav"]["rho_threshold"], json!(0.95));
    assert_eq!(
        v["alarms"][0]["message"],
        json!("efficiency below 0.95 on z since 12.3 s")
    );
    let _: FaultReport = serde_json::from_value(v).unwrap();
}

#[tokio::test]
async fn get_mission_and_formation() {
    let h = Harness::new(true);
    let m: MissionDef = serde_json::from_value(h.get("/api/v1/mission").await).unwrap();
    assert_eq!(m, circle());
    let f: FormationDef = serde_json::from_value(h.get("/api/v1/formation").await).unwrap();
    assert_eq!(f, square());
    assert!(h.requests().is_empty());
}

#[tokio::test]
async fn openapi_documents_every_route() {
    let h = Harness::new(true);
    let doc = h.get("/api/v1/openapi.json").await;
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    let paths = doc["paths"].as_object().unwrap();
    for (path, methods) in [
        ("/api/v1/status", &["get"][..]),
        ("/api/v1/mission", &["get", "put"]),
        ("/api/v1/mission/start", &["post"]),
        ("/api/v1/mission/hold", &["post"]),
        ("/api/v1/mission/resume", &["post"]),
        ("/api/v1/mission/stop", &["post"]),
        ("/api/v1/formation", &["get", "put"]),
        ("/api/v1/faults", &["get"]),
        ("/api/v1/sim/faults", &["post"]),
        ("/api/v1/sim/disturbances", &["post"]),
        ("/api/v1/telemetry", &["get"]),
        ("/api/v1/openapi.json", &["get"]),
    ] {
        for m in methods {
            assert!(paths[path].get(*m).is_some(), "{m} {path} not documented");
        }
    }
    assert!(doc["components"]["securitySchemes"]["bearer"].is_object());
    assert!(doc["components"]["schemas"]["FormationDef"].is_object());
}

#[tokio::test]
async fn dashboard_is_served_from_the_binary() {
    let h = Harness::new(true);
    let r = h.call(Method::GET, "/", Auth::None, None).await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.headers[header::CONTENT_TYPE]
        .to_str()
        .unwrap()
        .starts_with("text/html"));
    assert!(r.text.contains("<canvas"), "index.html has the canvases");
    for (path, ty) in [
        ("/style.css", "text/css"),
        ("/js/main.js", "text/javascript"),
        ("/js/api.js", "text/javascript"),
        ("/js/plot.js", "text/javascript"),
        ("/js/topview.js", "text/javascript"),
        ("/js/panels.js", "text/javascript"),
    ] {
        let r = h.call(Method::GET, path, Auth::None, None).await;
        assert_eq!(r.status, StatusCode::OK, "{path}");
        assert!(r.headers[header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .starts_with(ty));
        assert!(!r.text.is_empty(), "{path} is empty");
    }
    let r = h.call(Method::GET, "/nope.js", Auth::None, None).await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn unknown_api_route_is_a_json_404() {
    let h = Harness::new(true);
    let r = h.call(Method::GET, "/api/v1/nope", Auth::None, None).await;
    r.assert_error(StatusCode::NOT_FOUND, None, "GET /api/v1/nope");
}

// ---------------------------------------------------------------- mission actions

#[tokio::test]
async fn mission_actions_send_exactly_their_request() {
    let h = Harness::new(true);
    for (path, request) in [
        ("/api/v1/mission/start", Request::Start),
        ("/api/v1/mission/hold", Request::Hold),
        ("/api/v1/mission/resume", Request::Resume),
        ("/api/v1/mission/stop", Request::Stop),
    ] {
        let before = h.requests().len();
        let r = h.call(Method::POST, path, Auth::Good, None).await;
        assert_eq!(r.status, StatusCode::OK, "{path}: {}", r.text);
        assert_eq!(r.json["ok"], json!(true));
        assert_eq!(h.requests()[before..], [request]);
    }
}

#[tokio::test]
async fn mission_actions_need_the_token() {
    let h = Harness::new(true);
    for path in [
        "/api/v1/mission/start",
        "/api/v1/mission/hold",
        "/api/v1/mission/resume",
        "/api/v1/mission/stop",
    ] {
        for auth in [Auth::None, Auth::Wrong, Auth::Basic] {
            let before = h.get("/api/v1/status").await;
            let r = h.call(Method::POST, path, auth, None).await;
            r.assert_error(StatusCode::UNAUTHORIZED, None, path);
            assert!(r.headers[header::WWW_AUTHENTICATE]
                .to_str()
                .unwrap()
                .starts_with("Bearer"));
            assert_eq!(h.get("/api/v1/status").await, before);
        }
    }
    assert!(h.requests().is_empty(), "no request reached the service");
}

#[tokio::test]
async fn refusals_of_the_state_machine_map_to_409_and_503() {
    let h = Harness::new(true);
    h.refuse_next(RequestError::Conflict {
        state: MissionState::Idle,
        message: "nothing to resume".into(),
    });
    let r = h
        .call(Method::POST, "/api/v1/mission/resume", Auth::Good, None)
        .await;
    r.assert_error(StatusCode::CONFLICT, None, "resume when idle");
    assert!(r.json["error"]
        .as_str()
        .unwrap()
        .contains("nothing to resume"));

    h.refuse_next(RequestError::Invalid {
        field: "usv_offsets".into(),
        message: "the fleet changed".into(),
    });
    let r = h
        .call(
            Method::PUT,
            "/api/v1/formation",
            Auth::Good,
            Some(&serde_json::to_string(&square()).unwrap()),
        )
        .await;
    r.assert_error(
        StatusCode::UNPROCESSABLE_ENTITY,
        Some("usv_offsets"),
        "service says invalid",
    );

    h.refuse_next(RequestError::Unavailable);
    let r = h
        .call(Method::POST, "/api/v1/mission/start", Auth::Good, None)
        .await;
    r.assert_error(StatusCode::SERVICE_UNAVAILABLE, None, "service gone");
}

#[tokio::test]
async fn a_stopped_service_is_503() {
    let (req_tx, req_rx) = mpsc::channel::<Call>(1);
    drop(req_rx);
    let h = Harness::new(true);
    let handle = BridgeHandle {
        requests: req_tx,
        ..h.handle.clone()
    };
    let app = api::router(
        handle,
        ApiConfig {
            token: Some(TOKEN.into()),
            ..ApiConfig::default()
        },
    );
    let req = HttpRequest::post("/api/v1/mission/start")
        .header(header::HOST, "localhost:8080")
        .header(header::AUTHORIZATION, format!("Bearer {TOKEN}"))
        .body(Body::empty())
        .unwrap();
    let resp = app.oneshot(req).await.unwrap();
    assert_eq!(resp.status(), StatusCode::SERVICE_UNAVAILABLE);
}

// ---------------------------------------------------------------- formation

#[tokio::test]
async fn put_formation_sends_it_and_get_returns_it() {
    let h = Harness::new(true);
    let mut f = square();
    f.usv_offsets[1] = [8.0, -8.0];
    f.uav_offset = [1.0, -1.0];
    f.altitude = 12.5;
    let body = serde_json::to_string(&f).unwrap();
    let r = h
        .call(Method::PUT, "/api/v1/formation", Auth::Good, Some(&body))
        .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    assert_eq!(h.requests(), [Request::SetFormation(f.clone())]);
    let got: FormationDef = serde_json::from_value(h.get("/api/v1/formation").await).unwrap();
    assert_eq!(got, f);
}

fn formation_json(offsets: &str, uav: &str, altitude: &str) -> String {
    format!(r#"{{"usv_offsets": {offsets}, "uav_offset": {uav}, "altitude": {altitude}}}"#)
}

#[tokio::test]
async fn bad_formations_are_refused_and_change_nothing() {
    let h = Harness::new(true);
    let ok = "[[5,5],[5,-5],[-5,-5],[-5,5]]";
    let u422 = StatusCode::UNPROCESSABLE_ENTITY;
    let cases: Vec<(String, StatusCode, Option<&str>)> = vec![
        // malformed JSON
        (
            r#"{"usv_offsets": [[5,5],"#.into(),
            StatusCode::BAD_REQUEST,
            None,
        ),
        ("".into(), StatusCode::BAD_REQUEST, None),
        ("not json".into(), StatusCode::BAD_REQUEST, None),
        (
            formation_json(ok, "[0,0]", "10") + "}",
            StatusCode::BAD_REQUEST,
            None,
        ),
        // wrong types
        (
            formation_json("[[5,5],[5,\"a\"],[-5,-5],[-5,5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[1][1]"),
        ),
        (
            formation_json(ok, "[0,0]", "\"10\""),
            u422,
            Some("altitude"),
        ),
        (
            formation_json(ok, "[0,0,0]", "10"),
            u422,
            Some("uav_offset"),
        ),
        (formation_json(ok, "[0]", "10"), u422, Some("uav_offset")),
        (
            formation_json("[[5,5],[5],[-5,-5],[-5,5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[1]"),
        ),
        (formation_json(ok, "{}", "10"), u422, Some("uav_offset")),
        ("[1, 2, 3]".into(), u422, None),
        (
            r#"{"usv_offsets": [[5,5],[5,-5],[-5,-5],[-5,5]], "uav_offset": [0,0]}"#.into(),
            u422,
            Some("altitude"),
        ),
        // NaN / infinity cannot be JSON: as strings, as numbers too big for f64
        (
            formation_json(ok, "[0,0]", "\"NaN\""),
            u422,
            Some("altitude"),
        ),
        (
            formation_json(ok, "[\"inf\",0]", "10"),
            u422,
            Some("uav_offset[0]"),
        ),
        (
            formation_json("[[5,5],[5,-5],[-5,1e400],[-5,5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[2][1]"),
        ),
        (formation_json(ok, "[0,0]", "1e400"), u422, Some("altitude")),
        (
            formation_json(ok, "[0,0]", "-1e400"),
            u422,
            Some("altitude"),
        ),
        // out-of-range offsets
        (
            formation_json("[[5,5],[501,0],[-5,-5],[-5,5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[1]"),
        ),
        (
            formation_json("[[5,5],[5,-5],[-400,-400],[-5,5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[2]"),
        ),
        (
            formation_json(ok, "[0,1e6]", "10"),
            u422,
            Some("uav_offset"),
        ),
        // duplicate offsets
        (
            formation_json("[[5,5],[5,-5],[5,5],[-5,5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[2]"),
        ),
        (
            formation_json("[[5,5],[5,-5],[-5,-5],[-5,-5.1]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets[3]"),
        ),
        // wrong count
        (
            formation_json("[[5,5],[5,-5],[-5,-5]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets"),
        ),
        (
            formation_json("[[5,5],[5,-5],[-5,-5],[-5,5],[0,9]]", "[0,0]", "10"),
            u422,
            Some("usv_offsets"),
        ),
        (
            formation_json("[]", "[0,0]", "10"),
            u422,
            Some("usv_offsets"),
        ),
        // altitude not positive, or too high
        (formation_json(ok, "[0,0]", "-5"), u422, Some("altitude")),
        (formation_json(ok, "[0,0]", "0"), u422, Some("altitude")),
        (formation_json(ok, "[0,0]", "1000"), u422, Some("altitude")),
    ];
    for (body, status, field) in &cases {
        refused(
            &h,
            Method::PUT,
            "/api/v1/formation",
            "/api/v1/formation",
            Auth::Good,
            body,
            *status,
            *field,
        )
        .await;
    }
    assert!(h.accepted().is_empty());
    // Only the bodies that parse reached the service, whose check refused them.
    let parsed = cases
        .iter()
        .filter(|(body, _, _)| serde_json::from_str::<FormationDef>(body).is_ok())
        .count();
    assert!(parsed > 0);
    assert_eq!(h.requests().len(), parsed);
}

#[tokio::test]
async fn put_formation_needs_the_token_before_reading_the_body() {
    let h = Harness::new(true);
    let mut f = square();
    f.altitude = 20.0;
    let good = serde_json::to_string(&f).unwrap();
    for auth in [Auth::None, Auth::Wrong, Auth::Basic] {
        for body in [good.as_str(), "garbage"] {
            refused(
                &h,
                Method::PUT,
                "/api/v1/formation",
                "/api/v1/formation",
                auth,
                body,
                StatusCode::UNAUTHORIZED,
                None,
            )
            .await;
        }
    }
    assert!(h.requests().is_empty());
}

// ---------------------------------------------------------------- mission definition

#[tokio::test]
async fn put_mission_sends_it_and_get_returns_it() {
    let h = Harness::new(true);
    for reference in [
        ReferenceDef::Line {
            start: [10.0, -3.0],
            heading: 0.5,
            speed: 1.5,
        },
        ReferenceDef::Waypoints {
            points: vec![[0.0, 0.0], [50.0, 0.0], [50.0, 50.0]],
            speed: 2.0,
        },
        ReferenceDef::External {},
    ] {
        let mut m = circle();
        m.reference = reference;
        m.profile = controller::Profile::Paper;
        m.control_rate_hz = 100.0;
        let r = h
            .call(
                Method::PUT,
                "/api/v1/mission",
                Auth::Good,
                Some(&serde_json::to_string(&m).unwrap()),
            )
            .await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
        assert_eq!(h.requests().last(), Some(&Request::SetMission(m.clone())));
        let got: MissionDef = serde_json::from_value(h.get("/api/v1/mission").await).unwrap();
        assert_eq!(got, m);
    }
}

#[tokio::test]
async fn bad_missions_are_refused_and_change_nothing() {
    let h = Harness::new(true);
    let base = serde_json::to_value(circle()).unwrap();
    let with = |path: &[&str], v: Value| {
        let mut m = base.clone();
        let mut at = &mut m;
        for p in &path[..path.len() - 1] {
            at = &mut at[*p];
        }
        at[path[path.len() - 1]] = v;
        serde_json::to_string(&m).unwrap()
    };
    let u422 = StatusCode::UNPROCESSABLE_ENTITY;
    let cases: Vec<(String, StatusCode, Option<&str>)> = vec![
        (
            r#"{"reference": {"kind": "circle""#.into(),
            StatusCode::BAD_REQUEST,
            None,
        ),
        (
            with(&["reference", "radius"], json!(-1.0)),
            u422,
            Some("reference.radius"),
        ),
        // inside the tagged `reference` serde names the enum, not the member
        (
            with(&["reference", "radius"], json!("big")),
            u422,
            Some("reference"),
        ),
        (
            with(&["reference", "omega"], json!(5.0)),
            u422,
            Some("reference.omega"),
        ),
        (
            with(&["reference", "radius"], json!(1000.0)),
            u422,
            Some("reference.omega"),
        ),
        (
            with(&["reference", "centre"], json!([1e5, 0.0])),
            u422,
            Some("reference.centre"),
        ),
        (
            with(&["reference", "kind"], json!("spiral")),
            u422,
            Some("reference.kind"),
        ),
        (
            with(
                &["reference"],
                json!({"kind": "line", "start": [0, 0], "heading": 0, "speed": 50}),
            ),
            u422,
            Some("reference.speed"),
        ),
        (
            with(
                &["reference"],
                json!({"kind": "line", "start": [0, 0], "heading": 0, "speed": -1}),
            ),
            u422,
            Some("reference.speed"),
        ),
        (
            with(
                &["reference"],
                json!({"kind": "waypoints", "points": [], "speed": 1}),
            ),
            u422,
            Some("reference.points"),
        ),
        (
            with(
                &["reference"],
                json!({"kind": "waypoints", "points": [[0, 0]], "speed": 0}),
            ),
            u422,
            Some("reference.speed"),
        ),
        (with(&["profile"], json!("fast")), u422, Some("profile")),
        (
            with(&["usv_actuation"], json!("sail")),
            u422,
            Some("usv_actuation"),
        ),
        (
            with(&["control_rate_hz"], json!(0.0)),
            u422,
            Some("control_rate_hz"),
        ),
        (
            with(&["control_rate_hz"], json!(500.0)),
            u422,
            Some("control_rate_hz"),
        ),
        (
            with(&["telemetry_rate_hz"], json!(0.0)),
            u422,
            Some("telemetry_rate_hz"),
        ),
        (
            with(&["saturation"], json!("yes")),
            u422,
            Some("saturation"),
        ),
        (
            serde_json::to_string(&base)
                .unwrap()
                .replace("\"phase\":0.0", "\"phase\":1e400"),
            u422,
            Some("reference.phase"),
        ),
    ];
    for (body, status, field) in &cases {
        refused(
            &h,
            Method::PUT,
            "/api/v1/mission",
            "/api/v1/mission",
            Auth::Good,
            body,
            *status,
            *field,
        )
        .await;
    }
    let good = serde_json::to_string(&circle()).unwrap();
    for auth in [Auth::None, Auth::Wrong] {
        refused(
            &h,
            Method::PUT,
            "/api/v1/mission",
            "/api/v1/mission",
            auth,
            &good,
            StatusCode::UNAUTHORIZED,
            None,
        )
        .await;
    }
    assert!(h.accepted().is_empty());
    // Only the bodies that parse reached the service, whose check refused them.
    let parsed = cases
        .iter()
        .filter(|(body, _, _)| serde_json::from_str::<MissionDef>(body).is_ok())
        .count();
    assert!(parsed > 0);
    assert_eq!(h.requests().len(), parsed);
}

#[tokio::test]
async fn a_mission_refused_by_the_state_machine_changes_nothing() {
    let h = Harness::new(true);
    h.refuse_next(RequestError::Conflict {
        state: MissionState::Running,
        message: "stop the mission first".into(),
    });
    let mut m = circle();
    m.control_rate_hz = 20.0;
    let before = h.get("/api/v1/mission").await;
    let r = h
        .call(
            Method::PUT,
            "/api/v1/mission",
            Auth::Good,
            Some(&serde_json::to_string(&m).unwrap()),
        )
        .await;
    r.assert_error(StatusCode::CONFLICT, None, "mission while running");
    assert_eq!(h.get("/api/v1/mission").await, before);
    assert_eq!(
        h.requests(),
        [Request::SetMission(m)],
        "asked once, refused"
    );
}

// ---------------------------------------------------------------- simulation

#[tokio::test]
async fn sim_faults_and_disturbances_reach_the_plant() {
    let h = Harness::new(true);
    let r = h
        .call(
            Method::POST,
            "/api/v1/sim/faults",
            Auth::Good,
            Some(r#"{"uav_efficiency": [1, 1, 0.8], "uav_bias": [0, 0, -0.5]}"#),
        )
        .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let r = h
        .call(
            Method::POST,
            "/api/v1/sim/faults",
            Auth::Good,
            Some(r#"{"usv_efficiency": {"index": 2, "efficiency": [0.5, 1, 1]}, "onset_s": 3}"#),
        )
        .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let r = h
        .call(
            Method::POST,
            "/api/v1/sim/disturbances",
            Auth::Good,
            Some(r#"{"current": [0.2, -0.1], "wind": [1, 0, 0], "usv_force": [5, 0, 0]}"#),
        )
        .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    assert_eq!(
        h.sim_requests(),
        [
            SimRequest::Faults(SimFaults {
                uav_efficiency: Some([1.0, 1.0, 0.8]),
                uav_bias: Some([0.0, 0.0, -0.5]),
                ..SimFaults::default()
            }),
            SimRequest::Faults(SimFaults {
                usv_efficiency: Some(UsvEfficiency {
                    index: 2,
                    efficiency: [0.5, 1.0, 1.0]
                }),
                onset_s: Some(3.0),
                ..SimFaults::default()
            }),
            SimRequest::Disturbances(SimDisturbances {
                current: Some([0.2, -0.1]),
                wind: Some([1.0, 0.0, 0.0]),
                usv_force: Some([5.0, 0.0, 0.0]),
            }),
        ]
    );
    assert!(h.requests().is_empty(), "nothing of /sim is the mission's");
}

#[tokio::test]
async fn bad_sim_inputs_are_refused_and_change_nothing() {
    let h = Harness::new(true);
    let u422 = StatusCode::UNPROCESSABLE_ENTITY;
    let faults: Vec<(&str, StatusCode, Option<&str>)> = vec![
        (
            r#"{"uav_efficiency": [1, 1,"#,
            StatusCode::BAD_REQUEST,
            None,
        ),
        (
            r#"{"uav_efficiency": [1, 1, 0]}"#,
            u422,
            Some("uav_efficiency[2]"),
        ),
        (
            r#"{"uav_efficiency": [1, 1.5, 1]}"#,
            u422,
            Some("uav_efficiency[1]"),
        ),
        (
            r#"{"uav_efficiency": [-0.5, 1, 1]}"#,
            u422,
            Some("uav_efficiency[0]"),
        ),
        (
            r#"{"uav_efficiency": [1, 1, "NaN"]}"#,
            u422,
            Some("uav_efficiency[2]"),
        ),
        (
            r#"{"uav_efficiency": [1, 1, 1e400]}"#,
            u422,
            Some("uav_efficiency[2]"),
        ),
        (
            r#"{"uav_efficiency": [1, 1]}"#,
            u422,
            Some("uav_efficiency"),
        ),
        (r#"{"uav_bias": [0, 0, 1e9]}"#, u422, Some("uav_bias[2]")),
        (
            r#"{"usv_efficiency": {"index": 4, "efficiency": [1, 1, 1]}}"#,
            u422,
            Some("usv_efficiency.index"),
        ),
        (
            r#"{"usv_efficiency": {"index": -1, "efficiency": [1, 1, 1]}}"#,
            u422,
            Some("usv_efficiency.index"),
        ),
        (
            r#"{"usv_efficiency": {"index": 0, "efficiency": [1, 2, 1]}}"#,
            u422,
            Some("usv_efficiency.efficiency[1]"),
        ),
        (r#"{"onset_s": -1}"#, u422, Some("onset_s")),
    ];
    for (body, status, field) in faults {
        refused(
            &h,
            Method::POST,
            "/api/v1/sim/faults",
            "/api/v1/faults",
            Auth::Good,
            body,
            status,
            field,
        )
        .await;
    }
    let disturbances: Vec<(&str, StatusCode, Option<&str>)> = vec![
        ("{", StatusCode::BAD_REQUEST, None),
        (r#"{"current": [10, 0]}"#, u422, Some("current")),
        (r#"{"current": [1e400, 0]}"#, u422, Some("current[0]")),
        (r#"{"wind": [0, 0, 1000]}"#, u422, Some("wind[2]")),
        (r#"{"wind": "strong"}"#, u422, Some("wind")),
        (r#"{"usv_force": [0, 1e6, 0]}"#, u422, Some("usv_force[1]")),
    ];
    for (body, status, field) in disturbances {
        refused(
            &h,
            Method::POST,
            "/api/v1/sim/disturbances",
            "/api/v1/status",
            Auth::Good,
            body,
            status,
            field,
        )
        .await;
    }
    for path in ["/api/v1/sim/faults", "/api/v1/sim/disturbances"] {
        for auth in [Auth::None, Auth::Wrong] {
            refused(
                &h,
                Method::POST,
                path,
                "/api/v1/faults",
                auth,
                r#"{}"#,
                StatusCode::UNAUTHORIZED,
                None,
            )
            .await;
        }
    }
    assert!(h.requests().is_empty() && h.sim_requests().is_empty());
}

#[tokio::test]
async fn sim_routes_are_404_without_the_built_in_plant() {
    let h = Harness::new(false);
    refused(
        &h,
        Method::POST,
        "/api/v1/sim/faults",
        "/api/v1/faults",
        Auth::Good,
        r#"{"uav_efficiency": [1, 1, 0.8]}"#,
        StatusCode::NOT_FOUND,
        None,
    )
    .await;
    refused(
        &h,
        Method::POST,
        "/api/v1/sim/disturbances",
        "/api/v1/status",
        Auth::Good,
        r#"{"current": [0.1, 0]}"#,
        StatusCode::NOT_FOUND,
        None,
    )
    .await;
    // The plant's own word counts too.
    let h = Harness::new(true);
    h.refuse_next(RequestError::NotSimulated);
    let r = h
        .call(
            Method::POST,
            "/api/v1/sim/faults",
            Auth::Good,
            Some(r#"{"uav_bias": [0, 0, 1]}"#),
        )
        .await;
    r.assert_error(StatusCode::NOT_FOUND, None, "service says not simulated");
}

// ---------------------------------------------------------------- unknown fields, bounds

#[tokio::test]
async fn unknown_fields_are_refused_naming_them_and_change_nothing() {
    let h = Harness::new(true);
    let u422 = StatusCode::UNPROCESSABLE_ENTITY;
    let mut mission = serde_json::to_value(circle()).unwrap();
    mission["reference"]["radus"] = json!(30.0);
    let mission_typo = serde_json::to_string(&mission).unwrap();
    let mut mission = serde_json::to_value(circle()).unwrap();
    mission["control_rate"] = json!(10.0);
    let mission_extra = serde_json::to_string(&mission).unwrap();
    let mut mission = serde_json::to_value(circle()).unwrap();
    mission["reference"] = json!({"kind": "external", "radius": 30.0});
    let external_extra = serde_json::to_string(&mission).unwrap();
    let cases: Vec<(&str, &str, String, &str)> = vec![
        (
            "/api/v1/sim/faults",
            "/api/v1/faults",
            r#"{"uav_efficency": [1, 1, 0.5]}"#.into(),
            "uav_efficency",
        ),
        (
            "/api/v1/sim/faults",
            "/api/v1/faults",
            r#"{"usv_efficiency": {"index": 0, "efficiency": [1, 1, 1], "onset": 2}}"#.into(),
            "usv_efficiency.onset",
        ),
        (
            "/api/v1/sim/disturbances",
            "/api/v1/faults",
            r#"{"currnet": [0.1, 0]}"#.into(),
            "currnet",
        ),
        (
            "/api/v1/formation",
            "/api/v1/formation",
            r#"{"usv_offsets": [[5,5],[5,-5],[-5,-5],[-5,5]], "uav_offset": [0,0],
                "altitude": 10, "altitdue": 30}"#
                .into(),
            "altitdue",
        ),
        (
            "/api/v1/mission",
            "/api/v1/mission",
            mission_typo,
            "reference.radus",
        ),
        (
            "/api/v1/mission",
            "/api/v1/mission",
            mission_extra,
            "control_rate",
        ),
        (
            "/api/v1/mission",
            "/api/v1/mission",
            external_extra,
            "reference.radius",
        ),
    ];
    for (path, watch, body, field) in cases {
        let method = if path.starts_with("/api/v1/sim") {
            Method::POST
        } else {
            Method::PUT
        };
        refused(
            &h,
            method,
            path,
            watch,
            Auth::Good,
            &body,
            u422,
            Some(field),
        )
        .await;
    }
    assert!(h.requests().is_empty());
}

#[tokio::test]
async fn unbounded_angles_are_refused() {
    let h = Harness::new(true);
    let u422 = StatusCode::UNPROCESSABLE_ENTITY;
    let mut m = serde_json::to_value(circle()).unwrap();
    m["reference"]["phase"] = json!(1e308);
    let body = serde_json::to_string(&m).unwrap();
    let field = Some("reference.phase");
    refused(
        &h,
        Method::PUT,
        "/api/v1/mission",
        "/api/v1/mission",
        Auth::Good,
        &body,
        u422,
        field,
    )
    .await;
    let line = json!({"kind": "line", "start": [0, 0], "heading": -1e308, "speed": 1});
    m["reference"] = line;
    let body = serde_json::to_string(&m).unwrap();
    let field = Some("reference.heading");
    refused(
        &h,
        Method::PUT,
        "/api/v1/mission",
        "/api/v1/mission",
        Auth::Good,
        &body,
        u422,
        field,
    )
    .await;
    // An angle of a few turns is fine.
    m["reference"]["heading"] = json!(4.0 * std::f64::consts::PI);
    let body = serde_json::to_string(&m).unwrap();
    let r = h
        .call(Method::PUT, "/api/v1/mission", Auth::Good, Some(&body))
        .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
}

// ---------------------------------------------------------------- serving, telemetry

async fn served(h: &Harness, telemetry_rate_hz: f64) -> SocketAddr {
    let cfg = ApiConfig {
        bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
        token: Some(TOKEN.into()),
        telemetry_rate_hz,
        ..ApiConfig::default()
    };
    let (addr, _task) = api::serve(h.handle.clone(), cfg).await.unwrap();
    assert!(addr.ip().is_loopback() && addr.port() != 0);
    addr
}

fn frame(t_s: f64) -> Arc<Telemetry> {
    Arc::new(Telemetry {
        t_s,
        state: MissionState::Running,
        usvs: vec![UsvTelemetry {
            sysid: 1,
            position_ned: [t_s, 0.0],
            yaw: 0.0,
            desired_ned: [t_s, 0.1],
            error_m: 0.1,
            command: bridge::model::UsvCommandTelemetry::SpeedTurnRate {
                speed: 1.0,
                turn_rate: 0.0,
                psi_r: 0.0,
            },
        }],
        uav: None,
    })
}

/// Publishes frames at `hz` until the returned sender is dropped; returns how long the
/// slowest `broadcast::send` took.
fn publish(
    h: &Harness,
    hz: f64,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> tokio::task::JoinHandle<Duration> {
    let tx = h.handle.telemetry.clone();
    tokio::spawn(async move {
        let mut worst = Duration::ZERO;
        let mut t = 0.0;
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / hz));
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            tick.tick().await;
            t += 1.0 / hz;
            let t0 = Instant::now();
            let _ = tx.send(frame(t));
            worst = worst.max(t0.elapsed());
        }
        worst
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn telemetry_websocket_streams_frames_at_the_rate() {
    use futures_util::StreamExt;
    let h = Harness::new(true);
    let addr = served(&h, 20.0).await;
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let publisher = publish(&h, 100.0, stop.clone());

    let (mut ws, _) =
        tokio_tungstenite::connect_async(format!("ws://{addr}/api/v1/telemetry?token={TOKEN}"))
            .await
            .unwrap();
    // A client that never reads: it must not hold anything up.
    let (_slow, _) = tokio_tungstenite::connect_async(format!(
        "ws://{addr}/api/v1/telemetry?rate_hz=100&token={TOKEN}"
    ))
    .await
    .unwrap();
    let t0 = Instant::now();
    let mut frames = Vec::new();
    while t0.elapsed() < Duration::from_secs(2) {
        let msg = tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("a frame within 5 s")
            .expect("open")
            .unwrap();
        if let tokio_tungstenite::tungstenite::Message::Text(text) = msg {
            let f: Telemetry = serde_json::from_str(&text).unwrap();
            frames.push(f);
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let worst = publisher.await.unwrap();
    // 20 Hz for 2 s: about 40 frames, not the 200 published.
    assert!((25..=48).contains(&frames.len()), "{} frames", frames.len());
    assert!(
        frames.windows(2).all(|w| w[1].t_s > w[0].t_s),
        "newest first, in order"
    );
    assert!(worst < Duration::from_millis(50), "a send took {worst:?}");

    // Another rate on request; a rate out of range is refused.
    let (mut ws5, _) = tokio_tungstenite::connect_async(format!(
        "ws://{addr}/api/v1/telemetry?rate_hz=5&token={TOKEN}"
    ))
    .await
    .unwrap();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let publisher = publish(&h, 100.0, stop.clone());
    let t0 = Instant::now();
    let mut n = 0;
    while t0.elapsed() < Duration::from_secs(2) {
        if let Ok(Some(Ok(_))) = tokio::time::timeout(Duration::from_millis(500), ws5.next()).await
        {
            n += 1;
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    publisher.await.unwrap();
    assert!((6..=13).contains(&n), "{n} frames at 5 Hz in 2 s");
    match tokio_tungstenite::connect_async(format!(
        "ws://{addr}/api/v1/telemetry?rate_hz=1e6&token={TOKEN}"
    ))
    .await
    {
        Ok(_) => panic!("a rate of 1 MHz must be refused"),
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => {
            assert_eq!(resp.status(), StatusCode::UNPROCESSABLE_ENTITY)
        }
        Err(e) => panic!("unexpected {e}"),
    }
}

#[tokio::test]
async fn serve_binds_loopback_and_answers() {
    let h = Harness::new(true);
    let addr = served(&h, 20.0).await;
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    stream
        .write_all(
            format!("GET /api/v1/status HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n")
                .as_bytes(),
        )
        .await
        .unwrap();
    let mut out = String::new();
    tokio::time::timeout(Duration::from_secs(5), stream.read_to_string(&mut out))
        .await
        .unwrap()
        .unwrap();
    assert!(out.starts_with("HTTP/1.1 200"), "{out}");
    assert!(out.contains("\"simulated\":true"));
}

#[test]
fn default_config_binds_loopback_8080_and_redacts_the_token() {
    let cfg = ApiConfig {
        token: Some("secret".into()),
        ..ApiConfig::default()
    };
    assert_eq!(cfg.bind, SocketAddr::from((Ipv4Addr::LOCALHOST, 8080)));
    assert_eq!(cfg.telemetry_rate_hz, 20.0);
    assert!(!format!("{cfg:?}").contains("secret"));
    assert_eq!(
        cfg.dashboard_url(SocketAddr::from((Ipv4Addr::LOCALHOST, 8080))),
        "http://127.0.0.1:8080/?token=secret"
    );
}

// ---------------------------------------------------------------- limits, browser trust

#[tokio::test]
async fn bodies_over_the_limit_are_a_json_413_on_every_route() {
    let h = Harness::new(true);
    // Valid JSON, 300 KiB of it: over the 256 KiB default limit.
    let big = format!(r#"{{"pad": "{}"}}"#, "x".repeat(300 * 1024));
    for (method, path, watch) in [
        (Method::PUT, "/api/v1/mission", "/api/v1/mission"),
        (Method::PUT, "/api/v1/formation", "/api/v1/formation"),
        (Method::POST, "/api/v1/sim/faults", "/api/v1/faults"),
        (Method::POST, "/api/v1/sim/disturbances", "/api/v1/faults"),
    ] {
        let r = h.call(method.clone(), path, Auth::Good, Some(&big)).await;
        assert_eq!(
            r.headers[header::CONTENT_TYPE],
            "application/json",
            "{method} {path}"
        );
        refused(
            &h,
            method,
            path,
            watch,
            Auth::Good,
            &big,
            StatusCode::PAYLOAD_TOO_LARGE,
            None,
        )
        .await;
    }
    assert!(h.requests().is_empty());
    // A method the route does not have is a JSON error as well.
    let r = h
        .call(Method::DELETE, "/api/v1/formation", Auth::Good, None)
        .await;
    r.assert_error(StatusCode::METHOD_NOT_ALLOWED, None, "DELETE /formation");
}

#[tokio::test]
async fn dashboard_and_api_carry_the_security_headers() {
    let h = Harness::new(true);
    for path in ["/", "/js/main.js", "/api/v1/status"] {
        let r = h.call(Method::GET, path, Auth::None, None).await;
        assert_eq!(r.status, StatusCode::OK, "{path}");
        let csp = r.headers[header::CONTENT_SECURITY_POLICY].to_str().unwrap();
        assert!(csp.contains("default-src 'self'"), "{path}: {csp}");
        assert!(csp.contains("frame-ancestors 'none'"), "{path}: {csp}");
        assert!(!csp.contains("unsafe"), "{path}: {csp}");
        assert_eq!(r.headers[header::X_FRAME_OPTIONS], "DENY", "{path}");
        assert_eq!(r.headers[header::REFERRER_POLICY], "no-referrer", "{path}");
        assert_eq!(
            r.headers[header::X_CONTENT_TYPE_OPTIONS],
            "nosniff",
            "{path}"
        );
    }
    // The dashboard has nothing inline that the policy would block.
    let index = h.call(Method::GET, "/", Auth::None, None).await.text;
    assert!(
        !index.contains("style=") && !index.contains("<style"),
        "inline style"
    );
    assert!(
        index.matches("<script").count() == index.matches("<script type=\"module\" src=").count(),
        "inline script"
    );
}

async fn served_with(h: &Harness, edit: impl FnOnce(&mut ApiConfig)) -> SocketAddr {
    let mut cfg = ApiConfig {
        bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
        token: Some(TOKEN.into()),
        ..ApiConfig::default()
    };
    edit(&mut cfg);
    let (addr, _task) = api::serve(h.handle.clone(), cfg).await.unwrap();
    addr
}

/// One HTTP/1.1 request over a fresh connection; the answer as text, read until the server
/// closes or sends nothing for 1 s (an upgrade request keeps the connection open).
async fn raw(addr: SocketAddr, request: &str) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    stream.write_all(request.as_bytes()).await.unwrap();
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    while let Ok(Ok(n)) = tokio::time::timeout(Duration::from_secs(1), stream.read(&mut buf)).await
    {
        if n == 0 {
            break;
        }
        out.extend_from_slice(&buf[..n]);
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[tokio::test]
async fn a_foreign_host_is_421_on_every_route() {
    let h = Harness::new(true);
    let addr = served_with(&h, |_| {}).await;
    let port = addr.port();
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
                   Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    for path in ["/", "/js/main.js", "/api/v1/status", "/api/v1/openapi.json"] {
        for host in [
            "evil.example",
            "evil.example:80",
            &format!("127.0.0.1:{}", port + 1),
        ] {
            let out = raw(
                addr,
                &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
            )
            .await;
            assert!(out.starts_with("HTTP/1.1 421"), "{host} {path}: {out}");
            assert!(out.contains(r#""field":"Host""#), "{host} {path}: {out}");
        }
        for host in [
            format!("127.0.0.1:{port}"),
            format!("localhost:{port}"),
            format!("[::1]:{port}"),
        ] {
            let out = raw(
                addr,
                &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
            )
            .await;
            assert!(out.starts_with("HTTP/1.1 200"), "{host} {path}: {out}");
        }
    }
    let out = raw(
        addr,
        &format!(
            "GET /api/v1/telemetry?token={TOKEN} HTTP/1.1\r\nHost: evil.example\r\n{upgrade}\r\n"
        ),
    )
    .await;
    assert!(out.starts_with("HTTP/1.1 421"), "WebSocket: {out}");
    // No Host at all is refused too.
    let out = raw(addr, "GET /api/v1/status HTTP/1.0\r\n\r\n").await;
    assert!(
        out.starts_with("HTTP/1.0 421") || out.starts_with("HTTP/1.1 421"),
        "{out}"
    );
}

/// Opens the telemetry WebSocket with `headers`; the HTTP status of the answer.
async fn ws_status(addr: SocketAddr, query: &str, headers: &[(&str, &str)]) -> u16 {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let mut req = format!("ws://{addr}/api/v1/telemetry{query}")
        .into_client_request()
        .unwrap();
    for (k, v) in headers {
        req.headers_mut().insert(
            header::HeaderName::from_bytes(k.as_bytes()).unwrap(),
            v.parse().unwrap(),
        );
    }
    match tokio::time::timeout(
        Duration::from_secs(5),
        tokio_tungstenite::connect_async(req),
    )
    .await
    .expect("answered within 5 s")
    {
        Ok((_, resp)) => resp.status().as_u16(),
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => resp.status().as_u16(),
        Err(e) => panic!("unexpected {e}"),
    }
}

/// A query, request headers and the status expected.
type WsCase<'a> = (&'a str, Vec<(&'a str, &'a str)>, u16);

#[tokio::test]
async fn telemetry_websocket_needs_the_token_and_no_foreign_origin() {
    let h = Harness::new(true);
    let addr = served_with(&h, |_| {}).await;
    let own = format!("http://{addr}");
    let with_token = format!("?token={TOKEN}");
    let bearer = format!("Bearer {TOKEN}");
    let cases: Vec<WsCase> = vec![
        ("", vec![], 401),
        ("?token=wrong", vec![], 401),
        ("", vec![("authorization", "Bearer wrong")], 401),
        (&with_token, vec![], 101),
        ("", vec![("authorization", &bearer)], 101),
        // the dashboard: its own origin and the token; its origin alone is not enough
        ("", vec![("origin", &own)], 401),
        (&with_token, vec![("origin", &own)], 101),
        ("?token=wrong", vec![("origin", &own)], 401),
        // foreign and opaque origins, with or without the token
        ("", vec![("origin", "http://evil.example")], 403),
        (&with_token, vec![("origin", "http://evil.example")], 403),
        ("", vec![("origin", "null")], 403),
        (&with_token, vec![("origin", "null")], 403),
        (&with_token, vec![("origin", "http://localhost:1")], 403),
    ];
    for (query, headers, want) in cases {
        assert_eq!(
            ws_status(addr, query, &headers).await,
            want,
            "{query} {headers:?}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_big_websocket_message_closes_only_that_socket() {
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::Message;
    let h = Harness::new(true);
    let addr = served_with(&h, |_| {}).await;
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let publisher = publish(&h, 100.0, stop.clone());
    let url = format!("ws://{addr}/api/v1/telemetry?token={TOKEN}");
    let (mut big, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
    let (mut good, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
    // A message just under the limit is fine; 1 MiB is not.
    big.send(Message::binary(vec![0u8; 60 * 1024]))
        .await
        .unwrap();
    let sent = big.send(Message::binary(vec![0u8; 1024 * 1024])).await;
    let closed = tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            match big.next().await {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(_)) => {}
            }
        }
    })
    .await;
    assert!(
        sent.is_err() || closed.is_ok(),
        "the socket that sent 1 MiB is still open"
    );
    // The other client keeps receiving frames.
    let mut n = 0;
    let t0 = Instant::now();
    while n < 5 && t0.elapsed() < Duration::from_secs(5) {
        if let Ok(Some(Ok(Message::Text(_)))) =
            tokio::time::timeout(Duration::from_secs(1), good.next()).await
        {
            n += 1;
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    publisher.await.unwrap();
    assert_eq!(n, 5, "the other client stopped receiving");
}

#[tokio::test]
async fn idle_connections_are_closed_within_the_header_timeout() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let h = Harness::new(true);
    let addr = served_with(&h, |c| c.header_timeout_s = 0.5).await;
    // Nothing sent, half a header, and idling after a keep-alive response.
    let status = format!("GET /api/v1/status HTTP/1.1\r\nHost: {addr}\r\n\r\n");
    for first in ["", "GET /api/v1/status HTTP/1.1\r\nHost: ", status.as_str()] {
        let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
        s.write_all(first.as_bytes()).await.unwrap();
        let t0 = Instant::now();
        let mut out = Vec::new();
        tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut out))
            .await
            .expect("closed within 5 s")
            .ok();
        let took = t0.elapsed();
        assert!(
            took >= Duration::from_millis(400) && took < Duration::from_secs(3),
            "{first:?}: closed after {took:?}"
        );
        if !first.is_empty() && first.ends_with("\r\n\r\n") {
            assert!(String::from_utf8_lossy(&out).starts_with("HTTP/1.1 200"));
        }
    }
}

#[tokio::test]
async fn a_new_connection_displaces_the_oldest_silent_one() {
    use tokio::io::AsyncReadExt;
    let h = Harness::new(true);
    let addr = served_with(&h, |c| c.max_connections = 2).await;
    let mut idle_a = tokio::net::TcpStream::connect(addr).await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    let _idle_b = tokio::net::TcpStream::connect(addr).await.unwrap();
    // Let the server accept both before the third arrives.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let out = raw(
        addr,
        &format!("GET /api/v1/status HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    )
    .await;
    assert!(
        out.starts_with("HTTP/1.1 200"),
        "the newcomer is served: {out:?}"
    );
    let mut buf = [0u8; 16];
    let n = tokio::time::timeout(Duration::from_secs(2), idle_a.read(&mut buf))
        .await
        .expect("the oldest silent connection is closed");
    assert!(matches!(n, Ok(0) | Err(_)), "{n:?}");
}

#[tokio::test]
async fn connections_beyond_the_limit_are_closed_at_once_when_every_one_has_a_request() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let h = Harness::new(true);
    let addr = served_with(&h, |c| c.max_connections = 2).await;
    let mut busy = Vec::new();
    for _ in 0..2 {
        let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
        s.write_all(format!("GET /api/v1/status HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
            .await
            .unwrap();
        let mut buf = [0u8; 64];
        let n = tokio::time::timeout(Duration::from_secs(5), s.read(&mut buf))
            .await
            .expect("a keep-alive request is answered")
            .unwrap();
        assert!(buf[..n].starts_with(b"HTTP/1.1 200"), "{:?}", &buf[..n]);
        busy.push(s);
    }
    let mut third = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut buf = [0u8; 16];
    let n = tokio::time::timeout(Duration::from_secs(2), third.read(&mut buf))
        .await
        .expect("the third connection is closed at once");
    assert!(matches!(n, Ok(0) | Err(_)), "{n:?}");
    // One slot freed: a request is answered again.
    drop(busy.pop());
    let t0 = Instant::now();
    loop {
        let out = raw(
            addr,
            &format!("GET /api/v1/status HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
        )
        .await;
        if out.starts_with("HTTP/1.1 200") {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(3),
            "no slot freed: {out:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test]
async fn telemetry_without_the_upgrade_is_a_json_426() {
    let h = Harness::new(true);
    let addr = served_with(&h, |_| {}).await;
    let head = format!("GET /api/v1/telemetry?token={TOKEN} HTTP/1.1\r\nHost: {addr}\r\n");
    let upgrade = "Upgrade: websocket\r\nConnection: Upgrade\r\n";
    let key = "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    // (extra headers, status, the field named, a header the answer must carry)
    let cases = [
        (
            "Connection: close\r\n".to_string(),
            426,
            "Upgrade",
            "upgrade: websocket",
        ),
        (
            "Upgrade: websocket\r\nConnection: close\r\n".into(),
            426,
            "Upgrade",
            "upgrade: websocket",
        ),
        (
            format!("{upgrade}Sec-WebSocket-Version: 8\r\n{key}"),
            426,
            "Sec-WebSocket-Version",
            "sec-websocket-version: 13",
        ),
        (
            format!("{upgrade}Sec-WebSocket-Version: 13\r\n"),
            400,
            "Sec-WebSocket-Key",
            "content-type: application/json",
        ),
    ];
    for (extra, want, field, must_carry) in cases {
        let out = raw(addr, &format!("{head}{extra}\r\n")).await;
        assert!(
            out.starts_with(&format!("HTTP/1.1 {want}")),
            "{extra}: {out}"
        );
        let (headers, body) = out.split_once("\r\n\r\n").unwrap();
        let headers = headers.to_ascii_lowercase();
        assert!(headers.contains("content-type: application/json"), "{out}");
        assert!(headers.contains(must_carry), "{extra}: {out}");
        let body: Value = serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {out}"));
        assert_eq!(body["field"], field, "{out}");
        assert!(
            body["error"].as_str().is_some_and(|e| !e.is_empty()),
            "{out}"
        );
    }
    // Without the token the token is what is missing, whatever the handshake.
    let out = raw(
        addr,
        &format!("GET /api/v1/telemetry HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    )
    .await;
    assert!(out.starts_with("HTTP/1.1 401"), "{out}");
    // The document lists both answers.
    let doc = h.get("/api/v1/openapi.json").await;
    let responses = &doc["paths"]["/api/v1/telemetry"]["get"]["responses"];
    for status in ["400", "426"] {
        assert!(responses[status].is_object(), "{status}: {responses}");
    }
}
