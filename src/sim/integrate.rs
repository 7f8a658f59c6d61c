//! Hybrid integration: an adaptive explicit Runge–Kutta method (from the
//! `differential-equations` crate, chosen by measurement, see BENCHMARKS.md) between events;
//! mode changes located by Brent's method (`roots` crate) on the method's dense output,
//! restarts at every setpoint breakpoint, and output on a uniform grid by dense interpolation.
//!
//! The crate's own `EventSolout` is not used: its Brent–Dekker variant loses the bracket and
//! returned event times where the event function was far from zero (seen on a brake
//! release against a torque step).
//!
//! The run can be advanced incrementally (`advance_to`), with setpoints changed in between
//! (`set`), which is what the live WebSocket mode drives.

use differential_equations::ode::OrdinaryNumericalMethod;
use differential_equations::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use super::dynamics::{Mode, Motion, N_STATES, Point, R_G, RatioStop, State, W_IN, W_OUT};
use super::signals::Signals;
use crate::error::SimulationError;
use crate::model::Model;
pub use crate::params::Method;
use crate::scenario::{Channel, Schedule, Setpoints};

/// Band-limited slip-sensor noise: independent normal values `interval` apart, linearly
/// interpolated, so the right-hand side stays continuous and the run reproducible by seed.
#[derive(Debug, Clone)]
struct Noise {
    interval_s: f64,
    values: Vec<f64>,
}

impl Noise {
    fn new(std: f64, interval_s: f64, seed: u64, t_end_s: f64) -> Self {
        if std == 0.0 {
            return Self {
                interval_s,
                values: Vec::new(),
            };
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = (t_end_s / interval_s).ceil() as usize + 2;
        let values = (0..n)
            .map(|_| std * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng))
            .collect();
        Self { interval_s, values }
    }

    #[inline]
    fn at(&self, t: f64) -> f64 {
        if self.values.is_empty() {
            return 0.0;
        }
        let u = (t / self.interval_s).max(0.0);
        let k = (u as usize).min(self.values.len() - 2);
        let f = (u - k as f64).min(1.0);
        self.values[k] + f * (self.values[k + 1] - self.values[k])
    }
}

/// A mode change found during the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ModeEvent {
    pub time_s: f64,
    #[schema(value_type = String)]
    pub event: &'static str,
}

/// Integration statistics.
#[derive(Debug, Clone, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Stats {
    pub steps: usize,
    pub rejected_steps: usize,
    pub rhs_evaluations: usize,
    pub restarts: usize,
}

/// The system as the ODE crate sees it during one segment (fixed mode).
struct Segment<'a> {
    model: &'a Model,
    schedule: &'a Schedule,
    noise: &'a Noise,
    mode: Mode,
    /// Start of the segment: the setpoint changes up to here are in force.
    t0: f64,
    /// The setpoints when no ramp runs in the segment (they then hold until its end).
    fixed: Option<Setpoints>,
    /// Event function at the last right-hand-side evaluation. Dormand–Prince evaluates its
    /// last stage at the accepted point (FSAL), so the event check after a step is free.
    last_event: std::cell::Cell<(f64, State, f64)>,
}

impl<'a> Segment<'a> {
    fn new(
        model: &'a Model,
        schedule: &'a Schedule,
        noise: &'a Noise,
        mode: Mode,
        t0: f64,
    ) -> Self {
        let fixed = (!schedule.ramping_at(t0)).then(|| schedule.at(t0));
        Self {
            model,
            schedule,
            noise,
            mode,
            t0,
            fixed,
            last_event: std::cell::Cell::new((f64::NAN, [0.0; N_STATES], 0.0)),
        }
    }

    #[inline]
    fn point(&self, t: f64, y: &State) -> Point {
        let sp = self
            .fixed
            .unwrap_or_else(|| self.schedule.at_since(t, self.t0));
        self.model.point(y, &sp, self.mode, self.noise.at(t))
    }

