//! Black-box tests of the live WebSocket run.

mod api_support;

use std::time::{Duration, Instant};

use api_support::Server;
use futures_util::{SinkExt, StreamExt};
use gncvt::api::Config;
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(s: &Server) -> Ws {
    tokio_tungstenite::connect_async(s.ws_url())
        .await
        .unwrap()
        .0
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into())).await.unwrap();
}

async fn next(ws: &mut Ws) -> Value {
    loop {
        let msg = tokio::time::timeout(Duration::from_secs(60), ws.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        if let Message::Text(t) = msg {
            return serde_json::from_str(&t).unwrap();
        }
    }
}

/// Reads to `done`, collecting every frame's `time_s` and `torque_out_demand_nm`.
async fn collect(ws: &mut Ws) -> (Vec<f64>, Vec<f64>, Value) {
    let (mut t, mut demand) = (Vec::new(), Vec::new());
    loop {
        let m = next(ws).await;
        match m["type"].as_str().unwrap() {
            "frame" => {
                let col = |n: &str| {
                    m["signals"][n]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap())
                        .collect::<Vec<_>>()
                };
                t.extend(col("time_s"));
                demand.extend(col("torque_out_demand_nm"));
            }
            "progress" => {
                assert!(m["simulated_s"].as_f64().unwrap() <= m["t_end_s"].as_f64().unwrap())
            }
            "done" => return (t, demand, m),
            other => panic!("unexpected {other}: {m}"),
        }
    }
}

#[tokio::test]
async fn start_streams_every_sample_then_done() {
    let s = Server::start(Config::default()).await;
    let mut ws = connect(&s).await;
    send(
        &mut ws,
        json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": null}),
    )
    .await;
    let (t, _, done) = collect(&mut ws).await;
    let full = gncvt::sim::simulate(&gncvt::sim::SimulationRequest::named("paper_fig8")).unwrap();
    assert_eq!(t, full.signals.get("time_s").unwrap());
    assert!(done["summary"].is_object() && done["diagnostics"].is_object());
    assert_eq!(done["diagnostics"]["samples"], t.len());
}

#[tokio::test]
async fn set_changes_the_trajectory_and_is_recorded() {
    let s = Server::start(Config::default()).await;
    let mut ws = connect(&s).await;
    send(
        &mut ws,
        json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 5.0}),
    )
    .await;
    loop {
        let m = next(&mut ws).await;
        if m["type"] == "progress" && m["simulated_s"].as_f64().unwrap() > 1.0 {
            break;
        }
    }
    send(
        &mut ws,
        json!({"type": "set", "torque_out_demand_nm": 123.0}),
    )
    .await;
    let (_, demand, done) = collect(&mut ws).await;
    assert!(demand.contains(&123.0));
    let steps = done["scenario"]["steps"].as_array().unwrap();
    assert!(
        steps.iter().any(|s| s["torque_out_demand_nm"] == 123.0),
        "{steps:?}"
    );
    // The recorded scenario reproduces the run.
    let req = gncvt::sim::SimulationRequest::from_json(
        &json!({"scenario": done["scenario"]}).to_string(),
    )
    .unwrap();
    let rerun = gncvt::sim::simulate(&req).unwrap();
    assert!(
        rerun
            .signals
            .get("torque_out_demand_nm")
            .unwrap()
            .contains(&123.0)
    );
}

#[tokio::test]
async fn pause_resume_and_stop() {
    let s = Server::start(Config::default()).await;
    let mut ws = connect(&s).await;
    send(
        &mut ws,
        json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 2.0}),
    )
    .await;
    next(&mut ws).await;
    send(&mut ws, json!({"type": "pause"})).await;
    tokio::time::sleep(Duration::from_millis(150)).await;
    // Drain what was in flight, then nothing more arrives while paused.
    while tokio::time::timeout(Duration::from_millis(100), ws.next())
        .await
        .is_ok()
    {}
    assert!(
        tokio::time::timeout(Duration::from_millis(300), ws.next())
            .await
            .is_err(),
        "frames while paused"
    );
    send(&mut ws, json!({"type": "resume"})).await;
    assert_eq!(next(&mut ws).await["type"], "frame");
    send(&mut ws, json!({"type": "stop"})).await;
    let (t, _, done) = collect(&mut ws).await;
    let last = t.last().copied().unwrap_or(0.0);
    assert!(last < 8.0, "stopped run went on to {last}");
    assert!(done["diagnostics"]["samples"].as_u64().unwrap() > 0);
}

