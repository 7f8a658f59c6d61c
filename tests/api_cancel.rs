//! A REST simulation or fit whose request times out, or whose client goes away, stops
//! computing (its own test binary: it watches this process's CPU time).

mod api_support;

use std::time::Duration;

use api_support::{SIMULATIONS, Server};
use gncvt::api::Config;
use serde_json::{Value, json};

/// The tests watch the CPU time of the whole process, so they take turns.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// CPU time of this process (user + system), from /proc.
fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 of stat(5), counted after the command name's closing parenthesis.
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    ticks / 100.0
}

/// CPU seconds burnt over `wall` of waiting.
async fn cpu_over(wall: Duration) -> f64 {
    let c0 = cpu_s();
    tokio::time::sleep(wall).await;
    cpu_s() - c0
}

/// Several minutes of CPU in a debug build if it ran to the end.
fn long_request() -> Value {
    json!({"scenario": "paper_fig8", "t_end_s": 600, "sample_interval_s": 0.003,
        "parameters": {"solver": {"rtol": 1e-10, "atol": 1e-12}}})
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn timed_out_and_abandoned_runs_stop_computing() {
    let _turn = SERIAL.lock().await;
    // Server timeout: 503 with the error body, and the run stops.
    let s = Server::start(Config {
        request_timeout: Duration::from_millis(300),
        ..Config::default()
    })
    .await;
    let resp = s.post_simulation(&long_request()).await;
    assert_eq!(resp.status(), 503);
    let body = resp.json().await;
    assert_eq!(body["error"]["code"], "timeout", "{body}");
    tokio::time::sleep(Duration::from_millis(100)).await;
    let burnt = cpu_over(Duration::from_millis(600)).await;
    assert!(
        burnt < 0.15,
        "{burnt} CPU s in 0.6 s after the timeout: the run went on"
    );

    // The client gives up: the connection closes and the run stops too.
    let s = Server::start(Config::default()).await;
    let gave_up = s
        .request(reqwest::Method::POST, SIMULATIONS)
        .json(&long_request())
        .timeout(Duration::from_millis(300))
        .send()
        .await;
    assert!(gave_up.is_err_and(|e| e.is_timeout()));
    tokio::time::sleep(Duration::from_millis(100)).await;
    let burnt = cpu_over(Duration::from_millis(600)).await;
    assert!(
        burnt < 0.15,
        "{burnt} CPU s in 0.6 s after the client left: the run went on"
    );

    // And the server still answers.
    assert_eq!(s.get("/api/v1/health").await.status(), 200);
}

/// Bench CSV of `n` noise realisations of the default dataset (every operating point `n`
/// times as many rows): seconds of fitting in a debug build.
fn big_bench_csv(n: u64) -> String {
    let mut csv = gncvt::fit::bench::dataset_csv(1);
    for seed in 2..=n {
        let more = gncvt::fit::bench::dataset_csv(seed);
        csv.push_str(more.split_once('\n').unwrap().1);
    }
    csv
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn timed_out_and_abandoned_fits_stop_computing() {
    let _turn = SERIAL.lock().await;
    let csv = big_bench_csv(100);
    let s = Server::start(Config {
        request_timeout: Duration::from_millis(300),
        ..Config::default()
    })
    .await;
    let resp = s.post_fit_csv(&csv, "auto").await;
    let body = resp.json().await;
    assert_eq!(body["error"]["code"], "timeout", "{body}");
    // A fit checks its flag every few thousand rows read, at every operating point and in
    // every pass over an operating point's data; a fit that went on would burn most of the
    // two cores. Reading and grouping did not look at it: 0.06-0.13 CPU s after cancelling
    // here, now 0-0.01.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let burnt = cpu_over(Duration::from_millis(600)).await;
    assert!(
        burnt < 0.05,
        "{burnt} CPU s in 0.6 s after the timeout: the fit went on"
    );

    let s = Server::start(Config::default()).await;
    let gave_up = s
        .request(reqwest::Method::POST, "/api/v1/fits")
        .header("content-type", "text/csv")
        .body(csv)
        .timeout(Duration::from_millis(300))
        .send()
        .await;
    assert!(gave_up.is_err_and(|e| e.is_timeout()));
    // A fit checks its flag every few thousand rows read, at every operating point and in
    // every pass over an operating point's data; a fit that went on would burn most of the
    // two cores. Reading and grouping did not look at it: 0.06-0.13 CPU s after cancelling
    // here, now 0-0.01.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let burnt = cpu_over(Duration::from_millis(600)).await;
    assert!(
        burnt < 0.05,
        "{burnt} CPU s in 0.6 s after the client left: the fit went on"
    );
    assert_eq!(s.get("/api/v1/health").await.status(), 200);
}
