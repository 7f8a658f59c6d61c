//! One integration segment: the system in a fixed mode as the ODE crate sees it, the guards
//! that end the mode, and the location of their crossing on the dense output.
//!
//! The crate's own `EventSolout` is not used: its Brent–Dekker variant loses the bracket and
//! returned event times where the event function was far from zero (seen on a brake
//! release against a torque step).

use std::cell::Cell;

use differential_equations::prelude::*;

use super::dynamics::{Mode, Motion, Point, RatioStop, State};
use super::mode::{CapacityCommand, ClutchState};
use crate::cycles::TracePiece;
use crate::model::Model;
use crate::params::DrivelineKind;
use crate::scenario::Modes;
use crate::scenario::{Schedule, Setpoints};
use crate::sensor::SlipNoise;

/// Shift rate away from a ratio stop at which the ratio leaves it (1/s).
const RATIO_RATE_LEAVE_STOP_PER_S: f64 = 1e-3;
/// Puts the controller's thrust (N) on the scale of a shift rate (1/s) in the stop guards;
/// only its sign matters to the mode, the scale keeps the guard's root well conditioned.
const THRUST_GUARD_SCALE_PER_N: f64 = 1e-6;

/// A slipping clutch's slip may go this far against its direction before it counts as
/// reversed. A slip speed that touches zero and turns back (a clutch of no capacity yet,
/// while the on-coming one of a shift fills) would otherwise end the mode at every restart:
/// the chatter trap of MODEL.md §11. It moves a crossing by the time the slip needs for
/// 1e-6 rad/s; a clutch that locks is put on exactly zero slip.
const CLUTCH_SLIP_BAND_RAD_S: f64 = 1e-6;

/// The same for an open clutch (commanded to zero): its slip turning matters only to the
/// shift strategy, which acts on its zero crossing, and near the synchronous point its slip
/// hovers about zero (a car braking through the downshift's speed); a wider band keeps
/// those wiggles from ending the mode at every step. It moves a shift's start by the time
/// the slip needs for 0.05 rad/s (well under a millisecond in a launch).
const OPEN_CLUTCH_SLIP_BAND_RAD_S: f64 = 0.05;

/// How far a slipping clutch under `command` may slip against its direction before its
/// slip counts as reversed.
#[inline]
pub fn slip_band_rad_s(command: CapacityCommand) -> f64 {
    if command == CapacityCommand::Zero {
        OPEN_CLUTCH_SLIP_BAND_RAD_S
    } else {
        CLUTCH_SLIP_BAND_RAD_S
    }
}

/// Which guard of a mode ends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guard {
    /// Standstill held or motion in its direction.
    Motion = 0,
    /// The lower ratio stop (reached, or left).
    RatioLow = 1,
    /// The upper ratio stop (reached, or left).
    RatioHigh = 2,
    /// C1 locked (its torque within capacity) or slipping (in its direction).
    ClutchC1 = 3,
    /// The same for C2.
    ClutchC2 = 4,
    /// The end of a capacity ramp (a kink the integrator should not step over), or the
    /// time a pending shift starts.
    Handover = 5,
}

/// Number of guards.
pub const N_GUARDS: usize = 6;

impl Guard {
    const ALL: [Guard; N_GUARDS] = [
        Guard::Motion,
        Guard::RatioLow,
        Guard::RatioHigh,
        Guard::ClutchC1,
        Guard::ClutchC2,
        Guard::Handover,
    ];

    /// The guard of clutch `i` (0: C1, 1: C2).
    pub fn clutch(i: usize) -> Guard {
        if i == 0 {
            Guard::ClutchC1
        } else {
            Guard::ClutchC2
        }
    }
}