#[tokio::test]
async fn closing_the_socket_cancels_and_the_cap_answers_with_an_error() {
    let s = Server::start(Config {
        max_live_runs: 1,
        ..Config::default()
    })
    .await;
    let mut first = connect(&s).await;
    send(
        &mut first,
        json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 1.0}),
    )
    .await;
    next(&mut first).await;
    let mut second = connect(&s).await;
    send(
        &mut second,
        json!({"type": "start", "request": {"scenario": "paper_fig8"}}),
    )
    .await;
    let m = next(&mut second).await;
    assert_eq!(m["error"]["code"], "too_many_live_runs", "{m}");
    first.close(None).await.unwrap();
    drop(first);
    let closed = Instant::now();
    // The slot frees once the run is cancelled.
    loop {
        let mut third = connect(&s).await;
        send(
            &mut third,
            json!({"type": "start", "request": {"scenario": "paper_fig8"}}),
        )
        .await;
        if next(&mut third).await["type"] == "frame" {
            break;
        }
        assert!(
            closed.elapsed() < Duration::from_millis(500),
            "run not cancelled after close"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(
        closed.elapsed() < Duration::from_millis(100),
        "cancelled after {:?}",
        closed.elapsed()
    );
}

#[tokio::test]
async fn bad_messages_get_error_messages() {
    let s = Server::start(Config::default()).await;
    let mut ws = connect(&s).await;
    ws.send(Message::Text("not json".into())).await.unwrap();
    assert_eq!(next(&mut ws).await["error"]["code"], "malformed_body");
    send(
        &mut ws,
        json!({"type": "start", "request": {"parameters": {"vehicle": {"mass_kg": -1}}}}),
    )
    .await;
    assert_eq!(
        next(&mut ws).await["error"]["field"],
        "request.parameters.vehicle.mass_kg"
    );
    send(&mut ws, json!({"type": "start", "request": {}, "pace": -1})).await;
    assert_eq!(next(&mut ws).await["error"]["field"], "pace");
    send(&mut ws, json!({"type": "pause"})).await;
    assert_eq!(next(&mut ws).await["error"]["field"], "type");
}

#[tokio::test]
async fn plain_http_gets_426_in_the_error_body_and_the_spec_documents_the_messages() {
    let s = Server::start(Config::default()).await;
    let c = reqwest::Client::new();
    let resp = c
        .get(s.url("/api/v1/simulations/live"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 426);
    assert_eq!(resp.headers()["upgrade"], "websocket");
    let body: Value = resp.json().await.unwrap();
    assert_eq!(body["error"]["code"], "upgrade_required", "{body}");
    let spec: Value = c
        .get(s.url("/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let live = &spec["paths"]["/api/v1/simulations/live"]["get"];
    assert_eq!(
        live["x-websocket-messages"]["client"]["$ref"],
        "#/components/schemas/LiveClientMessage"
    );
    let types = |name: &str| -> Vec<String> {
        spec["components"]["schemas"][name]["oneOf"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                m["properties"]["type"]["const"]
                    .as_str()
                    .unwrap()
                    .to_string()
            })
            .collect()
    };
    assert_eq!(
        types("LiveClientMessage"),
        ["start", "set", "pause", "resume", "stop"]
    );
    assert_eq!(
        types("LiveServerMessage"),
        ["frame", "progress", "done", "error"]
    );
}
