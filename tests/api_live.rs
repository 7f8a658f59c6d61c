//! Black-box tests of the live WebSocket run.

mod api_support;

use std::time::{Duration, Instant};

use api_support::{Live, Server};
use gncvt::api::Config;
use serde_json::{Value, json};

/// The same request run the way REST runs it.
fn rest_run(request: Value) -> gncvt::sim::SimulationResult {
    let req = gncvt::sim::SimulationRequest::from_json(&request.to_string()).unwrap();
    gncvt::sim::simulate(&req).unwrap()
}

/// Every frame's signals, appended in arrival order.
#[derive(Default)]
struct Frames(std::collections::BTreeMap<String, Vec<f64>>);

impl Frames {
    /// Takes a frame's samples; other messages are left alone.
    fn absorb(&mut self, m: &Value) {
        if m["type"] != "frame" {
            return;
        }
        for (name, values) in m["signals"].as_object().unwrap() {
            self.0.entry(name.clone()).or_default().extend(
                values
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap()),
            );
        }
    }

    fn get(&self, name: &str) -> &[f64] {
        self.0.get(name).map_or(&[], Vec::as_slice)
    }
}

/// Reads to `done`, adding every frame to `frames`; checks progress on the way.
async fn collect_into(ws: &mut Live, frames: &mut Frames) -> Value {
    loop {
        let m = ws.next().await;
        match m["type"].as_str().unwrap() {
            "frame" => frames.absorb(&m),
            "progress" => {
                assert!(m["simulated_s"].as_f64().unwrap() <= m["t_end_s"].as_f64().unwrap())
            }
            "done" => return m,
            other => panic!("unexpected {other}: {m}"),
        }
    }
}

/// Reads to `done`, collecting every frame's `time_s` and `torque_out_demand_nm`.
async fn collect(ws: &mut Live) -> (Vec<f64>, Vec<f64>, Value) {
    let mut frames = Frames::default();
    let done = collect_into(ws, &mut frames).await;
    (
        frames.get("time_s").to_vec(),
        frames.get("torque_out_demand_nm").to_vec(),
        done,
    )
}

