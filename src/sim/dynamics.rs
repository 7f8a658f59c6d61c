//! The driveline's right-hand side (MODEL.md §3–6, §11–12): engine and vehicle inertias
//! linked by the GN-CVT in Low, overlap or High mode, with the controller, hydraulics,
//! clutches, engine and fuel in the loop, as a hybrid system.
//!
//! Continuous state (SI): engine speed, output speed, geometric ratio, the two pulley
//! pressures, engine torque, the engine PI integrator, the two clutch capacities, and
//! quadratures for the energy balance of MODEL.md §10, fuel and distance. Discrete mode
//! ([`Mode`]): standstill or motion, ratio stops, and the clutches. Mode changes are events
//! found by the integrator, so `w_out` is exactly 0 while held, the ratio exactly at its
//! stop while resting there, and a locked clutch slips exactly not at all.

use super::mode::{ClutchState, DriveState, PowerFlow};
pub use super::mode::{Direction, Mode, Motion, RatioStop};
use super::signals::Sample;
use crate::control;
use crate::driveline::{HighMode, LowMode, OverlapMode, PowerPath, ShaftTorques};
use crate::driver::IntegralRate;
use crate::engine::Engine;
use crate::model::Model;
use crate::params::DrivelineKind;
use crate::scenario::{Modes, Setpoints};
use crate::variator::hydraulics::pressure_rate_pa_s;
use crate::variator::loss::torque_pri_nm;
use crate::variator::traction::{
    mu_eff_from_torque, relaxed_torque_sec_nm, slip, slip_rate_per_s, torque_sec_nm,
};

pub const W_IN: usize = 0;
pub const W_OUT: usize = 1;
pub const R_G: usize = 2;
pub const P_PRI: usize = 3;
pub const P_SEC: usize = 4;
pub const T_ENG: usize = 5;
pub const I_ENG: usize = 6;
pub const E_ENG: usize = 7;
pub const E_SLIP: usize = 8;
pub const E_TLOSS: usize = 9;
pub const E_ROAD: usize = 10;
pub const E_BRAKE: usize = 11;
/// Capacities of C1 and C2 (kN m).
pub const CAP_C1: usize = 12;
pub const CAP_C2: usize = 13;
pub const E_CLUTCH: usize = 14;
/// Fuel burnt (g).
pub const M_FUEL: usize = 15;
/// Distance driven (m, signed).
pub const DIST: usize = 16;
/// The driver's speed-error integral (m).
pub const DRV_INT: usize = 17;
/// The squared speed error against the trace, integrated (m²/s).
pub const ERR2: usize = 18;
/// TC-CVT: turbine (= primary pulley) speed; the GN-CVT leaves it at 0.
pub const W_TURB: usize = 19;
/// TC-CVT: the integrator of the engine torque's PI correction (N m).
pub const I_TQ: usize = 20;
/// TC-CVT: converter heat (kJ).
pub const E_CONV: usize = 21;
pub const N_STATES: usize = 22;

/// The actuator lags (pulley pressures, engine torque, clutch capacities) and the
/// controllers' integrators (engine speed, driver, the TC-CVT's torque correction): states
/// that reach the run's figures only through the speeds they drive, integrated at
/// `parameters.solver.lag_tolerance_factor` times the run's tolerances
/// ([`crate::sim::solver::SolverConfig::tolerances`]).
pub const LAG_STATES: [usize; 8] = [P_PRI, P_SEC, T_ENG, I_ENG, CAP_C1, CAP_C2, DRV_INT, I_TQ];

/// Share of C1's capacity the controller's output-torque demand may load it with in Low
/// (see `Model::clutch_protected_demand_nm`): the rest covers the slip loop's torque
/// overshoot over the demand.
pub const C1_PROTECTION_SHARE: f64 = 0.8;

/// How fast the coordinated control lets an engine below idle speed recover (s): the
/// acceleration `(w_idle - w_in) / IDLE_RECOVERY_S` is always inside its torque window.
pub const IDLE_RECOVERY_S: f64 = 0.1;

/// Pressures are integrated in bar so that all states share one absolute tolerance scale.
pub const PA_PER_STATE: f64 = 1e5;
/// Energies are integrated in kJ for the same reason.
pub const J_PER_STATE: f64 = 1e3;
/// Clutch capacities are integrated in kN m.
pub const NM_PER_STATE: f64 = 1e3;

pub type State = [f64; N_STATES];

/// Everything at one instant: the output signals, the state derivative and what the mode
/// guards need. One function computes it, so the integrator, the output samples and the
/// invariant checks can never disagree.
#[derive(Debug, Clone, Copy, Default)]
pub struct Point {
    pub sample: Sample,
    /// Held: `|T_out - T_grade| - (T_roll + T_brake,cap)`; the vehicle leaves standstill
    /// once it exceeds [`DEPARTURE_MARGIN_NM`] (see [`Point::departure_push_nm`]).
    pub unhold_margin_nm: f64,
    /// Unconstrained shift rate (positive towards OD).
    pub ratio_rate_free_per_s: f64,
    /// The slip controller's shift thrust before the stop drops it (positive towards OD).
    pub shift_thrust_n: f64,
    /// A locked TC-CVT lock-up: how far it holds (its stick guard, set by `Model::point`),
    /// else infinite.
    pub lockup_hold_nm: f64,
    pub derivative: State,
}

impl Point {
    /// Held: how far the net push exceeds what holds the car, past [`DEPARTURE_MARGIN_NM`];
    /// the car leaves rest where it is positive (the held mode's guard, the check at an
    /// arrival and the TC-CVT's grip check all read it here).
    #[inline]
    pub fn departure_push_nm(&self) -> f64 {
        self.unhold_margin_nm - DEPARTURE_MARGIN_NM
    }
}

/// The clamping that carries torque, in secondary terms: `min(F_sec, F_pri / kappa)`.
///
/// Eq. 12–13 define `mu_eff` on `F_sec` as measured on the bench, where the primary holds
/// the ratio with `F_pri = kappa F_sec`, so at equilibrium this is exactly `F_sec`. MODEL.md
/// does not say which force carries the torque while shifting; physically the belt slips on
/// the pulley with the smaller clamping, and the Fig. 7 controller is built on that ("the
/// clamp force is always the lower of the two pulley forces", the shift force on top of it
/// only shifts). Using `F_sec` alone would let every downshift raise the torque capacity
/// with the shift force (a 40–60 % torque overshoot on the fig-8 launch, feeding back through
/// the engine load), which contradicts the paper's torque-limited launch.
#[inline]
pub fn clamping_effective_n(force_pri_n: f64, force_sec_n: f64, kappa: f64) -> f64 {
    force_sec_n.min(force_pri_n / kappa)
}

/// The variator stage: forces, traction, torques and the free shift rate at one state.
#[derive(Debug, Clone, Copy)]
pub(super) struct BeltStage {
    pub(super) slip: f64,
    pub(super) force_pri_n: f64,
    pub(super) force_sec_n: f64,
    pub(super) radius_sec_m: f64,
    pub(super) mu_eff: f64,
    pub(super) mu_max: f64,
    pub(super) kappa: f64,
    pub(super) torque_sec_nm: f64,
    pub(super) torque_loss_nm: f64,
    pub(super) torque_pri_nm: f64,
    pub(super) ratio_rate_free_per_s: f64,
    /// `dT_sec/ds` of the traction curve at the present slip, `K dmu_eff/ds`.
    pub(super) torque_per_slip_nm: f64,
    /// What the belt can carry, `K mu_max`.
    pub(super) capacity_nm: f64,
}

impl BeltStage {
    /// The stage with the belt carrying `t_sec` (and the primary the torque that goes with
    /// it at ratio `r_g` and primary speed `w_pri`).
    #[inline(always)]
    pub(super) fn with_torque_sec(mut self, t_sec: f64, r_g: f64, w_pri: f64) -> Self {
        self.torque_sec_nm = t_sec;
        self.torque_pri_nm = torque_pri_nm(r_g, t_sec, self.torque_loss_nm, w_pri);
        self
    }

    /// The geometric ratio's rate: the free shift rate, 0 while the ratio rests on a stop
    /// (it leaves the stop by an event).
    #[inline(always)]
    pub(super) fn ratio_rate_per_s(&self, ratio: RatioStop) -> f64 {
        if ratio == RatioStop::Free {
            self.ratio_rate_free_per_s
        } else {
            0.0
        }
    }
}

/// The controller stage (Fig. 7): measured slip, feedforward, thrust and pressure references.
#[derive(Debug, Clone, Copy)]
struct ControlStage {
    slip_measured: f64,
    slip_target: f64,
    force_clamp_n: f64,
    /// Thrust the slip controller asks for, before a stop drops it.
    thrust_wanted_n: f64,
    /// Engine accelerations the variator can follow (unbounded without coordination).
    engine_accel_window_rad_s2: (f64, f64),
    pressure_pri_ref_pa: f64,
    pressure_sec_ref_pa: f64,
}

/// What the demand asks of the belt, computed once per evaluation for the controller and
/// the coordinated control's estimate (see `Model::belt_demand`).
#[derive(Debug, Clone, Copy)]
struct BeltDemand {
    /// The slip to hold (signed by the power flow, faded near zero demand).
    slip_target: f64,
    /// The clamp-force feedforward for the belt torque the power flow needs for the demand.
    force_clamp_ff_n: f64,
}

/// The ratio motion the vehicle and the engine ask for (see `Model::ratio_motion`).
#[derive(Debug, Clone, Copy)]
struct RatioMotion {
    /// `A` in `dr_w/dt = A + B dw_in/dt`.
    rate_fixed_engine_per_s: f64,
    /// `B`.
    rate_per_engine_accel: f64,
    /// The engine's acceleration the feedforward follows (with the demand's load under
    /// coordination, see `Model::point_on`).
    engine_accel_rad_s2: f64,
    /// The product's coordinated control in force (`ControllerParams::coordinated_control`).
    coordinated: bool,
}

/// What the friction brake is asked for at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum BrakeCommand {
    /// An application in `[0, 1]` of the brake's capacity.
    Applied(f64),
    /// Bring the moving car to rest at `decel_out_rad_s2` (> 0, at the output shaft): the
    /// brake takes whatever the driveline, grade and road load leave, within its capacity
    /// (see [`crate::driver`]). `base` is the application for the inertia alone, which
    /// stands in where the brake is needed before the driveline's torque is known.
    Stop { decel_out_rad_s2: f64, base: f64 },
    /// A TC-CVT driver's brake on a speed trace: the application `base` for the force the
    /// driver wants, and the driveline's push on the car up to [`PUSH_PER_APPLICATION`]
    /// times that (see [`Model::brake_command`]).
    AgainstDrive { base: f64 },
}

/// How much of the driveline's push a TC-CVT's braking driver takes on top of the law's
/// application, per unit of that application: the whole push once the law asks for a
/// twentieth of it, in proportion below (so the brake stays continuous where braking
/// begins). With 1 (the push up to as much again, 2026-12-21 morning) the law's small
/// applications at the end of a stop left a light car's creep to the PI: a 900 kg TC-CVT
/// 2 km/h behind every stop of UDDS (4.9 s off the trace; 0.0 s now), the 1500 kg car 8.5 s
/// on WLTC (0.2 s). The whole push at once (no proportion) made the brake jump where it
/// begins: 35–160 % more steps. Twenty takes the same steps as one (BENCHMARKS.md).
pub const PUSH_PER_APPLICATION: f64 = 20.0;