/// The system during one segment (fixed mode).
pub struct Segment<'a> {
    model: &'a Model,
    schedule: &'a Schedule,
    noise: &'a SlipNoise,
    mode: Mode,
    /// Start of the segment: the setpoint changes up to here are in force.
    t0_s: f64,
    /// The setpoints when no ramp runs in the segment (they then hold until its end).
    fixed: Option<Setpoints>,
    /// The trace's piece the target follows in the segment, if the run follows a trace.
    trace_piece: Option<TracePiece>,
    /// Whether the run may shift modes (fixed for the run).
    modes: Modes,
    /// The integrator's last evaluation, `(t, y, point)`: a non-FSAL method evaluates the
    /// derivative at the end of every accepted step, where the step loop needs the whole
    /// point (guards, summary) at the same `(t, y)` (see [`Self::point_after_step`]).
    last: Cell<Option<(f64, State, Point)>>,
}

impl<'a> Segment<'a> {
    pub fn new(
        model: &'a Model,
        schedule: &'a Schedule,
        noise: &'a SlipNoise,
        mode: Mode,
        t0_s: f64,
    ) -> Self {
        let fixed = (!schedule.ramping_at(t0_s)).then(|| schedule.at(t0_s));
        let trace_piece = schedule.trace().map(|tr| tr.piece_since(t0_s));
        Self {
            modes: schedule.modes(),
            model,
            schedule,
            noise,
            mode,
            t0_s,
            fixed,
            trace_piece,
            last: Cell::new(None),
        }
    }

    /// The model at `t_s` in this segment's mode.
    #[inline]
    pub fn point(&self, t_s: f64, y: &State) -> Point {
        self.point_in(self.mode, t_s, y)
    }

    /// [`Self::point`] at the end of an accepted step: the integrator's own evaluation
    /// there if it made one at exactly `(t_s, y)` (the model is a pure function of them,
    /// so the result is the same bit for bit), else a new one. Saves one evaluation of
    /// about seven per step.
    pub fn point_after_step(&self, t_s: f64, y: &State) -> Point {
        match self.last.get() {
            Some((tl, yl, p))
                if same_bits(tl, t_s) && yl.iter().zip(y).all(|(a, b)| same_bits(*a, *b)) =>
            {
                p
            }
            _ => self.point(t_s, y),
        }
    }

    /// The model at `t_s` with this segment's setpoints, in `mode`.
    #[inline]
    pub fn point_in(&self, mode: Mode, t_s: f64, y: &State) -> Point {
        let target = self.trace_piece.map(|piece| piece.at(t_s));
        let sp = match self.fixed {
            Some(fixed) => Setpoints {
                speed_target: target,
                ..fixed
            },
            None => self.schedule.at_since_with_target(t_s, self.t0_s, target),
        };
        self.model.point(t_s, y, &sp, mode, self.noise.at(t_s))
    }

    /// Guards of the current mode at `t_s`, each positive while the mode holds (indexed
    /// by [`Guard`]).
    pub fn guards(&self, t_s: f64, p: &Point) -> [f64; N_GUARDS] {
        let [motion, lo, hi] = self.motion_and_ratio_guards(p);
        if self.model.driveline == DrivelineKind::TcCvt {
            let [stick, command, ramp] = self.lockup_guards(t_s, p);
            return [motion, lo, hi, stick, command, ramp];
        }
        let [c1, c2] = self.clutch_guards(p);
        let handover = self
            .mode
            .clutches
            .command
            .iter()
            .map(|c| match c {
                CapacityCommand::RampDown { from_s } => {
                    from_s + self.model.clutches.handover_s - t_s
                }
                _ => f64::INFINITY,
            })
            .fold(f64::INFINITY, f64::min)
            .min(
                self.mode
                    .clutches
                    .pending_shift_s
                    .map_or(f64::INFINITY, |at_s| at_s - t_s),
            );
        [motion, lo, hi, c1, c2, handover]
    }

