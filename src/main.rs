//! The `gncvt` command line (CONTRACT.md): exit 0 on success, 2 on bad input (message on
//! stderr naming the field), 1 otherwise.

use std::io::{Read, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use gncvt::error::{SimulationError, ValidationError};

mod batch_cli;
use gncvt::params::DrivelineKind;
use gncvt::sim::SimulationRequest;

/// jemalloc gives memory back after load (glibc's arenas kept about 110 MB after the mixed
/// soak of `benches/soak.sh`, jemalloc 14 MB; BENCHMARKS.md).
#[cfg(not(target_env = "msvc"))]
#[global_allocator]
static ALLOC: tikv_jemallocator::Jemalloc = tikv_jemallocator::Jemalloc;

#[derive(Parser)]
#[command(
    name = "gncvt",
    version,
    about = "Geared-neutral CVT simulator and traction-curve fitter"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum Format {
    Json,
    Csv,
}

#[derive(Clone, Copy, ValueEnum)]
enum FitFormat {
    Json,
}

#[derive(Parser, Clone)]
struct ServeArgs {
    /// Address to listen on (0.0.0.0:8080 inside the container).
    #[arg(long, env = "GNCVT_ADDR", default_value = "127.0.0.1:8080")]
    addr: std::net::SocketAddr,
    /// Largest request body; larger ones get 413.
    #[arg(long, env = "GNCVT_BODY_LIMIT_BYTES", default_value_t = 8 * 1024 * 1024)]
    body_limit_bytes: usize,
    /// Requests handled at once, each until its answer is sent; more are shed with 503.
    #[arg(long, env = "GNCVT_MAX_CONCURRENT_REQUESTS", default_value_t = 64)]
    max_concurrent_requests: usize,
    /// Requests running longer get 503.
    #[arg(long, env = "GNCVT_REQUEST_TIMEOUT_S", default_value_t = 30.0)]
    request_timeout_s: f64,
    /// Live WebSockets at once, counted from the handshake (waiting for `start` too); more
    /// get a `too_many_live_runs` error message.
    #[arg(long, env = "GNCVT_MAX_LIVE_RUNS", default_value_t = 64)]
    max_live_runs: usize,
    /// Open connections at once (lowered below the open-file limit); more wait in the
    /// listen backlog.
    #[arg(long, env = "GNCVT_MAX_CONNECTIONS", default_value_t = 4096)]
    max_connections: usize,
    /// A request's headers must be complete this long after its first byte.
    #[arg(long, env = "GNCVT_HEADER_READ_TIMEOUT_S", default_value_t = 10.0)]
    header_read_timeout_s: f64,
    /// A connection without a request for this long (new or keep-alive) is closed.
    #[arg(long, env = "GNCVT_IDLE_TIMEOUT_S", default_value_t = 60.0)]
    idle_timeout_s: f64,
    /// Sending an answer (or a live frame) that makes no progress this long closes the
    /// connection.
    #[arg(long, env = "GNCVT_WRITE_TIMEOUT_S", default_value_t = 30.0)]
    write_timeout_s: f64,
    /// A live WebSocket that sends no `start` within this long is closed.
    #[arg(long, env = "GNCVT_LIVE_START_TIMEOUT_S", default_value_t = 5.0)]
    live_start_timeout_s: f64,
    /// On SIGTERM/SIGINT, how long in-flight requests and live runs get; then they are
    /// dropped.
    #[arg(long, env = "GNCVT_SHUTDOWN_GRACE_S", default_value_t = 10.0)]
    shutdown_grace_s: f64,
    /// Compress answers (when the client asks) only while at most this many requests are in
    /// flight; busier, answers go out uncompressed. Default: the number of cores.
    #[arg(long, env = "GNCVT_COMPRESS_MAX_IN_FLIGHT")]
    compress_max_in_flight: Option<usize>,
    /// CORS origins allowed, comma-separated; `*` for any; none = same origin only.
    #[arg(long, env = "GNCVT_CORS_ORIGINS", value_delimiter = ',')]
    cors_origins: Vec<String>,
    /// Log lines on stderr: `text` (coloured only when stderr is a terminal) or `json` (one
    /// object a line, for log collectors).
    #[arg(long, env = "GNCVT_LOG_FORMAT", value_enum, default_value = "text")]
    log_format: LogFormat,
    /// Threads of the batch pool (run at a lower priority than requests). Default: the
    /// number of cores.
    #[arg(long, env = "GNCVT_BATCH_THREADS")]
    batch_threads: Option<usize>,
    /// A finished batch job is dropped this long after it ended.
    #[arg(long, env = "GNCVT_BATCH_EXPIRY_S", default_value_t = gncvt::api::batches::Batches::EXPIRY_DEFAULT_S as f64)]
    batch_expiry_s: f64,
    /// Batch jobs held at once (queued, running and finished); more get 429 `batch_capacity`.
    #[arg(long, env = "GNCVT_BATCH_MAX_JOBS", default_value_t = gncvt::api::batches::Batches::MAX_JOBS_DEFAULT)]
    batch_max_jobs: usize,
    /// Estimated bytes of the held batch tables; a batch that does not fit gets 429 `batch_capacity`.
    #[arg(long, env = "GNCVT_BATCH_MAX_BYTES", default_value_t = gncvt::api::batches::Batches::MAX_BYTES_DEFAULT)]
    batch_max_bytes: usize,
}

#[derive(Clone, Copy, ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

/// Logs to stderr, filtered by RUST_LOG.
fn init_logging(format: LogFormat) {
    use std::io::IsTerminal;
    let builder = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,tower_http=info".into()),
        )
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Text => builder.with_ansi(std::io::stderr().is_terminal()).init(),
        LogFormat::Json => builder.json().with_ansi(false).init(),
    }
}

