//! A live run: a simulation stepped in time with its client, taking setpoint changes,
//! pause, resume and stop while it runs, and recording the changes as steps of the
//! scenario so the run can be reproduced.
//!
//! The state machine lives here, free of any transport: it reads [`LiveCommand`]s from a
//! channel and hands [`LiveEvent`]s to a [`LiveSink`]; the service's WebSocket loop is one
//! such sink.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::integrate::{Simulation, samples_through};
use super::report::{Diagnostics, Summary, ran_parameters, ran_scenario, report};
use super::request::SimulationRequest;
use super::signals::Signals;
use crate::error::{SimulationError, ValidationError};
use crate::params::Parameters;
use crate::scenario::{Channel, CustomScenario, SetpointStep, SetpointValues};

/// What a client asks of a running live run.
#[derive(Debug, Clone, PartialEq)]
pub enum LiveCommand {
    /// Change some setpoints from the first sample the client has not been sent.
    Set(SetpointValues),
    Pause,
    Resume,
    /// End the run at the last sample sent.
    Stop,
}

/// What a live run tells its client. Serialized, it is the message of CONTRACT.md
/// (`{"type": "frame", ...}`); the two error variants are put in the service's error body
/// by the transport.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum LiveEvent {
    /// Consecutive samples.
    Frame {
        signals: Signals,
    },
    Progress {
        simulated_s: f64,
        t_end_s: f64,
    },
    /// The end: `scenario` is the scenario that ran, live changes included, and
    /// `parameters` the fully resolved set that ran (as a REST result's).
    Done {
        summary: Box<Summary>,
        diagnostics: Box<Diagnostics>,
        scenario: CustomScenario,
        parameters: Box<Parameters>,
    },
    /// A change that could not be applied (the run goes on).
    #[serde(skip)]
    Rejected(ValidationError),
    /// The run failed and ends.
    #[serde(skip)]
    Failed(SimulationError),
}

/// Where a live run's events go. `send` blocks while the receiver is behind and returns
/// `false` once it is gone (the run then ends).
pub trait LiveSink {
    fn send(&mut self, event: LiveEvent) -> bool;
}

/// Simulated time per frame when the client sets the pace by reading.
const FRAME_SPAN_S: f64 = 0.25;
/// Wall time between frames of a paced run.
const PACED_TICK: Duration = Duration::from_millis(20);

/// A live run set up and ready to drive.
pub struct LiveRun {
    sim: Simulation,
    scenario: CustomScenario,
    parameters: Parameters,
    pace: Option<f64>,
    cancelled: Arc<AtomicBool>,
}

/// Where the client is: samples sent, paused or not, and the pacing reference (simulated
/// time `clock.1` at wall instant `clock.0`).
struct Progress {
    sent: usize,
    paused: bool,
    clock: (Instant, f64),
}

impl LiveRun {
    /// Largest pace (simulated seconds per wall second); `None` runs as fast as the
    /// client reads.
    pub const PACE_MAX: f64 = 1000.0;

    /// Validates the pace and the request (fields named from the request root) and sets
    /// the run up.
    pub fn new(req: &SimulationRequest, pace: Option<f64>) -> Result<Self, ValidationError> {
        if let Some(p) = pace
            && !(p.is_finite() && p > 0.0 && p <= Self::PACE_MAX)
        {
            return Err(ValidationError::new(
                "pace",
                format!(
                    "must be within (0, {}] simulated s per wall s, or null",
                    Self::PACE_MAX
                ),
            ));
        }
        let mut sim = req.start()?;
        let scenario = ran_scenario(req, &sim)?;
        sim.keep_restarts();
        Ok(Self {
            parameters: ran_parameters(req, &sim),
            sim,
            scenario,
            pace,
            cancelled: Arc::new(AtomicBool::new(false)),
        })
    }