    /// A locked clutch holds while the torque it carries is within its capacity; a
    /// slipping one while it slips in its direction (one-directional: its guard starts
    /// positive after every event that set it). Low-only runs have no clutch events.
    fn clutch_guards(&self, p: &Point) -> [f64; 2] {
        if self.modes == Modes::LowOnly {
            return [f64::INFINITY; 2];
        }
        let s = &p.sample;
        let torque = [s.torque_clutch_c1_nm, s.torque_clutch_c2_nm];
        let slip = [s.slip_speed_clutch_c1_rad_s, s.slip_speed_clutch_c2_rad_s];
        let capacity = [s.capacity_clutch_c1_nm, s.capacity_clutch_c2_nm];
        let mut g = [0.0; 2];
        for (i, gi) in g.iter_mut().enumerate() {
            *gi = match self.mode.clutches.state(i) {
                ClutchState::Locked => capacity[i] - torque[i].abs(),
                ClutchState::Slipping(dir) => {
                    dir.sign() * slip[i] + slip_band_rad_s(self.mode.clutches.command[i])
                }
            };
        }
        g
    }

    /// The TC-CVT's lock-up clutch (in the slots of C1, C2 and the handover): locked while
    /// its torque is within capacity, slipping in its direction; its command engages above
    /// the engage speed with the speed ratio above its threshold and releases below the
    /// release speed; the end of the engagement ramp is a kink.
    fn lockup_guards(&self, t_s: f64, p: &Point) -> [f64; 3] {
        let s = &p.sample;
        let cv = &self.model.converter;
        let command = self.mode.clutches.command[0];
        let stick = match self.mode.clutches.c1 {
            _ if crate::sim::tc::lockup_open(self.mode, s.capacity_lockup_nm) => f64::INFINITY,
            ClutchState::Locked => p.lockup_hold_nm,
            ClutchState::Slipping(dir) => {
                dir.sign() * (s.engine_speed_rad_s - s.turbine_speed_rad_s)
                    + slip_band_rad_s(command)
            }
        };
        let v = s.vehicle_speed_m_s;
        let switch = match command {
            // A converter without lock-up.
            CapacityCommand::Zero if cv.lockup_capacity_nm == 0.0 => f64::INFINITY,
            CapacityCommand::Zero => {
                let sr = s.turbine_speed_rad_s / s.engine_speed_rad_s.max(1e-9);
                // With the engine fast enough to stay above the release speed.
                (cv.lockup_engage_speed_m_s - v)
                    .max(cv.lockup_speed_ratio - sr)
                    .max(cv.lockup_engine_speed_min_rad_s - s.engine_speed_rad_s)
            }
            _ => (v - cv.lockup_release_speed_m_s)
                .min(s.engine_speed_rad_s - cv.lockup_release_engine_speed_rad_s),
        };
        let ramp = match command {
            CapacityCommand::RampUp { from_s } => from_s + cv.lockup_ramp_s - t_s,
            _ => f64::INFINITY,
        };
        [stick, switch, ramp]
    }