impl Default for ServeArgs {
    fn default() -> Self {
        ServeArgs::parse_from(["serve"])
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run the HTTP service (the default without a subcommand). Logs go to stderr
    /// (RUST_LOG filters them).
    Serve(ServeArgs),
    /// Fit traction and loss curves to bench CSV and write the fit document.
    Fit {
        /// Bench CSV; `-` reads standard input.
        #[arg(long)]
        input: String,
        #[arg(long, default_value = "auto", value_parser = gncvt::fit::ModelChoice::NAMES)]
        model: String,
        #[arg(long, value_enum, default_value = "json")]
        format: FitFormat,
    },
    /// Write the embedded default bench dataset (or another noise realisation) as bench CSV.
    BenchData {
        #[arg(long, default_value_t = gncvt::fit::bench::DEFAULT_SEED)]
        seed: u64,
    },
    /// Run one simulation and write the result document (JSON) or its signals (CSV).
    Simulate {
        /// A named scenario (paper_fig8, full_launch, cycle_wltc_class3b, ...: `gncvt defaults`).
        #[arg(long, conflicts_with = "request")]
        scenario: Option<String>,
        /// A simulation request as JSON; `-` reads standard input.
        #[arg(long)]
        request: Option<String>,
        /// Run it on this driveline (sets `parameters.driveline.kind`).
        #[arg(long, value_parser = ["gn_cvt", "tc_cvt"])]
        driveline: Option<String>,
        #[arg(long, value_enum, default_value = "json")]
        format: Format,
    },
    /// Run a batch of simulations (or one shard of it) and write its table: one row per run
    /// with the varied values and the summary figures (or the run's error). A progress bar
    /// goes to stderr when it is a terminal. `gncvt batch merge` joins shard tables.
    Batch(batch_cli::BatchArgs),
    /// Run one request on both drivelines (GN-CVT and the TC-CVT baseline) and print the
    /// figures of MODEL.md §13 side by side (text) or the comparison document (JSON, keyed
    /// by `gn_cvt` and `tc_cvt`).
    Compare {
        /// A named scenario (e.g. stall_compare, cycle_wltc_class3b).
        #[arg(long, conflicts_with = "request")]
        scenario: Option<String>,
        /// A simulation request as JSON (without `parameters.driveline`); `-` reads stdin.
        #[arg(long)]
        request: Option<String>,
        #[arg(long, value_enum, default_value = "text")]
        format: CompareFormat,
    },
    /// List the shipped drive cycles (name, duration, distance, top speed).
    Cycles,
    /// Print the default parameter set and the scenario list as JSON.
    Defaults,
    /// Exit 0 when the service at `--addr` answers `GET /api/v1/health` with 200, else 1
    /// (the container's HEALTHCHECK: no curl in the image).
    Health {
        /// The server's address, from the same `GNCVT_ADDR` as `serve`; an unspecified one
        /// (0.0.0.0, ::) is asked on loopback.
        #[arg(long, env = "GNCVT_ADDR", default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
        #[arg(long, default_value_t = 2.0)]
        timeout_s: f64,
    },
}

pub(crate) enum Failure {
    BadInput(String),
    Other(String),
    /// Standard output's reader left (`gncvt simulate ... | head -1`): nothing more to
    /// say, and not an error of this program (exit 0, as a pipeline expects).
    ReaderGone,
}

/// A request file's JSON, read as the service reads a body.
fn request_value(text: &str) -> Result<serde_json::Value, Failure> {
    gncvt::api::request::json_value(text, "the request").map_err(api_failure)
}

/// The request in that JSON as the service reads it: the published schema (so an explicit
/// `null` means "absent" exactly where a field is optional), then serde with paths.
fn request_from_value(value: &serde_json::Value) -> Result<SimulationRequest, Failure> {
    gncvt::api::request::simulation_request(value, "").map_err(api_failure)
}

fn api_failure(e: gncvt::api::ApiError) -> Failure {
    match e {
        gncvt::api::ApiError::Validation(v) => Failure::BadInput(v.to_string()),
        other => Failure::BadInput(other.body().error.message),
    }
}

impl From<ValidationError> for Failure {
    fn from(e: ValidationError) -> Self {
        Failure::BadInput(e.to_string())
    }
}

impl From<SimulationError> for Failure {
    fn from(e: SimulationError) -> Self {
        match e {
            SimulationError::Invalid(v) => v.into(),
            other => Failure::Other(other.to_string()),
        }
    }
}

pub(crate) fn read_source(path: &str) -> Result<String, Failure> {
    let mut text = String::new();
    let res = if path == "-" {
        std::io::stdin().read_to_string(&mut text).map(|_| ())
    } else {
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_string(&mut text))
            .map(|_| ())
    };
    res.map_err(|e| Failure::BadInput(format!("cannot read {path}: {e}")))?;
    Ok(text)
}