    /// Guards of the current mode, each positive while the mode holds.
    fn guards(&self, p: &Point) -> [f64; 3] {
        let motion = match self.mode.motion {
            Motion::Held => -p.event_unhold,
            // A fresh departure starts at exactly 0; `+ 0.0` keeps that from reading as -0.
            Motion::Moving(dir) => dir as f64 * p.output_speed_rad_s + 0.0,
        };
        let (lo, hi) = match self.mode.ratio {
            RatioStop::Free => (
                p.ratio_geometric - self.model.ratio_min,
                self.model.ratio_max - p.ratio_geometric,
            ),
            // The ratio leaves a stop once the forces shift it away at a real rate (with
            // the thrust into the stop dropped, the forces settle on equilibrium and the free
            // rate creeps to zero, and a zero threshold would chatter on it) and the slip
            // controller no longer pushes into the stop. While it still does, leaving would
            // give the thrust back, shift the ratio straight into the stop again and chatter:
            // the ratio rests on the stop (the sliding mode of the two).
            RatioStop::AtMin => (
                (RATIO_RATE_LEAVE_STOP_PER_S - p.ratio_rate_free_per_s)
                    .max(-p.shift_thrust_n * THRUST_GUARD_SCALE_PER_N),
                f64::INFINITY,
            ),
            RatioStop::AtMax => (
                f64::INFINITY,
                (RATIO_RATE_LEAVE_STOP_PER_S + p.ratio_rate_free_per_s)
                    .max(p.shift_thrust_n * THRUST_GUARD_SCALE_PER_N),
            ),
        };
        [motion, lo, hi]
    }
}

impl ODE<f64, State> for Segment<'_> {
    fn diff(&self, t: f64, y: &State, dydt: &mut State) {
        let p = self.point(t, y);
        *dydt = p.derivative;
        let g = self.guards(&p);
        self.last_event.set((t, *y, g[0].min(g[1]).min(g[2])));
    }
}

impl Segment<'_> {
    /// The earliest guard to reach zero ends the mode: their minimum is continuous.
    fn event(&self, t: f64, y: &State) -> f64 {
        let (tc, yc, gc) = self.last_event.get();
        if tc == t && yc == *y {
            return gc;
        }
        let g = self.guards(&self.point(t, y));
        g[0].min(g[1]).min(g[2])
    }
}

/// Shift rate away from a ratio stop at which the ratio leaves it (1/s).
const RATIO_RATE_LEAVE_STOP_PER_S: f64 = 1e-3;
/// Puts the controller's thrust (N) on the scale of a shift rate (1/s) in the stop guards;
/// only its sign matters to the mode, the scale keeps the guard's root well conditioned.
const THRUST_GUARD_SCALE_PER_N: f64 = 1e-6;

/// Caps that bound the work of one run.
pub const MAX_SAMPLES: usize = 200_001;
pub const MAX_DURATION_S: f64 = 600.0;
const MAX_EVENTS: usize = 10_000;
/// Steps (accepted and rejected) a run may take: a base plus this many per simulated second,
/// plus a few per slip-noise sample (each is a kink the integrator must step onto). The
/// reference runs need about 60 per second (stability-limited in micro-slip), so this bounds
/// a request's work (under a second for the longest run) without limiting real scenarios.
const MAX_STEPS_BASE: usize = 2_000;
const MAX_STEPS_PER_SIMULATED_S: f64 = 1_000.0;
const MAX_STEPS_PER_NOISE_SAMPLE: f64 = 4.0;

/// First step of every segment (or the whole segment if shorter): about the step the
/// micro-slip dynamics allow an explicit method here; the step control shrinks or grows it
/// within a few steps. Not the sample interval, which may be a second or more.
const FIRST_STEP_MAX_S: f64 = 1e-2;

/// Longest integration segment: segments also end at every multiple of this, in every run,
/// so a live run computes at most this far ahead of its client (and a silent client's run
/// stops there) while REST and live runs still take the same steps.
const SEGMENT_MAX_S: f64 = 1.0;

/// Output samples on the grid `0, dt, 2 dt, ...` up to and including `t_s` (a sample a
/// rounding error past `t_s` counts as on it).
pub fn samples_through(t_s: f64, dt: f64) -> usize {
    (t_s / dt + 1e-9).floor() as usize + 1
}

/// Where one integration segment started: enough to integrate it again from there.
#[derive(Debug, Clone)]
struct Restart {
    t: f64,
    x: State,
    mode: Mode,
    stats: Stats,
    events: usize,
    samples: usize,
}

