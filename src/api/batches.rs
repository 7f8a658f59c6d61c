//! Batch jobs (CONTRACT.md "Additions"): `POST /api/v1/batches` validates the batch and
//! queues it (202 + `Location`); `GET /api/v1/batches/{id}` its state, progress and, when
//! done, the table (JSON columnar, or CSV); `GET .../events` a server-sent event stream of
//! its progress; `DELETE` cancels it (or drops a finished one).
//!
//! One worker thread runs the queued batches one at a time on a dedicated pool whose
//! threads run at a lower priority, so REST and live runs keep their latency while a batch
//! fills the cores. The store holds a bounded number of jobs and table bytes; finished jobs
//! expire.

use std::collections::HashMap;
use std::convert::Infallible;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use super::simulations::{compute, csv_error, json_error, negotiated_headers};
use super::{ApiError, AppState, Config, accept, body, request};
use crate::batch::{BatchPlan, BatchRequest, Table, run_rows, thread_pool};
use crate::error::SimulationError;

/// Where a job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum BatchState {
    Queued,
    Running,
    Done,
    Cancelled,
    Failed,
}

impl BatchState {
    /// The state as the API writes it (`running`).
    fn name(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Done => "done",
            Self::Cancelled => "cancelled",
            Self::Failed => "failed",
        }
    }

    fn finished(self) -> bool {
        matches!(self, Self::Done | Self::Cancelled | Self::Failed)
    }
}

/// A job's state and progress; with its table when done (JSON answers of `GET`).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct BatchStatus {
    pub id: String,
    pub state: BatchState,
    pub runs_total: usize,
    pub runs_done: usize,
    /// Rows with an error (when done).
    pub runs_failed: Option<usize>,
    /// Since the job started running (0 while queued).
    pub elapsed_s: f64,
    /// Estimated from the runs done so far (while running).
    pub remaining_s: Option<f64>,
    /// When a finished job is dropped.
    pub expires_in_s: Option<f64>,
    /// Why the job failed (never a run's own error: that is its row's).
    pub error: Option<String>,
    /// What the base sets, away from its defaults, that no run's driveline reads (e.g.
    /// `parameters.controller.slip_gain_n` when every run is a TC-CVT): the rows are the
    /// same without it.
    pub parameters_without_effect: Vec<String>,
    /// The whole table, when done and asked for with `GET`.
    #[schema(value_type = Option<crate::batch::TableDoc>)]
    pub table: Option<TableRef>,
}

/// A held table, serialized as its [`crate::batch::TableDoc`].
#[derive(Debug, Clone)]
pub struct TableRef(Arc<Table>);

impl Serialize for TableRef {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(s)
    }
}

struct Job {
    id: String,
    plan: BatchPlan,
    done: AtomicUsize,
    cancel: Arc<AtomicBool>,
    bytes: usize,
    inner: Mutex<JobInner>,
}

struct JobInner {
    state: BatchState,
    started: Option<Instant>,
    finished: Option<Instant>,
    table: Option<Arc<Table>>,
    error: Option<String>,
}

impl Job {
    fn inner(&self) -> MutexGuard<'_, JobInner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn finish(&self, state: BatchState, table: Option<Table>, error: Option<String>) {
        let mut i = self.inner();
        if i.state == BatchState::Cancelled {
            // Deleted while it ran: the worker's own end comes later and changes nothing.
            return;
        }
        i.state = state;
        i.finished = Some(Instant::now());
        i.table = table.map(Arc::new);
        i.error = error;
    }

    fn status(&self, expiry: Duration, with_table: bool) -> BatchStatus {
        let i = self.inner();
        let done = self.done.load(Ordering::Relaxed).min(self.plan.runs);
        let elapsed_s = match (i.started, i.finished) {
            (Some(s), Some(f)) => (f - s).as_secs_f64(),
            (Some(s), None) => s.elapsed().as_secs_f64(),
            _ => 0.0,
        };
        let remaining_s = (i.state == BatchState::Running && done > 0)
            .then(|| elapsed_s / done as f64 * (self.plan.runs - done) as f64);
        BatchStatus {
            id: self.id.clone(),
            state: i.state,
            runs_total: self.plan.runs,
            runs_done: done,
            runs_failed: i.table.as_ref().map(|t| t.failed()),
            elapsed_s,
            remaining_s,
            expires_in_s: i
                .finished
                .map(|f| expiry.saturating_sub(f.elapsed()).as_secs_f64()),
            error: i.error.clone(),
            parameters_without_effect: self.plan.parameters_without_effect.clone(),
            table: i.table.clone().filter(|_| with_table).map(TableRef),
        }
    }
}

