//! Black-box tests of the REST routes over real sockets.

mod api_support;

use api_support::{FITS, SIMULATIONS, Server, without_wall_time};
use gncvt::api::Config;
use reqwest::StatusCode;
use serde_json::{Value, json};

#[tokio::test]
async fn health_defaults_and_static_routes_answer() {
    let s = Server::start(Config::default()).await;
    let h = s.get("/api/v1/health").await.json().await;
    assert_eq!(h["status"], "ok");
    assert_eq!(s.get_defaults().await, gncvt::defaults_document());
    let index = s.get("/").await;
    assert_eq!(index.status(), 200);
    assert!(index.content_type().starts_with("text/html"));
    let docs = s.get("/docs/").await;
    assert_eq!(docs.status(), 200);
    assert!(docs.text().await.contains("swagger"));
    assert_eq!(s.get("/docs/swagger-ui-bundle.js").await.status(), 200);
}

#[tokio::test]
async fn served_spec_matches_committed_file() {
    let s = Server::start(Config::default()).await;
    let served = s.get_spec().await;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json");
    if std::env::var_os("GNCVT_UPDATE_OPENAPI").is_some() {
        std::fs::write(path, &served).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        served == committed,
        "the served spec differs from openapi/openapi.json; rerun with GNCVT_UPDATE_OPENAPI=1"
    );
    let spec: Value = serde_json::from_str(&served).unwrap();
    assert!(spec["openapi"].as_str().unwrap().starts_with("3.1"));
    for p in [
        "/api/v1/health",
        "/api/v1/defaults",
        "/api/v1/simulations",
        "/api/v1/fits",
        "/api/v1/datasets/bench-default",
    ] {
        assert!(spec["paths"][p].is_object(), "{p} missing from the spec");
    }
}

#[tokio::test]
async fn rest_simulation_equals_cli_and_negotiates_csv() {
    let s = Server::start(Config::default()).await;
    let req = json!({"scenario": "paper_fig8"});
    let rest = s.post_simulation(&req).await.json().await;
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_gncvt"))
        .args(["simulate", "--scenario", "paper_fig8"])
        .output()
        .unwrap();
    assert!(cli.status.success());
    let cli: Value = serde_json::from_slice(&cli.stdout).unwrap();
    assert_eq!(without_wall_time(rest.clone()), without_wall_time(cli));

    let csv = s
        .post_simulation_with(&req, &[("accept", "text/csv")])
        .await;
    assert_eq!(csv.status(), 200);
    assert!(csv.content_type().starts_with("text/csv"));
    let text = csv.text().await;
    let cli_csv = std::process::Command::new(env!("CARGO_BIN_EXE_gncvt"))
        .args(["simulate", "--scenario", "paper_fig8", "--format", "csv"])
        .output()
        .unwrap();
    assert_eq!(text.as_bytes(), cli_csv.stdout.as_slice());
    assert!(text.lines().next().unwrap().starts_with("time_s,"));
    assert_eq!(
        text.lines().count(),
        rest["signals"]["time_s"].as_array().unwrap().len() + 1
    );

    // Compressed answers decode to the same bytes: zstd preferred when offered, else gzip.
    let plain = s.post_simulation(&req).await;
    assert!(plain.headers().get("content-encoding").is_none());
    let plain = plain.bytes().await;
    for (offer, chosen) in [("gzip", "gzip"), ("gzip, deflate, br, zstd", "zstd")] {
        let r = s
            .post_simulation_with(&req, &[("accept-encoding", offer)])
            .await;
        assert_eq!(r.headers()["content-encoding"], chosen, "offered {offer}");
        assert!(r.headers().contains_key("x-request-id"));
        let packed = r.bytes().await;
        assert!(
            10 * packed.len() < 7 * plain.len(),
            "{chosen}: {} of {} B",
            packed.len(),
            plain.len()
        );
        let mut unpacked = Vec::new();
        if chosen == "gzip" {
            std::io::Read::read_to_end(
                &mut flate2::read::GzDecoder::new(&packed[..]),
                &mut unpacked,
            )
            .unwrap();
        } else {
            unpacked = zstd::decode_all(&packed[..]).unwrap();
        }
        let (a, b): (Value, Value) = (
            serde_json::from_slice(&unpacked).unwrap(),
            serde_json::from_slice(&plain).unwrap(),
        );
        assert_eq!(
            without_wall_time(a),
            without_wall_time(b),
            "{chosen} body differs"
        );
    }

    let none = s
        .post_simulation_with(&req, &[("accept", "image/png")])
        .await;
    assert_eq!(
        none.error(StatusCode::NOT_ACCEPTABLE).await["code"],
        "not_acceptable"
    );
}