/// An incremental simulation run.
///
/// It always integrates whole segments (setpoint breakpoint to breakpoint, or to a mode
/// event), so running it in pieces with [`Simulation::advance_to`] takes exactly the steps
/// a run in one piece takes. A live run ([`Simulation::keep_restarts`]) may therefore be
/// computed ahead of what its client has been shown; a setpoint change at the client's next
/// sample goes back to the start of the segment holding that sample and integrates it
/// again up to the change, which is what the recorded scenario's replay does.
pub struct Simulation {
    model: Model,
    schedule: Schedule,
    noise: Noise,
    method: Method,
    t: f64,
    x: State,
    x0: State,
    mode: Mode,
    dt: f64,
    n_samples: usize,
    signals: Signals,
    stats: Stats,
    events: Vec<ModeEvent>,
    cancel: Option<Arc<AtomicBool>>,
    /// Segment starts still reachable by a live change (live runs only).
    restarts: Option<Vec<Restart>>,
}

impl Simulation {
    /// Start a run at rest in equilibrium with the t = 0 setpoints. The sample interval
    /// and schedule are assumed validated against [`MAX_SAMPLES`] by the caller.
    pub fn new(model: Model, schedule: Schedule, sample_interval_s: f64, method: Method) -> Self {
        let sensor = &model.params.sensor;
        let noise = Noise::new(
            sensor.slip_noise_std,
            sensor.slip_noise_interval_s,
            sensor.seed,
            schedule.t_end_s,
        );
        let (x, mode) = model.initial_state(&schedule.at(0.0));
        let n_samples = samples_through(schedule.t_end_s, sample_interval_s);
        let mut sim = Self {
            model,
            schedule,
            noise,
            method,
            t: 0.0,
            x,
            x0: x,
            mode,
            dt: sample_interval_s,
            n_samples,
            signals: Signals::with_capacity(n_samples),
            stats: Stats::default(),
            events: Vec::new(),
            cancel: None,
            restarts: None,
        };
        sim.emit_sample(0.0, &x, 0.0);
        sim
    }

    pub fn time_s(&self) -> f64 {
        self.t
    }

    pub fn t_end_s(&self) -> f64 {
        self.schedule.t_end_s
    }

    pub fn is_done(&self) -> bool {
        self.signals.len() >= self.n_samples
    }

    pub fn signals(&self) -> &Signals {
        &self.signals
    }