/// The torque at the output (N m) by which the net push must exceed what holds a standing
/// car before it leaves rest (the held mode's guard and the check at an arrival). With 0 a
/// car whose driveline settled on the margin itself (a GN-CVT on 7 %, its driver's demand
/// rising at walking pace as the trace crawls off a stop: UDDS at 1300 kg, 1243.97 s) left
/// rest with an acceleration of 4e-8 m/s², met rest again within its first step and left
/// again, 10 000 times at one instant ("too many mode changes"; margins of 1e-3 and 1e-2
/// N m only slowed the cycle to 3 and 20 microseconds). At 0.1 N m (1.3 N at the tyres of
/// the default car, under 1 % of its rolling resistance) that car leaves with 1e-3 m/s² and
/// creeps off the stop in about 100 stick-slip cycles over 0.05 s, and every cycle × mass ×
/// grade batch of BENCHMARKS.md runs to its end.
pub const DEPARTURE_MARGIN_NM: f64 = 0.1;

impl BrakeCommand {
    /// The application the controllers read ahead of the driveline.
    #[inline]
    pub(super) fn base(self) -> f64 {
        match self {
            Self::Applied(b) | Self::Stop { base: b, .. } | Self::AgainstDrive { base: b } => b,
        }
    }

    /// Whether the brake's torque depends on the driveline's (so the car's acceleration is
    /// piecewise linear in the belt torque, with kinks where the brake saturates).
    #[inline]
    pub(super) fn takes_the_push(self) -> bool {
        !matches!(self, Self::Applied(_))
    }
}

/// The output speed above which Low's slip target on the minimum clamping carries the
/// feedforward's share in full (see `Model::slip_target_on_floor`); below it the share
/// blends linearly into the plain target at rest (10 rad/s: 2.7 km/h with the default
/// wheels and final drive). Measured over the batches of BENCHMARKS.md: 5 rad/s let UDDS
/// at 1700 kg up 5 % chatter between rest and motion at 766 s; 10 and 20 ran every run,
/// 10 with the less macro slip.
pub const LOW_SHARE_FULL_SPEED_RAD_S: f64 = 10.0;

/// The rigid belt torque: the root of the slip's rate `slip_rate(T)` (decreasing in `T`),
/// from the rate `rate` and slope `per_nm` at `t`. The micro-slip relaxation takes it as
/// the torque that keeps the slip where it is, from one linearisation at `t` (exact where
/// the rate is affine in `T`). A brake that takes the driveline's push makes the rate
/// piecewise linear, and a linearisation on the piece of `t` can miss the root by the
/// whole push: a TC-CVT's creep at rest against a brake of twice its own application
/// (the brake saturating beyond the push it takes) gave a torque 2 N m above the stall's,
/// the turbine decelerating at -17 rad/s^2 while the car accelerated, the slip crossed
/// zero at once and the car stopped and left again 10 000 times (a stop-and-go crawl).
/// Checks the linear estimate and, off the root, takes Newton steps with the local slope
/// (at most [`RIGID_TORQUE_NEWTON_STEPS`]; piecewise linear, each lands on the root of its
/// piece). `None`: the linear estimate is the root (to rounding), or a step failed.
/// (`!(x > y)` keeps a NaN of a trial stage on the linear estimate.)
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn rigid_torque_sec_nm(
    slip_rate: &impl Fn(f64) -> f64,
    t: f64,
    rate: f64,
    per_nm: f64,
) -> Option<f64> {
    if !(per_nm < 0.0) {
        return None;
    }
    let mut t_r = t - rate / per_nm;
    let mut r = slip_rate(t_r);
    let tol = 1e-9 * rate.abs().max(1e-9);
    if !(r.abs() > tol) {
        return None;
    }
    for _ in 0..RIGID_TORQUE_NEWTON_STEPS {
        let slope = slip_rate_slope_per_nm(slip_rate, t_r, r);
        if !(slope < 0.0) {
            break;
        }
        t_r -= r / slope;
        r = slip_rate(t_r);
        if !(r.abs() > tol) {
            break;
        }
    }
    t_r.is_finite().then_some(t_r)
}

/// The slope of the slip's rate in the belt torque at `t` (where the rate is `rate`), by a
/// forward difference of 1 N m plus 0.1 % of the torque.
#[inline(always)]
fn slip_rate_slope_per_nm(slip_rate: &impl Fn(f64) -> f64, t: f64, rate: f64) -> f64 {
    let delta_nm = 1.0 + 1e-3 * t.abs();
    (slip_rate(t + delta_nm) - rate) / delta_nm
}

/// Newton steps of [`rigid_torque_sec_nm`] past the linear estimate: the brake laws have
/// at most two kinks.
const RIGID_TORQUE_NEWTON_STEPS: usize = 3;

/// The vehicle stage: road load, brake and output acceleration.
#[derive(Debug, Clone, Copy)]
pub(super) struct VehicleStage {
    pub(super) torque_road_nm: f64,
    pub(super) torque_brake_nm: f64,
    /// The brake's application in `[0, 1]`.
    pub(super) brake: f64,
    pub(super) accel_out_rad_s2: f64,
    pub(super) unhold_margin_nm: f64,
}

/// What the stages see of the shafts and the driver at one instant.
#[derive(Debug, Clone, Copy)]
struct Speeds {
    engine_rad_s: f64,
    output_rad_s: f64,
    secondary_rad_s: f64,
    ratio_speed: f64,
}

/// The arguments of one evaluation.
#[derive(Clone, Copy)]
struct Instant<'a> {
    t_s: f64,
    x: &'a State,
    sp: &'a Setpoints,
    mode: Mode,
    noise: f64,
    /// Capacities of C1 and C2.
    capacity_nm: [f64; 2],
    /// On a speed trace: the rate of the driver's speed-error integral.
    driver_integral: Option<IntegralRate>,
}

/// The overlap's engine floor fades out over this top share of the engine's speed range
/// (below `engine.speed_max_rad_s`), where the speed controller must hold the engine back.
const OVERLAP_FLOOR_TOP_BAND: f64 = 0.05;

/// The demand as the controller uses it: the driver's, capped to the engine's power when
/// the engine speed is automatic, and the engine speed setpoint in force.
#[derive(Debug, Clone, Copy)]
struct Demand {
    torque_out_nm: f64,
    engine_speed_rad_s: f64,
}

impl Model {
    /// Evaluate the model at time `t_s`, state `x`, setpoints `sp` and `mode`, with slip
    /// sensor noise `noise` (already sampled for the instant). The driveline state picks
    /// the power path; everything else is the same for every path.
    #[inline(always)]
    pub fn point(&self, t_s: f64, x: &State, sp: &Setpoints, mode: Mode, noise: f64) -> Point {
        let mut p = self.point_as(t_s, x, sp, mode, noise);
        // Not for a TC-CVT with a rigid belt: its belt sticks at rest with the turbine
        // standing, and a moving evaluation from there carries no belt torque (the slip is
        // 0 until the turbine turns), so the check held the car for ever (WLTC with
        // `slip_relaxation_time_s` 0 never left rest); its departures stay the held
        // evaluation's. With the relaxation the moving belt carries the rigid torque there,
        // and the check is needed as on the GN-CVT (a stop-and-go crawl at 1-2 km/h, the
        // brake against the creep settling on the departure's margin, chattered 10 000
        // times at one instant).
        if mode.motion == Motion::Held
            && p.unhold_margin_nm > 0.0
            && (self.driveline == DrivelineKind::GnCvt
                || self.variator.slip_relaxation_time_s > 0.0)
        {
            // The held evaluation's margin is the torque with the output shaft fixed. Once
            // the output may move, the driveline's torque at the output changes with the
            // car's acceleration (the relaxed belt's torque holds the slip against the shaft
            // accelerations, and those include the output's), and the car can only leave
            // rest the way the moving mode then accelerates it. Where the two disagree — the
            // held mode cannot hold the car, and the moving one at rest accelerates it
            // against the way it would go — neither departure is a solution and the car
            // stays at rest (the sliding mode of the stick-slip): the margin is the smaller
            // of the two. Without this the car reversed and met rest again in the same
            // instant 10 000 times (UDDS at 766 s with a 0.05 s belt relaxation). Evaluated
            // only where the held margin is positive, which is the instant of a departure.
            let dir = self.departure_direction(&p);
            let moving = Mode {
                motion: Motion::Moving(dir),
                ..mode
            };
            // The car's acceleration as the sample gives it, in whichever state the output
            // turns (in the overlap it turns with the engine, not with its own state).
            let accel_m_s2 = self
                .point_as(t_s, x, sp, moving, noise)
                .sample
                .vehicle_accel_m_s2;
            let push_nm =
                dir.sign() * self.vehicle.output_speed_rad_s(accel_m_s2) * self.inertia_out_kg_m2;
            p.unhold_margin_nm = p.unhold_margin_nm.min(push_nm);
        }
        if self.driveline == DrivelineKind::TcCvt && mode.clutches.c1 == ClutchState::Locked {
            p.lockup_hold_nm = self.lockup_hold_nm(t_s, x, sp, mode, noise, &p);
        }
        p
    }

    /// How far a locked lock-up holds: its capacity less the torque it carries, and past
    /// its capacity, while the car moves, for as long as slipping the way that torque pushes
    /// would turn the slip straight back (the locked and the slipping equations then
    /// disagree, the sliding mode of stick-slip, and the clutch sticks): the slip's return
    /// as the engine's inertia torque, `-dir d(w_e - w_t)/dt J_e`. The TC-CVT's control and
    /// the micro-slip relaxation give the turbine its own acceleration once it turns free of
    /// the engine, and a lock-up smaller than the engine's torque met its capacity in an
    /// upshift (150 N m, `launch_and_stop` at 7.57 s: locked it had to carry 150.00003 N m,
    /// slipping forwards at 150 the slip fell at 6.2 rad/s², backwards it rose at 5 000),
    /// locked and slipped both ways 6 000 times and ran out of steps. It slips once the
    /// slip grows the way it pushes (at most 0.14 N m past its capacity on the runs of
    /// `tests/sim_tc.rs`); the guard is continuous at the capacity where the slip would grow
    /// at once.
    fn lockup_hold_nm(
        &self,
        t_s: f64,
        x: &State,
        sp: &Setpoints,
        mode: Mode,
        noise: f64,
        p: &Point,
    ) -> f64 {
        let (t_lu, cap) = (p.sample.torque_lockup_nm, p.sample.capacity_lockup_nm);
        let hold_nm = cap - t_lu.abs();
        if hold_nm >= 0.0 || mode.motion == Motion::Held {
            return hold_nm;
        }
        let dir = Direction::of(t_lu);
        let mut slipping = mode;
        slipping.clutches.c1 = ClutchState::Slipping(dir);
        let mut z = *x;
        z[W_TURB] = x[W_IN];
        let q = self.point_as(t_s, &z, sp, slipping, noise);
        let slip_accel = q.derivative[W_IN] - q.derivative[W_TURB];
        hold_nm.max(-dir.sign() * slip_accel * self.engine.inertia_kg_m2)
    }