#[tokio::test]
async fn start_streams_every_sample_then_done() {
    let s = Server::start(Config::default()).await;
    let mut ws = s.live().await;
    ws.send(json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": null}))
        .await;
    let (t, _, done) = collect(&mut ws).await;
    let full = gncvt::sim::simulate(&gncvt::sim::SimulationRequest::named("paper_fig8")).unwrap();
    assert_eq!(t, full.signals.get("time_s").unwrap());
    assert_eq!(
        done["summary"],
        serde_json::to_value(&full.summary).unwrap()
    );
    assert!(done["summary"].is_object() && done["diagnostics"].is_object());
    assert_eq!(done["diagnostics"]["samples"], t.len());
}

#[tokio::test]
async fn a_coarse_grid_streams_too() {
    // Samples further apart than a frame's span: every frame still moves on.
    let s = Server::start(Config::default()).await;
    let mut ws = s.live().await;
    let request = json!({"scenario": "paper_fig8", "sample_interval_s": 1.0});
    ws.send(json!({"type": "start", "request": request, "pace": null}))
        .await;
    let (t, _, done) = tokio::time::timeout(Duration::from_secs(20), collect(&mut ws))
        .await
        .expect("the run finishes");
    assert_eq!(t, (0..=15).map(f64::from).collect::<Vec<_>>());
    let rest = rest_run(request);
    assert_eq!(
        done["summary"],
        serde_json::to_value(&rest.summary).unwrap()
    );
}

#[tokio::test]
async fn done_carries_the_parameter_set_and_the_end_that_ran_as_a_rest_result_does() {
    // Partial overrides, a driveline and a speed trace's own tolerances: the set that ran is
    // the REST result's, every section the request left out at its default.
    let s = Server::start(Config::default()).await;
    let request = json!({
        "scenario": {"speed_trace": {"time_s": [0.0, 5.0, 8.0], "speed_m_s": [0.0, 4.0, 4.0]}},
        "sample_interval_s": 0.5,
        "parameters": {"driveline": {"kind": "tc_cvt"}, "vehicle": {"mass_kg": 1700.0},
                       "solver": {"atol": 1e-7}},
    });
    let mut ws = s.live().await;
    ws.send(json!({"type": "start", "request": request, "pace": null}))
        .await;
    let (_, _, done) = tokio::time::timeout(Duration::from_secs(20), collect(&mut ws))
        .await
        .expect("the run finishes");
    let rest = rest_run(request);
    assert_eq!(
        done["parameters"],
        serde_json::to_value(&rest.parameters).unwrap()
    );
    assert_eq!(done["parameters"]["vehicle"]["mass_kg"], 1700.0);
    assert_eq!(done["parameters"]["solver"]["rtol"], 1e-4);
    assert_eq!(done["parameters"]["solver"]["atol"], 1e-7);
    assert_eq!(done["parameters"]["driveline"]["kind"], "tc_cvt");
    assert!(done["parameters"]["engine"]["inertia_kg_m2"].is_number());
    // The scenario that ran too, with the trace's own end (it read 0 s, the request's).
    assert_eq!(
        done["scenario"],
        serde_json::to_value(&rest.scenario).unwrap()
    );
    assert_eq!(done["scenario"]["t_end_s"], 8.0);
}

#[tokio::test]
async fn set_changes_the_trajectory_and_is_recorded() {
    let s = Server::start(Config::default()).await;
    let mut ws = s.live().await;
    ws.send(json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 5.0}))
        .await;
    let mut frames = Frames::default();
    loop {
        let m = ws.next().await;
        frames.absorb(&m);
        if m["type"] == "progress" && m["simulated_s"].as_f64().unwrap() > 1.0 {
            break;
        }
    }
    ws.send(json!({"type": "set", "torque_out_demand_nm": 123.0}))
        .await;
    let done = collect_into(&mut ws, &mut frames).await;
    assert!(frames.get("torque_out_demand_nm").contains(&123.0));
    let steps = done["scenario"]["steps"].as_array().unwrap();
    assert!(
        steps.iter().any(|s| s["torque_out_demand_nm"] == 123.0),
        "{steps:?}"
    );
    // The recorded scenario reproduces the run: rerun over REST's path, it gives the same
    // summary to the last bit, and the frames sent are its samples — exactly, but for those
    // sent from inside the integration step that the change cut short (the run went back
    // to that step's segment and integrated it again up to the change), which agree to
    // well within the solver's tolerance.
    let rerun = rest_run(json!({"scenario": done["scenario"]}));
    assert_eq!(
        done["summary"],
        serde_json::to_value(&rerun.summary).unwrap()
    );
    assert_eq!(done["diagnostics"]["steps"], rerun.diagnostics.stats.steps);
    let set_at = (steps[0]["t_s"].as_f64().unwrap() / 0.01).round() as usize;
    for (name, col) in rerun.signals.columns() {
        let live = frames.get(name);
        assert_eq!(live.len(), col.len(), "{name}");
        let scale = col.iter().fold(1e-9f64, |m, v| m.max(v.abs()));
        for (k, (a, b)) in live.iter().zip(col).enumerate() {
            if k >= set_at {
                assert_eq!(a, b, "{name}[{k}], after the change");
            } else {
                assert!((a - b).abs() <= 1e-6 * scale, "{name}[{k}]: {a} vs {b}");
            }
        }
    }
}

#[tokio::test]
async fn pause_resume_and_stop() {
    let s = Server::start(Config::default()).await;
    let mut ws = s.live().await;
    ws.send(json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 2.0}))
        .await;
    ws.next().await;
    ws.send(json!({"type": "pause"})).await;
    tokio::time::sleep(Duration::from_millis(150)).await;
    // Drain what was in flight, then nothing more arrives while paused.
    while !ws.silent_for(Duration::from_millis(100)).await {}
    assert!(
        ws.silent_for(Duration::from_millis(300)).await,
        "frames while paused"
    );
    ws.send(json!({"type": "resume"})).await;
    assert_eq!(ws.next().await["type"], "frame");
    ws.send(json!({"type": "stop"})).await;
    let (t, _, done) = collect(&mut ws).await;
    let last = t.last().copied().unwrap_or(0.0);
    assert!(last < 8.0, "stopped run went on to {last}");
    let samples = done["diagnostics"]["samples"].as_u64().unwrap();
    assert!(samples > 0);
    // The run ends at the last sample sent, and so does its recorded scenario: run again,
    // it gives the same summary.
    let t_end = done["scenario"]["t_end_s"].as_f64().unwrap();
    assert!(
        (t_end - (samples - 1) as f64 * 0.01).abs() < 1e-9,
        "{t_end} vs {samples}"
    );
    let rerun = rest_run(json!({"scenario": done["scenario"]}));
    assert_eq!(
        done["summary"],
        serde_json::to_value(&rerun.summary).unwrap()
    );
}

