//! The `gncvt` command line (CONTRACT.md): exit 0 on success, 2 on bad input (message on
//! stderr naming the field), 1 otherwise.

use std::io::{Read, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use gncvt::error::{SimulationError, ValidationError};
use gncvt::sim::{SimulationRequest, simulate};

#[derive(Parser)]
#[command(name = "gncvt", version, about = "Geared-neutral CVT simulator and traction-curve fitter")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Json,
    Csv,
}

#[derive(Subcommand)]
enum Command {
    /// Run one simulation and write the result document (JSON) or its signals (CSV).
    Simulate {
        /// A named scenario (paper_fig8, reverse_launch).
        #[arg(long, conflicts_with = "request")]
        scenario: Option<String>,
        /// A simulation request as JSON; `-` reads standard input.
        #[arg(long)]
        request: Option<String>,
        #[arg(long, value_enum, default_value = "json")]
        format: Format,
    },
    /// Print the default parameter set and the scenario list as JSON.
    Defaults,
}

enum Failure {
    BadInput(String),
    Other(String),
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

fn read_source(path: &str) -> Result<String, Failure> {
    let mut text = String::new();
    let res = if path == "-" {
        std::io::stdin().read_to_string(&mut text).map(|_| ())
    } else {
        std::fs::File::open(path).and_then(|mut f| f.read_to_string(&mut text)).map(|_| ())
    };
    res.map_err(|e| Failure::BadInput(format!("cannot read {path}: {e}")))?;
    Ok(text)
}

fn write_out(bytes: &[u8]) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    out.write_all(bytes).and_then(|_| out.flush()).map_err(|e| Failure::Other(e.to_string()))
}

fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        None => Err(Failure::Other("the service is not part of this build yet; use a subcommand".into())),
        Some(Command::Simulate { scenario, request, format }) => {
            let req = match (scenario, request) {
                (_, Some(path)) => SimulationRequest::from_json(&read_source(&path)?)?,
                (Some(name), None) => SimulationRequest::named(&name),
                (None, None) => SimulationRequest::default(),
            };
            let result = simulate(&req)?;
            match format {
                Format::Json => {
                    let mut text = serde_json::to_vec(&result).map_err(|e| Failure::Other(e.to_string()))?;
                    text.push(b'\n');
                    write_out(&text)
                }
                Format::Csv => {
                    let mut buf = Vec::new();
                    result.signals.write_csv(&mut buf).map_err(|e| Failure::Other(e.to_string()))?;
                    write_out(&buf)
                }
            }
        }
        Some(Command::Defaults) => {
            let mut text = serde_json::to_vec_pretty(&gncvt::defaults_document()).map_err(|e| Failure::Other(e.to_string()))?;
            text.push(b'\n');
            write_out(&text)
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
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