/// The jobs of one server, their queue and the pool that runs them.
pub struct Batches {
    expiry: Duration,
    max_jobs: usize,
    max_bytes: usize,
    threads: usize,
    jobs: Mutex<HashMap<String, Arc<Job>>>,
    /// The worker is started with the first batch.
    queue: Mutex<Option<mpsc::Sender<Arc<Job>>>>,
}

impl Batches {
    /// A finished job is held this long by default (`--batch-expiry-s`).
    pub const EXPIRY_DEFAULT_S: u64 = 3600;
    /// Jobs held at once by default (`--batch-max-jobs`).
    pub const MAX_JOBS_DEFAULT: usize = 16;
    /// Table bytes held at once by default (`--batch-max-bytes`), about four full-size
    /// summary tables of [`BatchRequest::MAX_RUNS`] rows.
    pub const MAX_BYTES_DEFAULT: usize = 256 * 1024 * 1024;
    /// How often the event stream looks at a job.
    pub const EVENT_INTERVAL: Duration = Duration::from_millis(200);

    pub fn new(config: &Config) -> Self {
        Self {
            expiry: config.batch_expiry,
            max_jobs: config.batch_max_jobs,
            max_bytes: config.batch_max_bytes,
            threads: config.batch_threads,
            jobs: Mutex::new(HashMap::new()),
            queue: Mutex::new(None),
        }
    }

    /// The held jobs, without the expired ones.
    fn jobs(&self) -> MutexGuard<'_, HashMap<String, Arc<Job>>> {
        let mut jobs = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
        let expiry = self.expiry;
        jobs.retain(|_, j| j.inner().finished.is_none_or(|f| f.elapsed() < expiry));
        jobs
    }

    fn get(&self, id: &str) -> Result<Arc<Job>, ApiError> {
        self.jobs()
            .get(id)
            .cloned()
            .ok_or_else(|| ApiError::BatchNotFound(id.to_string()))
    }

    fn submit(&self, plan: BatchPlan) -> Result<Arc<Job>, ApiError> {
        let bytes = plan.table_bytes();
        let mut jobs = self.jobs();
        if jobs.len() >= self.max_jobs {
            return Err(ApiError::BatchCapacity(format!(
                "the server holds {} batch jobs, its limit; retry when one expires or DELETE a finished one",
                self.max_jobs
            )));
        }
        let held: usize = jobs.values().map(|j| j.bytes).sum();
        if held.saturating_add(bytes) > self.max_bytes {
            return Err(ApiError::BatchCapacity(format!(
                "this table needs about {bytes} bytes and the held jobs {held}; the server holds at most {} (fewer runs or outputs, or retry later)",
                self.max_bytes
            )));
        }
        let id = loop {
            let id = format!("{:016x}", rand::random::<u64>());
            if !jobs.contains_key(&id) {
                break id;
            }
        };
        let job = Arc::new(Job {
            id: id.clone(),
            plan,
            done: AtomicUsize::new(0),
            cancel: Arc::new(AtomicBool::new(false)),
            bytes,
            inner: Mutex::new(JobInner {
                state: BatchState::Queued,
                started: None,
                finished: None,
                table: None,
                error: None,
            }),
        });
        jobs.insert(id, job.clone());
        drop(jobs);
        let mut queue = self.queue.lock().unwrap_or_else(|p| p.into_inner());
        let tx = queue.get_or_insert_with(|| self.start_worker());
        if tx.send(job.clone()).is_err() {
            job.finish(
                BatchState::Failed,
                None,
                Some("the batch worker is gone".into()),
            );
        }
        Ok(job)
    }

    fn start_worker(&self) -> mpsc::Sender<Arc<Job>> {
        let (tx, rx) = mpsc::channel::<Arc<Job>>();
        let threads = self.threads;
        let spawned = std::thread::Builder::new()
            .name("gncvt-batches".into())
            .spawn(move || {
                let pool = match thread_pool(threads, true) {
                    Ok(p) => p,
                    Err(e) => {
                        for job in rx {
                            job.finish(
                                BatchState::Failed,
                                None,
                                Some(format!("no thread pool: {e}")),
                            );
                        }
                        return;
                    }
                };
                for job in rx {
                    run_job(&job, &pool);
                }
            });
        if let Err(e) = spawned {
            tracing::error!(error = %e, "the batch worker did not start");
        }
        tx
    }

    /// Drops a job, cancelling it first if it is queued or running (its runs stop within an
    /// integration step; the worker then takes the next job).
    fn delete(&self, id: &str) -> Result<BatchStatus, ApiError> {
        let job = self
            .jobs()
            .remove(id)
            .ok_or_else(|| ApiError::BatchNotFound(id.to_string()))?;
        job.cancel.store(true, Ordering::Relaxed);
        if !job.inner().state.finished() {
            job.finish(BatchState::Cancelled, None, None);
        }
        Ok(job.status(self.expiry, false))
    }
}