#[tokio::test]
async fn bad_inputs_get_the_documented_4xx() {
    let s = Server::start(Config {
        body_limit_bytes: 4096,
        ..Config::default()
    })
    .await;
    // (body, content type, status, error key, expected value)
    let cases = [
        (
            "{\"scenario\":",
            "application/json",
            StatusCode::BAD_REQUEST,
            "code",
            "malformed_body",
        ),
        // A member twice: the first was dropped unseen.
        (
            "{\"t_end_s\": 1, \"parameters\": {\"vehicle\": {\"mass_kg\": 1500, \"mass_kg\": 3000}}}",
            "application/json",
            StatusCode::BAD_REQUEST,
            "message",
            "the body is not valid JSON: the member `mass_kg` is given twice in one object at line 1 column 75",
        ),
        (
            "{}",
            "text/plain",
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "code",
            "unsupported_media_type",
        ),
        (
            "{\"bogus\": 1}",
            "application/json",
            StatusCode::UNPROCESSABLE_ENTITY,
            "field",
            "bogus",
        ),
        (
            "{\"parameters\": {\"vehicle\": {\"mass_kg\": -1}}}",
            "application/json",
            StatusCode::UNPROCESSABLE_ENTITY,
            "field",
            "parameters.vehicle.mass_kg",
        ),
        (
            "{\"sample_interval_s\": 0.0001, \"t_end_s\": 600}",
            "application/json",
            StatusCode::UNPROCESSABLE_ENTITY,
            "field",
            "sample_interval_s",
        ),
        (
            "{\"scenario\": \"nope\"}",
            "application/json",
            StatusCode::UNPROCESSABLE_ENTITY,
            "field",
            "scenario",
        ),
    ];
    for (body, ct, status, key, expected) in cases {
        let e = s.post_raw(SIMULATIONS, ct, body).await.error(status).await;
        assert_eq!(e[key], expected, "{body}");
    }

    let big = format!("{{\"scenario\": \"{}\"}}", "x".repeat(10_000));
    let resp = s.post_raw(SIMULATIONS, "application/json", big).await;
    assert_eq!(
        resp.error(StatusCode::PAYLOAD_TOO_LARGE).await["code"],
        "payload_too_large"
    );

    let e = s.get("/api/v1/nothing").await;
    assert_eq!(e.error(StatusCode::NOT_FOUND).await["code"], "not_found");
    let e = s.get(SIMULATIONS).await;
    assert_eq!(
        e.error(StatusCode::METHOD_NOT_ALLOWED).await["code"],
        "method_not_allowed"
    );
    for path in [
        "/../Cargo.toml",
        "/%2e%2e/Cargo.toml",
        "/..%2fCargo.toml",
        "/static/../Cargo.toml",
    ] {
        assert_eq!(s.get(path).await.status(), StatusCode::NOT_FOUND, "{path}");
    }
}