    /// The flag that cancels the run (raised when its client is gone).
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        self.cancelled.clone()
    }

    /// Time of the last sample the client has (the run may be computed ahead of it).
    fn shown_s(&self, sent: usize) -> f64 {
        self.sim.sample_time_s(sent.saturating_sub(1))
    }

    /// Runs to the end (or the stop, or the cancel), taking commands on the way.
    pub fn drive(mut self, commands: &Receiver<LiveCommand>, sink: &mut impl LiveSink) {
        let started = Instant::now();
        self.sim.set_cancel_flag(self.cancelled.clone());
        let mut at = Progress {
            sent: 0,
            paused: false,
            clock: (Instant::now(), 0.0),
        };
        loop {
            if self.cancelled.load(Ordering::Relaxed) {
                return;
            }
            match self.take_commands(commands, sink, &mut at) {
                Some(true) => {
                    if !self.stop_at(at.sent, sink) {
                        return;
                    }
                    break;
                }
                Some(false) => at.clock = (Instant::now(), self.shown_s(at.sent)),
                None => {}
            }
            if at.paused {
                std::thread::sleep(PACED_TICK);
                at.clock = (Instant::now(), self.shown_s(at.sent));
                continue;
            }
            match self.step(&mut at, sink) {
                Some(true) => break,
                Some(false) => {}
                None => return,
            }
            if self.pace.is_some() {
                std::thread::sleep(PACED_TICK);
            }
        }
        self.finish(at.sent, started, sink);
    }

    /// Stopped: the run ends at the last sample sent, integrated exactly to it, and the
    /// recorded scenario ends there too (without the steps it never reached). `false` if
    /// the run failed.
    fn stop_at(&mut self, sent: usize, sink: &mut impl LiveSink) -> bool {
        if let Err(e) = self.sim.end_at_sample(sent) {
            sink.send(LiveEvent::Failed(e));
            return false;
        }
        let t_end_s = self.sim.t_end_s();
        self.scenario.t_end_s = t_end_s;
        self.scenario.steps.retain(|s| s.t_s <= t_end_s);
        true
    }

    /// Computes up to the pace's target and sends what is due: `Some(true)` when the run
    /// is complete, `Some(false)` to go on, `None` when it failed or its client is gone.
    fn step(&mut self, at: &mut Progress, sink: &mut impl LiveSink) -> Option<bool> {
        let dt_s = self.sim.sample_interval_s();
        let t_end_s = self.sim.t_end_s();
        let target_s = match self.pace {
            Some(p) => at.clock.1 + at.clock.0.elapsed().as_secs_f64() * p,
            // At least one sample further, whatever the sample interval.
            None => self.shown_s(at.sent) + FRAME_SPAN_S.max(dt_s),
        }
        .min(t_end_s);
        if let Err(e) = self.sim.advance_to(target_s) {
            if !matches!(e, SimulationError::Cancelled) {
                sink.send(LiveEvent::Failed(e));
            }
            return None;
        }
        // Send the samples due by the target, not what was computed ahead.
        let computed = self.sim.signals().len();
        let due = if target_s >= t_end_s {
            computed
        } else {
            computed.min(samples_through(target_s, dt_s))
        };
        if due > at.sent {
            let frame = self.sim.signals().range(at.sent, due);
            at.sent = due;
            self.sim.forget_restarts_before(self.shown_s(at.sent));
            let progress = LiveEvent::Progress {
                simulated_s: self.shown_s(at.sent),
                t_end_s,
            };
            if !self.emit(sink, LiveEvent::Frame { signals: frame }) || !self.emit(sink, progress) {
                return None;
            }
        }
        Some(self.sim.is_done() && at.sent >= computed)
    }

    /// The last samples and the `done` event.
    fn finish(&mut self, sent: usize, started: Instant, sink: &mut impl LiveSink) {
        if self.sim.signals().len() > sent {
            let frame = self.sim.signals().tail(sent);
            self.emit(sink, LiveEvent::Frame { signals: frame });
        }
        let (summary, diagnostics) = report(&self.sim, started);
        self.emit(
            sink,
            LiveEvent::Done {
                summary: Box::new(summary),
                diagnostics: Box::new(diagnostics),
                scenario: self.scenario.clone(),
                parameters: Box::new(self.parameters.clone()),
            },
        );
    }

    /// Applies pending commands; `Some(true)` on stop, `Some(false)` on resume. Changes
    /// apply from sample `at.sent`, the first the client has not had.
    fn take_commands(
        &mut self,
        commands: &Receiver<LiveCommand>,
        sink: &mut impl LiveSink,
        at: &mut Progress,
    ) -> Option<bool> {
        let mut outcome = None;
        while let Ok(cmd) = commands.try_recv() {
            match cmd {
                LiveCommand::Stop => return Some(true),
                LiveCommand::Pause => at.paused = true,
                LiveCommand::Resume => {
                    at.paused = false;
                    outcome = Some(false);
                }
                LiveCommand::Set(v) => {
                    if let Err(e) = self.apply(&v, at.sent) {
                        self.emit(sink, LiveEvent::Rejected(e));
                    }
                }
            }
        }
        outcome
    }

    /// Applies a `set` from sample `sent` on and records it as a step of the scenario.
    fn apply(&mut self, v: &SetpointValues, sent: usize) -> Result<(), ValidationError> {
        // The recorded scenario must stay a valid request to run again.
        if self.scenario.steps.len() >= CustomScenario::MAX_STEPS {
            return Err(ValidationError::new(
                "set",
                format!(
                    "is one change too many: a run records at most {} steps",
                    CustomScenario::MAX_STEPS
                ),
            ));
        }
        // All or nothing: a change the run refuses leaves the others of the same `set` out.
        for ch in Channel::ALL {
            if let Some(value) = ch.of(v)
                && let Some(why) = self.sim.refuses(ch, value)
            {
                return Err(ValidationError::new(ch.name(), why));
            }
        }
        let mut t_from_s = None;
        for ch in Channel::ALL {
            let Some(value) = ch.of(v) else { continue };
            t_from_s = Some(self.sim.set_from_sample(sent, ch, value)?);
        }
        if let Some(t_s) = t_from_s {
            self.record(SetpointStep::new(t_s, 0.0, v.clone()));
        }
        Ok(())
    }

    /// A change as a step of the recorded scenario, in time order; several changes before
    /// one sample make one step, the last value of each field holding (as the schedule
    /// keeps them).
    fn record(&mut self, step: SetpointStep) {
        let steps = &mut self.scenario.steps;
        let at = steps.partition_point(|x| x.t_s <= step.t_s);
        match at.checked_sub(1).map(|i| &mut steps[i]) {
            Some(last) if last.t_s == step.t_s && last.ramp_s == 0.0 => {
                let merged = last.values().overlaid_with(&step.values());
                *last = SetpointStep::new(step.t_s, 0.0, merged);
            }
            _ => steps.insert(at, step),
        }
    }

    /// Hands an event on unless the run was cancelled; `false` once the client is gone.
    fn emit(&self, sink: &mut impl LiveSink, event: LiveEvent) -> bool {
        !self.cancelled.load(Ordering::Relaxed) && sink.send(event)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    /// Collects events, as a client that reads everything.
    #[derive(Default)]
    struct Collect(Vec<LiveEvent>);

    impl LiveSink for Collect {
        fn send(&mut self, event: LiveEvent) -> bool {
            self.0.push(event);
            true
        }
    }

    fn frames(events: &[LiveEvent]) -> Signals {
        let mut all: Option<Signals> = None;
        for e in events {
            if let LiveEvent::Frame { signals: f } = e {
                all = Some(match all {
                    None => f.clone(),
                    Some(a) => a.concat(f),
                });
            }
        }
        all.unwrap_or_default()
    }

    #[test]
    fn unchanged_live_run_is_the_rest_run_and_a_set_is_recorded() {
        let req = SimulationRequest::named("paper_fig8");
        let rest = crate::sim::simulate(&req).unwrap();
        let (tx, rx) = mpsc::channel();
        let mut sink = Collect::default();
        LiveRun::new(&req, None).unwrap().drive(&rx, &mut sink);
        assert_eq!(frames(&sink.0), rest.signals);
        let Some(LiveEvent::Done { summary, .. }) = sink.0.last() else {
            panic!("no done event");
        };
        assert_eq!(**summary, rest.summary);

        // A set before the start applies from sample 0 and becomes a step at 0 s; two
        // sets before one sample make one step with both fields.
        tx.send(LiveCommand::Set(SetpointValues {
            torque_out_demand_nm: Some(250.0),
            ..Default::default()
        }))
        .unwrap();
        tx.send(LiveCommand::Set(SetpointValues {
            slip_setpoint: Some(0.03),
            ..Default::default()
        }))
        .unwrap();
        let mut sink = Collect::default();
        LiveRun::new(&req, None).unwrap().drive(&rx, &mut sink);
        let Some(LiveEvent::Done { scenario, .. }) = sink.0.last() else {
            panic!("no done event");
        };
        assert_eq!(scenario.steps[0].t_s, 0.0);
        assert_eq!(scenario.steps[0].torque_out_demand_nm, Some(250.0));
        assert_eq!(scenario.steps[0].slip_setpoint, Some(0.03));
        assert_eq!(scenario.steps.len(), 3);
    }

    #[test]
    fn bad_pace_and_bad_set_are_named() {
        let req = SimulationRequest::named("paper_fig8");
        let e = LiveRun::new(&req, Some(0.0)).err().unwrap();
        assert_eq!(e.field, "pace");
        let (tx, rx) = mpsc::channel();
        tx.send(LiveCommand::Set(SetpointValues {
            slip_setpoint: Some(0.9),
            ..Default::default()
        }))
        .unwrap();
        tx.send(LiveCommand::Stop).unwrap();
        let mut sink = Collect::default();
        LiveRun::new(&req, None).unwrap().drive(&rx, &mut sink);
        assert!(matches!(&sink.0[0], LiveEvent::Rejected(e) if e.field == "slip_setpoint"));
        // Stopped before any sample was sent: the run is its first sample.
        let Some(LiveEvent::Done { diagnostics, .. }) = sink.0.last() else {
            panic!("no done event");
        };
        assert_eq!(diagnostics.samples, 1);
    }

    #[test]
    fn a_set_the_speed_trace_overrides_is_refused_whole() {
        // The driver model sets the demand on a cycle: a set of it is refused, and the slip
        // setpoint sent with it is not applied alone.
        let mut req = SimulationRequest::named("cycle_hwfet");
        req.t_end_s = Some(2.0);
        let (tx, rx) = mpsc::channel();
        tx.send(LiveCommand::Set(SetpointValues {
            torque_out_demand_nm: Some(250.0),
            slip_setpoint: Some(0.03),
            ..Default::default()
        }))
        .unwrap();
        let mut sink = Collect::default();
        LiveRun::new(&req, None).unwrap().drive(&rx, &mut sink);
        assert!(matches!(&sink.0[0], LiveEvent::Rejected(e) if e.field == "torque_out_demand_nm"));
        let Some(LiveEvent::Done { scenario, .. }) = sink.0.last() else {
            panic!("no done event");
        };
        assert!(scenario.steps.is_empty(), "{:?}", scenario.steps);
    }
}