    /// [`Self::point`] in exactly `mode`, the held margin as the held evaluation gives it.
    fn point_as(&self, t_s: f64, x: &State, sp: &Setpoints, mode: Mode, noise: f64) -> Point {
        let driven;
        let (sp, driver_integral) = match sp.speed_target {
            Some(target) => {
                let (with_driver, rate) = self.driven(sp, target, x, mode);
                driven = with_driver;
                (&driven, Some(rate))
            }
            None => (sp, None),
        };
        if self.driveline == DrivelineKind::TcCvt {
            return self.point_tc(t_s, x, sp, mode, driver_integral);
        }
        let cap = self.capacities_nm(x);
        let coulomb = |i: usize| match mode.clutches.state(i) {
            ClutchState::Slipping(dir) => cap[i] * dir.sign(),
            ClutchState::Locked => 0.0,
        };
        let gear = self.gear;
        let at = Instant {
            t_s,
            x,
            sp,
            mode,
            noise,
            capacity_nm: cap,
            driver_integral,
        };
        match mode.drive() {
            DriveState::Low => {
                let c2_nm = if sp.modes == Modes::LowOnly {
                    0.0
                } else {
                    coulomb(1)
                };
                self.point_on(LowMode { gear, c2_nm }, &at)
            }
            DriveState::High => self.point_on(
                HighMode {
                    gear,
                    c1_nm: coulomb(0),
                },
                &at,
            ),
            // C1's torque is solved with the load (see `shafts_and_vehicle`).
            DriveState::Overlap => self.point_on(OverlapMode { gear, c1_nm: 0.0 }, &at),
        }
    }

    /// The setpoints with the driver's demand and brake on a speed trace, and the engine
    /// speed from the operating line; with the rate of the driver's integral.
    fn driven(
        &self,
        sp: &Setpoints,
        target: (f64, f64),
        x: &State,
        mode: Mode,
    ) -> (Setpoints, IntegralRate) {
        let v = self.vehicle.speed_m_s(self.output_speed_in(mode, x));
        let held = mode.motion == Motion::Held;
        let out = self
            .driver
            .command(&self.vehicle, target, v, x[DRV_INT], held);
        let driven = Setpoints {
            torque_out_demand_nm: out.torque_out_demand_nm,
            brake: out.brake,
            stop_decel_m_s2: out.stop_decel_m_s2,
            engine_speed_auto: true,
            ..*sp
        };
        (driven, out.integral)
    }

    /// The output speed in `mode`: 0 while held, `r_F w_in` in the overlap, else the state.
    #[inline(always)]
    fn output_speed_in(&self, mode: Mode, x: &State) -> f64 {
        if self.driveline == DrivelineKind::TcCvt {
            return self.tc_speeds(mode, x).output_rad_s;
        }
        match (mode.drive(), mode.motion) {
            (DriveState::Overlap, _) => self.gear.chain_ratio * x[W_IN],
            (_, Motion::Held) => 0.0,
            _ => x[W_OUT],
        }
    }

    /// Capacities of C1 and C2 from the state (never negative).
    #[inline(always)]
    pub fn capacities_nm(&self, x: &State) -> [f64; 2] {
        [
            (x[CAP_C1] * NM_PER_STATE).max(0.0),
            (x[CAP_C2] * NM_PER_STATE).max(0.0),
        ]
    }

