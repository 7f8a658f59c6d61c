//! Hybrid integration: an adaptive Runge–Kutta method (from the `differential-equations`
//! crate, chosen by measurement, see BENCHMARKS.md) between events; mode changes (see
//! [`super::segment`]) located on the method's dense output, restarts at every setpoint
//! breakpoint, and output on a uniform grid by dense interpolation.
//!
//! The run can be advanced incrementally (`advance_to`), with setpoints changed in between
//! (`set_from_sample`), which is what a live run drives; it always integrates whole
//! segments, and keeps the segment starts a live change may go back to.

use differential_equations::error::Error as SolverError;
use differential_equations::ode::OrdinaryNumericalMethod;
use differential_equations::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use super::dynamics::{Mode, N_STATES, R_G, State, W_IN};
use super::observe::{Observed, Thresholds};
use super::segment::{Crossed, Guard, Segment, locate_event};
use super::signals::Signals;
use super::solver::{Method, SolverConfig};
use crate::error::{SimulationError, ValidationError};
use crate::model::Model;
use crate::scenario::{Channel, Schedule, Setpoints};
use crate::sensor::SlipNoise;

pub use super::events::{ModeEvent, ModeEventKind};

/// Integration statistics.
#[derive(Debug, Clone, Default, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected attempts (`bdf` retries inside its step and reports none).
    pub rejected_steps: usize,
    /// Right-hand-side evaluations, those of the implicit methods' finite-difference
    /// Jacobians included (`N + 1` for each Jacobian of the `N` states).
    pub rhs_evaluations: usize,
    /// Integration segments started (setpoint breakpoints, events, the 1 s chunks).
    pub restarts: usize,
}

/// The right-hand-side evaluations a call of the method made: the crate counts a
/// finite-difference Jacobian as one Jacobian evaluation, though it evaluates the right-hand
/// side once at the point and once per state.
fn rhs_evaluations(evals: &Evals) -> usize {
    evals.function + evals.jacobian * (N_STATES + 1)
}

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

/// Below this `rtol` the step budget's message names the tolerance as the likely cause.
const TIGHT_RTOL: f64 = 1e-8;

/// Output samples on the grid `0, dt, 2 dt, ...` up to and including `t_s` (a sample a
/// rounding error past `t_s` counts as on it).
pub fn samples_through(t_s: f64, dt_s: f64) -> usize {
    (t_s / dt_s + 1e-9).floor() as usize + 1
}

/// Output samples of a run to `t_end_s`: the grid through it and, where the end is off the
/// grid, one more at the end. A run ended at the grid's last point before its end: with
/// `t_end_s` 14.5 on a 0.7 s grid `paper_fig8` stopped at 14.0 s and its summary covered
/// 100.1 m of the 107.4 m it drives; a batch varying `t_end_s` over 2, 2.5 and 2.9 on the
/// default 1 s grid gave three runs to 2 s.
pub fn samples_in_run(t_end_s: f64, dt_s: f64) -> usize {
    let on_grid = samples_through(t_end_s, dt_s);
    let last_s = (on_grid - 1) as f64 * dt_s;
    on_grid + usize::from(t_end_s - last_s > 1e-9 * dt_s)
}

/// Time of output sample `k` of a run to `t_end_s`: `k dt`, the last one at the end.
pub fn sample_time_s(k: usize, dt_s: f64, t_end_s: f64) -> f64 {
    (k as f64 * dt_s).min(t_end_s)
}

/// Where one integration segment started: enough to integrate it again from there.
#[derive(Debug, Clone)]
struct Restart {
    t_s: f64,
    x: State,
    mode: Mode,
    stats: Stats,
    events: usize,
    samples: usize,
    observed: Observed,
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
    noise: SlipNoise,
    t_s: f64,
    x: State,
    x0: State,
    mode: Mode,
    dt_s: f64,
    n_samples: usize,
    signals: Signals,
    stats: Stats,
    events: Vec<ModeEvent>,
    /// What the summary needs, observed on every accepted step.
    observed: Observed,
    cancel: Option<Arc<AtomicBool>>,
    /// Segment starts still reachable by a live change (live runs only).
    restarts: Option<Vec<Restart>>,
    /// What the request set that this driveline does not read (reported, not refused).
    parameters_without_effect: Vec<String>,
    /// The first sample holding a non-finite signal, `(index in Signal::ALL, time)`: the
    /// states are checked on every step, but a signal computed from finite states and a
    /// parameter far outside its physical range can still overflow (a fuel heating value of
    /// 5e-324 J/kg made the fuel rate infinite at t = 0, answered 200 with nulls). The run
    /// fails on it ([`Self::advance_to`]).
    non_finite_signal: Option<(usize, f64)>,
}

impl Simulation {
    /// Most output samples of one run.
    pub const MAX_SAMPLES: usize = 200_001;
    /// Longest simulated time of one run.
    pub const MAX_DURATION_S: f64 = 3600.0;

