//! The committed spec as the tools people use read it: `openapi-spec-validator` finds it
//! valid, Spectral's `spectral:oas` ruleset finds no error, and `openapi-python-client`
//! generates every operation, whose client then talks to the real server
//! (`tests/pyclient/check_client.py`: a simulation, a CSV fit, a JSON fit, an error).
//!
//! The tools are pinned in `.ci/requirements.txt` (pip) and `tests/spectral/package.json`
//! (npm); `.ci/run` installs them. The tests are ignored unless built with `CI=true`
//! (`cfg(ci)`, see `build.rs`), and then fail if their tool is missing.

mod api_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use api_support::Server;
use gncvt::api::Config;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn spec_path() -> PathBuf {
    Path::new(ROOT).join("openapi/openapi.json")
}

/// Runs `program`, panicking with the install hint when it is not there.
fn run(program: &Path, args: &[&str], hint: &str) -> Output {
    Command::new(program)
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .unwrap_or_else(|e| panic!("{} not found ({e}): {hint}", program.display()))
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

const PIP_HINT: &str = "python3 -m pip install -r .ci/requirements.txt";

#[test]
#[cfg_attr(not(ci), ignore = "needs openapi-spec-validator; CI=true runs it")]
fn openapi_spec_validator_accepts_the_spec() {
    let spec = spec_path();
    let out = run(
        Path::new("openapi-spec-validator"),
        &[spec.to_str().unwrap()],
        PIP_HINT,
    );
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
#[cfg_attr(not(ci), ignore = "needs Spectral; CI=true runs it")]
fn spectral_oas_ruleset_finds_no_error() {
    let dir = Path::new(ROOT).join("tests/spectral");
    let spectral = dir.join("node_modules/.bin/spectral");
    let ruleset = dir.join(".spectral.yaml");
    let spec = spec_path();
    let out = run(
        &spectral,
        &[
            "lint",
            "--ruleset",
            ruleset.to_str().unwrap(),
            "--fail-severity",
            "error",
            "--format",
            "text",
            spec.to_str().unwrap(),
        ],
        "cd tests/spectral && npm ci",
    );
    assert!(out.status.success(), "Spectral errors:\n{}", text(&out));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(not(ci), ignore = "needs openapi-python-client; CI=true runs it")]
async fn generated_python_client_works_against_the_server() {
    let work = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyclient");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let package = work.join("gncvt_client");
    let spec = spec_path();
    let out = run(
        Path::new("openapi-python-client"),
        &[
            "generate",
            "--path",
            spec.to_str().unwrap(),
            "--meta",
            "none",
            "--output-path",
            package.to_str().unwrap(),
        ],
        PIP_HINT,
    );
    let log = text(&out);
    assert!(out.status.success(), "{log}");
    // Its only warnings: it sends no text/csv or text/plain bodies (JSON, forms and
    // octet-stream only), so the fit operation is generated with its JSON body; the script
    // sends the CSV itself.
    let warnings: Vec<&str> = log.lines().filter(|l| l.starts_with("WARNING")).collect();
    let unsupported: Vec<&str> = log
        .lines()
        .filter_map(|l| l.strip_prefix("Unsupported content type "))
        .collect();
    assert!(
        warnings.len() == 2
            && warnings
                .iter()
                .all(|w| *w == "WARNING parsing POST /api/v1/fits within fit.")
            && unsupported == ["text/csv", "text/plain"],
        "unexpected generator warnings:\n{log}"
    );
    // Every operation of the spec has its module.
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&spec).unwrap()).unwrap();
    for op in doc["paths"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|item| item.as_object().unwrap().values())
    {
        let (tag, id) = (
            op["tags"][0].as_str().unwrap(),
            op["operationId"].as_str().unwrap(),
        );
        let module = package.join("api").join(tag).join(format!("{id}.py"));
        assert!(module.exists(), "operation {id} was not generated");
    }

    let server = Server::start(Config::default()).await;
    let url = server.url("");
    let script = Path::new(ROOT).join("tests/pyclient/check_client.py");
    let out = tokio::task::spawn_blocking(move || {
        Command::new("python3")
            .arg(script)
            .arg(url)
            .env("PYTHONPATH", &work)
            .output()
            .expect("python3")
    })
    .await
    .unwrap();
    assert!(
        out.status.success(),
        "the client script failed:\n{}",
        text(&out)
    );
}
