//! `GET /api/v1/simulations/live`: a run streamed over a WebSocket (CONTRACT.md).
//!
//! The run steps on a blocking thread and hands frames to the socket through a bounded
//! channel, so a slow or silent client stalls only its own run; the socket task forwards
//! commands and cancels the run when the socket closes or the server shuts down.

use std::sync::atomic::Ordering;
use std::sync::mpsc as std_mpsc;
use std::time::Duration;

use axum::Extension;
use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use tokio::sync::{OwnedSemaphorePermit, mpsc};

use super::error::ErrorBody;
use super::server::{BusyGuard, ConnActivity};
use super::{ApiError, AppState, request};
use crate::error::ValidationError;
use crate::scenario::SetpointValues;
use crate::sim::SimulationRequest;
use crate::sim::live::{LiveCommand, LiveEvent, LiveRun, LiveSink};

/// Frames buffered between the run and the socket.
const FRAME_BUFFER: usize = 4;

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum ClientMessage {
    Start {
        request: serde_json::Value,
        #[serde(default)]
        pace: Option<f64>,
    },
    Set(SetpointValues),
    Pause,
    Resume,
    Stop,
}

/// A server message: a run's event as it serializes, or an error in the error body.
fn message(event: LiveEvent) -> Message {
    match event {
        LiveEvent::Rejected(e) => error_message(e.into()),
        LiveEvent::Failed(e) => error_message(e.into()),
        event => text(&event),
    }
}

/// The `error` message, whose `error` is the body every route answers errors with.
fn error_message(e: ApiError) -> Message {
    let ErrorBody { error } = e.body();
    text(&serde_json::json!({"type": "error", "error": error}))
}

fn text(msg: &impl Serialize) -> Message {
    Message::Text(serde_json::to_string(msg).unwrap_or_default().into())
}

/// The run's events into the socket task's bounded channel (blocking while it is full).
struct ChannelSink(mpsc::Sender<LiveEvent>);

impl LiveSink for ChannelSink {
    fn send(&mut self, event: LiveEvent) -> bool {
        self.0.blocking_send(event).is_ok()
    }
}

/// The handshake; a plain HTTP request gets 426 in the error body of every route.
pub async fn upgrade(
    State(state): State<AppState>,
    activity: Option<Extension<ConnActivity>>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let ws = ws.map_err(|r| ApiError::UpgradeRequired(r.body_text()))?;
    // The socket keeps its connection busy (no idle timeout) for as long as it is open.
    let busy = activity.map(|Extension(ConnActivity(a))| BusyGuard::new(&a));
    // Counted from the handshake (here, before the answer goes out), so sockets that never
    // start count against the cap too, in the order their handshakes came.
    let slot = state.live_runs.clone().try_acquire_owned().ok();
    Ok(ws.on_upgrade(move |socket| async move {
        let _busy = busy;
        session(socket, state, slot).await;
    }))
}

/// Close codes (RFC 6455 §7.4.1).
const NORMAL: u16 = 1000;
const GOING_AWAY: u16 = 1001;
const POLICY: u16 = 1008;
const TRY_AGAIN_LATER: u16 = 1013;
/// How long the server waits for the client's Close after sending its own.
const CLOSE_WAIT: Duration = Duration::from_secs(5);