    /// Start a run at rest in equilibrium with the t = 0 setpoints. The sample interval
    /// and schedule are assumed validated against [`Self::MAX_SAMPLES`] by the caller.
    pub fn new(model: Model, schedule: Schedule, sample_interval_s: f64) -> Self {
        let noise = model.sensor.noise(schedule.t_end_s);
        let (x, mode) = model.initial_state(&schedule.at(0.0));
        let n_samples = samples_in_run(schedule.t_end_s, sample_interval_s);
        let scripted = schedule.trace().is_none();
        let thresholds = Thresholds {
            macro_slip: model.variator.macro_slip_threshold,
            trace_off_m_s: model.driver.trace_off_speed_m_s,
        };
        let mut sim = Self {
            model,
            schedule,
            noise,
            t_s: 0.0,
            x,
            x0: x,
            mode,
            dt_s: sample_interval_s,
            n_samples,
            signals: Signals::with_capacity(n_samples),
            stats: Stats::default(),
            events: Vec::new(),
            observed: Observed::new(thresholds, scripted),
            cancel: None,
            restarts: None,
            parameters_without_effect: Vec::new(),
            non_finite_signal: None,
        };
        sim.emit_sample(0.0, &x, 0.0);
        let p0 = sim.segment().point(0.0, &x);
        let moving = mode.motion != super::dynamics::Motion::Held;
        sim.observed.start(0.0, &p0, moving);
        sim
    }

    pub fn time_s(&self) -> f64 {
        self.t_s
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

    /// Note the request's parameters this run's driveline does not read
    /// ([`crate::params::Parameters::without_effect_on`]), for its diagnostics.
    pub fn with_parameters_without_effect(mut self, paths: Vec<String>) -> Self {
        self.parameters_without_effect = paths;
        self
    }

    pub fn parameters_without_effect(&self) -> &[String] {
        &self.parameters_without_effect
    }

    pub fn events(&self) -> &[ModeEvent] {
        &self.events
    }

    /// The speed trace the run follows, if any.
    pub fn trace(&self) -> Option<&crate::cycles::Trace> {
        self.schedule.trace()
    }

    /// The summary's figures observed on the integrator's steps.
    pub fn observed(&self) -> &Observed {
        &self.observed
    }

    pub fn sample_interval_s(&self) -> f64 {
        self.dt_s
    }

    pub fn initial_state(&self) -> &State {
        &self.x0
    }

    pub fn state(&self) -> &State {
        &self.x
    }

    /// The discrete mode the run is in.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// A flag that, once raised, stops the run at its next integration step with
    /// [`SimulationError::Cancelled`] (a request that timed out or whose client left).
    pub fn set_cancel_flag(&mut self, flag: Arc<AtomicBool>) {
        self.cancel = Some(flag);
    }

    /// The step budget of this run.
    pub fn max_steps(&self) -> usize {
        let t_end_s = self.schedule.t_end_s;
        MAX_STEPS_BASE
            + (MAX_STEPS_PER_SIMULATED_S * t_end_s
                + MAX_STEPS_PER_NOISE_SAMPLE * self.noise.kinks_in(t_end_s)) as usize
    }

    /// Time of the next output sample not yet emitted.
    pub fn next_sample_time_s(&self) -> f64 {
        self.sample_time_s(self.signals.len())
    }

    /// Time of output sample `k` (see [`sample_time_s`]).
    pub fn sample_time_s(&self, k: usize) -> f64 {
        sample_time_s(k, self.dt_s, self.schedule.t_end_s)
    }

    /// Why this run cannot take `value` on `channel`, if it cannot: what only the GN-CVT
    /// has on the TC-CVT, and what the driver model and the operating line set on a speed
    /// trace.
    pub fn refuses(&self, channel: Channel, value: f64) -> Option<&'static str> {
        if self.model.driveline == crate::params::DrivelineKind::TcCvt
            && let Some(why) = crate::scenario::tc_cvt_refuses(channel, value)
        {
            return Some(why);
        }
        if self.schedule.trace().is_some() {
            return crate::scenario::speed_trace_refuses(channel, value, false);
        }
        None
    }

    /// Change a setpoint from the next output sample not yet computed on.
    pub fn set(&mut self, channel: Channel, value: f64) -> Result<f64, ValidationError> {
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
    ) -> Result<f64, ValidationError> {
        if let Some(why) = self.refuses(channel, value) {
            return Err(ValidationError::new(channel.name(), why));
        }
        let mut t_s = self.sample_time_s(k);
        if t_s < self.t_s && self.restart_before(t_s).is_none() {
            t_s = self.next_sample_time_s().max(self.t_s);
        }
        self.schedule.set(t_s, channel, value)?;
        if t_s < self.t_s {
            self.rewind_to(t_s);
        }
        Ok(t_s)
    }

    /// End the run with its first `n` samples (a live run stopped by its client): the
    /// last sample becomes the end of the run, integrated exactly to it.
    pub fn end_at_sample(&mut self, n: usize) -> Result<(), SimulationError> {
        let n = n.clamp(1, self.n_samples);
        let t_stop_s = self.sample_time_s(n - 1);
        if self.t_s > t_stop_s && !self.rewind_to(t_stop_s) {
            self.signals.truncate(n);
            self.n_samples = n;
            return Ok(());
        }
        self.schedule.t_end_s = t_stop_s;
        self.n_samples = n;
        self.advance_to(t_stop_s)
    }