impl Drop for Batches {
    /// A stopped server stops its batches.
    fn drop(&mut self) {
        let jobs = self.jobs.get_mut().unwrap_or_else(|p| p.into_inner());
        for job in jobs.values() {
            job.cancel.store(true, Ordering::Relaxed);
        }
    }
}

fn run_job(job: &Job, pool: &rayon::ThreadPool) {
    {
        let mut i = job.inner();
        if i.state != BatchState::Queued {
            return;
        }
        i.state = BatchState::Running;
        i.started = Some(Instant::now());
    }
    let plan = &job.plan;
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut table = Table::new(plan, None);
        let out = run_rows(plan, 0..plan.runs, pool, &job.cancel, &job.done, |row| {
            table.push(plan, row);
            Ok::<(), Infallible>(())
        });
        out.map(|_| table)
    }));
    match run {
        Ok(Ok(table)) => job.finish(BatchState::Done, Some(table), None),
        Ok(Err(SimulationError::Cancelled)) => job.finish(BatchState::Cancelled, None, None),
        Ok(Err(e)) => job.finish(BatchState::Failed, None, Some(e.to_string())),
        Err(_) => {
            tracing::error!(id = %job.id, "a batch panicked");
            job.finish(BatchState::Failed, None, Some("internal error".into()));
        }
    }
}

fn location(id: &str) -> String {
    format!("/api/v1/batches/{id}")
}

/// Queue a batch of runs.
#[utoipa::path(post, path = "/api/v1/batches", tag = "batch", operation_id = "create_batch",
    request_body(content = BatchRequest, content_type = "application/json",
        example = json!({"base": {"scenario": "paper_fig8"}, "vary": {"parameters.controller.slip_setpoint": {"linspace": [0.01, 0.04, 4]},
            "parameters.vehicle.mass_kg": [1500, 1800]}, "combine": "grid", "outputs": ["time_0_50_kmh_s", "energy_loss_slip_j"]})),
    responses(
        (status = 202, description = "Queued; poll `Location` (or its `/events` stream)", body = BatchStatus,
            headers(("Location" = String, description = "`/api/v1/batches/{id}`"))),
        (status = 400, description = "The body is not valid JSON", body = super::error::ErrorBody),
        (status = 406, description = "JSON is not acceptable", body = super::error::ErrorBody),
        (status = 413, description = "The body exceeds the size limit", body = super::error::ErrorBody),
        (status = 415, description = "The body is not application/json", body = super::error::ErrorBody),
        (status = 422, description = "A field is invalid: an unknown path (`vary.<path>`), a value its schema rejects (`vary.<path>[i]`), too many runs or too much simulated time (`vary`)",
            body = super::error::ErrorBody),
        (status = 429, description = "The server holds as many batch jobs or table bytes as it may (`batch_capacity`); retry when one expires or is deleted",
            body = super::error::ErrorBody),
    ))]
pub async fn post(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    accept::negotiate(&headers, &["application/json"])?;
    let body = body?;
    let text = request::json_text(&headers, &body)?.to_string();
    let value = request::json_value(&text, "the body")?;
    let plan = compute(&state, move |_| {
        BatchRequest::from_value(&value, &text).and_then(|r| r.plan())
    })
    .await??;
    let job = state.batches.submit(plan)?;
    let status = job.status(state.batches.expiry, false);
    let mut h = negotiated_headers("application/json", None);
    if let Ok(v) = HeaderValue::from_str(&location(&job.id)) {
        h.insert(header::LOCATION, v);
    }
    Ok((StatusCode::ACCEPTED, h, axum::Json(status)).into_response())
}