    pub fn into_signals(self) -> Signals {
        self.signals
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    pub fn events(&self) -> &[ModeEvent] {
        &self.events
    }

    pub fn sample_interval_s(&self) -> f64 {
        self.dt
    }

    pub fn initial_state(&self) -> &State {
        &self.x0
    }

    pub fn state(&self) -> &State {
        &self.x
    }

    /// A flag that, once raised, stops the run at its next integration step with
    /// [`SimulationError::Cancelled`] (a request that timed out or whose client left).
    pub fn set_cancel_flag(&mut self, flag: Arc<AtomicBool>) {
        self.cancel = Some(flag);
    }

    /// The step budget of this run.
    pub fn max_steps(&self) -> usize {
        let noise_samples = if self.noise.values.is_empty() {
            0.0
        } else {
            self.schedule.t_end_s / self.noise.interval_s
        };
        MAX_STEPS_BASE
            + (MAX_STEPS_PER_SIMULATED_S * self.schedule.t_end_s
                + MAX_STEPS_PER_NOISE_SAMPLE * noise_samples) as usize
    }

    /// Time of the next output sample not yet emitted.
    pub fn next_sample_time_s(&self) -> f64 {
        self.signals.len() as f64 * self.dt
    }

    /// Change a setpoint from the next output sample not yet computed on.
    pub fn set(
        &mut self,
        channel: Channel,
        value: f64,
    ) -> Result<f64, crate::error::ValidationError> {
        self.set_from_sample(self.signals.len(), channel, value)
    }

    /// Change a setpoint from output sample `k` on (live mode: the first sample its client
    /// has not been sent). If the run has been computed past that sample it goes back to
    /// the start of the segment holding it; without the restarts for that (not a live run)
    /// the change applies from the next sample not yet computed. Returns the time it
    /// applies from.
    pub fn set_from_sample(
        &mut self,
        k: usize,
        channel: Channel,
        value: f64,
    ) -> Result<f64, crate::error::ValidationError> {
        let mut t = k as f64 * self.dt;
        if t < self.t && self.restart_before(t).is_none() {
            t = self.next_sample_time_s().max(self.t);
        }
        self.schedule.set(t, channel, value)?;
        if t < self.t {
            self.rewind_to(t);
        }
        Ok(t)
    }

    /// End the run with its first `n` samples (a live run stopped by its client): the
    /// last sample becomes the end of the run, integrated exactly to it.
    pub fn end_at_sample(&mut self, n: usize) -> Result<(), SimulationError> {
        let n = n.clamp(1, self.n_samples);
        let t_stop = (n - 1) as f64 * self.dt;
        if self.t > t_stop && !self.rewind_to(t_stop) {
            self.signals.truncate(n);
            self.n_samples = n;
            return Ok(());
        }
        self.schedule.t_end_s = t_stop;
        self.n_samples = n;
        self.advance_to(t_stop)
    }

    /// Keep the segment starts a live change may go back to (see [`Simulation`]).
    pub fn keep_restarts(&mut self) {
        self.restarts.get_or_insert_with(Vec::new);
    }

    /// Live runs: forget the segment starts that no change can go back to any more, every
    /// sample up to `t` having been sent.
    pub fn forget_restarts_before(&mut self, t: f64) {
        if let Some(rs) = &mut self.restarts {
            let k = rs.partition_point(|r| r.t <= t);
            if k > 1 {
                rs.drain(..k - 1);
            }
        }
    }

    fn restart_before(&self, t: f64) -> Option<usize> {
        let rs = self.restarts.as_ref()?;
        rs.partition_point(|r| r.t <= t).checked_sub(1)
    }

    /// Go back to the last segment start at or before `t`, dropping what was computed
    /// after it; `false` if there is none.
    fn rewind_to(&mut self, t: f64) -> bool {
        let Some(k) = self.restart_before(t) else {
            return false;
        };
        // It is noted again when the integration resumes from it.
        let Some(r) = self.restarts.as_mut().and_then(|rs| {
            rs.truncate(k + 1);
            rs.pop()
        }) else {
            return false;
        };
        self.t = r.t;
        self.x = r.x;
        self.mode = r.mode;
        self.stats = r.stats;
        self.events.truncate(r.events);
        self.signals.truncate(r.samples);
        true
    }

    fn note_restart(&mut self) {
        if let Some(rs) = &mut self.restarts {
            rs.push(Restart {
                t: self.t,
                x: self.x,
                mode: self.mode,
                stats: self.stats.clone(),
                events: self.events.len(),
                samples: self.signals.len(),
            });
        }
    }

    /// Setpoints in force at `t`.
    pub fn setpoints_at(&self, t: f64) -> Setpoints {
        self.schedule.at(t)
    }

    /// Integrate at least up to `t_target` (clamped to the end of the run), emitting every
    /// output sample on the way. Whole segments: the run may end up past `t_target`, up to
    /// the end of the segment that holds it.
    pub fn advance_to(&mut self, t_target: f64) -> Result<(), SimulationError> {
        let t_target = t_target.min(self.schedule.t_end_s);
        while self.t < t_target && !self.is_done() {
            self.note_restart();
            let chunk_end = ((self.t / SEGMENT_MAX_S).floor() + 1.0) * SEGMENT_MAX_S;
            let seg_end = self.schedule.next_breakpoint_after(self.t).min(chunk_end);
            self.integrate_segment(seg_end)?;
        }
        if self.t >= self.schedule.t_end_s {
            // The grid's last sample may sit a rounding error past the final step.
            while !self.is_done() {
                let (t, x) = (self.next_sample_time_s(), self.x);
                self.emit_sample(t, &x, self.t);
            }
        }
        Ok(())
    }

    /// Record the sample at `t` of the segment that started at `t0`.
    fn emit_sample(&mut self, t: f64, y: &State, t0: f64) {
        let p = self.model.point(
            y,
            &self.schedule.at_since(t, t0),
            self.mode,
            self.noise.at(t),
        );
        self.signals.push(t, &p);
    }

    fn segment(&self) -> Segment<'_> {
        Segment::new(&self.model, &self.schedule, &self.noise, self.mode, self.t)
    }

    fn fail(&self, time_s: f64, reason: impl Into<String>) -> SimulationError {
        SimulationError::Numerical {
            time_s,
            reason: reason.into(),
        }
    }