/// A generated client sends unset optional fields as `null`: that means "absent" everywhere,
/// and the answer is the one without them; a required field stays required.
#[tokio::test]
async fn explicit_null_means_absent() {
    let s = Server::start(Config::default()).await;
    let plain = json!({"scenario": "paper_fig8", "t_end_s": 1.0, "sample_interval_s": 0.05});
    let with_nulls = json!({"scenario": "paper_fig8", "t_end_s": 1.0, "sample_interval_s": 0.05,
        "parameters": {"vehicle": {"mass_kg": null, "grade_rad": null}, "solver": null}});
    let a = s.post_simulation(&plain).await;
    assert_eq!(a.status(), 200);
    let b = s.post_simulation(&with_nulls).await;
    assert_eq!(b.status(), 200);
    assert_eq!(
        without_wall_time(a.json().await),
        without_wall_time(b.json().await)
    );
    let r = s
        .post_simulation(
            &json!({"parameters": null, "t_end_s": null, "scenario": null,
            "sample_interval_s": 0.05}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let custom = json!({"scenario": {"name": null, "t_end_s": 1.0, "initial": null,
        "steps": [{"t_s": 0.1, "ramp_s": null, "brake": null, "torque_out_demand_nm": 100.0}]},
        "sample_interval_s": 0.05});
    assert_eq!(s.post_simulation(&custom).await.status(), 200);
    let e = s
        .post_simulation(&json!({"scenario": {"t_end_s": null}}))
        .await
        .error(StatusCode::UNPROCESSABLE_ENTITY)
        .await;
    assert_eq!(e["field"], "scenario.t_end_s");
    let e = s
        .post_fit_json(&json!({"measurements": [], "model": null}))
        .await
        .error(StatusCode::UNPROCESSABLE_ENTITY)
        .await;
    assert_eq!(e["field"], "measurements", "{e}");
}

#[tokio::test]
async fn overload_is_shed_with_503() {
    let s = Server::start(Config {
        max_concurrent_requests: 1,
        ..Config::default()
    })
    .await;
    let req = json!({"scenario": "paper_fig8"});
    let sends = (0..6).map(|_| s.post_simulation(&req));
    let statuses: Vec<StatusCode> = futures_util::future::join_all(sends)
        .await
        .iter()
        .map(|r| r.status())
        .collect();
    assert!(
        statuses
            .iter()
            .all(|s| *s == StatusCode::OK || *s == StatusCode::SERVICE_UNAVAILABLE),
        "{statuses:?}"
    );
    assert!(
        statuses.contains(&StatusCode::SERVICE_UNAVAILABLE),
        "{statuses:?}"
    );
    assert!(statuses.contains(&StatusCode::OK), "{statuses:?}");
    assert_eq!(s.get("/api/v1/health").await.status(), 200);
}

#[tokio::test]
async fn fits_take_csv_or_json_and_the_bench_dataset_is_served() {
    let s = Server::start(Config::default()).await;
    let csv = s.get("/api/v1/datasets/bench-default").await;
    assert_eq!(csv.status(), 200);
    let csv = csv.text().await;
    assert_eq!(
        csv,
        gncvt::fit::bench::dataset_csv(gncvt::fit::bench::DEFAULT_SEED)
    );

    let fit = s.post_fit_csv(&csv, "tanh").await;
    assert_eq!(fit.status(), 200);
    let doc = fit.json().await;
    let expected =
        serde_json::to_value(gncvt::fit::fit_csv(&csv, gncvt::fit::ModelChoice::Tanh).unwrap())
            .unwrap();
    assert_eq!(doc, expected);
    assert!(doc["variator"].is_object());

    let bad = s.post_fit_csv(&csv, "cubic").await;
    assert_eq!(
        bad.error(StatusCode::UNPROCESSABLE_ENTITY).await["field"],
        "model"
    );
    let bad = s
        .post_fit_json(&json!({"measurements": [], "extra": 1}))
        .await;
    assert_eq!(
        bad.error(StatusCode::UNPROCESSABLE_ENTITY).await["field"],
        "extra"
    );
    let bad = s.post_raw(FITS, "application/xml", "<a/>").await;
    bad.error(StatusCode::UNSUPPORTED_MEDIA_TYPE).await;

    // `?model=` with a JSON body: it chooses when the body has no `model`, agrees or is
    // rejected when it has one.
    let rows: Vec<gncvt::fit::BenchRow> = csv::Reader::from_reader(csv.as_bytes())
        .deserialize()
        .map(Result::unwrap)
        .collect();
    let chosen = s
        .post_fit_json_with_model(&json!({"measurements": rows}), "tanh")
        .await;
    assert_eq!(chosen.status(), 200);
    assert_eq!(chosen.json().await, expected);
    let agreed = s
        .post_fit_json_with_model(&json!({"measurements": rows, "model": "tanh"}), "tanh")
        .await;
    assert_eq!(agreed.status(), 200);
    let e = s
        .post_fit_json_with_model(&json!({"measurements": rows, "model": "exp"}), "tanh")
        .await
        .error(StatusCode::UNPROCESSABLE_ENTITY)
        .await;
    assert_eq!(e["field"], "model", "{e}");
}

#[tokio::test]
async fn negotiated_answers_vary_on_accept_csv_is_a_download_and_406_everywhere() {
    let s = Server::start(Config::default()).await;
    let req = json!({"scenario": "paper_fig8", "t_end_s": 1});
    let csv = s
        .post_simulation_with(&req, &[("accept", "text/csv")])
        .await;
    assert_eq!(csv.status(), 200);
    let vary = |r: &api_support::Response| {
        r.headers()
            .get_all("vary")
            .iter()
            .map(|v| v.to_str().unwrap().to_ascii_lowercase())
            .collect::<Vec<_>>()
            .join(",")
    };
    assert!(vary(&csv).contains("accept"), "{}", vary(&csv));
    assert_eq!(
        csv.headers()["content-disposition"],
        "attachment; filename=\"gncvt-simulation.csv\""
    );
    let json = s.post_simulation(&req).await;
    assert!(vary(&json).contains("accept"));
    assert!(json.headers().get("content-disposition").is_none());
    let data = s.get("/api/v1/datasets/bench-default").await;
    assert_eq!(
        data.headers()["content-disposition"],
        "attachment; filename=\"bench-default.csv\""
    );
    assert!(vary(&data).contains("accept"));

    // A cycle is CSV by default (a download) or the points a speed_trace takes.
    let cycle = s.get("/api/v1/cycles/udds").await;
    assert_eq!(
        cycle.headers()["content-disposition"],
        "attachment; filename=\"udds.csv\""
    );
    assert!(vary(&cycle).contains("accept"));
    let points = s
        .request(reqwest::Method::GET, "/api/v1/cycles/hwfet")
        .header("accept", "application/json")
        .send()
        .await
        .unwrap();
    assert!(
        points.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("application/json")
    );
    let points: Value = points.json().await.unwrap();
    assert_eq!(points["time_s"].as_array().unwrap().len(), 766);
    let run = s
        .post_simulation(&json!({"scenario": {"speed_trace": points}, "t_end_s": 5}))
        .await;
    assert_eq!(run.status(), 200);

    // Every route answers 406 to a type it cannot produce, naming the ones it can.
    for (path, accept, offered) in [
        ("/api/v1/health", "text/csv", "produces application/json"),
        ("/api/v1/defaults", "text/csv", "produces application/json"),
        (
            "/api/v1/datasets/bench-default",
            "application/json",
            "produces text/csv",
        ),
        ("/openapi.json", "text/html", "produces application/json"),
        ("/api/v1/cycles", "text/csv", "produces application/json"),
        (
            "/api/v1/cycles/udds",
            "text/html",
            "application/json or text/csv",
        ),
    ] {
        let r = s
            .request(reqwest::Method::GET, path)
            .header("accept", accept)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 406, "{path} with Accept: {accept}");
        let body: Value = r.json().await.unwrap();
        let message = body["error"]["message"].as_str().unwrap();
        assert!(message.contains(offered), "{path}: {message}");
    }
    let r = s
        .post_simulation_with(&req, &[("accept", "application/xml")])
        .await;
    r.error(StatusCode::NOT_ACCEPTABLE).await;
    let r = s
        .request(reqwest::Method::POST, FITS)
        .header("accept", "text/csv")
        .header("content-type", "text/csv")
        .body(gncvt::fit::bench::dataset_csv(1))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 406);
    let r = s
        .request(reqwest::Method::POST, "/api/v1/comparisons")
        .header("accept", "text/csv")
        .json(&json!({"scenario": "stall_compare"}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 406);
}

#[tokio::test]
async fn a_query_parameter_a_route_does_not_take_is_named() {
    let s = Server::start(Config::default()).await;
    let req = json!({"scenario": "stall_compare", "t_end_s": 1});
    for (path, field) in [
        ("/api/v1/simulations?format=csv", "format"),
        ("/api/v1/comparisons?include_signal=true", "include_signal"),
        ("/api/v1/comparisons?include_signals=1", "include_signals"),
    ] {
        let r = s
            .request(reqwest::Method::POST, path)
            .json(&req)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 422, "{path}");
        let body: Value = r.json().await.unwrap();
        assert_eq!(body["error"]["field"], field, "{path}: {body}");
    }
    let e = s
        .get("/api/v1/health?verbose=1")
        .await
        .error(StatusCode::UNPROCESSABLE_ENTITY)
        .await;
    assert_eq!(e["field"], "verbose");
    assert!(
        e["message"]
            .as_str()
            .unwrap()
            .contains("takes no query parameters"),
        "{e}"
    );
    // What the spec declares still passes.
    let r = s
        .request(
            reqwest::Method::POST,
            "/api/v1/comparisons?include_signals=false",
        )
        .json(&req)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn a_query_model_that_contradicts_the_json_body_is_rejected() {
    let s = Server::start(Config::default()).await;
    let csv = gncvt::fit::bench::dataset_csv(gncvt::fit::bench::DEFAULT_SEED);
    let rows: Vec<gncvt::fit::BenchRow> = {
        let doc = s.post_fit_csv(&csv, "tanh").await;
        assert_eq!(doc.status(), 200);
        csv::Reader::from_reader(csv.as_bytes())
            .deserialize()
            .map(|r| r.unwrap())
            .collect()
    };
    let body = json!({"measurements": rows, "model": "tanh"});
    let r = s
        .request(reqwest::Method::POST, &format!("{FITS}?model=exp"))
        .json(&body)
        .send()
        .await
        .unwrap();
    let e = api_support::Response::from(r)
        .error(StatusCode::UNPROCESSABLE_ENTITY)
        .await;
    assert_eq!(e["field"], "model", "{e}");
    // The same family in both, or the query alone, is fine.
    for (query, body) in [
        ("tanh", json!({"measurements": rows, "model": "tanh"})),
        ("tanh", json!({"measurements": rows})),
    ] {
        let r = s
            .request(reqwest::Method::POST, &format!("{FITS}?model={query}"))
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        let doc: Value = r.json().await.unwrap();
        assert_eq!(doc["operating_points"][0]["model"], "tanh", "{query}");
    }
}

#[tokio::test]
async fn cycles_are_listed_and_served_as_csv() {
    let s = Server::start(Config::default()).await;
    let list = s.get("/api/v1/cycles").await.json().await;
    let names: Vec<&str> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"wltc_class3b") && names.contains(&"udds"),
        "{names:?}"
    );
    let r = s.get("/api/v1/cycles/udds").await;
    assert_eq!(r.status(), 200);
    let text = r.text().await;
    assert!(text.starts_with("time_s,speed_m_s\n"));
    assert_eq!(text.lines().count(), 1371);
    let e = s
        .get("/api/v1/cycles/nedc")
        .await
        .error(StatusCode::NOT_FOUND)
        .await;
    assert_eq!(e["code"], "cycle_not_found");
    let msg = e["message"].as_str().unwrap();
    assert!(
        msg.contains("`nedc`") && msg.contains("wltc_class3b, udds"),
        "{msg}"
    );
    // The scenario's name for a cycle is told apart from the cycle's.
    let e = s
        .get("/api/v1/cycles/cycle_udds")
        .await
        .error(StatusCode::NOT_FOUND)
        .await;
    let msg = e["message"].as_str().unwrap();
    assert!(msg.contains("the scenario that runs `udds`"), "{msg}");
}

