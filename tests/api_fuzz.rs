//! Fuzzes the real server from its own spec with schemathesis (`--checks all`): zero server
//! errors and zero responses or acceptances that contradict `openapi/openapi.json`.
//!
//! schemathesis is pinned in `.ci/requirements.txt`. The test is ignored unless built with
//! `CI=true` (`cfg(ci)`, see `build.rs`), and then fails if schemathesis is missing. The live WebSocket route is excluded (it is not
//! REST; `tests/api_live.rs` covers it). `tests/schemathesis.toml` says why 422 is an accepted
//! answer to schema-valid simulation and fit requests. Bounded: `GNCVT_FUZZ_EXAMPLES` cases
//! per operation and phase (default 50) with a fixed seed (`GNCVT_FUZZ_SEED`), about a
//! minute on two cores.

mod api_support;

use std::process::Command;
use std::time::Duration;

use api_support::Server;
use gncvt::api::Config;

fn tool_available() -> bool {
    Command::new("schemathesis")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(not(ci), ignore = "needs schemathesis; CI=true runs it")]
async fn schemathesis_finds_no_server_error_and_no_spec_violation() {
    assert!(
        tool_available(),
        "schemathesis not found: python3 -m pip install -r .ci/requirements.txt"
    );
    let server = Server::start(Config {
        request_timeout: Duration::from_secs(20),
        ..Config::default()
    })
    .await;
    let examples = std::env::var("GNCVT_FUZZ_EXAMPLES").unwrap_or_else(|_| "50".into());
    let seed = std::env::var("GNCVT_FUZZ_SEED").unwrap_or_else(|_| "20261212".into());
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/schemathesis.toml");
    let workdir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("schemathesis");
    std::fs::create_dir_all(&workdir).unwrap();
    let spec_url = server.url("/openapi.json");
    let out = tokio::task::spawn_blocking(move || {
        Command::new("schemathesis")
            .current_dir(&workdir)
            .env("NO_COLOR", "1")
            .args(["--config-file", config, "run", &spec_url])
            .args([
                "--checks",
                "all",
                "--max-examples",
                &examples,
                "--seed",
                &seed,
            ])
            .args([
                "--generation-database",
                "none",
                // One worker: with two, CPython 3.11.7's `ast` (under hypothesis's lambda
                // descriptions) failed at random with "AST constructor recursion depth
                // mismatch" on the deeper batch and comparison schemas; one is as fast here.
                "--workers",
                "1",
                "--continue-on-failure",
            ])
            .args(["--request-timeout", "45", "--no-color"])
            .args(["--exclude-path", "/api/v1/simulations/live"])
            .output()
            .expect("run schemathesis")
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "schemathesis found problems:\n{stdout}\n{stderr}"
    );
    // Every REST operation: health, defaults, simulations, comparisons, fits, the bench
    // dataset, the cycle list and one cycle, the four batch operations (create, get, delete,
    // events) and the spec route (the live route is a WebSocket).
    assert!(
        stdout.contains("Tested: 12"),
        "not every REST operation was tested:\n{stdout}"
    );
}