    fn motion_and_ratio_guards(&self, p: &Point) -> [f64; 3] {
        let var = &self.model.variator;
        let s = &p.sample;
        let motion = match self.mode.motion {
            // A TC-CVT's belt slipping at rest (its turbine turning forward) grips when the
            // turbine slows into the slip's regularisation band (below it the regularised
            // traction fades, while a gripping belt carries its torque statically): the same
            // slot, the event tells the two apart.
            Motion::Held if s.turbine_speed_rad_s != 0.0 => (-p.departure_push_nm())
                .min(s.turbine_speed_rad_s - self.model.tc_grip_speed_rad_s(s.ratio_geometric)),
            Motion::Held => -p.departure_push_nm(),
            // A fresh departure starts at exactly 0; `+ 0.0` keeps that from reading as -0.
            Motion::Moving(dir) => dir.sign() * s.output_speed_rad_s + 0.0,
        };
        let (lo, hi) = match self.mode.ratio {
            RatioStop::Free => (
                s.ratio_geometric - var.ratio_min,
                var.ratio_max - s.ratio_geometric,
            ),
            // The ratio leaves a stop once the forces shift it away at a real rate (with
            // the thrust into the stop dropped, the forces settle on equilibrium and the free
            // rate creeps to zero, and a zero threshold would chatter on it) and the slip
            // controller no longer pushes into it. While it still does, leaving would give
            // the thrust back, shift the ratio straight into the stop again and chatter: the
            // ratio rests on the stop (the sliding mode of the two).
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

    /// The guard closest to (or furthest past) its crossing.
    pub fn first_guard(&self, t_s: f64, p: &Point) -> Guard {
        let g = self.guards(t_s, p);
        Guard::ALL
            .into_iter()
            .min_by(|&a, &b| g[a as usize].total_cmp(&g[b as usize]))
            .unwrap_or(Guard::Motion)
    }

    /// The event function at a point already evaluated (the smallest guard).
    pub fn event_at(&self, t_s: f64, p: &Point) -> f64 {
        min_of(self.guards(t_s, p))
    }

    /// The earliest guard to reach zero ends the mode: their minimum is continuous.
    pub fn event(&self, t_s: f64, y: &State) -> f64 {
        self.event_at(t_s, &self.point(t_s, y))
    }

    /// The smallest of the guards in `crossed` at `(t_s, y)`: the event function of a step
    /// over which those guards crossed.
    pub fn event_of(&self, crossed: &Crossed, t_s: f64, y: &State) -> f64 {
        crossed.min_of(&self.guards(t_s, &self.point(t_s, y)))
    }
}

/// The guards that crossed zero over one step, each judged on its own values at the
/// step's ends: from positive to zero or below, or from exactly zero to below it (a ratio
/// that left its stop pushed back into it within the step). A guard that sits at zero at
/// the step's start and grows (the ratio guard just after the ratio left its stop) did
/// not cross, even if another one did: judged on their minimum, such a step located its
/// event at its start, where the zero guard is the smallest, and resolved it as that
/// guard's (UDDS at 1700 kg: a C2 crossing read as the ratio meeting its stop again, then
/// leaving it, 10 000 times at one instant).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crossed([bool; N_GUARDS]);

impl Crossed {
    /// The guards that crossed from `before` to `after`.
    pub fn between(before: &[f64; N_GUARDS], after: &[f64; N_GUARDS]) -> Self {
        Self(std::array::from_fn(|i| {
            let (a, b) = (before[i], after[i]);
            (a > 0.0 && b <= 0.0) || (a == 0.0 && b < 0.0)
        }))
    }

    pub fn any(&self) -> bool {
        self.0.iter().any(|&c| c)
    }

    /// The smallest of these guards' values (infinite if none crossed).
    pub fn min_of(&self, g: &[f64; N_GUARDS]) -> f64 {
        g.iter()
            .zip(self.0)
            .filter(|&(_, c)| c)
            .fold(f64::INFINITY, |m, (&v, _)| m.min(v))
    }

    /// Of these guards, the one closest to (or furthest past) its crossing in `g`.
    pub fn first(&self, g: &[f64; N_GUARDS]) -> Option<Guard> {
        Guard::ALL
            .into_iter()
            .filter(|&k| self.0[k as usize])
            .min_by(|&a, &b| g[a as usize].total_cmp(&g[b as usize]))
    }
}

fn min_of(g: [f64; N_GUARDS]) -> f64 {
    g.into_iter().fold(f64::INFINITY, f64::min)
}

/// Bitwise equality (`-0.0` and `0.0` differ, since `signum` tells them apart).
#[inline]
fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

impl ODE<f64, State> for Segment<'_> {
    fn diff(&self, t: f64, y: &State, dydt: &mut State) {
        let p = self.point(t, y);
        *dydt = p.derivative;
        self.last.set(Some((t, *y, p)));
    }
}

/// Time in `[t_prev_s, t_s]` where the first of the `crossed` guards reaches zero, by
/// Brent's method on the dense output; the later end of the final bracket, so the guard
/// there is already crossed.
pub fn locate_event<S>(
    seg: &Segment,
    solver: &mut S,
    crossed: &Crossed,
    t_prev_s: f64,
    t_s: f64,
) -> Result<f64, String>
where
    S: Interpolation<f64, State>,
{
    let mut g = |tau: f64| match solver.interpolate(tau) {
        Ok(y) => seg.event_of(crossed, tau, &y),
        Err(_) => f64::NAN,
    };
    let mut conv = roots::SimpleConvergency {
        eps: 1e-13 * t_s.abs().max(1.0),
        max_iter: 100,
    };
    // A guard at exactly zero at the step's start (a standstill just left, a ratio just
    // off its stop) that rose into its mode and came back through zero within the step
    // crossed where it came back, not at the start: the bracket then starts where it is
    // highest on a few points of the step. Located at the start, the event met the same
    // state again at the same instant (UDDS at 766 s with 0.34 m wheels: a car that had
    // stopped as the trace relaunched rolled back for microseconds while its torque
    // reversed, and "direction reversed" repeated 10 000 times). A guard that went
    // straight below zero keeps its crossing at the start.
    // Just after the start the guard's sign is its rate's there (the dense output's slope),
    // which a rollback lasting microseconds leaves no probe to see.
    let mut t_from_s = t_prev_s;
    if g(t_prev_s) == 0.0 {
        const PROBES: usize = 16;
        let just_after_s = t_prev_s + 1e-6 * (t_s - t_prev_s);
        let mut highest = g(just_after_s);
        if highest > 0.0 {
            t_from_s = just_after_s;
        }
        for k in 1..PROBES {
            let tau = t_prev_s + (t_s - t_prev_s) * k as f64 / PROBES as f64;
            let v = g(tau);
            if v > highest {
                (highest, t_from_s) = (v, tau);
            }
        }
    }
    let root = roots::find_root_brent(t_from_s, t_s, &mut g, &mut conv).map_err(|e| {
        let why = match e {
            roots::SearchError::NoBracketing => "the guard does not change sign over the step",
            roots::SearchError::NoConvergency => {
                "Brent's method did not converge in 100 iterations"
            }
            roots::SearchError::ZeroDerivative => "the guard is flat there",
        };
        format!(
            "the time of a mode change between {t_prev_s} s and {t_s} s could not be located: {why}"
        )
    })?;
    // Step just past the crossing when the root landed on its positive side.
    let mut te = root;
    let mut step_s = 1e-12 * t_s.abs().max(1.0);
    while g(te) > 0.0 && te < t_s {
        te = (te + step_s).min(t_s);
        step_s *= 2.0;
    }
    Ok(te)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SimulationRequest;
    use crate::sim::dynamics::{Direction, R_G};

    /// The fig-8 model at rest at t = 0 and its schedule.
    fn setup() -> (Model, Schedule, State, Mode) {
        let req = SimulationRequest::named("paper_fig8");
        let model = Model::try_from(&req.parameters).unwrap();
        let sc = req.resolved_scenario().unwrap();
        let schedule = Schedule::new(&sc, &model, "scenario", 600.0).unwrap();
        let (x, mode) = model.initial_state(&schedule.at(0.0));
        (model, schedule, x, mode)
    }

    #[test]
    fn guards_hold_at_rest_and_point_the_right_way() {
        let (model, schedule, x, mode) = setup();
        let noise = model.sensor.noise(15.0);
        assert_eq!(mode.motion, Motion::Held);
        let seg = Segment::new(&model, &schedule, &noise, mode, 0.0);
        let g = seg.guards(0.0, &seg.point(0.0, &x));
        assert!(g.iter().all(|&v| v > 0.0), "{g:?}");
        // The event function is the smallest guard.
        assert_eq!(seg.event(0.0, &x), min_of(g));

        // Moving forward at zero speed: the motion guard is exactly at its crossing; on
        // the low stop, a ratio below it is past the guard.
        let moving = Mode {
            motion: Motion::Moving(Direction::Forward),
            ratio: RatioStop::Free,
            ..mode
        };
        let seg = Segment::new(&model, &schedule, &noise, moving, 0.0);
        let mut y = x;
        y[R_G] = model.variator.ratio_min - 1e-3;
        let p = seg.point(0.0, &y);
        assert_eq!(seg.guards(0.0, &p)[Guard::Motion as usize], 0.0);
        assert!(seg.guards(0.0, &p)[Guard::RatioLow as usize] < 0.0);
        assert_eq!(seg.first_guard(0.0, &p), Guard::RatioLow);
    }
}