#[tokio::test]
async fn comparisons_run_both_drivelines() {
    let s = Server::start(Config::default()).await;
    let body = json!({"scenario": "stall_compare", "t_end_s": 6});
    let r = s
        .post_raw("/api/v1/comparisons", "application/json", body.to_string())
        .await;
    assert_eq!(r.status(), 200);
    let c = r.json().await;
    let gn = &c["gn_cvt"]["summary"];
    let tc = &c["tc_cvt"]["summary"];
    assert!(
        gn["stall_heat_power_w"].as_f64().unwrap() < tc["stall_heat_power_w"].as_f64().unwrap()
    );
    assert!(c["gn_cvt"].get("signals").is_none());
    let rows = c["differences"].as_array().unwrap();
    let heat = rows
        .iter()
        .find(|d| d["figure"] == "stall_heat_power_w")
        .unwrap();
    let diff =
        tc["stall_heat_power_w"].as_f64().unwrap() - gn["stall_heat_power_w"].as_f64().unwrap();
    assert!((heat["difference"].as_f64().unwrap() - diff).abs() < 1e-9);
    // With both signal sets.
    let r = s
        .post_raw(
            "/api/v1/comparisons?include_signals=true",
            "application/json",
            json!({"scenario": "stall_compare", "t_end_s": 3}).to_string(),
        )
        .await;
    assert_eq!(r.status(), 200);
    let c = r.json().await;
    for side in ["gn_cvt", "tc_cvt"] {
        assert_eq!(c[side]["signals"]["time_s"].as_array().unwrap().len(), 301);
        assert!(c[side]["signals"]["power_loss_converter_w"].is_array());
    }
    // What a comparison cannot take is named: a driveline, the simulation default
    // (gn_cvt, which was taken) included, and a scenario the TC-CVT refuses.
    let server = &s;
    let refused = |body: Value| async move {
        server
            .post_raw("/api/v1/comparisons", "application/json", body.to_string())
            .await
            .error(StatusCode::UNPROCESSABLE_ENTITY)
            .await
    };
    for kind in ["tc_cvt", "gn_cvt"] {
        let e = refused(json!({"parameters": {"driveline": {"kind": kind}}})).await;
        assert_eq!(e["field"], "parameters.driveline.kind", "{kind}: {e}");
    }
    // One parameter set for both: each half names what it does not read.
    let r = s
        .post_raw(
            "/api/v1/comparisons",
            "application/json",
            json!({"scenario": "stall_compare", "t_end_s": 3, "parameters": {
                "controller": {"slip_gain_n": 5e5}, "torque_converter": {"lockup_ramp_s": 0.4}}})
            .to_string(),
        )
        .await;
    assert_eq!(r.status(), 200);
    let c = r.json().await;
    let unread = |side: &str| c[side]["diagnostics"]["parameters_without_effect"].clone();
    assert_eq!(
        unread("gn_cvt"),
        json!(["parameters.torque_converter.lockup_ramp_s"])
    );
    assert_eq!(
        unread("tc_cvt"),
        json!(["parameters.controller.slip_gain_n"])
    );
    let e = refused(json!({"scenario": "paper_fig8"})).await;
    assert_eq!(e["field"], "scenario.modes", "{e}");
    assert!(e["message"].as_str().unwrap().contains("tc_cvt"), "{e}");
    // Without a scenario a comparison runs stall_compare (it ran paper_fig8, Low only,
    // which the TC-CVT refused).
    let r = s
        .post_raw(
            "/api/v1/comparisons",
            "application/json",
            json!({"t_end_s": 3}).to_string(),
        )
        .await;
    assert_eq!(r.status(), 200);
    let c = r.json().await;
    assert!(
        c["tc_cvt"]["summary"]["stall_heat_power_w"]
            .as_f64()
            .unwrap()
            > 0.0,
        "{c}"
    );
}