    /// Keep the segment starts a live change may go back to (see [`Simulation`]).
    pub fn keep_restarts(&mut self) {
        self.restarts.get_or_insert_with(Vec::new);
    }

    /// Live runs: forget the segment starts that no change can go back to any more, every
    /// sample up to `t_s` having been sent.
    pub fn forget_restarts_before(&mut self, t_s: f64) {
        if let Some(rs) = &mut self.restarts {
            let k = rs.partition_point(|r| r.t_s <= t_s);
            if k > 1 {
                rs.drain(..k - 1);
            }
        }
    }

    fn restart_before(&self, t_s: f64) -> Option<usize> {
        let rs = self.restarts.as_ref()?;
        rs.partition_point(|r| r.t_s <= t_s).checked_sub(1)
    }

    /// Go back to the last segment start at or before `t_s`, dropping what was computed
    /// after it; `false` if there is none.
    fn rewind_to(&mut self, t_s: f64) -> bool {
        let Some(k) = self.restart_before(t_s) else {
            return false;
        };
        // It is noted again when the integration resumes from it.
        let Some(r) = self.restarts.as_mut().and_then(|rs| {
            rs.truncate(k + 1);
            rs.pop()
        }) else {
            return false;
        };
        self.t_s = r.t_s;
        self.x = r.x;
        self.mode = r.mode;
        self.stats = r.stats;
        self.events.truncate(r.events);
        self.signals.truncate(r.samples);
        self.observed = r.observed;
        true
    }

    fn note_restart(&mut self) {
        if let Some(rs) = &mut self.restarts {
            rs.push(Restart {
                t_s: self.t_s,
                x: self.x,
                mode: self.mode,
                stats: self.stats.clone(),
                events: self.events.len(),
                samples: self.signals.len(),
                observed: self.observed.clone(),
            });
        }
    }

    /// Setpoints in force at `t_s`.
    pub fn setpoints_at(&self, t_s: f64) -> Setpoints {
        self.schedule.at(t_s)
    }

    /// Integrate at least up to `t_target_s` (clamped to the end of the run), emitting
    /// every output sample on the way. Whole segments: the run may end up past
    /// `t_target_s`, up to the end of the segment that holds it.
    pub fn advance_to(&mut self, t_target_s: f64) -> Result<(), SimulationError> {
        let t_target_s = t_target_s.min(self.schedule.t_end_s);
        while self.t_s < t_target_s && !self.is_done() {
            self.note_restart();
            let chunk_end_s = ((self.t_s / SEGMENT_MAX_S).floor() + 1.0) * SEGMENT_MAX_S;
            let seg_end_s = self
                .schedule
                .next_breakpoint_after(self.t_s)
                .min(chunk_end_s);
            self.check_signals()?;
            self.integrate_segment(seg_end_s)?;
        }
        if self.t_s >= self.schedule.t_end_s {
            // The grid's last sample may sit a rounding error past the final step.
            while !self.is_done() {
                let (t_s, x) = (self.next_sample_time_s(), self.x);
                self.emit_sample(t_s, &x, self.t_s);
            }
        }
        self.check_signals()
    }

    /// The run's failure if a sample so far holds a non-finite signal.
    fn check_signals(&self) -> Result<(), SimulationError> {
        match self.non_finite_signal {
            Some((i, t_s)) => Err(self.fail(
                t_s,
                format!(
                    "the signal {} is not finite (a parameter far outside its physical range?)",
                    super::signals::Signal::ALL[i].name()
                ),
            )),
            None => Ok(()),
        }
    }

    /// Record the sample at `t_s` of the segment that started at `t0_s`.
    fn emit_sample(&mut self, t_s: f64, y: &State, t0_s: f64) {
        let p = self.model.point(
            t_s,
            y,
            &self.schedule.at_since(t_s, t0_s),
            self.mode,
            self.noise.at(t_s),
        );
        if self.non_finite_signal.is_none()
            && let Some(i) = super::signals::row(t_s, &p.sample)
                .iter()
                .position(|v| !v.is_finite())
        {
            self.non_finite_signal = Some((i, t_s));
        }
        self.signals.push(t_s, &p.sample);
    }