/// How the wait for `start` ended.
enum Start {
    // Boxed: the set-up run dwarfs the other answers.
    Run(Box<LiveRun>),
    /// Close the socket with this code and reason.
    Close(u16, &'static str),
    /// The client is gone.
    Gone,
}

/// Reads messages until a valid `start` (answering bad ones with an error message), the
/// start timeout, the server's shutdown, or the client leaving.
async fn await_start(
    socket: &mut WebSocket,
    state: &AppState,
    shutdown: &mut tokio::sync::watch::Receiver<bool>,
) -> Start {
    let start_by = tokio::time::Instant::now() + state.config.live_start_timeout;
    loop {
        let msg = tokio::select! {
            m = tokio::time::timeout_at(start_by, socket.recv()) => m,
            _ = stopped(shutdown) => return Start::Close(GOING_AWAY, "the server is shutting down"),
        };
        let msg = match msg {
            Ok(Some(Ok(msg))) => msg,
            Ok(_) => return Start::Gone,
            Err(_) => {
                let e = ValidationError::new(
                    "type",
                    format!(
                        "no `start` within {} s of the handshake",
                        state.config.live_start_timeout.as_secs_f64()
                    ),
                );
                send(socket, error_message(e.into())).await;
                return Start::Close(POLICY, "no start");
            }
        };
        let started = match parse(&msg) {
            Some(Ok(ClientMessage::Start { request, pace })) => begin(&request, pace),
            Some(Ok(_)) => {
                Err(ValidationError::new("type", "the first message must be `start`").into())
            }
            Some(Err(e)) => Err(e),
            None => continue,
        };
        match started {
            Ok(v) => return Start::Run(Box::new(v)),
            Err(e) => send(socket, error_message(e)).await,
        }
    }
}

async fn session(mut socket: WebSocket, state: AppState, slot: Option<OwnedSemaphorePermit>) {
    // A socket over the cap is refused as soon as it is open: it was counted at its
    // handshake, and waiting for its first message left a client that waits for the server
    // (or sends nothing) upgraded and unanswered until the start timeout.
    let Some(slot) = slot else {
        let e = ApiError::TooManyLiveRuns {
            max: state.config.max_live_runs,
        };
        send(&mut socket, error_message(e)).await;
        close(socket, TRY_AGAIN_LATER, "too many live runs").await;
        return;
    };
    let mut shutdown = state.shutdown.clone();
    let run = match await_start(&mut socket, &state, &mut shutdown).await {
        Start::Run(run) => *run,
        Start::Close(code, reason) => {
            drop(slot);
            close(socket, code, reason).await;
            return;
        }
        Start::Gone => return,
    };

    let cancelled = run.cancel_flag();
    let (frames_tx, mut frames_rx) = mpsc::channel::<LiveEvent>(FRAME_BUFFER);
    let (cmd_tx, cmd_rx) = std_mpsc::sync_channel::<LiveCommand>(64);
    let worker = tokio::task::spawn_blocking(move || {
        run.drive(&cmd_rx, &mut ChannelSink(frames_tx));
    });

    // How the socket ends: closed by the client, the run over, or the server going away.
    let mut ending = None;
    loop {
        tokio::select! {
            out = frames_rx.recv() => match out {
                Some(m) => {
                    if socket.send(message(m)).await.is_err() { break; }
                }
                None => { ending = Some((NORMAL, "done")); break; }
            },
            incoming = socket.recv() => match incoming {
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(msg)) => {
                    let cmd = match parse(&msg) {
                        None => continue,
                        Some(Ok(ClientMessage::Set(v))) => LiveCommand::Set(v),
                        Some(Ok(ClientMessage::Pause)) => LiveCommand::Pause,
                        Some(Ok(ClientMessage::Resume)) => LiveCommand::Resume,
                        Some(Ok(ClientMessage::Stop)) => LiveCommand::Stop,
                        Some(Ok(ClientMessage::Start { .. })) => {
                            let e = ValidationError::new("type", "a run is already going on this socket");
                            send(&mut socket, error_message(e.into())).await;
                            continue;
                        }
                        Some(Err(e)) => { send(&mut socket, error_message(e)).await; continue; }
                    };
                    match cmd_tx.try_send(cmd) {
                        Ok(()) => {}
                        // The run has ended: its last frames and `done` are on their way.
                        Err(std_mpsc::TrySendError::Disconnected(_)) => {}
                        Err(std_mpsc::TrySendError::Full(_)) => {
                            send(&mut socket, error_message(ApiError::Overloaded)).await;
                        }
                    }
                }
            },
            _ = stopped(&mut shutdown) => {
                ending = Some((GOING_AWAY, "the server is shutting down"));
                break;
            }
        }
    }
    cancelled.store(true, Ordering::Relaxed);
    drop(frames_rx);
    let _ = worker.await;
    drop(slot);
    if let Some((code, reason)) = ending {
        close(socket, code, reason).await;
    }
}

/// The closing handshake: our Close, then the client's messages read (and ignored) until
/// its Close, so nothing it sent late makes the kernel reset the connection before it has
/// read everything.
async fn close(mut socket: WebSocket, code: u16, reason: &'static str) {
    let frame = CloseFrame {
        code,
        reason: reason.into(),
    };
    if socket.send(Message::Close(Some(frame))).await.is_err() {
        return;
    }
    let _ = tokio::time::timeout(CLOSE_WAIT, async {
        while let Some(Ok(msg)) = socket.recv().await {
            if matches!(msg, Message::Close(_)) {
                break;
            }
        }
    })
    .await;
}

async fn stopped(flag: &mut tokio::sync::watch::Receiver<bool>) {
    let _ = flag.wait_for(|s| *s).await.map(|_| ());
}

/// Each client message's component schema (`LiveClientMessage`'s variants), by its `type`.
const MESSAGE_SCHEMAS: [(&str, &str); 5] = [
    ("start", "LiveStart"),
    ("set", "LiveSet"),
    ("pause", "LivePause"),
    ("resume", "LiveResume"),
    ("stop", "LiveStop"),
];

/// A client message through the one request-parsing path; `None` for frames that carry
/// no text (pings, pongs). A message of a known `type` is read against its own variant's
/// schema, so each field is named as it is in the message (`pace`, a missing `request`, an
/// unknown `bogus`, a `set`'s `torq`): through the internally tagged enum every error was
/// the message's `type`. Only a message without a known `type` fails at `type`.
fn parse(msg: &Message) -> Option<Result<ClientMessage, ApiError>> {
    let text = match msg {
        Message::Text(t) => t.as_str(),
        Message::Binary(b) => std::str::from_utf8(b).ok()?,
        _ => return None,
    };
    Some(request::json_value(text, "the message").and_then(|v| {
        let tag = v.get("type").and_then(serde_json::Value::as_str);
        let Some(&(_, schema)) = MESSAGE_SCHEMAS.iter().find(|(t, _)| Some(*t) == tag) else {
            return crate::error::deserialize_named(&v)
                .map_err(|e| ApiError::Validation(ValidationError::new("type", e.message)));
        };
        let message: ClientMessage = request::from_value(&v, schema, "")?;
        if matches!(&message, ClientMessage::Set(values) if *values == SetpointValues::default()) {
            // As a scenario step that changes no setpoint is.
            return Err(ValidationError::new("type", "a set message changes no setpoint").into());
        }
        Ok(message)
    }))
}

/// Validates a start message's request (fields named from `request`) and sets up the run.
fn begin(value: &serde_json::Value, pace: Option<f64>) -> Result<LiveRun, ApiError> {
    let req: SimulationRequest = request::simulation_request(value, "request")?;
    LiveRun::new(&req, pace).map_err(|e| {
        let e = if e.field == "pace" {
            e
        } else {
            e.under("request")
        };
        ApiError::Validation(e)
    })
}

async fn send(socket: &mut WebSocket, msg: Message) {
    let _ = socket.send(msg).await;
}