    #[inline(always)]
    fn point_on<P: PowerPath + Copy + 'static>(&self, path: P, at: &Instant) -> Point {
        let Instant {
            t_s,
            x,
            sp,
            mode,
            noise,
            capacity_nm: cap,
            driver_integral,
        } = *at;
        let drive = mode.drive();
        let w_in = x[W_IN];
        let w_out = self.output_speed_in(mode, x);
        // Kinematics, then variator, controller, shafts, engine and vehicle.
        let r_w = path.ratio_speed(w_in, w_out);
        let speeds = Speeds {
            engine_rad_s: w_in,
            output_rad_s: w_out,
            secondary_rad_s: r_w * w_in,
            ratio_speed: r_w,
        };
        let mut belt = self.belt_stage(x, &speeds);
        let demand = self.demand(sp, x, &speeds, mode);
        let e = &self.engine;
        let limits_nm = e.torque_limits_nm(w_in);
        let t_eng = Engine::delivered_torque_nm(x[T_ENG], limits_nm);
        let brake = self.brake_command(sp);
        // The shafts and the vehicle with the belt torque of `b`.
        let shafts_with = |b: &BeltStage| {
            self.shafts_and_vehicle(path, drive, mode.motion, b, t_eng, w_out, brake)
        };
        // The slip moves with the shafts only while the vehicle moves outside the overlap
        // (held at geared neutral or tied by both clutches it is fixed by the ratio).
        if mode.motion != Motion::Held && drive != DriveState::Overlap {
            let r_g = x[R_G];
            let r_g_rate = belt.ratio_rate_per_s(mode.ratio);
            let trial = belt;
            self.relax_belt(&mut belt, r_g, w_in, brake, |t_sec| {
                let (shafts, veh) = shafts_with(&trial.with_torque_sec(t_sec, r_g, w_in));
                let a_in = (t_eng - shafts.in_nm) / e.inertia_kg_m2;
                let r_w_rate = path.ratio_speed_rate_per_s(w_in, w_out, a_in, veh.accel_out_rad_s2);
                slip_rate_per_s(r_w, r_w_rate, r_g, r_g_rate)
            });
        }
        // The shafts and the vehicle depend on the pressures (states), not on this instant's
        // pressure references, so their accelerations are known to the controller.
        let (shafts, veh) = shafts_with(&belt);
        let accel_in_rad_s2 = (t_eng - shafts.in_nm) / e.inertia_kg_m2;
        let coordinated = self.slip_controller.coordinated_control
            && (sp.engine_speed_auto || sp.modes == Modes::Auto);
        // Under coordination: the shafts' torques and the vehicle with the belt torque the
        // demand sets at the slip target (the engine's load and the ratio-rate feedforward's
        // accelerations; see `Model::belt_estimate`).
        let belt_demand = self.belt_demand(sp, &demand, &belt, mode.clutches.flow, x[R_G], w_out);
        let at_demand = coordinated
            .then(|| shafts_with(&self.belt_estimate(&belt, &belt_demand, x[R_G], w_in)));
        // The ratio-rate feedforward follows the accelerations the shafts have with that
        // expected belt torque: the present ones depend on the clamping force the
        // feedforward sets (through the belt torque), a loop of gain 10-100 through the
        // 30 ms hydraulics that made the secondary pressure a stiff mode (eigenvalues to
        // -4600 1/s on WLTC) and that no controller measuring an acceleration could close.
        // Measured on the cycles: half the steps, and less macro slip (UDDS 0.43 -> 0.19 s).
        // The engine's part comes in with its speed error (see
        // `ControllerParams::ratio_feedforward_engine_band_rad_s`): it leads the ratio
        // through run-ups and run-downs; in full at the setpoint its loop through the engine
        // torque held the cruise in a limit cycle.
        let (accel_in_ff, accel_out_ff) = match &at_demand {
            Some((shafts_d, veh_d)) => (
                self.slip_controller
                    .engine_feedforward_weight(demand.engine_speed_rad_s - w_in)
                    * (t_eng - shafts_d.in_nm)
                    / e.inertia_kg_m2,
                veh_d.accel_out_rad_s2,
            ),
            None => (accel_in_rad_s2, veh.accel_out_rad_s2),
        };
        let motion = self.ratio_motion(path, &speeds, accel_in_ff, accel_out_ff, coordinated);
        let ctl = self.control_stage(&belt_demand, &belt, mode, noise, &speeds, motion);
        // Coordinated engine control: the torque command within what lets the engine
        // accelerate inside the controller's window, over a load spanning the shaft's present
        // torque and its torque at the demand (so the engine can always load a belt that
        // carries less than the demand; held to the present torque it could not raise the
        // slip to its target), plus that load as the speed controller's feedforward.
        // The window's top rests on the larger load only while the slip is near its
        // target: past it (`SlipController::slip_excess_weight`) the belt carries more than
        // the demand because it slips, and the larger load, the present one, let the engine
        // push it on. A 3000 kg car's run-up from idle in High (WLTC at 802 s: the target
        // 120 -> 238 rad/s, the clamping on the capped demand at 5 kN, the engine at full
        // load behind its lag and the shift behind the hydraulics) slipped the belt to
        // 8.6 %, 0.64 s above 6 % on the cycle.
        // Without coordination (the paper's runs) the engine's own limits and no feedforward.
        let (t_min, t_max) = limits_nm;
        let (t_min, t_max, load_ff) = if let Some((shafts_d, _)) = at_demand {
            let t_in_d = shafts_d.in_nm;
            let (a_lo, a_hi) = ctl.engine_accel_window_rad_s2;
            // Never below idle: where the variator cannot follow even a steady engine (a
            // stop braked in Low, the ratio racing towards geared neutral) the window would
            // decelerate the engine with the car, and every rpm lost makes the shift it asks
            // for faster (`dr_w/dt ~ 1/w_in`): it stalled the engine at WLTC's stop at 567 s.
            // Below idle the engine may recover at `(w_idle - w_in) / IDLE_RECOVERY_S`
            // whatever the belt does (it slips rather than stall the engine).
            let a_hi = a_hi.max((e.idle_speed_rad_s - w_in) / IDLE_RECOVERY_S);
            let j_e = e.inertia_kg_m2;
            let (load_lo, load_hi) = (shafts.in_nm.min(t_in_d), shafts.in_nm.max(t_in_d));
            let excess = self
                .slip_controller
                .slip_excess_weight(ctl.slip_measured, ctl.slip_target);
            let load_top = load_hi - excess * (load_hi - load_lo);
            (
                (load_lo + j_e * a_lo).max(t_min).min(t_max),
                (load_top + j_e * a_hi).max(t_min).min(t_max),
                t_in_d,
            )
        } else {
            (t_min, t_max, 0.0)
        };
        // In the overlap both clutches tie the engine to the car (`w_out = r_F w_in`), so
        // the engine's torque reaches the output at once, `dT_out/dT_eng = J_v r_F /
        // (J_e + r_F² J_v)`. Where an upshift lifts Low's engine-speed bound the operating
        // line falls below the engine's speed, and the speed controller throttled the engine
        // towards its drag and braked the car through the clutches under a forward demand
        // (WLTC at 516 s: -58 N m at the output for 150 N m demanded; 3 of 9 upshifts on
        // WLTC; with 0.3 s clutches 2.6 s of the cycle and -67 N m). Under a driving demand
        // (faded in over the zero-demand threshold) the command is now held at least at the
        // engine torque with which the output carries `mode_shift.overlap_torque_share` of
        // the demand (0 by default: the output dips to zero and does not reverse, MODEL.md
        // §11). The setpoint and the feedforward stay: moving them (BENCHMARKS.md, "The
        // overlap's engine control, tried") made C1 chatter at its release with slower
        // clutches. A share above 0 shortens a launch's dip (`full_launch` 76 % at 0, 49 % at
        // 0.5) but holds the engine pulling through a long overlap (0.5 s clutches: the
        // engine to 714 rad/s in `stall_compare`, clutch heat up to 14 times) and makes a
        // tip-out inside the overlap chatter; it fades out over the top 5 % of the engine's
        // speed range, where the engine must be held back whatever the car does.
        let (t_min, t_max) = if drive == DriveState::Overlap && sp.modes == Modes::Auto {
            let r_f = self.gear.chain_ratio;
            let j_out = self.inertia_out_kg_m2;
            let per_engine_nm = j_out * r_f / (e.inertia_kg_m2 + r_f * r_f * j_out);
            let t_d = demand.torque_out_nm.max(0.0);
            let t_floor =
                t_eng + (self.clutches.overlap_torque_share * t_d - shafts.out_nm) / per_engine_nm;
            let below_top = ((e.speed_max_rad_s - w_in)
                / (OVERLAP_FLOOR_TOP_BAND * e.speed_max_rad_s))
                .clamp(0.0, 1.0);
            let w =
                (t_d / self.slip_controller.zero_demand_threshold_nm).clamp(0.0, 1.0) * below_top;
            let floor = (t_min + w * (t_floor - t_min)).min(limits_nm.1);
            (t_min.max(floor), t_max.max(floor))
        } else {
            (t_min, t_max)
        };
        let speed = self.speed_controller.control_with_feedforward(
            demand.engine_speed_rad_s - w_in,
            x[I_ENG],
            load_ff,
            t_min,
            t_max,
        );
        let slip_c = self.clutch_slip_speeds(mode, w_in, w_out, speeds.secondary_rad_s);
        let clutch_loss_w = clutch_loss_w(mode, &cap, &slip_c);
        let mut d = [0.0; N_STATES];
        d[W_IN] = accel_in_rad_s2;
        d[W_OUT] = veh.accel_out_rad_s2;
        self.variator_rates(
            &mut d,
            mode.ratio,
            &belt,
            x,
            (ctl.pressure_pri_ref_pa, ctl.pressure_sec_ref_pa),
        );
        d[T_ENG] = e.torque_rate_nm_s(x[T_ENG], speed.torque_cmd_nm);
        d[I_ENG] = speed.integrator_rate_nm_s;
        let mut sample = self.sample(x, sp, &speeds, &belt, &ctl, &veh, shafts, t_eng);
        [
            sample.slip_speed_clutch_c1_rad_s,
            sample.slip_speed_clutch_c2_rad_s,
        ] = slip_c;
        [sample.capacity_clutch_c1_nm, sample.capacity_clutch_c2_nm] = cap;
        sample.engine_speed_setpoint_rad_s = demand.engine_speed_rad_s;
        sample.torque_out_demand_nm = demand.torque_out_nm;
        sample.mode = match drive {
            DriveState::Low => 0.0,
            DriveState::Overlap => 1.0,
            DriveState::High => 2.0,
        };
        sample.power_loss_clutch_w = clutch_loss_w;
        sample.fuel_rate_g_s = self.fuel.rate_g_s(e, w_in, t_eng);
        d[CAP_C1] = self.capacity_rate(0, mode, sp, t_s, x);
        d[CAP_C2] = self.capacity_rate(1, mode, sp, t_s, x);
        // The drive is saturated where the power cap or the clutch protection cut the
        // driver's demand (see `IntegralRate::under`).
        let saturated = demand.torque_out_nm < sp.torque_out_demand_nm;
        quadratures(&mut d, &mut sample, sp, driver_integral, saturated);
        Point {
            sample,
            unhold_margin_nm: veh.unhold_margin_nm,
            ratio_rate_free_per_s: belt.ratio_rate_free_per_s,
            shift_thrust_n: ctl.thrust_wanted_n,
            lockup_hold_nm: f64::INFINITY,
            derivative: d,
        }
    }

    /// What the ratio must do as the vehicle and the engine move (MODEL.md §12, product
    /// extension): the speed ratio's rate is affine in the engine's acceleration,
    /// `dr_w/dt = A + B dw_in/dt`, at the given accelerations.
    #[inline(always)]
    fn ratio_motion<P: PowerPath>(
        &self,
        path: P,
        w: &Speeds,
        accel_in_rad_s2: f64,
        accel_out_rad_s2: f64,
        coordinated: bool,
    ) -> RatioMotion {
        let (w_in, w_out) = (w.engine_rad_s, w.output_rad_s);
        let a = path.ratio_speed_rate_per_s(w_in, w_out, 0.0, accel_out_rad_s2);
        RatioMotion {
            rate_fixed_engine_per_s: a,
            rate_per_engine_accel: path.ratio_speed_rate_per_s(w_in, w_out, 1.0, accel_out_rad_s2)
                - a,
            engine_accel_rad_s2: accel_in_rad_s2,
            coordinated,
        }
    }

    /// The engine accelerations the variator can follow (see
    /// `ControllerParams::coordinated_control`): it changes the ratio at most within
    /// `(1 - s*) k_r |w_pri| [-dF_down, dF_up]` (full pressure on one pulley, the clamping
    /// force on the other), of which the engine may use `engine_rate_shift_share`.
    /// Unbounded where the ratio does not depend on the engine's speed (held at geared
    /// neutral, the overlap) or without coordination.
    #[inline(always)]
    fn engine_accel_window_rad_s2(
        &self,
        motion: &RatioMotion,
        w: &Speeds,
        kappa: f64,
        force_clamp_n: f64,
        slip_target: f64,
    ) -> (f64, f64) {
        let b = motion.rate_per_engine_accel;
        if !motion.coordinated || b.is_nan() || b.abs() <= 1e-9 {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        let var = &self.variator;
        let f_pri_max = var
            .cylinder_pri
            .force_n(var.pressure_max_pa, w.engine_rad_s);
        let f_sec_max = var
            .cylinder_sec
            .force_n(var.pressure_max_pa, w.secondary_rad_s);
        let thrust_up = (f_pri_max - kappa * force_clamp_n).max(0.0);
        let thrust_down = (kappa * (f_sec_max - force_clamp_n)).max(0.0);
        let per_n = self.slip_controller.engine_rate_shift_share
            * (1.0 - slip_target)
            * var.shift.gain_per_n_rad
            * w.engine_rad_s.abs();
        let a = motion.rate_fixed_engine_per_s;
        let a1 = (-per_n * thrust_down - a) / b;
        let a2 = (per_n * thrust_up - a) / b;
        (a1.min(a2), a1.max(a2))
    }

    /// The variator's state rates, one rule for both drivelines: on a stop the ratio rests
    /// until the forces move it away (an event), and each pulley's pressure follows its
    /// reference with the hydraulic lag.
    #[inline(always)]
    pub(super) fn variator_rates(
        &self,
        d: &mut State,
        ratio: RatioStop,
        belt: &BeltStage,
        x: &State,
        (p_pri_ref, p_sec_ref): (f64, f64),
    ) {
        d[R_G] = belt.ratio_rate_per_s(ratio);
        let tau_p = self.variator.hydraulic_time_constant_s;
        let (p_pri, p_sec) = (x[P_PRI] * PA_PER_STATE, x[P_SEC] * PA_PER_STATE);
        d[P_PRI] = pressure_rate_pa_s(p_pri, p_pri_ref, tau_p) / PA_PER_STATE;
        d[P_SEC] = pressure_rate_pa_s(p_sec, p_sec_ref, tau_p) / PA_PER_STATE;
    }

    /// Rate of clutch `i`'s capacity state towards its command at `t_s` (first-order lag).
    #[inline(always)]
    fn capacity_rate(&self, i: usize, mode: Mode, sp: &Setpoints, t_s: f64, x: &State) -> f64 {
        if sp.modes == Modes::LowOnly {
            return 0.0;
        }
        let target = self.clutches.commanded_nm(i, mode.clutches.command[i], t_s);
        (target / NM_PER_STATE - x[CAP_C1 + i]) / self.clutches.time_constant_s
    }

    /// Slip speeds of C1 (`r_F w_in - w_carrier`) and C2 (`w_sec - w_out`), with the
    /// carrier's speed from Willis (MODEL.md §11); exactly 0 for a locked clutch (Willis gives
    /// it a rounding error at most).
    #[inline(always)]
    pub fn clutch_slip_speeds(&self, mode: Mode, w_in: f64, w_out: f64, w_sec: f64) -> [f64; 2] {
        let g = &self.gear;
        let w_carrier = (w_sec + g.planetary_ratio * w_out) / (1.0 + g.planetary_ratio);
        let slip = [g.chain_ratio * w_in - w_carrier, w_sec - w_out];
        [0, 1].map(|i| match mode.clutches.state(i) {
            ClutchState::Locked => 0.0,
            ClutchState::Slipping(_) => slip[i],
        })
    }

    /// Shaft torques and the vehicle's response. In the overlap the output is tied to the
    /// engine, so the load comes first and C1's torque follows from it.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn shafts_and_vehicle<P: PowerPath + Copy + 'static>(
        &self,
        path: P,
        drive: DriveState,
        motion: Motion,
        belt: &BeltStage,
        t_eng: f64,
        w_out: f64,
        brake: BrakeCommand,
    ) -> (ShaftTorques, VehicleStage) {
        let (t_pri, t_sec) = (belt.torque_pri_nm, belt.torque_sec_nm);
        if drive != DriveState::Overlap {
            let shafts = path.torques(t_pri, t_sec);
            return (
                shafts,
                self.vehicle_stage(motion, shafts.out_nm, w_out, brake),
            );
        }
        let moving = Motion::Moving(Direction::of(w_out));
        // Tied to the engine through both clutches, the car's load is solved with C1's
        // torque: the brake stays at its base application here (a stop braked within the
        // 0.2 s overlap decelerates a little less or more than the stop rate).
        let brake = BrakeCommand::Applied(brake.base());
        let probe = self.vehicle_stage(moving, 0.0, w_out, brake);
        let load = probe.torque_road_nm + probe.torque_brake_nm;
        let c1_nm = OverlapMode::c1_torque_nm(
            &self.gear,
            t_eng,
            t_pri,
            t_sec,
            load,
            self.engine.inertia_kg_m2,
            self.inertia_out_kg_m2,
        );
        let shafts = OverlapMode {
            gear: self.gear,
            c1_nm,
        }
        .torques(t_pri, t_sec);
        (
            shafts,
            self.vehicle_stage(moving, shafts.out_nm, w_out, brake),
        )
    }

    /// The demand the controller works with and the engine speed setpoint in force: the
    /// explicit setpoint or the operating line's, and away from standstill the driver's
    /// demand capped to the engine's power with its run-up reserve (MODEL.md §12), so the
    /// slip controller never pulls the engine down. The paper's runs (`modes: "low_only"`
    /// with an explicit engine speed) keep the paper's controller, which has no cap: its
    /// launch draws on an engine still running up (Fig. 8).
    #[inline(always)]
    fn demand(&self, sp: &Setpoints, x: &State, w: &Speeds, mode: Mode) -> Demand {
        let w_set = if sp.engine_speed_auto {
            let line =
                self.auto_engine_speed_rad_s(sp.torque_out_demand_nm, w.output_rad_s, mode, sp);
            if mode.drive() == DriveState::Overlap {
                // Both clutches locked tie the engine to the vehicle (`w_out = r_F w_in`):
                // a setpoint above its present speed would make the speed controller push
                // the car through the clutches (measured: 200 N m into a braked car while
                // the shift-rate floor ran the engine up in a downshift). Below it, the
                // setpoint still holds the engine back (an upshift at top speed).
                line.min(w.engine_rad_s)
            } else {
                line
            }
        } else {
            sp.engine_speed_setpoint_rad_s
        };
        let capped = sp.engine_speed_auto || sp.modes == Modes::Auto;
        let t_d = if !capped || mode.motion == Motion::Held {
            sp.torque_out_demand_nm
        } else {
            let cap =
                self.operating_line
                    .torque_cap_nm(&self.engine, x[W_IN], w_set, w.output_rad_s);
            // Never `clamp`: a trial stage far off the solution may carry a negative or NaN
            // engine speed, and the integrator's error test must see it, not a panic.
            sp.torque_out_demand_nm.max(-cap).min(cap)
        };
        let t_d = self.clutch_protected_demand_nm(t_d, x, mode, sp);
        Demand {
            torque_out_nm: t_d,
            engine_speed_rad_s: w_set,
        }
    }

    /// Clutch protection (product extension; MODEL.md §11 sizes C1 but does not say what a
    /// demand beyond it does): in Low the locked C1 carries `T_C1 = -(1 + rho) T_sec =
    /// (1 + rho) / rho T_out` (the geared neutral multiplies the belt's torque onto the
    /// output), so the controller asks at most [`C1_PROTECTION_SHARE`] of what C1's present
    /// capacity carries. The model has no mode with C1 slipping while C2 is open (no drive
    /// path locked), and a demand past it (3000 N m from rest, or a 3000 kg car on a brisk
    /// trace) ended the run with a 422; a transmission controller limits the torque to
    /// protect its clutch the same way. Runs without mode shifts (the paper's) have no
    /// clutch events and keep their demand.
    #[inline(always)]
    fn clutch_protected_demand_nm(&self, t_d: f64, x: &State, mode: Mode, sp: &Setpoints) -> f64 {
        if sp.modes != Modes::Auto || mode.drive() != DriveState::Low {
            return t_d;
        }
        let rho = self.gear.planetary_ratio;
        let limit = C1_PROTECTION_SHARE * rho / (1.0 + rho) * self.capacities_nm(x)[0];
        t_d.max(-limit).min(limit)
    }

    /// The `"auto"` engine speed (MODEL.md §12): the operating line for the uncapped
    /// demand, clamped to what the ratio range allows at this output speed, raised to the
    /// shift-rate floor once the vehicle moves, within idle and the top setpoint.
    fn auto_engine_speed_rad_s(
        &self,
        demand_nm: f64,
        w_out: f64,
        mode: Mode,
        sp: &Setpoints,
    ) -> f64 {
        let (g, var, e) = (&self.gear, &self.variator, &self.engine);
        let mut w = self.operating_line.line_speed_rad_s(demand_nm, w_out);
        let high = mode.drive() != DriveState::Low;
        // The ratio range at the present output speed, with room for the slip the belt
        // needs to carry torque: at exactly `w_out / r_max` (High) the ratio would sit on
        // its stop at zero slip and the belt carry nothing. MODEL.md §12 states the range
        // without slip; twice the setpoint slip keeps the controller off the stop.
        let k = &self.slip_controller;
        let (lo, hi) = if high {
            let r_top = var.ratio_max * (1.0 - 2.0 * k.slip_setpoint_high);
            let r_bottom = var.ratio_min * (1.0 + 2.0 * k.slip_setpoint_high);
            let (lo, hi) = (w_out.abs() / r_top, w_out.abs() / r_bottom);
            (lo, hi.max(lo))
        } else {
            // At most the synchronous speed ratio (the chain ratio): the stop's margin
            // (0.4066 with the defaults) lies beyond it, and an engine held at that bound
            // kept the speed ratio short of the synchronous point, so C2 reached it only
            // through the slip's swings (UDDS with a 1400 kg car: 0.5 rad/s short for 1.5 s
            // on the low stop, the slip at 6-7 % against 3.5 %).
            let r_bottom = (var.ratio_min * (1.0 + 2.0 * sp.slip_setpoint)).min(g.chain_ratio);
            // Reversing, the speed ratio lies beyond the geared neutral, towards OD, and the
            // range ends at `r_max`: `w_in >= rho |w_out| / (r_max - r_GN)` (MODEL.md §12
            // states the forward bound only; with it a reverse on the line held the engine
            // at the shift-rate floor, the ratio met its OD stop at 3.1 s and the car stayed
            // at -20 km/h with -14 N m of the -300 demanded).
            let span = if w_out < 0.0 {
                var.ratio_max * (1.0 - 2.0 * sp.slip_setpoint) - g.ratio_geared_neutral()
            } else {
                g.ratio_geared_neutral() - r_bottom
            };
            let lo = g.planetary_ratio * w_out.abs() / span;
            (lo, f64::INFINITY)
        };
        w = w.max(lo).min(hi);
        if mode.motion != Motion::Held {
            // The variator shifts at most k_r w_in K_p s_ref per second; a launch needs
            // dr_w/dt = rho (dw_out/dt) / w_in (Eq. 14), in High dr_w/dt = (dw_out/dt) / w_in.
            // Braking decelerates the vehicle as a negative demand would, and the ratio must
            // follow it just as fast (MODEL.md is silent here; without it an idling engine
            // cannot shift fast enough while braking, and the belt slips grossly), so the
            // brake's capacity counts with the demand.
            let k = &self.slip_controller;
            let s_ref = if high {
                k.slip_setpoint_high
            } else {
                sp.slip_setpoint
            };
            let per = if high { 1.0 } else { g.planetary_ratio };
            let torque_nm = demand_nm.abs() + self.vehicle.brake_capacity_out_nm(sp.brake);
            // The demand stands for the torque that accelerates the car (`J_v dw_out/dt`),
            // which it is on the flat, less the road load that only slows the car. Down a
            // grade that pulls harder than rolling resistance and drag the car accelerates
            // beyond the demand, and the ratio must follow that: the floor takes the larger
            // (a 900 kg car on UDDS down 4 %: 0.53 s of macro slip, 0.11 s with it). Flat and
            // uphill the road load is positive and the demand stays the larger.
            let torque_nm = if mode.motion == Motion::Moving(Direction::Forward) {
                torque_nm.max(demand_nm - self.road.torque_moving_nm(1.0, w_out))
            } else {
                torque_nm
            };
            let floor = (per * torque_nm
                / (self.inertia_out_kg_m2 * var.shift.gain_per_n_rad * k.slip_gain_n * s_ref))
                .sqrt();
            w = w.max(floor);
            // Driving (no brake) in High, the floor stays inside the ratio range: on the low
            // stop the engine turns with the car, and the ratio need not shift at all until
            // the car is fast enough to leave it, while a floor above the stop's speed (a
            // light car's small output inertia makes it large: 120 against 102 rad/s at
            // 11 km/h for 800 kg) asks for an engine speed the belt can only reach by macro
            // slip (13 % for a second after an upshift of WLTC). Braking towards the stop
            // the ratio must shift as fast as the car slows, and the floor holds.
            if sp.brake == 0.0 {
                w = w.min(hi);
            }
        }
        w.clamp(e.idle_speed_rad_s, e.speed_max_rad_s)
    }

    /// The output signals from the stages; the loss powers are non-negative by
    /// construction (MODEL.md §3, §10).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn sample(
        &self,
        x: &State,
        sp: &Setpoints,
        w: &Speeds,
        belt: &BeltStage,
        ctl: &ControlStage,
        veh: &VehicleStage,
        shafts: ShaftTorques,
        t_eng: f64,
    ) -> Sample {
        let (w_in, w_out, r_g) = (w.engine_rad_s, w.output_rad_s, x[R_G]);
        let v = &self.vehicle;
        Sample {
            engine_speed_rad_s: w_in,
            engine_speed_setpoint_rad_s: sp.engine_speed_setpoint_rad_s,
            output_speed_rad_s: w_out,
            secondary_speed_rad_s: w.secondary_rad_s,
            vehicle_speed_m_s: v.speed_m_s(w_out),
            vehicle_accel_m_s2: v.speed_m_s(veh.accel_out_rad_s2),
            ratio_geometric: r_g,
            ratio_speed: w.ratio_speed,
            slip: belt.slip,
            slip_measured: ctl.slip_measured,
            slip_setpoint: ctl.slip_target.abs(),
            mu_eff: belt.mu_eff,
            torque_engine_nm: t_eng,
            torque_in_nm: shafts.in_nm,
            torque_primary_nm: belt.torque_pri_nm,
            torque_secondary_nm: belt.torque_sec_nm,
            torque_out_nm: shafts.out_nm,
            torque_out_demand_nm: sp.torque_out_demand_nm,
            torque_loss_nm: belt.torque_loss_nm,
            torque_brake_nm: veh.torque_brake_nm,
            torque_road_nm: veh.torque_road_nm,
            force_primary_n: belt.force_pri_n,
            force_secondary_n: belt.force_sec_n,
            force_clamp_ref_n: ctl.force_clamp_n,
            pressure_primary_pa: x[P_PRI] * PA_PER_STATE,
            pressure_secondary_pa: x[P_SEC] * PA_PER_STATE,
            brake: veh.brake,
            power_engine_w: t_eng * w_in,
            power_primary_w: belt.torque_pri_nm * w_in,
            power_secondary_w: belt.torque_sec_nm * w.secondary_rad_s,
            power_chain_w: shafts.chain_nm * w_in,
            power_out_w: shafts.out_nm * w_out,
            power_loss_slip_w: belt.torque_sec_nm * r_g * belt.slip * w_in,
            power_loss_torque_w: belt.torque_loss_nm * w_in.abs(),
            power_road_w: veh.torque_road_nm * w_out,
            power_brake_w: veh.torque_brake_nm * w_out,
            mode: 0.0,
            torque_clutch_c1_nm: shafts.c1_nm,
            torque_clutch_c2_nm: shafts.c2_nm,
            slip_speed_clutch_c1_rad_s: 0.0,
            slip_speed_clutch_c2_rad_s: 0.0,
            power_loss_clutch_w: 0.0,
            fuel_rate_g_s: 0.0,
            capacity_clutch_c1_nm: 0.0,
            capacity_clutch_c2_nm: 0.0,
            vehicle_speed_target_m_s: 0.0,
            turbine_speed_rad_s: w_in,
            torque_turbine_nm: 0.0,
            torque_pump_nm: 0.0,
            power_loss_converter_w: 0.0,
            lockup: 0.0,
            torque_lockup_nm: 0.0,
            capacity_lockup_nm: 0.0,
        }
    }

    /// Slip (Eq. 11), clamping forces and traction (Eq. 13), torque loss and split (Eq. 9,
    /// §3), and the Ide shift rate.
    #[inline(always)]
    fn belt_stage(&self, x: &State, w: &Speeds) -> BeltStage {
        let s = slip(w.ratio_speed, x[R_G]);
        self.belt_at(x, s, w.engine_rad_s, w.secondary_rad_s)
    }

    /// The variator stage at slip `s` with primary and secondary speeds `w_pri`, `w_sec`.
    #[inline(always)]
    pub(super) fn belt_at(&self, x: &State, s: f64, w_pri: f64, w_sec: f64) -> BeltStage {
        let var = &self.variator;
        let r_g = x[R_G];
        let (p_pri, p_sec) = (x[P_PRI] * PA_PER_STATE, x[P_SEC] * PA_PER_STATE);
        let f_pri = var.cylinder_pri.force_n(p_pri, w_pri);
        let f_sec = var.cylinder_sec.force_n(p_sec, w_sec);
        let radius_sec_m = var.radius.radius_sec_m(r_g);
        let (mu, mu_slope, mu_max) = var.traction.mu_eff_slope_and_max(r_g, s);
        let kappa = var.shift.kappa(r_g);
        let torque_per_mu = torque_sec_nm(
            clamping_effective_n(f_pri, f_sec, kappa),
            1.0,
            radius_sec_m,
            var.cos_beta,
        );
        let t_sec = torque_per_mu * mu;
        let t_loss = var.loss.torque_loss_nm(r_g, f_sec);
        BeltStage {
            slip: s,
            force_pri_n: f_pri,
            force_sec_n: f_sec,
            radius_sec_m,
            mu_eff: mu,
            mu_max,
            kappa,
            torque_sec_nm: t_sec,
            torque_loss_nm: t_loss,
            torque_pri_nm: torque_pri_nm(r_g, t_sec, t_loss, w_pri),
            ratio_rate_free_per_s: var.shift.rate_with_kappa_per_s(kappa, w_pri, f_pri, f_sec),
            torque_per_slip_nm: torque_per_mu * mu_slope,
            capacity_nm: torque_per_mu * mu_max,
        }
    }

    /// The belt as the coordinated control expects it to carry the demand: at the slip
    /// target, with the clamp force the demand's feedforward sets, `K(F_ff) mu_eff(s*)`
    /// (the torque loss the present one). The demand's own belt torque is what the
    /// feedforward designs the clamping for at the plateau `mu_max`, so at the slip target
    /// the belt carries only `mu_eff(s*) / mu_max` of it: at every steady state the shafts'
    /// accelerations under the demand's torque were not zero, and the ratio feedforward
    /// held the slip off its target (1.77 % for 1.5 % at share 0.75 on a 50 km/h cruise;
    /// BENCHMARKS.md). The estimate is the present torque at a steady state on the target.
    #[inline(always)]
    fn belt_estimate(&self, belt: &BeltStage, d: &BeltDemand, r_g: f64, w_pri: f64) -> BeltStage {
        let var = &self.variator;
        let t_sec = torque_sec_nm(
            d.force_clamp_ff_n,
            var.traction.mu_eff(r_g, d.slip_target),
            belt.radius_sec_m,
            var.cos_beta,
        );
        belt.with_torque_sec(t_sec, r_g, w_pri)
    }

    /// What the demand asks of the belt in power flow `flow`: the slip target and the
    /// clamp-force feedforward for the demand's belt torque at the belt's present plateau
    /// and radius, at output speed `w_out`.
    #[inline(always)]
    fn belt_demand(
        &self,
        sp: &Setpoints,
        demand: &Demand,
        belt: &BeltStage,
        flow: PowerFlow,
        r_g: f64,
        w_out: f64,
    ) -> BeltDemand {
        let torque_sec_nm = crate::driveline::torque_sec_for_output_nm(
            &self.gear,
            flow == PowerFlow::High,
            demand.torque_out_nm,
        );
        let force_raw_n = control::clamp_force_for_torque_n(
            torque_sec_nm,
            self.variator.cos_beta,
            belt.mu_max,
            belt.radius_sec_m,
        );
        BeltDemand {
            slip_target: self.slip_target_on_floor(
                flow,
                self.slip_target(sp, demand.torque_out_nm, flow),
                force_raw_n,
                r_g,
                w_out,
            ),
            force_clamp_ff_n: self.slip_controller.clamp_force_within_n(force_raw_n),
        }
    }

    /// The slip target where the clamp-force feedforward rests on its minimum: the
    /// feedforward carries the demand's belt torque at `mu_eff(s*) / mu_max` of it (the
    /// plateau design), and at the minimum clamping, larger than the demand needs, the
    /// setpoint slip would carry more: the output over-delivered light demands by the
    /// minimum clamping's torque (a 36 km/h cruise: 16.4 N m at the output against a
    /// driver's demand of 3 N m, the driver's integral absorbing the rest; on WLTC 55 s
    /// with the output more than 8 N m above a demand below 5 N m). The target is then the
    /// slip at which the traction curve carries the feedforward's share of the setpoint's
    /// traction, `F_ff,raw / F_min`, so the belt carries the same fraction of the demand
    /// as above the minimum (MODEL.md §6 is silent on the floor; the paper's runs clamp
    /// above it).
    ///
    /// In Low too, since 2026-12-21: there the minimum clamping at the 3.5 % setpoint
    /// carries about 65 N m at the output, and a light car driven at a light demand ran
    /// ahead of it (700 kg on UDDS at 1199 s: 64 N m for a demand of 5-9 N m, the belt
    /// then slipping past 6 % as the ratio swept: 0.82 s of macro slip, now 0). Over 390
    /// cycle runs of car, grade and controller batches the macro slip fell from 32.8 to
    /// 12.1 s in all (BENCHMARKS.md). Near rest the share blends in linearly with the
    /// output speed up to [`LOW_SHARE_FULL_SPEED_RAD_S`], so that a standing car and the
    /// moving mode at rest see the same target (with the share in full at rest, UDDS at
    /// 1700 kg up 1.5 % stopped and left rest 10 000 times at 956.9 s). It had been left
    /// out of Low because a weak slip loop (`slip_gain_n` 2e5) then kept C2 short of the
    /// synchronous point (WLTC ran in Low to 75 km/h); since the Low engine-speed bound
    /// reaches that point (README, "Operating line") that run shifts as before, with
    /// 0.08 s less macro slip.
    #[inline(always)]
    fn slip_target_on_floor(
        &self,
        flow: PowerFlow,
        slip_target: f64,
        force_raw_n: f64,
        r_g: f64,
        w_out: f64,
    ) -> f64 {
        let f_min = self.slip_controller.clamp_force_min_n;
        // `force_raw_n.is_nan()`: a far-off trial stage keeps the plain target.
        if slip_target == 0.0 || force_raw_n >= f_min || force_raw_n.is_nan() {
            return slip_target;
        }
        let mut share = force_raw_n / f_min;
        if flow == PowerFlow::Low {
            let blend = (w_out.abs() / LOW_SHARE_FULL_SPEED_RAD_S).min(1.0);
            share += (1.0 - share) * (1.0 - blend);
        }
        self.variator
            .traction
            .slip_at_share(r_g, slip_target.abs(), share)
            .copysign(slip_target)
    }

    /// The belt stage with the micro-slip relaxation applied (see
    /// [`relaxed_torque_sec_nm`]): `slip_rate(T_sec)` is the slip's rate were the belt to
    /// carry `T_sec` (affine in it), `w_pri` the primary's speed.
    ///
    /// `brake` says whether the slip's rate is affine in the belt torque: a brake that
    /// takes the driveline's push (a stop at its deceleration, the TC-CVT's driver against
    /// the creep) makes the car's acceleration, and so the rate, piecewise linear in it,
    /// and the rigid torque is then found on the right piece (see [`rigid_torque_sec_nm`]).
    #[inline(always)]
    pub(super) fn relax_belt(
        &self,
        belt: &mut BeltStage,
        r_g: f64,
        w_pri: f64,
        brake: BrakeCommand,
        slip_rate: impl Fn(f64) -> f64,
    ) {
        let var = &self.variator;
        let tau = var.slip_relaxation_time_s;
        if tau <= 0.0 {
            return;
        }
        let t = belt.torque_sec_nm;
        let mut rate = slip_rate(t);
        let per_nm = slip_rate_slope_per_nm(&slip_rate, t, rate);
        if brake.takes_the_push() {
            // The same relaxation about the rigid torque of the right piece: passed as the
            // rate that the local slope carries to it.
            if let Some(t_rigid) = rigid_torque_sec_nm(&slip_rate, t, rate, per_nm) {
                rate = (t - t_rigid) * per_nm;
            }
        }
        let relaxed = relaxed_torque_sec_nm(
            t,
            belt.torque_per_slip_nm,
            belt.capacity_nm,
            belt.slip,
            (rate, per_nm),
            tau,
        );
        if relaxed != t {
            *belt = belt.with_torque_sec(relaxed, r_g, w_pri);
            belt.mu_eff = mu_eff_from_torque(
                relaxed,
                clamping_effective_n(belt.force_pri_n, belt.force_sec_n, belt.kappa),
                belt.radius_sec_m,
                var.cos_beta,
            );
        }
    }

    /// The signed slip to hold (MODEL.md §6, §11): the sign of the variator's power flow
    /// — Low: `s < 0` for a forward demand, High: `s > 0` — at the flow's setpoint; neutral
    /// (0) at zero demand, and in between the target fades in linearly over the zero-demand
    /// threshold. MODEL.md §6 switches to neutral below the threshold; a switch makes the
    /// right-hand side jump, and where a driver's demand settles at the threshold (a slow
    /// deceleration on a trace, WLTC at 1411 s) the integrator chattered on it for 300 000
    /// steps. Above the threshold it is the same target.
    #[inline(always)]
    pub fn slip_target(&self, sp: &Setpoints, torque_out_demand_nm: f64, flow: PowerFlow) -> f64 {
        let k = &self.slip_controller;
        let t = torque_out_demand_nm.abs();
        let weight = if t >= k.zero_demand_threshold_nm {
            1.0
        } else {
            t / k.zero_demand_threshold_nm
        };
        let sign = if t == 0.0 {
            0.0
        } else {
            torque_out_demand_nm.signum()
        };
        weight
            * match flow {
                PowerFlow::Low => -sign * sp.slip_setpoint,
                PowerFlow::High => sign * k.slip_setpoint_high,
            }
    }

    /// The Fig. 7 controller: feedforward of the belt torque the power flow needs for the
    /// demand (held at its minimum while the slip has the wrong sign, see
    /// [`control::SlipController::clamp_force_with_sign_n`]), slip P-control, the force
    /// interchanger and the pressure references.
    #[inline(always)]
    fn control_stage(
        &self,
        d: &BeltDemand,
        belt: &BeltStage,
        mode: Mode,
        noise: f64,
        w: &Speeds,
        motion: RatioMotion,
    ) -> ControlStage {
        let var = &self.variator;
        let k = &self.slip_controller;
        let flow = mode.clutches.flow;
        let s_meas = belt.slip + self.sensor.slip_offset + noise;
        let (s_target, f_ff) = (d.slip_target, d.force_clamp_ff_n);
        // The minimum clamp force while the slip has the wrong sign lets the controller
        // drive it through zero by shifting; on a ratio stop it cannot shift that way (the
        // slip's sign is the kinematics', as at the end of `paper_fig8`), and a low clamp
        // force there would only add slip, so the feedforward stays.
        let f_clamp = if mode.ratio == RatioStop::Free {
            k.clamp_force_with_sign_n(f_ff, s_target, s_meas)
        } else {
            f_ff
        };
        // The ratio-rate feedforward follows the engine as far as the variator can: within
        // the window the engine's torque is held to (an engine outside it, run up by the
        // belt slipping, is not followed further than the variator can shift). Without
        // coordination (the paper's runs) there is none and the window is unbounded.
        let window = self.engine_accel_window_rad_s2(&motion, w, belt.kappa, f_clamp, s_target);
        let thrust_ff = if motion.coordinated {
            let share = match flow {
                PowerFlow::Low => k.ratio_feedforward_low,
                PowerFlow::High => k.ratio_feedforward_high,
            };
            let ratio_speed_rate_per_s = motion.rate_fixed_engine_per_s
                + motion.rate_per_engine_accel
                    * motion.engine_accel_rad_s2.max(window.0).min(window.1);
            control::SlipController::ratio_feedforward_thrust_n(
                share,
                ratio_speed_rate_per_s,
                s_target,
                var.shift.gain_per_n_rad,
                w.engine_rad_s,
            )
        } else {
            0.0
        };
        let thrust_wanted = control::shift_thrust_n(s_target, s_meas, k.slip_gain_n) + thrust_ff;
        // On a ratio stop the controller drops the thrust that pushes into the stop: it
        // cannot shift further, and holding it would only over-clamp one pulley.
        let thrust = match mode.ratio {
            RatioStop::Free => thrust_wanted,
            RatioStop::AtMin => thrust_wanted.max(0.0),
            RatioStop::AtMax => thrust_wanted.min(0.0),
        };
        let (f_pri_ref, f_sec_ref) = control::interchange_forces_n(f_clamp, belt.kappa, thrust);
        ControlStage {
            slip_measured: s_meas,
            slip_target: s_target,
            force_clamp_n: f_clamp,
            thrust_wanted_n: thrust_wanted,
            engine_accel_window_rad_s2: window,
            pressure_pri_ref_pa: var.pressure_ref_pa(&var.cylinder_pri, f_pri_ref, w.engine_rad_s),
            pressure_sec_ref_pa: var.pressure_ref_pa(
                &var.cylinder_sec,
                f_sec_ref,
                w.secondary_rad_s,
            ),
        }
    }

    /// The brake command of the setpoints (the driver's stop deceleration at the output).
    #[inline(always)]
    pub(super) fn brake_command(&self, sp: &Setpoints) -> BrakeCommand {
        match sp.stop_decel_m_s2 {
            Some(a) => BrakeCommand::Stop {
                decel_out_rad_s2: self.vehicle.output_speed_rad_s(a),
                base: sp.brake,
            },
            // A TC-CVT's driver on a trace brakes against the converter's creep too (up to
            // 120 N m at the output near rest, at zero demand): MODEL.md §12's brake
            // `-F r_wheel` left it to the PI, and the TC-CVT reached every stop of UDDS
            // 2.7 km/h behind the trace (27.6 s off it; 45.7 s with a 900 rpm idle, past
            // issue 10's 3 %), which the comparison then reported as the baseline's trace
            // error. A driver of an automatic presses the pedal until the car slows as
            // intended: the brake takes the driveline's push on top of the law's
            // application, at most `PUSH_PER_APPLICATION` times that (continuous where
            // braking begins; the full push at once made the brake jump there and doubled
            // the rejected steps).
            // The GN-CVT's output follows its demand, zero while braking, so its driver
            // keeps the law: taking its transient pushes (the belt slipping while an idle
            // engine shifts in Low) braked WLTC's stops harder than the ratio could follow
            // (macro slip 0.00 -> 0.44 s).
            None if sp.speed_target.is_some()
                && sp.brake > 0.0
                && self.driveline == DrivelineKind::TcCvt =>
            {
                BrakeCommand::AgainstDrive { base: sp.brake }
            }
            None => BrakeCommand::Applied(sp.brake),
        }
    }

    /// Road load and brake stiction at the output shaft.
    #[inline(always)]
    pub(super) fn vehicle_stage(
        &self,
        motion: Motion,
        t_out: f64,
        w_out: f64,
        brake: BrakeCommand,
    ) -> VehicleStage {
        let (t_roll, t_grade) = (self.road.rolling_nm, self.road.grade_nm);
        let applied = |b: f64| (b, self.vehicle.brake_capacity_out_nm(b));
        // The application and capacity against a driveline pushing the car with `push_nm`
        // (in the direction it moves, or would leave rest).
        let against_drive = |base: f64, push_nm: f64| {
            let full = self.vehicle.brake_capacity_out_nm(1.0);
            let own = self.vehicle.brake_capacity_out_nm(base);
            let cap = (own + push_nm.clamp(0.0, PUSH_PER_APPLICATION * own)).min(full);
            (if full > 0.0 { cap / full } else { 0.0 }, cap)
        };
        let (t_road, t_brake, dw_out, (brake, brake_cap)) = match motion {
            Motion::Held => {
                let hold = t_out - t_grade;
                let roll_part = hold.clamp(-t_roll, t_roll);
                // Against the drive the held brake is the one the car would meet leaving
                // rest the way the net torque pushes it (the moving case below at zero
                // speed): with the driver's own application alone the converter's creep
                // left rest, met the doubled brake, stopped in the same instant and left
                // again (a stop-and-go crawl at 1-2 km/h: "too many mode changes").
                let braked = match brake {
                    BrakeCommand::AgainstDrive { base } => {
                        against_drive(base, Direction::of(hold).sign() * t_out)
                    }
                    _ => applied(brake.base()),
                };
                (t_grade + roll_part, hold - roll_part, 0.0, braked)
            }
            Motion::Moving(dir) => {
                let dir = dir.sign();
                let t_road = self.road.torque_moving_nm(dir, w_out);
                let (b, cap) = match brake {
                    BrakeCommand::Applied(b) => applied(b),
                    BrakeCommand::AgainstDrive { base } => against_drive(base, dir * t_out),
                    BrakeCommand::Stop {
                        decel_out_rad_s2, ..
                    } => {
                        // The torque that decelerates the car at the stop rate against the
                        // rest: `J_v dw/dt = T_out - T_road - dir T_brake = -dir J_v a`.
                        let full = self.vehicle.brake_capacity_out_nm(1.0);
                        let need =
                            self.inertia_out_kg_m2 * decel_out_rad_s2 + dir * (t_out - t_road);
                        // `!(need > 0)` also keeps a NaN trial stage's torque out of the brake.
                        #[allow(clippy::neg_cmp_op_on_partial_ord)]
                        let cap = if !(need > 0.0) { 0.0 } else { need.min(full) };
                        (if full > 0.0 { cap / full } else { 0.0 }, cap)
                    }
                };
                let t_brake = dir * cap;
                (
                    t_road,
                    t_brake,
                    (t_out - t_road - t_brake) / self.inertia_out_kg_m2,
                    (b, cap),
                )
            }
        };
        VehicleStage {
            torque_road_nm: t_road,
            torque_brake_nm: t_brake,
            brake,
            accel_out_rad_s2: dw_out,
            unhold_margin_nm: (t_out - t_grade).abs() - (t_roll + brake_cap),
        }
    }

    /// Direction the net torque pushes a standing vehicle, from a point evaluated in the
    /// held mode.
    pub fn departure_direction(&self, held: &Point) -> Direction {
        Direction::of(held.sample.torque_out_nm - self.road.grade_nm)
    }

    /// What a standing vehicle does, from a point evaluated in the held mode: stays held
    /// while brake and rolling resistance can take the net torque, else departs.
    pub fn motion_from_standstill(&self, held: &Point) -> Motion {
        if held.departure_push_nm() > 0.0 {
            Motion::Moving(self.departure_direction(held))
        } else {
            Motion::Held
        }
    }

    /// The state at rest in equilibrium with the setpoints at t = 0, in Low mode with C1
    /// locked at full capacity: engine at its setpoint, vehicle at standstill, slip at its
    /// (signed) target so the controller asks for no shift, pressures at their references
    /// and engine torque balancing the transmission, so a run starts without an artificial
    /// transient.
    pub fn initial_state(&self, sp: &Setpoints) -> (State, Mode) {
        if self.driveline == DrivelineKind::TcCvt {
            return self.initial_state_tc(sp);
        }
        let var = &self.variator;
        let clutches = super::mode::Clutches::LOW;
        let mut x = [0.0; N_STATES];
        x[CAP_C1] = self.clutches.capacity_nm[0] / NM_PER_STATE;
        let probe_mode = Mode {
            motion: Motion::Held,
            ratio: RatioStop::Free,
            clutches,
        };
        // The engine speed first (the operating line at rest gives idle or the floor).
        let w_in = if sp.engine_speed_auto {
            self.auto_engine_speed_rad_s(sp.torque_out_demand_nm, 0.0, probe_mode, sp)
        } else {
            sp.engine_speed_setpoint_rad_s
        };
        let r_w = self.gear.ratio_geared_neutral();
        let offset = self.sensor.slip_offset;
        let t_d = self.clutch_protected_demand_nm(sp.torque_out_demand_nm, &x, probe_mode, sp);
        let t_sec_d = crate::driveline::torque_sec_for_output_nm(&self.gear, false, t_d);
        let s_set = self.slip_target(sp, t_d, clutches.flow);
        // s_meas = s + offset = s_target, on the minimum clamping's target at the ratio the
        // setpoint gives (the two ratios differ by a fraction of the slip).
        let raw_at = |r_g: f64| {
            control::clamp_force_for_torque_n(
                t_sec_d,
                var.cos_beta,
                var.traction.mu_max(r_g),
                var.radius.radius_sec_m(r_g),
            )
        };
        let r_g = var.clamp_ratio(r_w / (1.0 - (s_set - offset)));
        let s_target = self.slip_target_on_floor(clutches.flow, s_set, raw_at(r_g), r_g, 0.0);
        let r_g = var.clamp_ratio(r_w / (1.0 - (s_target - offset)));
        let f_clamp = self.slip_controller.clamp_force_within_n(raw_at(r_g));
        let (f_pri, f_sec) = control::interchange_forces_n(f_clamp, var.shift.kappa(r_g), 0.0);
        let w_sec = r_w * w_in;
        x[W_IN] = w_in;
        x[R_G] = r_g;
        x[P_PRI] = var.pressure_ref_pa(&var.cylinder_pri, f_pri, w_in) / PA_PER_STATE;
        x[P_SEC] = var.pressure_ref_pa(&var.cylinder_sec, f_sec, w_sec) / PA_PER_STATE;
        let ratio = if r_g <= var.ratio_min {
            RatioStop::AtMin
        } else if r_g >= var.ratio_max {
            RatioStop::AtMax
        } else {
            RatioStop::Free
        };
        let held = Mode {
            ratio,
            ..probe_mode
        };
        let probe = self.point(0.0, &x, sp, held, 0.0);
        let t_eng = probe.sample.torque_in_nm.clamp(
            self.engine.torque_min_nm(w_in),
            self.engine.torque_max_nm(w_in),
        );
        x[T_ENG] = t_eng;
        x[I_ENG] = t_eng;
        let motion = self.motion_from_standstill(&probe);
        (
            x,
            Mode {
                motion,
                ratio,
                clutches,
            },
        )
    }
}