    /// One segment with fixed setpoint structure, ending at `t_end` or at an event.
    fn integrate_segment(&mut self, t_end: f64) -> Result<(), SimulationError> {
        let (rtol, atol) = (self.model.params.solver.rtol, self.model.params.solver.atol);
        // The crate's own cap stays above the run budget, which is checked per step below.
        let n = 2 * self.max_steps() + 16;
        // A first step that does not depend on where the segment ends (the crate's own
        // estimate is capped by the segment's length, and at rest in equilibrium it is that
        // length): a segment integrated again up to a live change then takes the steps it
        // took the first time, so a live client's earlier frames stay the run's samples.
        let h0 = FIRST_STEP_MAX_S.min(t_end - self.t);
        macro_rules! run {
            ($method:expr) => {
                self.integrate_with($method.rtol(rtol).atol(atol).h0(h0).max_steps(n), t_end)
            };
        }
        match self.method {
            Method::Dopri5 => run!(ExplicitRungeKutta::dopri5()),
            Method::Dop853 => run!(ExplicitRungeKutta::dop853()),
            Method::Rkf45 => run!(ExplicitRungeKutta::rkf45()),
            Method::CashKarp => run!(ExplicitRungeKutta::cash_karp()),
            Method::Radau5 => run!(ImplicitRungeKutta::radau5()),
        }
    }

    fn integrate_with<S>(&mut self, solver: S, t_end: f64) -> Result<(), SimulationError>
    where
        S: OrdinaryNumericalMethod<f64, State> + Interpolation<f64, State>,
    {
        // A setpoint change at the segment start may end the mode at once (brake released
        // against a drive torque): switch before integrating, as the crossing has no width.
        let t0 = self.t;
        let ended_at_start = {
            let seg = self.segment();
            seg.guards(&seg.point(t0, &self.x)).iter().any(|&g| g < 0.0)
        };
        if ended_at_start {
            return self.apply_event(t0, self.x);
        }
        // Field by field, so the statistics stay writable while the segment borrows.
        let seg = Segment::new(&self.model, &self.schedule, &self.noise, self.mode, t0);
        let mut solver = solver;
        let evals = solver
            .init(&seg, t0, t_end, &self.x)
            .map_err(|e| self.fail(t0, format!("{e:?}")))?;
        self.stats.rhs_evaluations += evals.function;
        self.stats.restarts += 1;
        let mut g_prev = seg.event(t0, &self.x);
        let mut pending: Vec<(f64, State)> = Vec::new();
        let eps = 1e-12 * t_end.abs().max(1.0);
        let mut event = None;
        while t_end - solver.t() > eps {
            if solver.t() + solver.h() > t_end {
                solver.set_h(t_end - solver.t());
            }
            let t_before = solver.t();
            let evals = solver
                .step(&seg)
                .map_err(|e| self.fail(t_before, format!("{e:?}")))?;
            self.stats.rhs_evaluations += evals.function;
            if self.stats.steps + self.stats.rejected_steps >= self.max_steps() {
                return Err(self.fail(
                    solver.t(),
                    format!(
                        "the run needs more than {} integration steps (very stiff parameters?); \
                         try parameters.solver.method = \"radau5\"",
                        self.max_steps()
                    ),
                ));
            }
            if let Status::RejectedStep = solver.status() {
                self.stats.rejected_steps += 1;
                continue;
            }
            self.stats.steps += 1;
            if self
                .cancel
                .as_ref()
                .is_some_and(|c| c.load(Ordering::Relaxed))
            {
                return Err(SimulationError::Cancelled);
            }
            let (t, t_prev) = (solver.t(), solver.t_prev());
            let y = *solver.y();
            check_state(&self.model, t, &y).map_err(|r| self.fail(t, r))?;
            let g = seg.event(t, &y);
            // A guard that starts at exactly zero (a standstill with nothing pushing, a
            // departure, a ratio just off its stop) ends the mode once it goes negative, even
            // within the first step: a ratio that leaves its stop and is pushed back into it
            // before the step ends must meet the stop again, not run through it unnoticed
            // (it did: 3.19 against a 2.3 limit in `reverse_launch`). A mode begins only where
            // its guards point into it (departure in the direction of the net torque, a ratio
            // leaving at a real rate away from the stop), so this does not flip back at once.
            let crossed = (g_prev > 0.0 && g <= 0.0) || (g_prev == 0.0 && g < 0.0);
            let t_stop = if crossed {
                let te = locate_event(&seg, &mut solver, t_prev, t).map_err(|r| self.fail(t, r))?;
                let ye = solver
                    .interpolate(te)
                    .map_err(|e| self.fail(te, format!("{e:?}")))?;
                event = Some((te, ye));
                te
            } else {
                t
            };
            g_prev = g;
            // Samples inside this step (up to the event, if any), by dense output.
            let mut k = self.signals.len() + pending.len();
            while k < self.n_samples {
                let tk = k as f64 * self.dt;
                if tk > t_stop + 1e-9 * self.dt {
                    break;
                }
                let yk = solver
                    .interpolate(tk.min(t_stop))
                    .map_err(|e| self.fail(tk, format!("{e:?}")))?;
                pending.push((tk, yk));
                k += 1;
            }
            if event.is_some() {
                break;
            }
        }
        for (tk, yk) in pending {
            self.emit_sample(tk, &yk, t0);
        }
        match event {
            Some((te, ye)) => self.apply_event(te, ye),
            None => {
                self.t = t_end;
                self.x = *solver.y();
                Ok(())
            }
        }
    }

