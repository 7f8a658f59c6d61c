//! `GET /api/v1/simulations/live`: a run streamed over a WebSocket (CONTRACT.md).
//!
//! The run steps on a blocking thread and hands frames to the socket through a bounded
//! channel, so a slow or silent client stalls only its own run; the socket task forwards
//! commands and cancels the run when the socket closes or the server shuts down.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc as std_mpsc;
use std::time::{Duration, Instant};

use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use tokio::sync::mpsc;

use super::error::ErrorBody;
use super::{ApiError, AppState};
use crate::error::ValidationError;
use crate::scenario::{BrakeValue, Channel, CustomScenario, MAX_SCENARIO_STEPS, SetpointStep};
use crate::sim::integrate::samples_through;
use crate::sim::run::{Diagnostics, Summary, finish};
use crate::sim::signals::Signals;
use crate::sim::{Simulation, SimulationRequest};

/// Simulated time per frame when the client sets the pace by reading.
const FRAME_SPAN_S: f64 = 0.25;
/// Wall time between frames of a paced run.
const PACED_TICK: Duration = Duration::from_millis(20);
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
    Set(SetValues),
    Pause,
    Resume,
    Stop,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SetValues {
    engine_speed_setpoint_rad_s: Option<f64>,
    torque_out_demand_nm: Option<f64>,
    brake: Option<BrakeValue>,
    slip_setpoint: Option<f64>,
}

#[derive(Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
enum ServerMessage {
    Frame {
        signals: Signals,
    },
    Progress {
        simulated_s: f64,
        t_end_s: f64,
    },
    /// `scenario` is the scenario that ran, live changes included: rerun it to reproduce.
    // Boxed: the summary and diagnostics dwarf the other messages.
    Done {
        summary: Box<Summary>,
        diagnostics: Box<Diagnostics>,
        scenario: CustomScenario,
    },
    Error {
        error: super::error::ErrorDetail,
    },
}

impl ServerMessage {
    fn error(e: ApiError) -> Self {
        let ErrorBody { error } = e.body();
        ServerMessage::Error { error }
    }

    fn to_ws(&self) -> Message {
        Message::Text(serde_json::to_string(self).unwrap_or_default().into())
    }
}

enum Command {
    Set(SetValues),
    Pause,
    Resume,
    Stop,
}

/// The handshake; a plain HTTP request gets 426 in the error body of every route.
pub async fn upgrade(
    State(state): State<AppState>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let ws = ws.map_err(|r| ApiError::UpgradeRequired(r.body_text()))?;
    Ok(ws.on_upgrade(move |socket| session(socket, state)))
}

async fn session(mut socket: WebSocket, state: AppState) {
    let (scenario, sim, pace) = loop {
        let Some(Ok(msg)) = socket.recv().await else {
            return;
        };
        let started = match parse(&msg) {
            Some(Ok(ClientMessage::Start { request, pace })) => begin(request, pace),
            Some(Ok(_)) => {
                Err(ValidationError::new("type", "the first message must be `start`").into())
            }
            Some(Err(e)) => Err(e),
            None => continue,
        };
        match started {
            Ok(v) => break v,
            Err(e) => send(&mut socket, ServerMessage::error(e)).await,
        }
    };
    let Ok(_slot) = state.live_runs.clone().try_acquire_owned() else {
        let e = ApiError::TooManyLiveRuns {
            max: state.config.max_live_runs,
        };
        send(&mut socket, ServerMessage::error(e)).await;
        return;
    };

    let cancelled = Arc::new(AtomicBool::new(false));
    let (frames_tx, mut frames_rx) = mpsc::channel::<ServerMessage>(FRAME_BUFFER);
    let (cmd_tx, cmd_rx) = std_mpsc::sync_channel::<Command>(64);
    let run = Run {
        sim,
        scenario,
        pace,
        out: frames_tx,
        commands: cmd_rx,
        cancelled: cancelled.clone(),
    };
    let worker = tokio::task::spawn_blocking(move || run.drive());

    let mut shutdown = state.shutdown.clone();
    loop {
        tokio::select! {
            out = frames_rx.recv() => match out {
                Some(m) => {
                    if socket.send(m.to_ws()).await.is_err() { break; }
                }
                None => break,
            },
            incoming = socket.recv() => match incoming {
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(msg)) => {
                    let cmd = match parse(&msg) {
                        None => continue,
                        Some(Ok(ClientMessage::Set(v))) => Command::Set(v),
                        Some(Ok(ClientMessage::Pause)) => Command::Pause,
                        Some(Ok(ClientMessage::Resume)) => Command::Resume,
                        Some(Ok(ClientMessage::Stop)) => Command::Stop,
                        Some(Ok(ClientMessage::Start { .. })) => {
                            let e = ValidationError::new("type", "a run is already going on this socket");
                            send(&mut socket, ServerMessage::error(e.into())).await;
                            continue;
                        }
                        Some(Err(e)) => { send(&mut socket, ServerMessage::error(e)).await; continue; }
                    };
                    if cmd_tx.try_send(cmd).is_err() {
                        send(&mut socket, ServerMessage::error(ApiError::Overloaded)).await;
                    }
                }
            },
            _ = async { shutdown.wait_for(|stop| *stop).await.map(|_| ()) } => {
                let _ = socket.send(Message::Close(None)).await;
                break;
            }
        }
    }
    cancelled.store(true, Ordering::Relaxed);
    drop(frames_rx);
    let _ = worker.await;
}