fn write_out(bytes: &[u8]) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|_| out.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => Failure::ReaderGone,
            _ => Failure::Other(e.to_string()),
        })
}

fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        None => serve(ServeArgs::default()),
        Some(Command::Serve(args)) => serve(args),
        Some(Command::Fit {
            input,
            model,
            format: FitFormat::Json,
        }) => {
            let model: gncvt::fit::ModelChoice = model.parse()?;
            // Bad input exits 2; a fit that fails on valid input, 1.
            let doc = gncvt::fit::fit_csv(&read_source(&input)?, model).map_err(|e| match e {
                gncvt::fit::FitError::Invalid(v) => Failure::from(v),
                other => Failure::Other(other.to_string()),
            })?;
            let mut text = serde_json::to_vec(&doc).map_err(|e| Failure::Other(e.to_string()))?;
            text.push(b'\n');
            write_out(&text)
        }
        Some(Command::BenchData { seed }) => {
            write_out(gncvt::fit::bench::dataset_csv(seed).as_bytes())
        }
        Some(Command::Simulate {
            scenario,
            request,
            driveline,
            format,
        }) => {
            // Whether the request itself names its driveline (an explicit "gn_cvt" too).
            let mut names_kind = false;
            let mut req = match (scenario, request) {
                (_, Some(path)) => {
                    let value = request_value(&read_source(&path)?)?;
                    names_kind = value
                        .pointer("/parameters/driveline/kind")
                        .is_some_and(|k| !k.is_null());
                    request_from_value(&value)?
                }
                (Some(name), None) => SimulationRequest::named(&name),
                (None, None) => SimulationRequest::default(),
            };
            if let Some(kind) = driveline {
                let kind = DrivelineKind::ALL
                    .into_iter()
                    .find(|k| k.name() == kind)
                    .unwrap_or_default();
                let given = req.parameters.driveline.kind;
                if names_kind && given != kind {
                    return Err(Failure::BadInput(format!(
                        "--driveline {} contradicts the request's parameters.driveline.kind = {}",
                        kind.name(),
                        given.name()
                    )));
                }
                req.parameters.driveline.kind = kind;
            }
            let result = gncvt::sim::simulate(&req)?;
            // Why: the driveline does not read it, or the scenario does not use it (no speed
            // trace, Low alone, no slip noise, a fuel-rate map): README, "Drivelines".
            for path in &result.diagnostics.parameters_without_effect {
                eprintln!(
                    "note: {path} has no effect on this {} run: its driveline does not read it or its scenario does not use it (diagnostics.parameters_without_effect)",
                    req.parameters.driveline.kind.name()
                );
            }
            match format {
                Format::Json => {
                    let mut text =
                        serde_json::to_vec(&result).map_err(|e| Failure::Other(e.to_string()))?;
                    text.push(b'\n');
                    write_out(&text)
                }
                Format::Csv => {
                    let mut buf = Vec::new();
                    result
                        .signals
                        .write_csv(&mut buf)
                        .map_err(|e| Failure::Other(e.to_string()))?;
                    write_out(&buf)
                }
            }
        }
        Some(Command::Compare {
            scenario,
            request,
            format,
        }) => {
            use gncvt::sim::compare::{DEFAULT_SCENARIO, comparison_request};
            let req = match (scenario, request) {
                (_, Some(path)) => {
                    let value = request_value(&read_source(&path)?)?;
                    comparison_request(&value, request_from_value(&value)?)?
                }
                (Some(name), None) => SimulationRequest::named(&name),
                (None, None) => SimulationRequest::named(DEFAULT_SCENARIO),
            };
            let c =
                gncvt::sim::compare::compare(&req, false, None, gncvt::sim::compare::Threads::Two)?;
            let text = match format {
                CompareFormat::Json => {
                    serde_json::to_string(&c).map_err(|e| Failure::Other(e.to_string()))? + "\n"
                }
                CompareFormat::Text => compare_table(&c),
            };
            write_out(text.as_bytes())
        }
        Some(Command::Health { addr, timeout_s }) => health(addr, timeout_s),
        Some(Command::Batch(args)) => batch_cli::run(args),
        Some(Command::Cycles) => {
            let mut text =
                String::from("name            points  duration_s  distance_km  max_km_h\n");
            for c in gncvt::cycles::shipped_infos() {
                text.push_str(&format!(
                    "{:<15} {:>6} {:>11} {:>12.3} {:>9.1}\n",
                    c.name,
                    c.points,
                    c.duration_s,
                    c.distance_m / 1e3,
                    c.speed_max_m_s * 3.6
                ));
            }
            write_out(text.as_bytes())
        }
        Some(Command::Defaults) => {
            let mut text = serde_json::to_vec_pretty(&gncvt::defaults_document())
                .map_err(|e| Failure::Other(e.to_string()))?;
            text.push(b'\n');
            write_out(&text)
        }
    }
}

