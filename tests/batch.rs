//! Batches (MODEL.md §14): the tables of grids and zips are complete and in run order,
//! failed runs are rows, bad batches are refused naming the path, jobs are capped, cancel
//! and expire, and shards merge into the whole table exactly, whatever the thread count.

mod api_support;

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use api_support::Server;
use gncvt::api::Config;
use serde_json::{Value, json};

const BIN: &str = env!("CARGO_BIN_EXE_gncvt");

/// 3 × 3 short fig-8 runs (demand at 3 s, so the stall figures are there), one mass the
/// model rejects. As text: the first path of `vary` is the grid's slow axis.
const SMALL_GRID: &str = r#"{"base": {"scenario": "paper_fig8", "t_end_s": 4},
    "vary": {"parameters.variator.ratio_min": [0.38, 1.5, 0.42],
             "parameters.controller.slip_setpoint": {"linspace": [0.01, 0.03, 3]}},
    "outputs": ["stall_torque_out_nm", "max_abs_slip", "shifts_up"]}"#;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("batch");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn gncvt(args: &[&str]) -> Output {
    let out = Command::new(BIN).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "gncvt {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn write_request(name: &str, body: &str) -> String {
    let path = tmp(name);
    std::fs::write(&path, body).unwrap();
    path.to_str().unwrap().to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_base_parameter_no_run_reads_is_named_in_the_status() {
    let s = Server::start(Config::default()).await;
    let body = json!({"base": {"scenario": "stall_compare", "t_end_s": 2,
            "parameters": {"driveline": {"kind": "tc_cvt"}, "sensor": {"slip_offset": 0.001}}},
        "vary": {"parameters.vehicle.mass_kg": [1400, 1600]}});
    let loc = s.start_batch(&body.to_string()).await;
    let status = s.wait_batch(&loc, Duration::from_secs(60)).await;
    assert_eq!(status["state"], "done", "{status}");
    assert_eq!(
        status["parameters_without_effect"],
        json!(["parameters.sensor.slip_offset"])
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_grid_is_complete_ordered_and_failed_runs_are_rows() {
    let s = Server::start(Config::default()).await;
    let loc = s.start_batch(SMALL_GRID).await;
    let status = s.wait_batch(&loc, Duration::from_secs(60)).await;
    assert_eq!(status["state"], "done", "{status}");
    assert_eq!(status["runs_total"], 9);
    assert_eq!(status["parameters_without_effect"], json!([]));
    assert_eq!(status["runs_done"], 9);
    assert_eq!(status["runs_failed"], 3);
    let t = &status["table"];
    assert_eq!(t["rows"], 9);
    assert_eq!(
        t["varied"],
        json!([
            "parameters.variator.ratio_min",
            "parameters.controller.slip_setpoint"
        ])
    );
    let c = &t["columns"];
    assert_eq!(c["run"], json!([0, 1, 2, 3, 4, 5, 6, 7, 8]));
    assert_eq!(
        c["parameters.variator.ratio_min"],
        json!([0.38, 0.38, 0.38, 1.5, 1.5, 1.5, 0.42, 0.42, 0.42])
    );
    assert_eq!(
        c["parameters.controller.slip_setpoint"],
        json!([0.01, 0.02, 0.03, 0.01, 0.02, 0.03, 0.01, 0.02, 0.03])
    );
    for r in 0..9 {
        let err = &c["error"][r];
        if (3..6).contains(&r) {
            assert_eq!(err["code"], "validation_failed");
            // A ratio range without the geared-neutral ratio: only the model finds it
            // (each value is valid on its own).
            assert_eq!(err["field"], "parameters.variator.ratio_min");
            assert!(c["stall_torque_out_nm"][r].is_null());
        } else {
            assert!(err.is_null(), "{err}");
            assert!(c["stall_torque_out_nm"][r].as_f64().unwrap() > 100.0);
            assert_eq!(c["shifts_up"][r], 0);
        }
    }
    // A higher slip setpoint holds more torque at stall (the figures are each run's own).
    let stall = |r: usize| c["stall_torque_out_nm"][r].as_f64().unwrap();
    assert!(stall(0) < stall(2), "{} {}", stall(0), stall(2));

    // The same row as a single simulation of that request (at the batch's sampling).
    let single = s
        .post_simulation(
            &json!({"scenario": "paper_fig8", "t_end_s": 4, "sample_interval_s": 1.0,
            "parameters": {"variator": {"ratio_min": 0.42}, "controller": {"slip_setpoint": 0.02}}}),
        )
        .await
        .json()
        .await;
    assert_eq!(single["summary"]["max_abs_slip"], c["max_abs_slip"][7]);

    // CSV of the same table.
    let csv = s
        .request(reqwest::Method::GET, &loc)
        .header("accept", "text/csv")
        .send()
        .await
        .unwrap();
    assert_eq!(csv.status(), 200);
    assert!(
        csv.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    let text = csv.text().await.unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "run,parameters.variator.ratio_min,parameters.controller.slip_setpoint,stall_torque_out_nm,max_abs_slip,shifts_up,error_code,error_field,error_message"
    );
    assert_eq!(lines.len(), 10);
    assert!(
        lines[4].starts_with("3,1.5,0.01,,,,validation_failed,parameters.variator.ratio_min,"),
        "{}",
        lines[4]
    );
    assert!(lines[9].starts_with("8,0.42,0.03,"), "{}", lines[9]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn zip_pairs_values_and_the_progress_stream_ends_with_the_state() {
    let s = Server::start(Config::default()).await;
    let loc = s
        .start_batch(r#"{"base": {"t_end_s": 2}, "combine": "zip",
            "vary": {"t_end_s": [1, 1.5, 2], "scenario": ["paper_fig8", "reverse_launch", "paper_fig8"]},
            "outputs": ["distance_m"]}"#)
        .await;
    let events = s
        .request(reqwest::Method::GET, &format!("{loc}/events"))
        .send()
        .await
        .unwrap();
    assert!(
        events.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/event-stream")
    );
    let text = events.text().await.unwrap();
    let last = text.trim_end().rsplit("\n\n").next().unwrap();
    assert!(last.starts_with("event: end"), "{text}");
    let data: Value =
        serde_json::from_str(last.lines().find_map(|l| l.strip_prefix("data: ")).unwrap()).unwrap();
    assert_eq!(data["state"], "done");
    assert_eq!(data["runs_done"], 3);
    let t = s.get(&loc).await.json().await["table"].clone();
    assert_eq!(t["columns"]["t_end_s"], json!([1, 1.5, 2]));
    assert_eq!(
        t["columns"]["scenario"],
        json!(["paper_fig8", "reverse_launch", "paper_fig8"])
    );
    assert_eq!(t["combine"], "zip");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_batches_are_refused_naming_the_path() {
    let s = Server::start(Config::default()).await;
    let cases = [
        (
            json!({"vary": {"parameters.vehicle.weight_kg": [1]}}),
            "vary.parameters.vehicle.weight_kg",
        ),
        (
            json!({"vary": {"parameters.vehicle.mass_kg": [1500, 1600, 1700, "heavy"]}}),
            "vary.parameters.vehicle.mass_kg[3]",
        ),
        (
            json!({"vary": {"scenario": ["paper_fig8", "no_such"]}}),
            "vary.scenario[1]",
        ),
        (
            json!({"vary": {"parameters.vehicle.mass_kg": {"linspace": [1, 2, 0]}}}),
            "vary.parameters.vehicle.mass_kg.linspace",
        ),
        (
            json!({"vary": {"a": {"linspace": [1, 2]}}}),
            "vary.a.linspace",
        ),
        (
            json!({"vary": {"t_end_s": {"linspace": [1, 2, 1000]}, "parameters.vehicle.mass_kg": {"linspace": [1000, 2000, 1000]}}}),
            "vary",
        ),
        (
            json!({"vary": {"t_end_s": [3600], "parameters.vehicle.mass_kg": {"linspace": [1000, 2000, 1000]}}}),
            "vary",
        ),
        // (a `json!` object is sorted: the mass is the first path, `t_end_s` the odd one)
        (
            json!({"combine": "zip", "vary": {"t_end_s": [1, 2], "parameters.vehicle.mass_kg": [1]}}),
            "vary.t_end_s",
        ),
        (json!({"outputs": ["fuel_g", "nope"]}), "outputs[1]"),
        (
            json!({"base": {"sample_interval_s": 0}}),
            "base.sample_interval_s",
        ),
        (json!({"bogus": 1}), "bogus"),
        (
            json!({"vary": {"parameters.driveline.kind": ["gn_cvt", "nope"]}}),
            "vary.parameters.driveline.kind[1]",
        ),
    ];
    for (body, field) in cases {
        let e = s
            .post_batch(&body)
            .await
            .error(reqwest::StatusCode::UNPROCESSABLE_ENTITY)
            .await;
        assert_eq!(e["field"], field, "{body}: {e}");
    }
    let e = s.post_batch(&json!({"vary": {"t_end_s": {"linspace": [1, 2, 1000]}, "parameters.vehicle.mass_kg": {"linspace": [1000, 2000, 1000]}}}))
        .await
        .error(reqwest::StatusCode::UNPROCESSABLE_ENTITY)
        .await;
    assert!(
        e["message"]
            .as_str()
            .unwrap()
            .contains(&gncvt::batch::BatchRequest::MAX_RUNS.to_string()),
        "{e}"
    );
    let r = s.post_raw(gncvt_batches(), "application/json", "{").await;
    assert_eq!(r.status(), 400);
    assert_eq!(s.get("/api/v1/batches/0123").await.status(), 404);
    assert_eq!(s.delete("/api/v1/batches/0123").await.status(), 404);
}

fn gncvt_batches() -> &'static str {
    api_support::BATCHES
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_are_capped_and_finished_ones_expire() {
    let config = Config {
        batch_max_jobs: 1,
        batch_expiry: Duration::from_millis(400),
        ..Config::default()
    };
    let s = Server::start(config).await;
    let tiny = r#"{"base": {"t_end_s": 0.5}, "outputs": ["distance_m"]}"#;
    let loc = s.start_batch(tiny).await;
    let e = s
        .post_raw(api_support::BATCHES, "application/json", tiny)
        .await
        .error(reqwest::StatusCode::TOO_MANY_REQUESTS)
        .await;
    assert_eq!(e["code"], "batch_capacity");
    let status = s.wait_batch(&loc, Duration::from_secs(30)).await;
    assert_eq!(status["state"], "done");
    assert!(status["expires_in_s"].as_f64().unwrap() <= 0.4);
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(s.get(&loc).await.status(), 404);
    // The slot is free again; a finished job can also be dropped at once.
    let loc = s.start_batch(tiny).await;
    s.wait_batch(&loc, Duration::from_secs(30)).await;
    assert_eq!(s.delete(&loc).await.status(), 200);
    assert_eq!(s.get(&loc).await.status(), 404);

    let small = Server::start(Config {
        batch_max_bytes: 1000,
        ..Config::default()
    })
    .await;
    let e = small
        .post_batch(&json!({"vary": {"t_end_s": {"linspace": [0.1, 1, 100]}}}))
        .await
        .error(reqwest::StatusCode::TOO_MANY_REQUESTS)
        .await;
    assert!(e["message"].as_str().unwrap().contains("1000"), "{e}");
}

/// CPU seconds used so far by process `pid` (utime + stime of /proc/PID/stat).
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap()
        .split_whitespace()
        .collect();
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

/// The service as its own process (so its CPU time is its own, not the other tests').
struct ChildServer {
    child: std::process::Child,
    base: String,
}

impl ChildServer {
    fn start() -> ChildServer {
        use std::io::BufRead;
        let mut child = Command::new(BIN)
            .args(["serve", "--addr", "127.0.0.1:0"])
            .env("RUST_LOG", "warn")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let base = line.trim().rsplit(' ').next().unwrap().to_string();
        ChildServer { child, base }
    }
}

impl Drop for ChildServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn delete_cancels_a_running_batch_within_100_ms_of_cpu() {
    let server = ChildServer::start();
    let client = reqwest::Client::new();
    let url = |p: &str| format!("{}{p}", server.base);
    let r = client
        .post(url(api_support::BATCHES))
        .header("content-type", "application/json")
        .body(r#"{"base": {"scenario": "full_launch"}, "vary": {"parameters.vehicle.mass_kg": {"linspace": [1200, 2400, 400]}}}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let loc = r.headers()["location"].to_str().unwrap().to_string();
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let st: Value = client
            .get(url(&loc))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if st["state"] == "running" && st["runs_done"].as_u64().unwrap() > 0 {
            break;
        }
        assert!(Instant::now() < until, "{st}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let events = client
        .get(url(&format!("{loc}/events")))
        .header("accept", "text/event-stream")
        .send()
        .await
        .unwrap();
    assert_eq!(events.status(), 200);
    let pid = server.child.id();
    let cpu0 = cpu_s(pid);
    let r = client.delete(url(&loc)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    let status: Value = r.json().await.unwrap();
    assert_eq!(status["state"], "cancelled", "{status}");
    let done = status["runs_done"].as_u64().unwrap();
    assert!(done < 400);
    assert!(status["table"].is_null());
    // The stream's last event is the cancelled job's: the runs the cancel stopped are not
    // counted (they were: a batch deleted at 28 of 60 ended its stream at 60 of 60). Runs
    // that ended as the cancel came may still count, one per thread at most.
    let text = tokio::time::timeout(Duration::from_secs(10), events.text())
        .await
        .expect("the stream ends")
        .unwrap();
    let end = text
        .split("event: end")
        .nth(1)
        .and_then(|rest| rest.lines().find_map(|l| l.strip_prefix("data: ")))
        .expect("an end event");
    let end: Value = serde_json::from_str(end).unwrap();
    assert_eq!(end["state"], "cancelled", "{end}");
    let end_done = end["runs_done"].as_u64().unwrap();
    assert!(
        end_done >= done && end_done <= done + 2,
        "{end_done} against {done}"
    );
    assert_eq!(client.get(url(&loc)).send().await.unwrap().status(), 404);
    // Two busy cores would burn 0.6 CPU s in these 300 ms.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let cpu = cpu_s(pid) - cpu0;
    assert!(cpu < 0.1, "{cpu} CPU s in the 300 ms after DELETE");
    // The pool is free for the next batch.
    let r = client
        .post(url(api_support::BATCHES))
        .header("content-type", "application/json")
        .body(r#"{"base": {"t_end_s": 0.5}, "outputs": ["distance_m"]}"#)
        .send()
        .await
        .unwrap();
    let loc = r.headers()["location"].to_str().unwrap().to_string();
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let st: Value = client
            .get(url(&loc))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if st["state"] == "done" {
            break;
        }
        assert!(Instant::now() < until, "{st}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[test]
fn shards_merge_into_the_whole_table_and_threads_do_not_change_it() {
    let req = write_request("grid.json", SMALL_GRID);
    let whole = gncvt(&["batch", "--request", &req, "--threads", "2"]).stdout;
    let one = gncvt(&["batch", "--request", &req, "--threads", "1"]).stdout;
    assert_eq!(whole, one, "the table depends on the thread count");
    let whole_csv = gncvt(&["batch", "--request", &req, "--format", "csv"]).stdout;
    let doc: Value = serde_json::from_slice(&whole).unwrap();
    assert_eq!(doc["rows"], 9);
    for n in [1, 3, 7] {
        let mut json_files = Vec::new();
        let mut csv_files = Vec::new();
        for i in 0..n {
            let shard = format!("{i}/{n}");
            let out = gncvt(&[
                "batch",
                "--request",
                &req,
                "--shard",
                &shard,
                "--threads",
                "1",
            ])
            .stdout;
            let f = tmp(&format!("shard-{i}-of-{n}.json"));
            std::fs::write(&f, out).unwrap();
            json_files.push(f.to_str().unwrap().to_string());
            let out = gncvt(&[
                "batch",
                "--request",
                &req,
                "--shard",
                &shard,
                "--format",
                "csv",
            ])
            .stdout;
            let f = tmp(&format!("shard-{i}-of-{n}.csv"));
            std::fs::write(&f, out).unwrap();
            csv_files.push(f.to_str().unwrap().to_string());
        }
        // Shuffled inputs: the merge orders by run index.
        json_files.reverse();
        let args = |files: &[String], extra: &[&str]| {
            let mut a = vec!["batch".to_string(), "merge".to_string()];
            a.extend(files.iter().cloned());
            a.extend(extra.iter().map(|s| s.to_string()));
            a
        };
        let merged = gncvt(
            &args(&json_files, &[])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        )
        .stdout;
        assert_eq!(merged, whole, "{n} JSON shards");
        let merged = gncvt(
            &args(&csv_files, &[])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        )
        .stdout;
        assert_eq!(merged, whole_csv, "{n} CSV shards");
        let merged = gncvt(
            &args(&json_files, &["--format", "csv"])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        )
        .stdout;
        assert_eq!(merged, whole_csv, "{n} JSON shards to CSV");
        if n > 1 {
            // A missing shard is an error naming a run.
            let out = Command::new(BIN)
                .args(args(&json_files[1..], &[]))
                .output()
                .unwrap();
            assert_eq!(out.status.code(), Some(2));
            assert!(String::from_utf8_lossy(&out.stderr).contains("run"));
        }
    }
    // A shard of another sweep over the same paths (stale files of an earlier run) is
    // refused, not merged into a table of both.
    let other = write_request("other.json", &SMALL_GRID.replace("0.42", "0.40"));
    let mut files = Vec::new();
    for (i, r) in [&req, &other, &req].into_iter().enumerate() {
        let shard = format!("{i}/3");
        let out = gncvt(&["batch", "--request", r, "--shard", &shard]).stdout;
        let f = tmp(&format!("mixed-{i}-of-3.json"));
        std::fs::write(&f, out).unwrap();
        files.push(f.to_str().unwrap().to_string());
    }
    let out = Command::new(BIN)
        .args(["batch", "merge"])
        .args(&files)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("batch_sha256"), "{err}");
}

#[test]
fn the_cli_refuses_bad_batches_and_shards() {
    let req = write_request("bad.json", r#"{"vary": {"parameters.vehicle.nope": [1]}}"#);
    let out = Command::new(BIN)
        .args(["batch", "--request", &req])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("vary.parameters.vehicle.nope"));
    let req = write_request("ok.json", SMALL_GRID);
    let out = Command::new(BIN)
        .args(["batch", "--request", &req, "--shard", "3/3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