fn parse(msg: &Message) -> Option<Result<ClientMessage, ApiError>> {
    let text = match msg {
        Message::Text(t) => t.as_str(),
        Message::Binary(b) => std::str::from_utf8(b).ok()?,
        _ => return None,
    };
    if let Err(e) = serde_json::from_str::<serde::de::IgnoredAny>(text) {
        return Some(Err(ApiError::Malformed(format!(
            "the message is not valid JSON: {e}"
        ))));
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    Some(serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." {
            "type".to_string()
        } else {
            path
        };
        let msg = e.inner().to_string();
        ApiError::Validation(ValidationError::new(
            field,
            msg.split(" at line ").next().unwrap_or(&msg),
        ))
    }))
}

/// Validates a start message into the scenario it runs and the run set up.
fn begin(
    request: serde_json::Value,
    pace: Option<f64>,
) -> Result<(CustomScenario, Simulation, Option<f64>), ApiError> {
    if let Some(p) = pace
        && !(p.is_finite() && p > 0.0 && p <= 1000.0)
    {
        return Err(ValidationError::new(
            "pace",
            "must be within (0, 1000] simulated s per wall s, or null",
        )
        .into());
    }
    super::schema_check::check("SimulationRequest", &request, "request")?;
    let req = SimulationRequest::from_json(&request.to_string()).map_err(in_request)?;
    let scenario = req.resolved_scenario().map_err(in_request)?;
    let sim = req.start().map_err(in_request)?;
    Ok((scenario, sim, pace))
}

/// Field paths of the start message run from its root.
fn in_request(e: ValidationError) -> ValidationError {
    ValidationError::new(format!("request.{}", e.field), e.message)
}

async fn send(socket: &mut WebSocket, msg: ServerMessage) {
    let _ = socket.send(msg.to_ws()).await;
}

/// The blocking side of a live run.
struct Run {
    sim: Simulation,
    scenario: CustomScenario,
    pace: Option<f64>,
    out: mpsc::Sender<ServerMessage>,
    commands: std_mpsc::Receiver<Command>,
    cancelled: Arc<AtomicBool>,
}

impl Run {
    fn drive(mut self) {
        let started = Instant::now();
        self.sim.keep_restarts();
        let dt = self.sim.sample_interval_s();
        let t_end = self.sim.t_end_s();
        // Time of the last sample the client has (the run may be computed ahead of it).
        let shown = |sent: usize| sent.saturating_sub(1) as f64 * dt;
        let (mut sent, mut paused) = (0usize, false);
        // Pacing reference: simulated time `clock.1` at wall instant `clock.0`.
        let mut clock = (Instant::now(), 0.0);
        loop {
            if self.cancelled.load(Ordering::Relaxed) {
                return;
            }
            match self.take_commands(&mut paused, sent) {
                Some(true) => {
                    // Stopped: the run ends at the last sample sent, integrated exactly to
                    // it, and the recorded scenario ends there too (without the steps it
                    // never reached).
                    if let Err(e) = self.sim.end_at_sample(sent) {
                        self.emit(ServerMessage::error(e.into()));
                        return;
                    }
                    let t_end = self.sim.t_end_s();
                    self.scenario.t_end_s = t_end;
                    self.scenario.steps.retain(|s| s.t_s <= t_end);
                    break;
                }
                Some(false) => clock = (Instant::now(), shown(sent)),
                None => {}
            }
            if paused {
                std::thread::sleep(PACED_TICK);
                clock = (Instant::now(), shown(sent));
                continue;
            }
            let target = match self.pace {
                Some(p) => clock.1 + clock.0.elapsed().as_secs_f64() * p,
                // At least one sample further, whatever the sample interval.
                None => shown(sent) + FRAME_SPAN_S.max(dt),
            }
            .min(t_end);
            if let Err(e) = self.sim.advance_to(target) {
                self.emit(ServerMessage::error(e.into()));
                return;
            }
            // Send the samples due by `target`, not what was computed ahead.
            let computed = self.sim.signals().len();
            let due = if target >= t_end {
                computed
            } else {
                computed.min(samples_through(target, dt))
            };
            if due > sent {
                let frame = self.sim.signals().range(sent, due);
                sent = due;
                self.sim.forget_restarts_before(shown(sent));
                let progress = ServerMessage::Progress {
                    simulated_s: shown(sent),
                    t_end_s: t_end,
                };
                if !self.emit(ServerMessage::Frame { signals: frame }) || !self.emit(progress) {
                    return;
                }
            }
            if self.sim.is_done() && sent >= computed {
                break;
            }
            if self.pace.is_some() {
                std::thread::sleep(PACED_TICK);
            }
        }
        if self.sim.signals().len() > sent {
            let frame = self.sim.signals().tail(sent);
            self.emit(ServerMessage::Frame { signals: frame });
        }
        let result = finish(&self.sim, self.scenario.clone(), started);
        self.emit(ServerMessage::Done {
            summary: Box::new(result.summary),
            diagnostics: Box::new(result.diagnostics),
            scenario: result.scenario,
        });
    }