/// A bare HTTP/1.1 GET of the health route over std's TCP stream.
fn health(mut addr: std::net::SocketAddr, timeout_s: f64) -> Result<(), Failure> {
    if !(timeout_s.is_finite() && timeout_s > 0.0) {
        return Err(Failure::BadInput("timeout_s must be positive".into()));
    }
    if addr.ip().is_unspecified() {
        addr.set_ip(match addr {
            std::net::SocketAddr::V4(_) => std::net::Ipv4Addr::LOCALHOST.into(),
            std::net::SocketAddr::V6(_) => std::net::Ipv6Addr::LOCALHOST.into(),
        });
    }
    let timeout = std::time::Duration::from_secs_f64(timeout_s);
    // A read or write past its timeout surfaces as `WouldBlock` ("Resource temporarily
    // unavailable", EAGAIN) on Unix: say what it means.
    let fail = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => Failure::Other(format!(
            "{addr}: no answer within {timeout_s} s (--timeout-s)"
        )),
        _ => Failure::Other(format!("{addr}: {e}")),
    };
    let mut stream = std::net::TcpStream::connect_timeout(&addr, timeout).map_err(fail)?;
    stream.set_read_timeout(Some(timeout)).map_err(fail)?;
    stream.set_write_timeout(Some(timeout)).map_err(fail)?;
    write!(
        stream,
        "GET /api/v1/health HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .map_err(fail)?;
    let mut reply = String::new();
    stream.read_to_string(&mut reply).map_err(fail)?;
    let status = reply.lines().next().unwrap_or("");
    if status.split_whitespace().nth(1) == Some("200") && reply.contains("\"ok\"") {
        println!("ok");
        Ok(())
    } else {
        Err(Failure::Other(format!("unhealthy: {status}")))
    }
}

