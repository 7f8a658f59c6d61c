//! The `gncvt` command line as CONTRACT.md states it: exit 0 on success, 2 on bad input with
//! a message naming the field, 1 otherwise.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn gncvt(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gncvt"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("gncvt runs");
    if let Some(text) = stdin {
        child
            .stdin
            .take()
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
    }
    drop(child.stdin.take());
    child.wait_with_output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn simulate_writes_json_and_csv() {
    let o = gncvt(
        &[
            "simulate",
            "--scenario",
            "reverse_launch",
            "--format",
            "csv",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "time_s");
    assert!(header.contains(&"torque_out_demand_nm") && header.contains(&"power_loss_torque_w"));
    assert_eq!(lines.count(), 1501);

    let o = gncvt(
        &["simulate", "--request", "-"],
        Some(r#"{"scenario": "paper_fig8", "t_end_s": 4}"#),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["signals"]["time_s"].as_array().unwrap().len(), 401);
    assert!(doc["diagnostics"]["energy_residual_rel"].as_f64().unwrap() < 1e-4);
    assert_eq!(doc["parameters"]["vehicle"]["mass_kg"], 1500.0);
}

#[test]
fn bad_input_exits_2_naming_the_field() {
    let cases = [
        (
            r#"{"parameters": {"vehicle": {"mass_kg": 0}}}"#,
            "parameters.vehicle.mass_kg must be > 0",
        ),
        (
            r#"{"scenario": "fig9"}"#,
            "scenario must be one of paper_fig8",
        ),
        (r#"{"sample_interval_s": -1}"#, "sample_interval_s"),
        (r#"{"parameters": {"controler": {}}}"#, "controler"),
        ("not json", "request"),
    ];
    for (body, expect) in cases {
        let o = gncvt(&["simulate", "--request", "-"], Some(body));
        assert_eq!(o.status.code(), Some(2), "{body}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{body}: {}", stderr(&o));
        assert!(o.stdout.is_empty());
    }
    let o = gncvt(
        &["simulate", "--request", "/nonexistent/request.json"],
        None,
    );
    assert_eq!(o.status.code(), Some(2));
    // --driveline against the request's own driveline, the default one written out too.
    let o = gncvt(
        &["simulate", "--request", "-", "--driveline", "tc_cvt"],
        Some(r#"{"parameters": {"driveline": {"kind": "gn_cvt"}}}"#),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("contradicts"), "{}", stderr(&o));
    let o = gncvt(
        &["fit", "--input", "-"],
        Some("ratio_geometric,omega_pri_rad_s\n1,2\n"),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("columns"), "{}", stderr(&o));
}

#[test]
fn a_failing_run_exits_1() {
    // A 1e-6 kg m² engine under a stiff speed controller exceeds the step budget at 1.0 s
    // (1e-5 did only at 1.998 s of the 2, too near the budget's end to test it).
    let body = r#"{"scenario": "paper_fig8", "t_end_s": 2, "parameters": {"engine": {"inertia_kg_m2": 0.000001,
        "speed_kp_nm_s_per_rad": 50}}}"#;
    let o = gncvt(&["simulate", "--request", "-"], Some(body));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("integration steps"));
}

#[test]
fn defaults_bench_data_and_fit() {
    let o = gncvt(&["defaults"], None);
    assert!(o.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["parameters"]["controller"]["slip_setpoint"], 0.035);
    assert!(doc["scenarios"]["paper_fig8"]["steps"].is_array());

    let a = gncvt(&["bench-data"], None);
    let b = gncvt(&["bench-data", "--seed", "7"], None);
    assert!(a.status.success() && b.status.success());
    assert_ne!(
        a.stdout, b.stdout,
        "another seed, another noise realisation"
    );
    assert_eq!(
        gncvt(&["bench-data", "--seed", "7"], None).stdout,
        b.stdout,
        "reproducible"
    );

    let csv = String::from_utf8(b.stdout).unwrap();
    let o = gncvt(&["fit", "--input", "-", "--model", "tanh"], Some(&csv));
    assert!(o.status.success(), "{}", stderr(&o));
    let fit: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(fit["operating_points"].as_array().unwrap().len(), 27);
    assert!(fit["variator"]["traction"]["mu_eff"].is_array());
}

/// `gncvt serve` with stderr to a pipe (a file, a collector): the log lines of one request and
/// of the shutdown, in the format asked for, with no ANSI colour codes.
fn serve_logs(format: &str) -> String {
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(env!("CARGO_BIN_EXE_gncvt"))
        .args(["serve", "--addr", "127.0.0.1:0"])
        .env("GNCVT_LOG_FORMAT", format)
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("gncvt serve runs");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line.trim().rsplit("http://").next().unwrap().to_string();
    // A generous timeout: the test binaries run side by side on CI's two cores.
    let health = gncvt(&["health", "--addr", &addr, "--timeout-s", "30"], None);
    assert!(health.status.success(), "{}", stderr(&health));
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    stderr(&child.wait_with_output().unwrap())
}

/// A server that takes the connection and never answers: the check fails within its
/// timeout and says so (the socket's read timeout surfaces as EAGAIN, "Resource temporarily
/// unavailable", which named no timeout).
#[test]
fn health_names_its_timeout_when_the_server_stays_silent() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let o = gncvt(&["health", "--addr", &addr, "--timeout-s", "0.3"], None);
    drop(listener);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("no answer within 0.3 s"), "{e}");
}

#[test]
fn server_logs_carry_no_colour_codes_off_a_terminal_and_json_on_request() {
    let text = serve_logs("text");
    assert!(text.contains("shutting down"), "{text}");
    assert!(
        !text.contains('\u{1b}'),
        "ANSI codes in piped logs:\n{text}"
    );
    let json = serve_logs("json");
    let lines: Vec<&str> = json.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(lines.len() >= 2, "{json}");
    for l in lines {
        let v: serde_json::Value =
            serde_json::from_str(l).unwrap_or_else(|e| panic!("not a JSON log line ({e}): {l}"));
        assert!(v["level"].is_string() && v["fields"].is_object(), "{l}");
    }
}

#[test]
fn compare_prints_both_drivelines_and_simulate_takes_one() {
    let o = gncvt(
        &["compare", "--request", "-", "--format", "json"],
        Some(r#"{"scenario": "stall_compare", "t_end_s": 5}"#),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for side in ["gn_cvt", "tc_cvt"] {
        assert!(
            doc[side]["summary"]["stall_torque_out_nm"]
                .as_f64()
                .unwrap()
                > 380.0
        );
    }
    assert!(doc["differences"].as_array().unwrap().len() >= 10);
    let o = gncvt(&["compare", "--scenario", "full_launch"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.starts_with("figure") && text.contains("time_0_100_kmh_s"),
        "{text}"
    );

    let o = gncvt(
        &[
            "simulate",
            "--scenario",
            "full_launch",
            "--driveline",
            "tc_cvt",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["parameters"]["driveline"]["kind"], "tc_cvt");
    assert!(doc["summary"]["lockups"].as_u64().unwrap() >= 1);
    // The TC-CVT refuses the paper's Low-only run by name (exit 2).
    let o = gncvt(
        &[
            "simulate",
            "--scenario",
            "paper_fig8",
            "--driveline",
            "tc_cvt",
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("scenario.modes"), "{}", stderr(&o));
}

#[test]
fn a_parameter_the_driveline_does_not_read_is_named() {
    let req = r#"{"scenario": "stall_compare", "t_end_s": 3,
        "parameters": {"driveline": {"kind": "tc_cvt"}, "controller": {"slip_gain_n": 5e5}}}"#;
    let o = gncvt(&["simulate", "--request", "-"], Some(req));
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        doc["diagnostics"]["parameters_without_effect"],
        serde_json::json!(["parameters.controller.slip_gain_n"])
    );
    assert!(
        stderr(&o).contains("parameters.controller.slip_gain_n has no effect on this tc_cvt run"),
        "{}",
        stderr(&o)
    );
    // A comparison shares the set: the table says which half did not read what.
    let req = r#"{"scenario": "stall_compare", "t_end_s": 3,
        "parameters": {"tc_cvt_control": {"safety_factor": 1.4}}}"#;
    let o = gncvt(&["compare", "--request", "-"], Some(req));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("gn_cvt does not read: parameters.tc_cvt_control.safety_factor")
            && !text.contains("tc_cvt does not read"),
        "{text}"
    );
}

#[test]
fn a_reader_that_leaves_early_is_no_error() {
    // `gncvt simulate ... | head -1` printed "error: Broken pipe (os error 32)" and exited 1.
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(env!("CARGO_BIN_EXE_gncvt"))
        .args(["simulate", "--scenario", "cycle_udds", "--format", "csv"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("gncvt runs");
    let mut header = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut header)
        .unwrap();
    assert!(header.starts_with("time_s,"), "{header}");
    // The reader is dropped here, with most of the CSV unread.
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{:?}: {}", o.status, stderr(&o));
    assert_eq!(stderr(&o), "");
}