    fn segment(&self) -> Segment<'_> {
        Segment::new(
            &self.model,
            &self.schedule,
            &self.noise,
            self.mode,
            self.t_s,
        )
    }

    fn fail(&self, time_s: f64, reason: impl Into<String>) -> SimulationError {
        SimulationError::Numerical {
            time_s,
            reason: reason.into(),
        }
    }

    /// One segment with fixed setpoint structure, ending at `t_end_s` or at an event.
    fn integrate_segment(&mut self, t_end_s: f64) -> Result<(), SimulationError> {
        let solver = self.model.solver;
        // The crate's own cap stays above the run budget, which is checked per step below.
        let n = 2 * self.max_steps() + 16;
        // A first step that does not depend on where the segment ends (the crate's own
        // estimate is capped by the segment's length, and at rest in equilibrium it is that
        // length): a segment integrated again up to a live change then takes the steps it
        // took the first time, so a live client's earlier frames stay the run's samples.
        let h0 = FIRST_STEP_MAX_S.min(t_end_s - self.t_s);
        // One tolerance for all states unless the lags take their own: the crate's error
        // norm indexes a per-state tolerance on every step.
        macro_rules! run {
            ($method:expr) => {{
                let m = $method.h0(h0).max_steps(n);
                let m = if solver.lag_tolerance_factor == 1.0 {
                    m.rtol(solver.rtol).atol(solver.atol)
                } else {
                    let (rtol, atol) = solver.tolerances();
                    m.rtol(rtol).atol(atol)
                };
                self.integrate_with(m, t_end_s)
            }};
        }
        match solver.method {
            Method::Dopri5 => run!(ExplicitRungeKutta::dopri5()),
            Method::Dop853 => run!(ExplicitRungeKutta::dop853()),
            Method::Rkf45 => run!(ExplicitRungeKutta::rkf45()),
            Method::CashKarp => run!(ExplicitRungeKutta::cash_karp()),
            Method::Radau5 => run!(ImplicitRungeKutta::radau5()),
            Method::Bdf => run!(BackwardDifferentiationFormula::adaptive()),
        }
    }

    /// The budget message: a very tight tolerance is named first (an implicit method would
    /// not help there: WLTC at rtol 1e-12 ran out of steps on rkf45 and on bdf at 1e-10,
    /// and the message pointed to the implicit methods alone), else an explicit method is
    /// pointed to the implicit one.
    fn too_many_steps(&self, t_s: f64) -> SimulationError {
        let SolverConfig { method, rtol, .. } = self.model.solver;
        let hint = if rtol < TIGHT_RTOL {
            format!(
                "rtol {rtol:e} asks for very small steps: loosen parameters.solver.rtol, which \
                 is {:e} on a scripted run and {:e} on a speed trace unless set",
                SolverConfig::RTOL_DEFAULT,
                SolverConfig::RTOL_SPEED_TRACE,
            )
        } else if matches!(method, Method::Radau5 | Method::Bdf) {
            "the parameters make the run too stiff or too fast-switching even for an implicit \
             method"
                .into()
        } else {
            // bdf first: radau5 stops at the tables' kinks on the drive cycles (WLTC at
            // 926.9 s), bdf runs every shipped scenario (BENCHMARKS.md); radau5 takes the
            // largest steps where no kink is met.
            "very stiff parameters? try parameters.solver.method = \"bdf\" or \"radau5\", \
             implicit methods"
                .into()
        };
        self.fail(
            t_s,
            format!(
                "the run needs more than {} integration steps ({hint})",
                self.max_steps()
            ),
        )
    }

    fn integrate_with<S>(&mut self, solver: S, t_end_s: f64) -> Result<(), SimulationError>
    where
        S: OrdinaryNumericalMethod<f64, State> + Interpolation<f64, State>,
    {
        // A setpoint change at the segment start may end the mode at once (brake released
        // against a drive torque): switch before integrating, as the crossing has no width.
        // Field by field, so the statistics stay writable while the segment borrows.
        let t0_s = self.t_s;
        let seg = Segment::new(&self.model, &self.schedule, &self.noise, self.mode, t0_s);
        let p0 = seg.point(t0_s, &self.x);
        let mut g_prev = seg.guards(t0_s, &p0);
        if g_prev.iter().any(|&g| g < 0.0) {
            let which = seg.first_guard(t0_s, &p0);
            return self.apply_event(t0_s, self.x, which);
        }
        let mut solver = solver;
        let evals = solver
            .init(&seg, t0_s, t_end_s, &self.x)
            .map_err(|e| self.fail(t0_s, solver_failure(&e)))?;
        self.stats.rhs_evaluations += rhs_evaluations(&evals);
        self.stats.restarts += 1;
        self.observed.note_demand(t0_s, &p0);
        let held = self.mode.motion == super::dynamics::Motion::Held;
        let mut prev = (t0_s, p0);
        let mut pending: Vec<(f64, State)> = Vec::new();
        let eps_s = 1e-12 * t_end_s.abs().max(1.0);
        let mut event = None;
        while t_end_s - solver.t() > eps_s {
            if solver.t() + solver.h() > t_end_s {
                solver.set_h(t_end_s - solver.t());
            }
            let t_before_s = solver.t();
            let (attempt, rhs) = step_finite(&mut solver, &seg, t_end_s - t0_s)
                .map_err(|r| self.fail(t_before_s, r))?;
            self.stats.rhs_evaluations += rhs;
            if self.stats.steps + self.stats.rejected_steps >= self.max_steps() {
                return Err(self.too_many_steps(solver.t()));
            }
            if attempt == Attempt::Rejected {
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
            let (t_s, t_prev_s) = (solver.t(), solver.t_prev());
            let y = *solver.y();
            check_state(&self.model, t_s, &y).map_err(|r| self.fail(t_s, r))?;
            let p = seg.point_after_step(t_s, &y);
            let g = seg.guards(t_s, &p);
            // A guard that starts at exactly zero (a standstill with nothing pushing, a
            // departure, a ratio just off its stop) ends the mode once it goes negative, even
            // within the first step: a ratio that leaves its stop and is pushed back into it
            // before the step ends must meet the stop again, not run through it unnoticed
            // (it did: 3.19 against a 2.3 limit in `reverse_launch`). A mode begins only where
            // its guards point into it (departure in the direction of the net torque, a ratio
            // leaving at a real rate away from the stop), so this does not flip back at once.
            // Each guard is judged on its own ([`Crossed`]), and the event is the first of
            // those that crossed, located on them alone.
            let crossed = Crossed::between(&g_prev, &g);
            let t_stop_s = if crossed.any() {
                let te = locate_event(&seg, &mut solver, &crossed, t_prev_s, t_s)
                    .map_err(|r| self.fail(t_s, r))?;
                let ye = solver
                    .interpolate(te)
                    .map_err(|e| self.fail(te, solver_failure(&e)))?;
                let pe = seg.point(te, &ye);
                let which = crossed.first(&seg.guards(te, &pe)).unwrap_or(Guard::Motion);
                event = Some((te, ye, which, pe));
                te
            } else {
                t_s
            };
            g_prev = g;
            // The summary's figures on this step (up to the event, if any).
            let end = match event {
                Some((.., pe)) => pe,
                None => p,
            };
            {
                let mut probe =
                    |tau: f64| solver.interpolate(tau).ok().map(|yt| seg.point(tau, &yt));
                self.observed
                    .step((prev.0, &prev.1), (t_stop_s, &end), held, &mut probe);
            }
            prev = (t_stop_s, end);
            // Samples inside this step (up to the event, if any), by dense output.
            let first = self.signals.len() + pending.len();
            grid_samples(
                &mut solver,
                (self.model.variator.ratio_min, self.model.variator.ratio_max),
                first,
                self.n_samples,
                (self.dt_s, self.schedule.t_end_s),
                t_stop_s,
                &mut pending,
            )
            .map_err(|(tk, r)| self.fail(tk, r))?;
            if event.is_some() {
                break;
            }
        }
        for (tk, yk) in pending {
            self.emit_sample(tk, &yk, t0_s);
        }
        match event {
            Some((te, ye, which, _)) => self.apply_event(te, ye, which),
            None => {
                self.t_s = t_end_s;
                self.x = *solver.y();
                Ok(())
            }
        }
    }

    /// Switch the mode at an event and restart there with the state put exactly on the
    /// constraint it meets.
    fn apply_event(&mut self, te_s: f64, y: State, which: Guard) -> Result<(), SimulationError> {
        if self.events.len() >= MAX_EVENTS {
            let reason = format!(
                "too many mode changes (chattering between modes: {})",
                chattering_events(&self.events)
            );
            return Err(self.fail(te_s, reason));
        }
        let seg = self.segment();
        let (mode, y, kind) = super::events::resolve(&self.model, &seg, which, self.mode, te_s, y)
            .map_err(|r| self.fail(te_s, r))?;
        match kind {
            ModeEventKind::StandstillReleased => self.observed.note_launch(te_s),
            ModeEventKind::UpshiftStarted | ModeEventKind::LockupLocked => {
                self.observed.note_launch_phase_over()
            }
            _ => {}
        }
        self.events.push(ModeEvent {
            time_s: te_s,
            event: kind,
        });
        self.mode = mode;
        self.t_s = te_s;
        self.x = y;
        Ok(())
    }
}