    /// Switch the mode at an event and restart there with the state put exactly on the
    /// constraint it meets.
    fn apply_event(&mut self, te: f64, mut y: State) -> Result<(), SimulationError> {
        if self.events.len() >= MAX_EVENTS {
            return Err(self.fail(te, "too many mode changes (chattering between modes)"));
        }
        let seg = self.segment();
        let g = seg.guards(&seg.point(te, &y));
        let which = (0..3).min_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap_or(0);
        let mut mode = self.mode;
        let name = match (which, self.mode.ratio) {
            (0, _) => match self.mode.motion {
                Motion::Held => {
                    let held = self.held_point(te, &y);
                    mode.motion = Motion::Moving(self.model.departure_direction(&held));
                    "standstill released"
                }
                Motion::Moving(_) => {
                    y[W_OUT] = 0.0;
                    mode.motion = self.model.motion_from_standstill(&self.held_point(te, &y));
                    if mode.motion == Motion::Held {
                        "standstill"
                    } else {
                        "direction reversed"
                    }
                }
            },
            (1, RatioStop::Free) => {
                y[R_G] = self.model.ratio_min;
                mode.ratio = RatioStop::AtMin;
                "ratio at low limit"
            }
            (2, RatioStop::Free) => {
                y[R_G] = self.model.ratio_max;
                mode.ratio = RatioStop::AtMax;
                "ratio at high limit"
            }
            _ => {
                mode.ratio = RatioStop::Free;
                "ratio leaves limit"
            }
        };
        self.events.push(ModeEvent {
            time_s: te,
            event: name,
        });
        self.mode = mode;
        self.t = te;
        self.x = y;
        Ok(())
    }

    /// The model at `t` in the held mode (the segment's setpoints), to decide standstill.
    fn held_point(&self, t: f64, y: &State) -> Point {
        let held = Mode {
            motion: Motion::Held,
            ..self.mode
        };
        self.model.point(
            y,
            &self.schedule.at_since(t, self.t),
            held,
            self.noise.at(t),
        )
    }
}

/// Time in `[t_prev, t]` where the segment's event function reaches zero, by Brent's
/// method on the dense output; the later end of the final bracket, so the guard there is
/// already crossed.
fn locate_event<S>(seg: &Segment, solver: &mut S, t_prev: f64, t: f64) -> Result<f64, String>
where
    S: Interpolation<f64, State>,
{
    let mut g = |tau: f64| match solver.interpolate(tau) {
        Ok(y) => seg.event(tau, &y),
        Err(_) => f64::NAN,
    };
    let mut conv = roots::SimpleConvergency {
        eps: 1e-13 * t.abs().max(1.0),
        max_iter: 100,
    };
    let root = roots::find_root_brent(t_prev, t, &mut g, &mut conv)
        .map_err(|e| format!("event location failed: {e:?}"))?;
    // Step just past the crossing when the root landed on its positive side.
    let mut te = root;
    let mut dt = 1e-12 * t.abs().max(1.0);
    while g(te) > 0.0 && te < t {
        te = (te + dt).min(t);
        dt *= 2.0;
    }
    Ok(te)
}

/// States must stay physical; a run that leaves the range fails instead of emitting NaN.
fn check_state(model: &Model, t: f64, y: &State) -> Result<(), String> {
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(format!("state {i} is not finite at t = {t}"));
    }
    let w_min = 0.25 * model.params.engine.idle_speed_rad_s;
    if y[W_IN] < w_min {
        return Err(format!(
            "engine stalled: speed {:.1} rad/s below {:.1} rad/s",
            y[W_IN], w_min
        ));
    }
    Ok(())
}