#[tokio::test]
async fn closing_the_socket_cancels_and_the_cap_answers_with_an_error() {
    let (s, first) = Server::with_its_one_live_run_going().await;
    let mut second = s.live().await;
    second
        .send(json!({"type": "start", "request": {"scenario": "paper_fig8"}}))
        .await;
    let m = second.next().await;
    assert_eq!(m["error"]["code"], "too_many_live_runs", "{m}");
    first.close().await;
    let closed = Instant::now();
    // The slot frees once the run is cancelled.
    loop {
        let mut third = s.live().await;
        third
            .send(json!({"type": "start", "request": {"scenario": "paper_fig8"}}))
            .await;
        if third.next().await["type"] == "frame" {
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
    let mut ws = s.live().await;
    ws.send_text("not json").await;
    assert_eq!(ws.next().await["error"]["code"], "malformed_body");
    ws.send(json!({"type": "start", "request": {"parameters": {"vehicle": {"mass_kg": -1}}}}))
        .await;
    assert_eq!(
        ws.next().await["error"]["field"],
        "request.parameters.vehicle.mass_kg"
    );
    ws.send(json!({"type": "start", "request": {}, "pace": -1}))
        .await;
    assert_eq!(ws.next().await["error"]["field"], "pace");
    // A start message's own fields are named as a set's are (they all were `type`).
    for (start, field) in [
        (
            json!({"type": "start", "request": {}, "pace": "fast"}),
            "pace",
        ),
        (json!({"type": "start"}), "request"),
        (json!({"type": "start", "request": {}, "bogus": 1}), "bogus"),
        (json!({"type": "start", "request": 1}), "request"),
    ] {
        ws.send(start.clone()).await;
        let e = ws.next().await;
        assert_eq!(e["error"]["field"], field, "{start}: {e}");
    }
    ws.send(json!({"type": "pause"})).await;
    assert_eq!(ws.next().await["error"]["field"], "type");
    // A set message's own fields are named, and a set of nothing is refused.
    ws.send(json!({"type": "set", "torq": 1})).await;
    assert_eq!(ws.next().await["error"]["field"], "torq");
    ws.send(json!({"type": "set", "torque_out_demand_nm": "100"}))
        .await;
    assert_eq!(ws.next().await["error"]["field"], "torque_out_demand_nm");
    ws.send(json!({"type": "set"})).await;
    let e = ws.next().await;
    assert_eq!(e["error"]["field"], "type");
    assert!(
        e["error"]["message"]
            .as_str()
            .unwrap()
            .contains("changes no setpoint"),
        "{e}"
    );
}

#[tokio::test]
async fn plain_http_gets_426_in_the_error_body_and_the_spec_documents_the_messages() {
    let s = Server::start(Config::default()).await;
    let resp = s.get("/api/v1/simulations/live").await;
    assert_eq!(resp.status(), 426);
    assert_eq!(resp.headers()["upgrade"], "websocket");
    let body = resp.json().await;
    assert_eq!(body["error"]["code"], "upgrade_required", "{body}");
    let spec = s.get("/openapi.json").await.json().await;
    let live = &spec["paths"]["/api/v1/simulations/live"]["get"];
    assert_eq!(
        live["x-websocket-messages"]["client"]["$ref"],
        "#/components/schemas/LiveClientMessage"
    );
    // Each variant is a titled schema of its own, which the discriminator maps its tag to.
    let schemas = &spec["components"]["schemas"];
    let types = |name: &str| -> Vec<String> {
        let union = &schemas[name];
        union["oneOf"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                let r = m["$ref"].as_str().unwrap();
                let variant = &schemas[r.trim_start_matches("#/components/schemas/")];
                let tag = variant["properties"]["type"]["const"].as_str().unwrap();
                assert_eq!(union["discriminator"]["mapping"][tag], r);
                assert!(variant["title"].is_string());
                tag.to_string()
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
    // A set takes an engine speed or "auto", as a scenario step does (the spec said a
    // number only).
    for speed in [json!("auto"), json!(300.0)] {
        let set = json!({"type": "set", "engine_speed_setpoint_rad_s": speed});
        gncvt::api::schema_check::check("LiveSet", &set, "").unwrap();
    }
}

#[tokio::test]
async fn whole_car_runs_go_live_and_take_an_auto_engine_speed() {
    // Every named scenario streams to `done`, as REST runs it.
    let s = Server::start(Config::default()).await;
    for name in [
        "full_launch",
        "full_launch_auto",
        "kickdown",
        "launch_and_stop",
    ] {
        let mut ws = s.live().await;
        let request = json!({"scenario": name, "sample_interval_s": 0.1});
        ws.send(json!({"type": "start", "request": request, "pace": null}))
            .await;
        let (_, _, done) = tokio::time::timeout(Duration::from_secs(60), collect(&mut ws))
            .await
            .expect("the run finishes");
        let rest = rest_run(request);
        assert_eq!(
            done["summary"],
            serde_json::to_value(&rest.summary).unwrap(),
            "{name}"
        );
    }
    // A fixed-speed launch switched to the operating line while it runs: the change is
    // taken, recorded as an "auto" step, and the run shifts to High.
    let mut ws = s.live().await;
    ws.send(json!({"type": "start", "request": {"scenario": "full_launch"}, "pace": 20.0}))
        .await;
    let mut frames = Frames::default();
    loop {
        let m = ws.next().await;
        frames.absorb(&m);
        if m["type"] == "progress" && m["simulated_s"].as_f64().unwrap() > 4.0 {
            break;
        }
    }
    ws.send(json!({"type": "set", "engine_speed_setpoint_rad_s": "auto"}))
        .await;
    let done = collect_into(&mut ws, &mut frames).await;
    let steps = done["scenario"]["steps"].as_array().unwrap();
    assert!(
        steps
            .iter()
            .any(|s| s["engine_speed_setpoint_rad_s"] == "auto"),
        "{steps:?}"
    );
    assert_eq!(done["summary"]["shifts_up"], 1);
    let rerun = rest_run(json!({"scenario": done["scenario"]}));
    assert_eq!(
        done["summary"],
        serde_json::to_value(&rerun.summary).unwrap()
    );
}

#[tokio::test]
async fn a_run_ends_with_done_and_close_1000_even_after_a_late_stop() {
    let s = Server::start(Config::default()).await;
    // Unpaced and not read while the run computes to its end.
    let mut live = s.live().await;
    live.send(json!({"type": "start", "request": {"scenario": "paper_fig8", "t_end_s": 2, "sample_interval_s": 0.001}}))
        .await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    // A `stop` after the end (the run may be over before its frames are read).
    live.send(json!({"type": "stop"})).await;
    live.send(json!({"type": "pause"})).await;
    let (msgs, code) = live.until_close(Duration::from_secs(60)).await;
    assert!(
        msgs.iter().all(|m| m["type"] != "error"),
        "a late command was answered with an error: {:?}",
        msgs.iter().find(|m| m["type"] == "error")
    );
    assert_eq!(msgs.last().map(|m| m["type"].clone()), Some(json!("done")));
    assert_eq!(code, Some(1000));
}

#[tokio::test]
async fn shutdown_closes_live_runs_with_1001() {
    let mut s = Server::start(Config::default()).await;
    let mut live = s.live().await;
    live.send(json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 1.0}))
        .await;
    assert_eq!(live.next().await["type"], "frame");
    s.shutdown();
    let (_, code) = live.until_close(Duration::from_secs(10)).await;
    assert_eq!(code, Some(1001));
}