/// The kinds of event the run's last [`CHATTER_WINDOW`] events switched between, in the
/// order they first appear there, and since when: what a user needs to see which rule
/// chattered.
fn chattering_events(events: &[ModeEvent]) -> String {
    let last = &events[events.len().saturating_sub(CHATTER_WINDOW)..];
    let mut kinds: Vec<String> = Vec::new();
    for e in last {
        let name = serde_json::to_value(e.event)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        if !kinds.contains(&name) {
            kinds.push(name);
        }
    }
    match last.first() {
        Some(first) => format!("{} since t = {:.4} s", kinds.join(", "), first.time_s),
        None => "none".into(),
    }
}

/// How many of the last events a chattering run's error names the kinds of.
const CHATTER_WINDOW: usize = 20;

/// How one attempt of the method's step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Attempt {
    Accepted,
    Rejected,
}

/// Share of a step retried after it left the finite numbers.
const NON_FINITE_RETRY_SHARE: f64 = 0.25;

/// One attempt of the method's step, with its right-hand-side evaluations. A step that
/// lands on a non-finite state counts as rejected and is tried again from its start with a
/// quarter of its length: the crate's error norm takes a `max` over the components, which
/// skips NaN, so a step whose trial stages went far enough off the solution to make the
/// model NaN (a negative engine speed in a square root, say) can pass its error test. It
/// did on WLTC with a different first step per segment (then "state 0 is not finite at
/// t = 1710.2 s"); the model's own comments rely on a NaN reaching the error test.
/// `span_s` is the segment's length: the method checks its first step against the span it
/// is initialised for, and the step loop, not the method, stops at the segment's end.
/// A failure of the method comes as its sentence ([`solver_failure`]).
fn step_finite<S, F>(solver: &mut S, ode: &F, span_s: f64) -> Result<(Attempt, usize), String>
where
    S: OrdinaryNumericalMethod<f64, State>,
    F: ODE<f64, State>,
{
    let evals = solver.step(ode).map_err(|e| solver_failure(&e))?;
    let mut rhs = rhs_evaluations(&evals);
    if let Status::RejectedStep = solver.status() {
        return Ok((Attempt::Rejected, rhs));
    }
    if solver.y().iter().all(|v| v.is_finite()) {
        return Ok((Attempt::Accepted, rhs));
    }
    let (t0_s, y0, h_s) = (
        solver.t_prev(),
        *solver.y_prev(),
        solver.t() - solver.t_prev(),
    );
    let evals = solver
        .init(ode, t0_s, t0_s + span_s, &y0)
        .map_err(|e| solver_failure(&e))?;
    rhs += rhs_evaluations(&evals);
    solver.set_h(NON_FINITE_RETRY_SHARE * h_s);
    Ok((Attempt::Rejected, rhs))
}