/// A duration flag in seconds: finite and positive.
fn seconds(name: &str, value: f64) -> Result<std::time::Duration, Failure> {
    if value.is_finite() && value > 0.0 && value < 1e9 {
        Ok(std::time::Duration::from_secs_f64(value))
    } else {
        Err(Failure::BadInput(format!("{name} must be positive")))
    }
}

fn serve(args: ServeArgs) -> Result<(), Failure> {
    let request_timeout = seconds("request_timeout_s", args.request_timeout_s)?;
    let header_read_timeout = seconds("header_read_timeout_s", args.header_read_timeout_s)?;
    let idle_timeout = seconds("idle_timeout_s", args.idle_timeout_s)?;
    let write_timeout = seconds("write_timeout_s", args.write_timeout_s)?;
    let live_start_timeout = seconds("live_start_timeout_s", args.live_start_timeout_s)?;
    let shutdown_grace = seconds("shutdown_grace_s", args.shutdown_grace_s)?;
    let batch_expiry = seconds("batch_expiry_s", args.batch_expiry_s)?;
    if args.max_concurrent_requests == 0
        || args.max_live_runs == 0
        || args.max_connections == 0
        || args.batch_max_jobs == 0
    {
        return Err(Failure::BadInput(
            "max_concurrent_requests, max_live_runs, max_connections and batch_max_jobs must be at least 1".into(),
        ));
    }
    init_logging(args.log_format);
    let config = gncvt::api::Config {
        body_limit_bytes: args.body_limit_bytes,
        max_concurrent_requests: args.max_concurrent_requests,
        request_timeout,
        max_live_runs: args.max_live_runs,
        cors_origins: args.cors_origins,
        max_connections: args.max_connections,
        header_read_timeout,
        idle_timeout,
        write_timeout,
        live_start_timeout,
        shutdown_grace,
        compress_max_in_flight: args
            .compress_max_in_flight
            .unwrap_or_else(gncvt::api::cores),
        batch_threads: args.batch_threads.unwrap_or_else(gncvt::api::cores),
        batch_expiry,
        batch_max_jobs: args.batch_max_jobs,
        batch_max_bytes: args.batch_max_bytes,
    };
    let rt = tokio::runtime::Runtime::new().map_err(|e| Failure::Other(e.to_string()))?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind(args.addr)
            .await
            .map_err(|e| Failure::Other(format!("cannot listen on {}: {e}", args.addr)))?;
        let addr = listener
            .local_addr()
            .map_err(|e| Failure::Other(e.to_string()))?;
        println!("gncvt listening on http://{addr}");
        gncvt::api::serve_on(listener, config, gncvt::api::shutdown_signal())
            .await
            .map_err(|e| Failure::Other(e.to_string()))
    })
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) | Err(Failure::ReaderGone) => ExitCode::SUCCESS,
        Err(Failure::BadInput(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::Other(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}

/// The output of `gncvt compare --format text`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum CompareFormat {
    Text,
    Json,
}

/// The difference table as aligned text: figure, GN-CVT, TC-CVT, TC - GN.
fn compare_table(c: &gncvt::sim::compare::Comparison) -> String {
    let cell = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4}"));
    let mut out = format!(
        "{:<28} {:>16} {:>16} {:>16}\n",
        "figure", "gn_cvt", "tc_cvt", "tc_cvt - gn_cvt"
    );
    for d in &c.differences {
        out += &format!(
            "{:<28} {:>16} {:>16} {:>16}\n",
            d.figure,
            cell(d.gn_cvt),
            cell(d.tc_cvt),
            cell(d.difference)
        );
    }
    // A comparison shares one parameter set: each driveline's own parts are lost on the
    // other, which is said here rather than left to the reader.
    for (kind, diagnostics) in [
        (DrivelineKind::GnCvt, &c.gn_cvt.diagnostics),
        (DrivelineKind::TcCvt, &c.tc_cvt.diagnostics),
    ] {
        if !diagnostics.parameters_without_effect.is_empty() {
            out += &format!(
                "\n{} does not read: {}\n",
                kind.name(),
                diagnostics.parameters_without_effect.join(", ")
            );
        }
    }
    out
}