#[tokio::test]
async fn a_rule_over_several_fields_names_the_field_the_request_set() {
    let s = Server::start(Config::default()).await;
    let refused = |parameters: Value| {
        let s = &s;
        async move {
            let body = json!({"parameters": parameters, "t_end_s": 1});
            s.post_simulation(&body)
                .await
                .error(StatusCode::UNPROCESSABLE_ENTITY)
                .await
        }
    };
    // (parameters sent, the field named, words its message holds)
    let cases = [
        // The geared-neutral ratio against the ratio range: ratio_max or the gearing.
        (
            json!({"variator": {"ratio_max": 1.2}}),
            "parameters.variator.ratio_max",
            "(transmission.chain_ratio and transmission.planetary_ratio are the defaults)",
        ),
        (
            json!({"transmission": {"chain_ratio": 10}}),
            "parameters.transmission.chain_ratio",
            "r_GN = (1 + planetary_ratio) chain_ratio = 35",
        ),
        (
            json!({"transmission": {"planetary_ratio": 20}}),
            "parameters.transmission.planetary_ratio",
            "(variator.ratio_max and chain_ratio are the defaults)",
        ),
        // The shift model's coefficient against the end of the range: the end was sent.
        (
            json!({"variator": {"ratio_min": 1e-9}}),
            "parameters.variator.ratio_min",
            "(kappa_log_coefficient is the default)",
        ),
        // One of a pair: that one, in its own words; both: the rule's, the other named.
        (
            json!({"variator": {"ratio_min": 3}}),
            "parameters.variator.ratio_min",
            "must be < ratio_max (2.3) (ratio_max is the default)",
        ),
        (
            json!({"variator": {"ratio_min": 3, "ratio_max": 2.3}}),
            "parameters.variator.ratio_max",
            "must be > ratio_min (3)",
        ),
        (
            json!({"engine": {"idle_speed_rad_s": 700}}),
            "parameters.engine.idle_speed_rad_s",
            "must be < speed_max_rad_s",
        ),
        // A curve's two arrays: both lengths, and which one is the default.
        (
            json!({"engine": {"full_load_speed_rad_s": [100, 200, 300]}}),
            "parameters.engine.full_load_speed_rad_s",
            "has 3 points and full_load_torque_nm has 7 values: the curve needs one torque per \
             speed (full_load_torque_nm is the default)",
        ),
        (
            json!({"torque_converter": {"speed_ratio": [0, 0.5, 0.9]}}),
            "parameters.torque_converter.speed_ratio",
            "has 3 points and k_factor_rad_s_per_sqrt_nm has 5 values",
        ),
    ];
    for (parameters, field, words) in cases {
        let e = refused(parameters.clone()).await;
        assert_eq!(e["field"], field, "{parameters}: {e}");
        let message = e["message"].as_str().unwrap();
        assert!(message.contains(words), "{parameters}: {message}");
    }
}