/// The quadrature states' rates from a sample (the energy balance of MODEL.md §10, fuel,
/// distance) and, on a speed trace, the driver's integral and the squared speed error; the
/// trace's speed goes into the sample. Every driveline ends its right-hand side with this.
#[inline(always)]
pub(super) fn quadratures(
    d: &mut State,
    sample: &mut Sample,
    sp: &Setpoints,
    driver_integral: Option<IntegralRate>,
    drive_saturated: bool,
) {
    d[E_ENG] = sample.power_engine_w / J_PER_STATE;
    d[E_SLIP] = sample.power_loss_slip_w / J_PER_STATE;
    d[E_TLOSS] = sample.power_loss_torque_w / J_PER_STATE;
    d[E_ROAD] = sample.power_road_w / J_PER_STATE;
    d[E_BRAKE] = sample.power_brake_w / J_PER_STATE;
    d[E_CLUTCH] = sample.power_loss_clutch_w / J_PER_STATE;
    d[E_CONV] = sample.power_loss_converter_w / J_PER_STATE;
    d[M_FUEL] = sample.fuel_rate_g_s;
    d[DIST] = sample.vehicle_speed_m_s;
    if let (Some((v_ref, _)), Some(integral)) = (sp.speed_target, driver_integral) {
        let v = sample.vehicle_speed_m_s;
        d[DRV_INT] = integral.under(drive_saturated);
        d[ERR2] = (v - v_ref) * (v - v_ref);
        sample.vehicle_speed_target_m_s = v_ref;
    }
}

