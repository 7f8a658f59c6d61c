//! `gncvt batch` (a batch or one shard of it, as a table on stdout) and `gncvt batch merge`.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use clap::{Args, Subcommand};

use gncvt::batch::{BatchRequest, Shard, Table, csv_header, run_rows, thread_pool, write_csv_row};
use gncvt::error::SimulationError;

use crate::{Failure, Format, read_source};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BatchArgs {
    #[command(subcommand)]
    command: Option<BatchCommand>,
    /// A batch request as JSON (`base`, `vary`, `combine`, `outputs`); `-` reads stdin.
    #[arg(long, required = true)]
    request: Option<String>,
    /// Run only shard I of N: the runs whose index mod N is I (e.g. a Kubernetes Indexed
    /// Job's `$JOB_COMPLETION_INDEX/N`); `gncvt batch merge` joins the shards' tables.
    #[arg(long, default_value = "0/1", value_parser = Shard::parse)]
    shard: Shard,
    /// Threads of the pool (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    #[arg(long, value_enum, default_value = "json")]
    format: Format,
    /// Write the table to this file (written whole or not at all) instead of stdout.
    #[arg(long)]
    output: Option<PathBuf>,
}

#[derive(Subcommand)]
enum BatchCommand {
    /// Merge shard tables (all JSON, or all CSV) into the whole table in run order.
    Merge {
        #[arg(required = true, num_args = 1..)]
        files: Vec<String>,
        /// Default: the inputs' format (JSON tables may be written as CSV).
        #[arg(long, value_enum)]
        format: Option<Format>,
        /// Write the table to this file (written whole or not at all) instead of stdout.
        #[arg(long)]
        output: Option<PathBuf>,
    },
}

/// Stdout, or a file that appears under its name only once it is complete (a shard that
/// dies half-way leaves no table for the merge to take).
enum Sink {
    Stdout(std::io::BufWriter<std::io::StdoutLock<'static>>),
    File {
        w: std::io::BufWriter<std::fs::File>,
        partial: PathBuf,
        path: PathBuf,
    },
}

impl Sink {
    fn open(path: Option<PathBuf>) -> Result<Sink, Failure> {
        let Some(path) = path else {
            return Ok(Sink::Stdout(std::io::BufWriter::with_capacity(
                1 << 16,
                std::io::stdout().lock(),
            )));
        };
        let mut partial = path.clone().into_os_string();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let f = std::fs::File::create(&partial)
            .map_err(|e| Failure::BadInput(format!("cannot write {}: {e}", partial.display())))?;
        Ok(Sink::File {
            w: std::io::BufWriter::with_capacity(1 << 16, f),
            partial,
            path,
        })
    }

    /// Flushes and, for a file, gives it its name.
    fn finish(self) -> Result<(), Failure> {
        let other = |e: std::io::Error| Failure::Other(e.to_string());
        match self {
            Sink::Stdout(mut w) => w.flush().map_err(other),
            Sink::File { w, partial, path } => {
                let f = w.into_inner().map_err(|e| other(e.into_error()))?;
                f.sync_all().map_err(other)?;
                std::fs::rename(&partial, &path).map_err(other)
            }
        }
    }
}

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Sink::Stdout(w) => w.write(buf),
            Sink::File { w, .. } => w.write(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sink::Stdout(w) => w.flush(),
            Sink::File { w, .. } => w.flush(),
        }
    }
}

/// At most this many threads.
const MAX_THREADS: usize = 1024;

pub fn run(args: BatchArgs) -> Result<(), Failure> {
    if let Some(BatchCommand::Merge {
        files,
        format,
        output,
    }) = args.command
    {
        return merge(&files, format, output);
    }
    let path = args.request.unwrap_or_default();
    let plan = BatchRequest::from_json(&read_source(&path)?)?.plan()?;
    for p in &plan.parameters_without_effect {
        eprintln!(
            "note: {p} (in base) has no effect on any run of this batch: their drivelines do not read it or their scenarios do not use it"
        );
    }
    if args.threads > MAX_THREADS {
        return Err(Failure::BadInput(format!(
            "threads must be at most {MAX_THREADS}"
        )));
    }
    let pool = thread_pool(args.threads, false).map_err(|e| Failure::Other(e.to_string()))?;
    let shard = args.shard;
    let runs = shard.runs(plan.runs);
    let bar = progress_bar(shard.len(plan.runs) as u64);
    let (cancel, done) = (Arc::new(AtomicBool::new(false)), AtomicUsize::new(0));
    let mut out = Sink::open(args.output)?;
    let other = |e: &dyn std::fmt::Display| Failure::Other(e.to_string());
    let tick = |done: &AtomicUsize| {
        if let Some(b) = &bar {
            b.set_position(done.load(Ordering::Relaxed) as u64);
        }
    };
    let result = match args.format {
        Format::Csv => {
            let mut w = csv::Writer::from_writer(&mut out);
            w.write_record(csv_header(
                &plan.paths().map(String::from).collect::<Vec<_>>(),
                &plan.outputs,
            ))
            .map_err(|e| other(&e))?;
            run_rows(&plan, runs, &pool, &cancel, &done, |row| {
                tick(&done);
                let (figures, error) = match &row.figures {
                    Ok(f) => (f.clone(), None),
                    Err(e) => (vec![None; plan.outputs.len()], Some(e)),
                };
                write_csv_row(&mut w, row.run, &plan.values_of(row.run), &figures, error)
            })
            .map_err(fail)?
            .map_err(|e| other(&e))?;
            w.flush().map_err(|e| other(&e))
        }
        Format::Json => {
            let mut table = Table::new(&plan, (shard.count > 1).then_some(shard));
            run_rows(&plan, runs, &pool, &cancel, &done, |row| {
                tick(&done);
                table.push(&plan, row);
                Ok::<(), std::convert::Infallible>(())
            })
            .map_err(fail)?
            .map_err(|e| other(&e))?;
            serde_json::to_writer(&mut out, &table)
                .map_err(|e| other(&e))
                .and_then(|_| out.write_all(b"\n").map_err(|e| other(&e)))
        }
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    result?;
    out.finish()
}

fn fail(e: SimulationError) -> Failure {
    Failure::Other(e.to_string())
}

/// A bar on stderr when it is a terminal; nothing in a pipe or a log.
fn progress_bar(len: u64) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(len);
    let style = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} runs  {elapsed_precise} elapsed, ~{eta} left",
    );
    if let Ok(style) = style {
        bar.set_style(style);
    }
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    Some(bar)
}

fn merge(files: &[String], format: Option<Format>, output: Option<PathBuf>) -> Result<(), Failure> {
    let inputs = files
        .iter()
        .map(|f| Ok((f.clone(), read_source(f)?)))
        .collect::<Result<Vec<_>, Failure>>()?;
    let mut out = Sink::open(output)?;
    let csv = format.map(|f| matches!(f, Format::Csv));
    gncvt::batch::merge(&inputs, csv, &mut out).map_err(|e| match e {
        gncvt::batch::MergeError::Io(e) => Failure::Other(e.to_string()),
        other => Failure::BadInput(other.to_string()),
    })?;
    out.finish()
}