#[tokio::test]
async fn a_table_error_names_the_entry() {
    let s = Server::start(Config::default()).await;
    let defaults = s.get_defaults().await;
    let variator = &defaults["parameters"]["variator"];
    let mut traction = variator["traction"].clone();
    traction["mu_eff"][2][5] = json!(-0.1);
    let mut loss = variator["torque_loss"].clone();
    loss["torque_loss_nm"][1][3] = json!(-1.0);
    let mut short_row = variator["traction"].clone();
    short_row["mu_eff"][3].as_array_mut().unwrap().pop();
    let fuel = json!({"speed_rad_s": [0, 1], "torque_nm": [0, 1], "fuel_rate_g_s": [[0, 0], [0]]});
    // Axes outside what they measure: a negative geometric ratio, a negative force.
    let mut negative_ratio = variator["traction"].clone();
    negative_ratio["ratio_geometric"][0] = json!(-1.0);
    let mut negative_force = variator["torque_loss"].clone();
    negative_force["force_sec_n"][0] = json!(-100.0);
    for (parameters, field) in [
        (
            json!({"variator": {"traction": negative_ratio}}),
            "parameters.variator.traction.ratio_geometric[0]",
        ),
        (
            json!({"variator": {"torque_loss": negative_force}}),
            "parameters.variator.torque_loss.force_sec_n[0]",
        ),
        (
            json!({"variator": {"traction": traction}}),
            "parameters.variator.traction.mu_eff[2][5]",
        ),
        (
            json!({"variator": {"torque_loss": loss}}),
            "parameters.variator.torque_loss.torque_loss_nm[1][3]",
        ),
        (
            json!({"variator": {"traction": short_row}}),
            "parameters.variator.traction.mu_eff[3]",
        ),
        (
            json!({"fuel": {"fuel_rate_g_s": fuel}}),
            "parameters.fuel.fuel_rate_g_s.fuel_rate_g_s[1]",
        ),
    ] {
        let e = s
            .post_simulation(&json!({"parameters": parameters, "t_end_s": 1}))
            .await
            .error(StatusCode::UNPROCESSABLE_ENTITY)
            .await;
        assert_eq!(e["field"], field, "{e}");
    }
}