/// Heat of the slipping clutches, `T_cap |slip speed|` each (`>= 0`: a slipping clutch
/// slips in its direction, or the guard has ended the mode).
#[inline(always)]
fn clutch_loss_w(mode: Mode, cap: &[f64; 2], slip: &[f64; 2]) -> f64 {
    (0..2)
        .map(|i| match mode.clutches.state(i) {
            ClutchState::Slipping(dir) => (cap[i] * dir.sign() * slip[i]).max(0.0),
            ClutchState::Locked => 0.0,
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Parameters;

    /// Setpoints at rest with no demand, the engine speed on the operating line or not.
    fn setpoints(engine_speed_auto: bool) -> Setpoints {
        Setpoints {
            engine_speed_setpoint_rad_s: 100.0,
            engine_speed_auto,
            modes: Modes::Auto,
            torque_out_demand_nm: 0.0,
            brake: 0.0,
            stop_decel_m_s2: None,
            speed_target: None,
            slip_setpoint: 0.035,
        }
    }

    #[test]
    fn the_rigid_torque_is_found_on_the_right_piece_of_the_brake_law() {
        // Affine: the linear estimate is the root, nothing to refine.
        let affine = |t: f64| 3.0 - 0.01 * t;
        let (t0, d) = (0.0, 1.0);
        let slope = (affine(t0 + d) - affine(t0)) / d;
        assert_eq!(rigid_torque_sec_nm(&affine, t0, affine(t0), slope), None);
        // A brake that takes the push up to its own 50 N m and saturates beyond: the car's
        // acceleration (and so the rate) is flat in the torque below the kink, steeper
        // above. Linearised at 0 the root seems to be at 300 N m; it is at 175.
        let kinked = |t: f64| 3.0 - 0.01 * t - 0.01 * (t - 50.0).max(0.0);
        let slope = (kinked(t0 + d) - kinked(t0)) / d;
        let t_r = rigid_torque_sec_nm(&kinked, t0, kinked(t0), slope).unwrap();
        assert!((t_r - 175.0).abs() < 1e-9, "{t_r}");
        // Three pieces (a stop's brake: zero, then all of the push, the shafts' part of the
        // slope left, then saturated), from each of them.
        let stop = |t: f64| 2.0 - 0.01 * t + 0.008 * (t - 40.0).clamp(0.0, 100.0);
        for t0 in [0.0, 60.0, 200.0] {
            let slope = (stop(t0 + d) - stop(t0)) / d;
            let t_r =
                rigid_torque_sec_nm(&stop, t0, stop(t0), slope).unwrap_or(t0 - stop(t0) / slope);
            assert!(
                stop(t_r).abs() < 1e-9,
                "from {t0}: {t_r}, rate {}",
                stop(t_r)
            );
        }
        // A rate that does not fall with the torque is left to the linear estimate.
        assert_eq!(rigid_torque_sec_nm(&|t: f64| 1.0 + t, 0.0, 1.0, 1.0), None);
    }

    #[test]
    fn the_demand_in_low_stays_within_what_c1_carries() {
        let m = Model::try_from(&Parameters::default()).unwrap();
        let mut sp = setpoints(true);
        let mut x = [0.0; N_STATES];
        x[CAP_C1] = 1.2; // kN m
        let limit = C1_PROTECTION_SHARE * 2.5 / 3.5 * 1200.0;
        let low = Mode {
            motion: Motion::Held,
            ratio: RatioStop::Free,
            clutches: crate::sim::mode::Clutches::LOW,
        };
        for (t_d, want) in [(3000.0, limit), (-3000.0, -limit), (400.0, 400.0)] {
            let got = m.clutch_protected_demand_nm(t_d, &x, low, &sp);
            assert!((got - want).abs() < 1e-9, "{t_d}: {got}");
        }
        // Other modes carry the demand on the variator (High) or on both clutches, and
        // the paper's runs (no shifts, no clutch events) keep theirs.
        let high = Mode {
            clutches: crate::sim::mode::Clutches {
                c1: ClutchState::Slipping(Direction::Forward),
                c2: ClutchState::Locked,
                ..crate::sim::mode::Clutches::LOW
            },
            ..low
        };
        assert_eq!(m.clutch_protected_demand_nm(3000.0, &x, high, &sp), 3000.0);
        sp.modes = Modes::LowOnly;
        assert_eq!(m.clutch_protected_demand_nm(3000.0, &x, low, &sp), 3000.0);
    }

    #[test]
    fn a_stop_brakes_at_its_deceleration_against_whatever_else_acts() {
        let mut p = Parameters::default();
        p.vehicle.grade_rad = -0.06;
        let m = Model::try_from(&p).unwrap();
        let a_out = m.vehicle.output_speed_rad_s(1.5);
        let stop = BrakeCommand::Stop {
            decel_out_rad_s2: a_out,
            base: 0.1,
        };
        let full = m.vehicle.brake_capacity_out_nm(1.0);
        let forward = Motion::Moving(Direction::Forward);
        let backward = Motion::Moving(Direction::Reverse);
        // Creep and grade push: the brake takes them and the car decelerates at the rate.
        for (motion, t_out, w_out) in [
            (forward, 120.0, 8.0),
            (forward, 0.0, 30.0),
            (backward, -50.0, -3.0),
        ] {
            let v = m.vehicle_stage(motion, t_out, w_out, stop);
            let dir = if w_out > 0.0 { 1.0 } else { -1.0 };
            assert!(
                (v.accel_out_rad_s2 + dir * a_out).abs() < 1e-9,
                "{t_out}: {v:?}"
            );
            assert!(v.brake > 0.0 && v.brake < 1.0);
            assert!((v.torque_brake_nm - dir * v.brake * full).abs() < 1e-9);
            assert!(v.torque_brake_nm * w_out >= 0.0);
        }
        // More than the brake can hold: full application, the car slows less.
        let v = m.vehicle_stage(forward, 2.0 * full, 8.0, stop);
        assert_eq!(v.brake, 1.0);
        assert!(v.accel_out_rad_s2 > -a_out);
        // Rolling backwards up a steep descent the grade alone slows the car faster than
        // the rate: no brake (a brake cannot push).
        let mut p = Parameters::default();
        p.vehicle.grade_rad = -0.3;
        let m = Model::try_from(&p).unwrap();
        let v = m.vehicle_stage(backward, 0.0, -1.0, stop);
        assert_eq!((v.brake, v.torque_brake_nm), (0.0, 0.0));
        assert!(v.accel_out_rad_s2 > a_out);
        // An application is that application; held, a stop reads its base application.
        let v = m.vehicle_stage(forward, 100.0, 8.0, BrakeCommand::Applied(0.3));
        assert_eq!(v.brake, 0.3);
        assert_eq!(m.vehicle_stage(Motion::Held, 100.0, 0.0, stop).brake, 0.1);
        // Against the drive: the application's torque plus the driveline's push along the
        // motion, at most PUSH_PER_APPLICATION times the application; no push against the
        // motion; held, the brake the car would meet leaving rest the way the net torque
        // pushes it.
        let k = PUSH_PER_APPLICATION;
        let against = BrakeCommand::AgainstDrive { base: 0.01 };
        let own = m.vehicle.brake_capacity_out_nm(0.01);
        let t_brake = |motion, t_out| m.vehicle_stage(motion, t_out, 8.0, against).torque_brake_nm;
        assert!((t_brake(forward, 0.5 * own) - 1.5 * own).abs() < 1e-9);
        assert!((t_brake(forward, 0.5 * k * own) - (1.0 + 0.5 * k) * own).abs() < 1e-9);
        assert!((t_brake(forward, 2.0 * k * own) - (1.0 + k) * own).abs() < 1e-9);
        assert!((t_brake(forward, -50.0) - own).abs() < 1e-9);
        assert!(
            (m.vehicle_stage(backward, -0.5 * own, -8.0, against)
                .torque_brake_nm
                + 1.5 * own)
                .abs()
                < 1e-9
        );
        for t_out in [100.0, 0.5 * own, -100.0] {
            let held = m.vehicle_stage(Motion::Held, t_out, 0.0, against);
            let dir = Motion::Moving(Direction::of(t_out - m.road.grade_nm));
            let leaving = m.vehicle_stage(dir, t_out, 0.0, against);
            assert_eq!(held.brake, leaving.brake, "{t_out}");
            assert!(held.brake >= 0.01);
        }
        // Pushed forward, held with more than the base.
        assert!(m.vehicle_stage(Motion::Held, 0.5 * own, 0.0, against).brake > 0.01);
    }

    #[test]
    fn the_slip_target_fades_in_over_the_zero_demand_threshold() {
        let m = Model::try_from(&Parameters::default()).unwrap();
        let sp = setpoints(false);
        let thr = m.slip_controller.zero_demand_threshold_nm;
        let target = |t: f64, f| m.slip_target(&sp, t, f);
        assert_eq!(target(0.0, PowerFlow::Low), 0.0);
        assert_eq!(target(0.5 * thr, PowerFlow::Low), -0.5 * 0.035);
        assert_eq!(target(-0.5 * thr, PowerFlow::Low), 0.5 * 0.035);
        assert_eq!(target(thr, PowerFlow::Low), -0.035);
        assert_eq!(target(400.0, PowerFlow::Low), -0.035);
        let high = m.slip_controller.slip_setpoint_high;
        assert_eq!(target(0.25 * thr, PowerFlow::High), 0.25 * high);
        assert_eq!(target(-400.0, PowerFlow::High), -high);
        // Continuous through the threshold.
        let eps = 1e-9;
        assert!((target(thr - eps, PowerFlow::Low) - target(thr, PowerFlow::Low)).abs() < 1e-9);
    }
}