/// The output samples `first..` of the grid (`dt_s` apart, fewer than `n_samples`, the
/// last at the run's end `t_end_s`) up to `t_stop_s`, by the solver's dense output.
///
/// The ratio of an interpolated sample is held within its stops: the dense output is a cubic
/// Hermite between the step's ends, and where the ratio leaves a stop fast (its rate from
/// about 0 at the step's start to a large one at its end) the cubic undershoots the stop
/// between two ends that both lie on the right side of it, by up to 3.4e-7 (a 2500 kg
/// TC-CVT on UDDS at 1260.5 s), where the integrated solution never crosses it (a crossing
/// would have been an event). A ratio past its stop is not a state the variator can be in.
fn grid_samples<S: Interpolation<f64, State>>(
    solver: &mut S,
    (ratio_min, ratio_max): (f64, f64),
    first: usize,
    n_samples: usize,
    (dt_s, t_end_s): (f64, f64),
    t_stop_s: f64,
    pending: &mut Vec<(f64, State)>,
) -> Result<(), (f64, String)> {
    for k in first..n_samples {
        let tk = sample_time_s(k, dt_s, t_end_s);
        if tk > t_stop_s + 1e-9 * dt_s {
            break;
        }
        let mut yk = solver
            .interpolate(tk.min(t_stop_s))
            .map_err(|e| (tk, solver_failure(&e)))?;
        yk[R_G] = yk[R_G].clamp(ratio_min, ratio_max);
        pending.push((tk, yk));
    }
    Ok(())
}

/// The integrator's failure as a sentence.
fn solver_failure(e: &SolverError<f64, State>) -> String {
    match e {
        SolverError::BadInput { msg } => format!("the integrator rejected its input ({msg})"),
        SolverError::MaxSteps { t, .. } => {
            format!("the integrator reached its step limit at t = {t:.4} s")
        }
        SolverError::StepSize { t, .. } => format!(
            "the step size fell below what the integrator can resolve at t = {t:.4} s \
             (a discontinuity or very stiff dynamics there)"
        ),
        SolverError::Stiffness { t, .. } => format!(
            "the integrator detected stiffness at t = {t:.4} s; parameters.solver.method = \
             \"bdf\" is an implicit method for stiff runs"
        ),
        SolverError::OutOfBounds { t_interp, .. } => {
            format!("dense output was asked for at t = {t_interp:.4} s, outside the last step")
        }
        SolverError::LinearAlgebra { t, msg, .. } => {
            format!("a linear solve inside the implicit method failed at t = {t:.4} s ({msg})")
        }
        SolverError::NoLags | SolverError::InsufficientHistory { .. } => {
            "the integrator reported a delay-equation error on an ODE".to_string()
        }
    }
}

