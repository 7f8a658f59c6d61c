//! The runs of a batch on a bounded thread pool, in chunks whose rows come back in run
//! order: the table is the same whatever the thread count, and rows can be written as they
//! come (a CSV of 100 000 rows holds one chunk, never every run).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::BatchPlan;
use crate::error::SimulationError;
use crate::sim::integrate::Simulation;

/// Why one run has no figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RowError {
    /// `validation_failed` (the model rejects this combination), `simulation_failed` (the
    /// integrator), `cancelled`.
    pub code: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    pub message: String,
}

impl From<SimulationError> for RowError {
    fn from(e: SimulationError) -> Self {
        match e {
            SimulationError::Invalid(v) => RowError {
                code: "validation_failed".into(),
                field: Some(v.field.clone()),
                message: v.message,
            },
            SimulationError::Numerical { .. } => RowError {
                code: "simulation_failed".into(),
                field: None,
                message: e.to_string(),
            },
            SimulationError::Cancelled => RowError {
                code: "cancelled".into(),
                field: None,
                message: e.to_string(),
            },
        }
    }
}

/// One run's row: its index and its figures (in the plan's `outputs` order) or its error.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub run: usize,
    pub figures: Result<Vec<Option<f64>>, RowError>,
}

impl Row {
    /// Whether the batch's cancel stopped this run (or it never started).
    pub fn cancelled(&self) -> bool {
        matches!(&self.figures, Err(e) if e.code == "cancelled")
    }
}

/// A pool for batch runs with `threads` threads (0: one per core). In the `background`
/// (the server's pool) its threads run at a lower priority on Linux (nice 10), so the
/// service's own requests and live runs go first while a batch fills the cores; the
/// command line's pool runs at the priority it was started with.
pub fn thread_pool(
    threads: usize,
    background: bool,
) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("gncvt-batch-{i}"))
        .start_handler(move |_| {
            if background {
                lower_priority();
            }
        })
        .build()
}

#[cfg(target_os = "linux")]
fn lower_priority() {
    // SAFETY: plain system calls on the calling thread; a failure only leaves the priority.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, 10);
    }
}

#[cfg(not(target_os = "linux"))]
fn lower_priority() {}

/// Runs `runs` (ascending run indices) of `plan` on `pool` and hands each row to `sink` in
/// that order; `done` counts finished runs. A raised `cancel` stops the runs in flight
/// within an integration step and the rest before they start; then `Err(Cancelled)`.
pub fn run_rows<E>(
    plan: &BatchPlan,
    runs: impl Iterator<Item = usize>,
    pool: &rayon::ThreadPool,
    cancel: &Arc<AtomicBool>,
    done: &AtomicUsize,
    mut sink: impl FnMut(Row) -> Result<(), E>,
) -> Result<Result<(), E>, SimulationError> {
    // Enough runs per chunk that the threads rarely wait at its end, few enough that the
    // rows waiting to be written stay small.
    let chunk = 64 * pool.current_num_threads().max(1);
    let mut runs = runs.peekable();
    while runs.peek().is_some() {
        let batch: Vec<usize> = runs.by_ref().take(chunk).collect();
        let rows: Vec<Row> = pool.install(|| {
            batch
                .par_iter()
                .map(|&r| {
                    let row = run_one(plan, r, cancel);
                    // A run the cancel stopped (or never started) is not done: counted, a
                    // batch deleted at 28 of 60 runs ended its event stream at 60 of 60.
                    if !row.cancelled() {
                        done.fetch_add(1, Ordering::Relaxed);
                    }
                    row
                })
                .collect()
        });
        if cancel.load(Ordering::Relaxed) {
            return Err(SimulationError::Cancelled);
        }
        for row in rows {
            if let Err(e) = sink(row) {
                return Ok(Err(e));
            }
        }
    }
    Ok(Ok(()))
}

/// One run: its request, the run to its end, the chosen figures of its summary.
pub fn run_one(plan: &BatchPlan, run: usize, cancel: &Arc<AtomicBool>) -> Row {
    let figures = (|| {
        if cancel.load(Ordering::Relaxed) {
            return Err(SimulationError::Cancelled);
        }
        let req = plan.request(run)?;
        let mut sim: Simulation = req.start()?;
        sim.set_cancel_flag(cancel.clone());
        sim.advance_to(f64::INFINITY)?;
        let summary = serde_json::to_value(crate::sim::report::summarize(&sim)).map_err(|e| {
            SimulationError::Numerical {
                time_s: sim.time_s(),
                reason: e.to_string(),
            }
        })?;
        Ok(plan
            .outputs
            .iter()
            .map(|name| summary.get(name).and_then(serde_json::Value::as_f64))
            .collect())
    })()
    .map_err(RowError::from);
    Row { run, figures }
}