    /// Applies pending commands; `Some(true)` on stop, `Some(false)` on resume. Changes
    /// apply from sample `sent`, the first the client has not had.
    fn take_commands(&mut self, paused: &mut bool, sent: usize) -> Option<bool> {
        let mut outcome = None;
        while let Ok(cmd) = self.commands.try_recv() {
            match cmd {
                Command::Stop => return Some(true),
                Command::Pause => *paused = true,
                Command::Resume => {
                    *paused = false;
                    outcome = Some(false);
                }
                Command::Set(v) => {
                    if let Err(e) = self.apply(v, sent) {
                        self.emit(ServerMessage::error(e.into()));
                    }
                }
            }
        }
        outcome
    }

    /// Applies a `set` from sample `sent` on and records it as a step of the scenario.
    fn apply(&mut self, v: SetValues, sent: usize) -> Result<(), ValidationError> {
        // The recorded scenario must stay a valid request to run again.
        if self.scenario.steps.len() >= MAX_SCENARIO_STEPS {
            return Err(ValidationError::new(
                "set",
                format!("is one change too many: a run records at most {MAX_SCENARIO_STEPS} steps"),
            ));
        }
        let changes = [
            (Channel::EngineSpeed, v.engine_speed_setpoint_rad_s),
            (Channel::TorqueDemand, v.torque_out_demand_nm),
            (Channel::Brake, v.brake.map(BrakeValue::level)),
            (Channel::Slip, v.slip_setpoint),
        ];
        let mut step: Option<SetpointStep> = None;
        for (ch, value) in changes {
            let Some(value) = value else { continue };
            let t_s = self
                .sim
                .set_from_sample(sent, ch, value)
                .map_err(|e| ValidationError::new(ch.name(), e.message))?;
            let s = step.get_or_insert(SetpointStep {
                t_s,
                ramp_s: 0.0,
                engine_speed_setpoint_rad_s: None,
                torque_out_demand_nm: None,
                brake: None,
                slip_setpoint: None,
            });
            match ch {
                Channel::EngineSpeed => s.engine_speed_setpoint_rad_s = Some(value),
                Channel::TorqueDemand => s.torque_out_demand_nm = Some(value),
                Channel::Brake => s.brake = v.brake,
                Channel::Slip => s.slip_setpoint = Some(value),
            }
        }
        if let Some(s) = step {
            let at = self.scenario.steps.partition_point(|x| x.t_s <= s.t_s);
            match at.checked_sub(1).map(|i| &mut self.scenario.steps[i]) {
                // Several changes before one sample: one step, the last value of each
                // field holding (as the schedule keeps them).
                Some(last) if last.t_s == s.t_s && last.ramp_s == 0.0 => {
                    last.engine_speed_setpoint_rad_s = s
                        .engine_speed_setpoint_rad_s
                        .or(last.engine_speed_setpoint_rad_s);
                    last.torque_out_demand_nm =
                        s.torque_out_demand_nm.or(last.torque_out_demand_nm);
                    last.brake = s.brake.or(last.brake);
                    last.slip_setpoint = s.slip_setpoint.or(last.slip_setpoint);
                }
                _ => self.scenario.steps.insert(at, s),
            }
        }
        Ok(())
    }

    /// Blocks while the socket side is behind; `false` once it is gone.
    fn emit(&self, msg: ServerMessage) -> bool {
        !self.cancelled.load(Ordering::Relaxed) && self.out.blocking_send(msg).is_ok()
    }
}