/// States must stay physical; a run that leaves the range fails instead of emitting NaN.
fn check_state(model: &Model, t_s: f64, y: &State) -> Result<(), String> {
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(format!("state {i} is not finite at t = {t_s}"));
    }
    let w_min = model.engine.stall_speed_rad_s();
    if y[W_IN] < w_min {
        return Err(format!(
            "engine stalled: speed {:.1} rad/s below {:.1} rad/s",
            y[W_IN], w_min
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SimulationRequest;
    use crate::sim::dynamics::{N_STATES, R_G};

    fn fig8(t_end_s: f64) -> Simulation {
        let mut req = SimulationRequest::named("paper_fig8");
        req.t_end_s = Some(t_end_s);
        req.start().unwrap()
    }

    #[test]
    fn the_step_budget_names_a_very_tight_tolerance() {
        let message = |rtol: f64| {
            let mut req = SimulationRequest::named("paper_fig8");
            req.t_end_s = Some(1.0);
            req.parameters.solver.rtol = Some(rtol);
            req.start().unwrap().too_many_steps(0.5).to_string()
        };
        let tight = message(1e-12);
        assert!(tight.contains("loosen parameters.solver.rtol"), "{tight}");
        let usual = message(1e-6);
        assert!(usual.contains("\"bdf\""), "{usual}");
        assert!(!usual.contains("loosen"), "{usual}");
    }

    #[test]
    fn a_non_finite_signal_fails_the_run() {
        // A heating value far below its range (the type refuses it now; schemathesis sent
        // 5e-324 when it only had to be positive): the fuel rate of the first sample is
        // infinite while every state is finite.
        let req = SimulationRequest::named("paper_fig8");
        let mut model = Model::try_from(&req.parameters).unwrap();
        model.fuel.map = crate::fuel::FuelMap::Willans {
            indicated_efficiency: 0.38,
            lower_heating_value_j_kg: 5e-324,
        };
        let sc = req.resolved_scenario().unwrap();
        let schedule = Schedule::new(&sc, &model, "scenario", Simulation::MAX_DURATION_S).unwrap();
        let mut sim = Simulation::new(model, schedule, 0.01);
        let e = sim.advance_to(f64::INFINITY).unwrap_err().to_string();
        assert!(e.contains("fuel_rate_g_s is not finite"), "{e}");
        assert_eq!(sim.time_s(), 0.0, "stopped before integrating");
        // The same run at the default heating value passes the check.
        let mut ok = fig8(0.5);
        ok.advance_to(f64::INFINITY).unwrap();
    }

    #[test]
    fn a_finite_difference_jacobian_counts_its_evaluations() {
        let mut evals = Evals::new();
        evals.function = 7;
        evals.jacobian = 2;
        assert_eq!(rhs_evaluations(&evals), 7 + 2 * (N_STATES + 1));
    }

    /// `dy0/dt = -y0`, written so that a negative `y0` (only a trial stage far off the
    /// solution gets there) makes the derivative NaN; the other states rest.
    struct NanBelowZero;

    impl ODE<f64, State> for NanBelowZero {
        fn diff(&self, _t: f64, y: &State, dydt: &mut State) {
            *dydt = [0.0; N_STATES];
            dydt[0] = -y[0].sqrt() * y[0].sqrt();
        }
    }

    fn toy_solver(h0: f64) -> impl OrdinaryNumericalMethod<f64, State> {
        let mut y0 = [0.0; N_STATES];
        y0[0] = 1.0;
        let mut solver = ExplicitRungeKutta::rkf45().rtol(1e-6).atol(1e-8).h0(h0);
        solver.init(&NanBelowZero, 0.0, 20.0, &y0).unwrap();
        solver
    }

    #[test]
    fn a_step_that_lands_on_nan_is_rejected_and_retried_shorter() {
        // The crate alone accepts the step: its error norm's `max` skips the NaN.
        let mut raw = toy_solver(10.0);
        raw.step(&NanBelowZero).unwrap();
        assert!(!matches!(raw.status(), Status::RejectedStep));
        assert!(raw.y()[0].is_nan());
        // Here it is a rejection, and the retry starts where the step started, shorter.
        let mut solver = toy_solver(10.0);
        let (attempt, rhs) = step_finite(&mut solver, &NanBelowZero, 20.0).unwrap();
        assert_eq!(attempt, Attempt::Rejected);
        assert!(rhs > 0);
        assert_eq!((solver.t(), solver.y()[0]), (0.0, 1.0));
        assert_eq!(solver.h(), NON_FINITE_RETRY_SHARE * 10.0);
        // Integrated on, the solution stays finite and on e^-t.
        let mut accepted = 0;
        while solver.t() < 20.0 {
            if solver.t() + solver.h() > 20.0 {
                solver.set_h(20.0 - solver.t());
            }
            let (attempt, _) = step_finite(&mut solver, &NanBelowZero, 20.0).unwrap();
            if attempt == Attempt::Accepted {
                accepted += 1;
                let y = solver.y()[0];
                assert!(y.is_finite(), "y = {y} at t = {}", solver.t());
                assert!(
                    (y - (-solver.t()).exp()).abs() < 1e-6,
                    "y = {y} at t = {}",
                    solver.t()
                );
            }
        }
        assert!(accepted > 0);
    }

    #[test]
    fn the_grid_counts_a_sample_a_rounding_error_away_as_on_it() {
        assert_eq!(samples_through(15.0, 0.01), 1501);
        // 0.3 / 0.1 = 2.9999999999999996
        assert_eq!(samples_through(0.3, 0.1), 4);
        assert_eq!(samples_through(0.0, 0.01), 1);
        assert_eq!(samples_through(0.0149, 0.01), 2);
        // A run's end off the grid is a sample of its own; on it (to rounding) it is not.
        assert_eq!(samples_in_run(14.5, 0.7), 22);
        assert_eq!(sample_time_s(21, 0.7, 14.5), 14.5);
        assert_eq!(samples_in_run(0.3, 0.1), 4);
        assert_eq!(sample_time_s(3, 0.1, 0.3), 0.3);
        assert_eq!(samples_in_run(15.0, 0.01), 1501);
        assert_eq!(samples_in_run(0.0149, 0.01), 3);
    }

    #[test]
    fn a_run_in_pieces_takes_the_steps_of_a_run_in_one() {
        let mut whole = fig8(6.0);
        whole.advance_to(f64::INFINITY).unwrap();
        let mut pieces = fig8(6.0);
        for t_s in [0.37, 2.5, 3.0, 5.2, 9.0] {
            pieces.advance_to(t_s).unwrap();
            // Whole segments: never short of the target, never past the segment holding it.
            assert!(pieces.time_s() >= t_s.min(6.0) && pieces.time_s() <= (t_s + 1.0).min(6.0));
        }
        assert!(pieces.is_done());
        assert_eq!(pieces.signals(), whole.signals());
        assert_eq!(pieces.stats(), whole.stats());
        assert_eq!(pieces.events(), whole.events());
        assert_eq!(pieces.state(), whole.state());
    }

    #[test]
    fn a_change_behind_the_run_rewinds_only_with_restarts() {
        // Without restarts (not a live run) a change applies from the next sample not yet
        // computed.
        let mut sim = fig8(6.0);
        sim.advance_to(3.5).unwrap();
        let computed = sim.signals().len();
        let t_s = sim
            .set_from_sample(100, Channel::TorqueDemand, 100.0)
            .unwrap();
        assert_eq!(t_s, sim.time_s().max(sim.next_sample_time_s()));
        assert_eq!(sim.signals().len(), computed);

        // With them it goes back to the segment start holding the sample.
        let mut sim = fig8(6.0);
        sim.keep_restarts();
        sim.advance_to(3.5).unwrap();
        let t_s = sim
            .set_from_sample(350, Channel::TorqueDemand, 100.0)
            .unwrap();
        assert!((t_s - 3.5).abs() < 1e-12);
        assert!(sim.time_s() <= 3.5 && sim.signals().len() <= 351);
        // Forgetting the restarts up to a sent sample keeps the one holding it.
        sim.forget_restarts_before(3.2);
        assert!(sim.restart_before(3.2).is_some());
        assert!(sim.restart_before(1.5).is_none());
    }

    #[test]
    fn ending_at_a_sample_ends_the_run_there() {
        let mut sim = fig8(6.0);
        sim.advance_to(4.2).unwrap();
        // No restarts to go back to: the samples are cut.
        sim.end_at_sample(300).unwrap();
        assert!(sim.is_done());
        assert_eq!(sim.signals().len(), 300);
        let mut sim = fig8(6.0);
        sim.end_at_sample(0).unwrap();
        assert_eq!(sim.signals().len(), 1, "at least the first sample");
    }

    #[test]
    fn a_chattering_run_names_the_events_it_switched_between() {
        let ev = |time_s: f64, event: ModeEventKind| ModeEvent { time_s, event };
        let mut events = vec![ev(1.0, ModeEventKind::UpshiftStarted)];
        for k in 0..30 {
            let t = 2.0 + 1e-6 * k as f64;
            events.push(ev(t, ModeEventKind::StandstillReleased));
            events.push(ev(t, ModeEventKind::Standstill));
        }
        let text = chattering_events(&events);
        assert_eq!(text, "standstill released, standstill since t = 2.0000 s");
        assert_eq!(chattering_events(&[]), "none");
    }

    #[test]
    fn failures_read_as_sentences() {
        let y = [1.0; N_STATES];
        let msg = solver_failure(&SolverError::StepSize { t: 1.25, y });
        assert!(msg.contains("t = 1.2500 s") && !msg.contains('['), "{msg}");
        let msg = solver_failure(&SolverError::Stiffness { t: 2.0, y });
        assert!(msg.contains("\"bdf\""), "{msg}");
        let sim = fig8(1.0);
        let e = sim.too_many_steps(0.5).to_string();
        assert!(e.contains("try parameters.solver.method = \"bdf\""), "{e}");
        let mut req = SimulationRequest::named("paper_fig8");
        req.parameters.solver.method = Method::Radau5;
        let e = req.start().unwrap().too_many_steps(0.5).to_string();
        assert!(
            e.contains("even for an implicit") && !e.contains("try"),
            "{e}"
        );
    }

    #[test]
    fn states_leaving_the_physical_range_fail_the_run() {
        let sim = fig8(1.0);
        let mut y = *sim.state();
        assert!(check_state(sim.model(), 0.0, &y).is_ok());
        y[R_G] = f64::NAN;
        assert!(
            check_state(sim.model(), 0.0, &y)
                .unwrap_err()
                .contains("not finite")
        );
        let mut y = *sim.state();
        y[W_IN] = 0.2 * sim.model().engine.idle_speed_rad_s;
        assert!(
            check_state(sim.model(), 0.0, &y)
                .unwrap_err()
                .contains("stalled")
        );
    }

    #[test]
    fn the_step_budget_grows_with_the_run_and_its_noise() {
        let short = fig8(1.0).max_steps();
        let long = fig8(10.0).max_steps();
        assert_eq!(long - short, 9_000);
        let mut req = SimulationRequest::named("paper_fig8");
        req.t_end_s = Some(1.0);
        req.parameters.sensor.slip_noise_std = 0.001;
        let noisy = req.start().unwrap().max_steps();
        assert_eq!(
            noisy - short,
            800,
            "4 per noise sample, 200 samples per second"
        );
    }
}