/// A batch's state and progress; when done, its table.
#[utoipa::path(get, path = "/api/v1/batches/{id}", tag = "batch", operation_id = "get_batch",
    params(("id" = String, Path, description = "From the `Location` of `POST /api/v1/batches`")),
    responses(
        (status = 200, description = "The status (with `table` when done); with `Accept: text/csv` the table as CSV (`run,<paths>,<figures>,error_code,error_field,error_message`)",
            content((BatchStatus = "application/json"), (String = "text/csv")),
            headers(("Vary" = String, description = "`Accept`: the answer's type follows it"))),
        (status = 404, description = "No such batch (or it expired)", body = super::error::ErrorBody),
        (status = 406, description = "Neither JSON nor CSV is acceptable", body = super::error::ErrorBody),
        (status = 409, description = "CSV asked for before the batch is done", body = super::error::ErrorBody),
    ))]
pub async fn get(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let format = accept::negotiate(&headers, &["application/json", "text/csv"])?;
    let job = state.batches.get(&id)?;
    let status = job.status(state.batches.expiry, true);
    if format == "text/csv" {
        let Some(TableRef(table)) = status.table else {
            return Err(ApiError::BatchNotDone(format!(
                "batch {id} is {}; its table comes when it is done",
                status.state.name()
            )));
        };
        let body = body::stream(move |w| table.write_csv(w).map_err(csv_error));
        let name = format!("gncvt-batch-{id}.csv");
        return Ok((
            negotiated_headers("text/csv; charset=utf-8", Some(&name)),
            body,
        )
            .into_response());
    }
    let body = body::stream(move |w| serde_json::to_writer(w, &status).map_err(json_error));
    Ok((negotiated_headers("application/json", None), body).into_response())
}

/// Drop a batch, cancelling it if it is queued or running.
#[utoipa::path(delete, path = "/api/v1/batches/{id}", tag = "batch", operation_id = "delete_batch",
    params(("id" = String, Path, description = "From the `Location` of `POST /api/v1/batches`")),
    responses(
        (status = 200, description = "The job is dropped (later requests for it get 404); its last status, `cancelled` if it was queued or running (its runs stop within an integration step)",
            body = BatchStatus),
        (status = 404, description = "No such batch (or it expired)", body = super::error::ErrorBody),
        (status = 406, description = "JSON is not acceptable (the job is left as it is)", body = super::error::ErrorBody),
    ))]
pub async fn delete(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    // Before the job is touched: an answer the client cannot take must not drop it.
    accept::negotiate(&headers, &["application/json"])?;
    Ok(axum::Json(state.batches.delete(&id)?).into_response())
}

/// A batch's progress as server-sent events.
#[utoipa::path(get, path = "/api/v1/batches/{id}/events", tag = "batch", operation_id = "batch_events",
    params(("id" = String, Path, description = "From the `Location` of `POST /api/v1/batches`")),
    responses(
        (status = 200, description = "`text/event-stream`: an `event: progress` frame whose `data` is a `BatchStatus` (without `table`) when the progress changes (at most every 200 ms), and a last `event: end` frame with the final status once the job is done, cancelled or failed; then the stream ends. Comment lines keep the connection alive.",
            content_type = "text/event-stream", body = String),
        (status = 404, description = "No such batch (or it expired)", body = super::error::ErrorBody),
        (status = 406, description = "`text/event-stream` is not acceptable", body = super::error::ErrorBody),
    ))]
pub async fn events(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    accept::negotiate(&headers, &["text/event-stream"])?;
    let job = state.batches.get(&id)?;
    let expiry = state.batches.expiry;
    let start = (job, None::<(BatchState, usize)>, false, true);
    let frames = futures_util::stream::unfold(start, move |(job, last, ended, first)| async move {
        if ended {
            return None;
        }
        if !first {
            tokio::time::sleep(Batches::EVENT_INTERVAL).await;
        }
        loop {
            let status = job.status(expiry, false);
            let now = (status.state, status.runs_done);
            let finished = status.state.finished();
            if finished || last != Some(now) {
                let name = if finished { "end" } else { "progress" };
                let event = Event::default()
                    .event(name)
                    .json_data(&status)
                    .unwrap_or_else(|_| Event::default().event(name));
                return Some((
                    Ok::<_, Infallible>(event),
                    (job, Some(now), finished, false),
                ));
            }
            tokio::time::sleep(Batches::EVENT_INTERVAL).await;
        }
    });
    Ok(Sse::new(frames)
        .keep_alive(KeepAlive::default())
        .into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_states_name_is_the_one_serde_writes() {
        use BatchState::*;
        for s in [Queued, Running, Done, Cancelled, Failed] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.name(), "{s:?}");
        }
    }
}
