//! The TC-CVT baseline's right-hand side (MODEL.md §13): engine → torque converter (pump on
//! the engine shaft, turbine on the primary) with its lock-up clutch → variator → final
//! drive, `w_out = w_sec`. The same engine, vehicle, variator and hydraulics as the GN-CVT
//! (`Model::belt_at`, `Model::vehicle_stage`); what differs is this driveline's
//! kinematics and its control: a torque-controlled engine (feedforward through the
//! converter and the ratio, PI on the output torque, idle governor as the floor), ratio
//! control on the operating line and clamping by a safety factor on the turbine torque.
//!
//! Discrete state: the vehicle held or moving, the ratio on a stop, and the lock-up clutch
//! (slot 0 of [`Clutches`], see [`Clutches::TC_OPEN`]) locked or slipping with its capacity
//! command. While the vehicle is held the belt sticks and the turbine stands with the output
//! (a braked car at stall: the converter alone slips), so the stiff regularised slip of
//! MODEL.md §13 is integrated only while the car moves; the one exception is a belt that
//! arrives at rest slipping grossly, which slips on at rest until it grips.

use super::dynamics::{
    CAP_C1, I_ENG, I_TQ, N_STATES, NM_PER_STATE, P_PRI, P_SEC, PA_PER_STATE, Point, R_G, State,
    T_ENG, W_IN, W_OUT, W_TURB, clamping_effective_n,
};
use super::mode::{CapacityCommand, ClutchState, Clutches, Direction, Mode, Motion, RatioStop};
use super::signals::Sample;
use crate::control;
use crate::converter::ConverterTorques;
use crate::driver::IntegralRate;
use crate::engine::Engine;
use crate::model::Model;
use crate::scenario::Setpoints;
use crate::variator::loss::torque_pri_nm;
use crate::variator::traction::mu_eff_from_torque;

// `w_reg` below is the regularisation speed of the variator slip at rest, `s = (r_G w_pri -
// w_sec) / max(r_G |w_pri|, W_REG)` (MODEL.md §13: 1 rad/s,
// `tc_cvt_control.slip_regularisation_speed_rad_s`).

/// An open lock-up clutch (commanded to zero) whose decaying capacity is below this counts
/// as fully open: no torque, no stick/slip events. Its slip hovers about zero whenever the
/// converter couples (coasting at SR = 1), and every crossing would otherwise be an event
/// for a torque of a fraction of a newton metre.
pub const LOCKUP_OPEN_NM: f64 = 0.5;

/// Whether the lock-up is fully open in `mode` with capacity `cap_nm`.
#[inline(always)]
pub fn lockup_open(mode: Mode, cap_nm: f64) -> bool {
    mode.clutches.command[0] == CapacityCommand::Zero
        && mode.clutches.c1 != ClutchState::Locked
        && cap_nm < LOCKUP_OPEN_NM
}

/// The regularised variator slip `s = (r_G w_t - w_out) / max(r_G |w_t|, W_REG)`.
#[inline(always)]
pub fn regularised_slip(w_reg: f64, r_g: f64, w_t: f64, w_out: f64) -> f64 {
    (r_g * w_t - w_out) / (r_g * w_t.abs()).max(w_reg)
}

/// Rate of the regularised slip `s = (r_G w_t - w_out) / max(r_G |w_t|, W_REG)` as the
/// ratio, the turbine and the output move.
#[inline(always)]
pub fn regularised_slip_rate_per_s(
    w_reg: f64,
    r_g: f64,
    r_g_rate_per_s: f64,
    w_t: f64,
    a_t: f64,
    w_out: f64,
    a_out: f64,
) -> f64 {
    let n = r_g * w_t - w_out;
    let dn = r_g_rate_per_s * w_t + r_g * a_t - a_out;
    let d_raw = r_g * w_t.abs();
    if d_raw > w_reg {
        let dd = (r_g_rate_per_s * w_t + r_g * a_t) * w_t.signum();
        (dn * d_raw - n * dd) / (d_raw * d_raw)
    } else {
        dn / w_reg
    }
}

/// The torque a standing variator passes to the output (= secondary) for a torque `t_pri`
/// into the primary, with the output's grade torque `t_grade` to hold.
///
/// Standing, the variator's torque loss `L` is static friction: the primary balances
/// `r_G T_sec + f` for any `f` in `[-L, L]`, so the output can see any torque in
/// `[(t_pri - L) / r_G, (t_pri + L) / r_G]`. It takes the one nearest to what holds the car
/// on its grade; brake and rolling resistance hold the rest (`VehicleStage`), and the car
/// departs when they cannot. Moving, the loss is kinetic and opposes the primary's
/// rotation (Eq. 9): forward the output gets the band's lower end, rolling back at most its
/// upper end (less within the regularisation speed of rest, [`rolling_back_loss_share`]), so
/// a car that departs keeps moving the way it departed. MODEL.md §13 leaves the
/// standing variator's loss open; charging it always against the turbine (the band's lower
/// end) let a car on a 0.15 rad grade depart backwards at the lower end, meet at once the
/// upper end's larger torque, stop, depart again, and chatter until the step budget ran
/// out (a hill start with the brake released). On the flat the two rules agree.
#[inline]
pub fn held_torque_sec_nm(t_pri: f64, t_loss: f64, r_g: f64, t_grade: f64) -> f64 {
    let (lo, hi) = ((t_pri - t_loss) / r_g, (t_pri + t_loss) / r_g);
    t_grade.max(lo).min(hi)
}

/// The share of the variator's torque loss a car rolling back feels at primary speed `w_pri`:
/// the Coulomb loss `T_loss sign(w_pri)` of Eq. 9, regularised linearly within
/// `w_reg` of rest (the slip's own regularisation speed).
///
/// Rolling back, the wheels turn the primary backwards while the converter drives it
/// forwards; once the engine has run up, the 0.05 kg m² turbine reverses while the belt
/// still slips, and the loss's sign flip there (about 14 N m, 280 rad/s² on the turbine)
/// is a stick-slip point: the integrator chattered on it until the step budget ran out
/// (a 0.25 rad hill start). Regularised, it is a mode of `T_loss / (W_REG J_t)`, about
/// 280 1/s. Forwards the primary does not come to rest while the car moves, and the loss
/// keeps Eq. 9 exactly. The loss power `T_loss,eff |w_pri|` stays non-negative.
#[inline]
pub fn rolling_back_loss_share(w_reg: f64, w_pri: f64) -> f64 {
    (w_pri.abs() / w_reg).min(1.0)
}

/// The speeds of the three shafts in a mode.
#[derive(Debug, Clone, Copy)]
pub struct TcSpeeds {
    pub engine_rad_s: f64,
    pub turbine_rad_s: f64,
    pub output_rad_s: f64,
}

impl Model {
    /// The turbine speed at which a belt slipping at rest grips: the edge of the slip's
    /// regularisation band at zero output speed, `W_REG / r_G` (inside it the regularised
    /// traction fades with the turbine's speed).
    #[inline]
    pub fn tc_grip_speed_rad_s(&self, ratio_geometric: f64) -> f64 {
        self.tc_control.slip_regularisation_speed_rad_s / ratio_geometric
    }

    /// Engine, turbine and output speed in `mode`: the turbine turns with the engine while
    /// the lock-up is locked, and stands with the output while the car is held.
    #[inline(always)]
    pub fn tc_speeds(&self, mode: Mode, x: &State) -> TcSpeeds {
        let held = mode.motion == Motion::Held;
        let w_e = x[W_IN];
        TcSpeeds {
            engine_rad_s: w_e,
            turbine_rad_s: match (held, mode.clutches.c1) {
                // 0 exactly while the belt sticks at rest; the speed of the turbine while a
                // belt that arrived at rest slipping still slips (see `point_tc`).
                (true, _) => x[W_TURB],
                (false, ClutchState::Locked) => w_e,
                (false, ClutchState::Slipping(_)) => x[W_TURB],
            },
            output_rad_s: if held { 0.0 } else { x[W_OUT] },
        }
    }

    /// The regularised variator slip of the TC-CVT (0 while the belt sticks at rest).
    #[inline(always)]
    pub fn tc_slip(&self, mode: Mode, r_g: f64, w: &TcSpeeds) -> f64 {
        if mode.motion == Motion::Held && w.turbine_rad_s == 0.0 {
            return 0.0;
        }
        let w_reg = self.tc_control.slip_regularisation_speed_rad_s;
        regularised_slip(w_reg, r_g, w.turbine_rad_s, w.output_rad_s)
    }

    /// The capacity the lock-up clutch is commanded to at `t_s`.
    #[inline(always)]
    pub fn lockup_commanded_nm(&self, command: CapacityCommand, t_s: f64) -> f64 {
        let c = &self.converter;
        command.capacity_nm(c.lockup_capacity_nm, t_s, c.lockup_ramp_s)
    }

    /// The engine speed the ratio control aims for: the operating line's for the demand
    /// (MODEL.md §12) or the scenario's explicit setpoint, within idle and the top speed,
    /// and at least the lock-up's engine speed while the lock-up is on and, open, above its
    /// engage speed (blended in from the release speed, so the target is continuous in the
    /// vehicle's speed).
    ///
    /// The floor above the engage speed is a product extension: the ratio control steers
    /// the turbine, and on the operating line a light cruise runs it at about 810 rpm
    /// (WLTC at 28 km/h), where the engage rule's engine speed (1000 rpm) and speed ratio
    /// (0.85) cannot hold together; the lock-up then engaged only in the instant of a
    /// transient in which the engine fell through 1000 rpm as the speed ratio rose through
    /// 0.85, and whether the integrator's step saw that instant depended on the tolerance
    /// (WLTC 14 to 17 lock-ups between rtol 1e-4 and 1e-3).
    #[inline(always)]
    fn tc_engine_speed_target_rad_s(&self, sp: &Setpoints, w_out: f64, mode: Mode) -> f64 {
        let e = &self.engine;
        let cv = &self.converter;
        let w = if sp.engine_speed_auto {
            self.operating_line
                .line_speed_rad_s(sp.torque_out_demand_nm, w_out)
        } else {
            sp.engine_speed_setpoint_rad_s
        };
        let lockup_floor = cv.lockup_engine_speed_min_rad_s.max(e.idle_speed_rad_s);
        let floor = if mode.clutches.command[0] == CapacityCommand::Zero {
            let v = self.vehicle.speed_m_s(w_out);
            let share = ((v - cv.lockup_release_speed_m_s)
                / (cv.lockup_engage_speed_m_s - cv.lockup_release_speed_m_s))
                .clamp(0.0, 1.0);
            e.idle_speed_rad_s + share * (lockup_floor - e.idle_speed_rad_s)
        } else {
            lockup_floor
        };
        w.max(floor).min(e.speed_max_rad_s)
    }

    /// The belt's protection (product extension; MODEL.md §13 clamps by a safety factor but
    /// says nothing of a torque the maximum clamping cannot carry): a limit on the engine
    /// torque command, as a transmission controller asks the engine for a torque reduction,
    /// that keeps the belt's traction `T` (the torque into the primary, with an upshift's
    /// primary inertia on top, less the variator's torque loss) within the budget
    /// `B = tc_cvt_control.belt_capacity_share` of its capacity at the maximum clamping
    /// (Eq. 13 on the primary, `2 F_max mu_max R_pri / cos(beta)`; [`Self::belt_budget_nm`]).
    ///
    /// The engine torque reaches the primary multiplied by the converter's torque ratio
    /// (1 once locked), so the steady limit is `(B + T_loss) / TR`; taken alone it also held
    /// back the engine's run-up, where the pump torque trails the engine torque (a 1500 kg
    /// kickdown from rest: 0.09 s slower to 50 km/h, the belt's traction at no more than
    /// 83 % of its capacity, against 95 % without a limit; 0.02 s and 90 % with the gain 2).
    /// The limit is therefore `(g B - (g - 1) T + T_loss) / TR` with
    /// `g = belt_protection_gain`: `g` times the budget on an unloaded belt, the steady
    /// limit once the traction reaches it, the engine's run-up stopped as the traction
    /// approaches it. A downshift's primary inertia relieves the belt; that relief is not
    /// credited (it ends with the shift, faster than the engine torque's lag). Without the
    /// limit a heavy car's kickdown slipped the belt grossly at the 45 kN limit (2500 kg:
    /// 0.37 s above 6 %, up to 25 %; BENCHMARKS.md).
    #[inline(always)]
    fn belt_torque_limit_nm(
        &self,
        budget_nm: f64,
        torque_ratio: f64,
        load_nm: f64,
        torque_loss_nm: f64,
    ) -> f64 {
        let g = self.tc_control.belt_protection_gain;
        let traction_nm = load_nm - torque_loss_nm;
        ((g * budget_nm - (g - 1.0) * traction_nm).max(0.0) + torque_loss_nm) / torque_ratio
    }

    /// The belt protection's budget `B`: `tc_cvt_control.belt_capacity_share` of the belt's
    /// capacity at the maximum clamping, Eq. 13 (`torque_sec_nm`) at the primary's radius.
    #[inline(always)]
    fn belt_budget_nm(&self, mu_max: f64, radius_pri_m: f64) -> f64 {
        let capacity_nm = 2.0 * mu_max * radius_pri_m * self.slip_controller.clamp_force_max_n
            / self.variator.cos_beta;
        self.tc_control.belt_capacity_share * capacity_nm
    }

    /// The belt protection's upshift limit (product extension, with the torque limit
    /// above): the largest shift thrust towards OD whose ratio rate slows the primary side
    /// by no more than the belt's budget leaves room for. The primary side (inertia
    /// `j_primary`, speed `w_pri = w_out / r_G`) slows at
    /// `w_out / r_G² dr_G/dt - a_out / r_G`, and its inertia torque adds to the belt's load;
    /// the room is the budget less the present traction (the torque into the primary less
    /// the torque loss). With the pressures at their references the rate is
    /// `k_r |w_pri| thrust` (Ide, `variator::shift`), so the thrust is held to
    /// `(room / j_primary + a_out / r_G) r_G² / (w_out k_r |w_pri|)`. Without a room left it is
    /// the thrust that holds the engine's speed while the car accelerates, so a car at the
    /// belt's budget still shifts as it gathers speed. Without it a heavy car's fast upshift
    /// (the operating line's target falling with the demand as the trace eased: US06 at
    /// 2500 kg, 60 s) slowed the engine by 200 rad/s in 0.2 s, and that inertia alone slipped
    /// the belt past its capacity at the maximum clamping (0.17 s above 6 %).
    /// `None` where no limit applies (the output or the primary standing).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn upshift_thrust_max_n(
        &self,
        budget_nm: f64,
        traction_nm: f64,
        j_primary_kg_m2: f64,
        r_g: f64,
        w_out: f64,
        a_out: f64,
        w_pri: f64,
    ) -> Option<f64> {
        let room_nm = (budget_nm - traction_nm.max(0.0)).max(0.0);
        self.thrust_for_primary_inertia_n(room_nm, j_primary_kg_m2, r_g, w_out, a_out, w_pri)
    }

    /// The thrust (N, a magnitude) that shifts the ratio away from the car's own speed change
    /// at the rate whose primary-side inertia torque is `room_nm`: the primary's speed
    /// `w_out / r_G` changes at `a_out / r_G - w_out / r_G² dr_G/dt`, and a shift at
    /// `k_r |w_pri| thrust` (Ide, the pressures at their references) towards OD slows it,
    /// towards Low speeds it up. `a_along` is the output's acceleration in the shift's
    /// direction (`a_out` for an upshift, `-a_out` for a downshift). `None` with the output
    /// or the primary standing.
    #[inline(always)]
    fn thrust_for_primary_inertia_n(
        &self,
        room_nm: f64,
        j_primary_kg_m2: f64,
        r_g: f64,
        w_out: f64,
        a_along: f64,
        w_pri: f64,
    ) -> Option<f64> {
        let rate_per_thrust = self.variator.shift.gain_per_n_rad * w_pri.abs();
        if !(w_out > 0.0 && rate_per_thrust > 0.0) {
            return None;
        }
        let rate_max = (room_nm / j_primary_kg_m2 + a_along / r_g) * r_g * r_g / w_out;
        Some((rate_max / rate_per_thrust).max(0.0))
    }

    /// The TC-CVT at one instant (see the module's documentation), with the setpoints
    /// as [`Model::point`] has them after the driver model, and the rate of the driver's
    /// integral on a speed trace.
    pub(super) fn point_tc(
        &self,
        t_s: f64,
        x: &State,
        sp: &Setpoints,
        mode: Mode,
        driver_integral: Option<IntegralRate>,
    ) -> Point {
        let (e, var, tc, cv) = (
            &self.engine,
            &self.variator,
            &self.tc_control,
            &self.converter,
        );
        let held = mode.motion == Motion::Held;
        let w = self.tc_speeds(mode, x);
        let (w_e, w_t, w_out) = (w.engine_rad_s, w.turbine_rad_s, w.output_rad_s);
        let r_g = x[R_G];
        let limits_nm = self.engine.torque_limits_nm(w_e);
        let t_eng = Engine::delivered_torque_nm(x[T_ENG], limits_nm);
        let ct: ConverterTorques = cv.torques(w_e, w_t);
        let cap_lu = (x[CAP_C1] * NM_PER_STATE).max(0.0);
        let locked = mode.clutches.c1 == ClutchState::Locked;
        // What the controller takes the lock-up to be: engaged while it is locked or holds
        // its full command slipping (at its capacity, the engine and turbine within micro-
        // radians per second of each other). The physics reads the stick state; the
        // control's inertia, clamping and shift limits read this. A controller that switched
        // them with the stick state had a lock-up smaller than the engine's torque chatter
        // between locked and slipping at one instant (150 N m on WLTC at 1722 s: locked it
        // had to carry 150.0000001 N m, slipping at 150 the turbine, shifted with the other
        // limits, ran 0.7 rad/s² ahead of the engine, so it locked again at once).
        let engaged = locked || mode.clutches.command[0] == CapacityCommand::Full;
        let brake = self.brake_command(sp);

        // Variator: traction from the regularised slip while moving; a sticking belt at rest
        // carries what the turbine gets (the static balance of the standing turbine).
        let s = self.tc_slip(mode, r_g, &w);
        let mut belt = self.belt_at(x, s, w_t, w_out);
        if mode.motion == Motion::Moving(Direction::Reverse) {
            let w_reg = self.tc_control.slip_regularisation_speed_rad_s;
            belt.torque_loss_nm *= rolling_back_loss_share(w_reg, w_t);
            belt.torque_pri_nm = torque_pri_nm(r_g, belt.torque_sec_nm, belt.torque_loss_nm, w_t);
        }
        // The lock-up clutch: Coulomb torque while slipping, else what keeps the turbine
        // turning with the engine (solved with the accelerations below).
        let coulomb_lu = match mode.clutches.c1 {
            _ if lockup_open(mode, cap_lu) => 0.0,
            ClutchState::Slipping(dir) => cap_lu * dir.sign(),
            ClutchState::Locked => 0.0,
        };
        // A belt that arrived at rest slipping (a heavy car stopped on a grade its belt
        // cannot climb, the turbine still turning) slips on with the turbine free until it
        // grips (the turbine slows to `tc_grip_speed_rad_s`, an event); the output stands on
        // stiction meanwhile.
        let belt_slipping = held && w_t != 0.0;
        if held && !belt_slipping {
            let t_pri = ct.turbine_nm
                + if locked {
                    t_eng - ct.pump_nm
                } else {
                    coulomb_lu
                };
            let t_sec = held_torque_sec_nm(t_pri, belt.torque_loss_nm, r_g, self.road.grade_nm);
            belt.torque_sec_nm = t_sec;
            belt.torque_pri_nm = t_pri;
            belt.mu_eff = mu_eff_from_torque(
                t_sec,
                clamping_effective_n(belt.force_pri_n, belt.force_sec_n, belt.kappa),
                belt.radius_sec_m,
                var.cos_beta,
            );
        }
        let (j_e, j_t) = (e.inertia_kg_m2, cv.turbine_inertia_kg_m2);
        // The turbine's acceleration while the car moves, for a torque `t_pri` into the
        // primary: with the engine while locked, on its own while the lock-up slips.
        let accel_turbine = |t_pri: f64| {
            if locked {
                (t_eng - ct.pump_nm + ct.turbine_nm - t_pri) / (j_e + j_t)
            } else {
                (ct.turbine_nm + coulomb_lu - t_pri) / j_t
            }
        };
        if !held {
            // The micro-slip relaxation (as for the GN-CVT, see `Model::relax_belt`): the
            // turbine's 0.05 kg m² on a steep traction curve was the TC-CVT's stiff mode.
            let r_g_rate = belt.ratio_rate_per_s(mode.ratio);
            let loss = belt.torque_loss_nm;
            self.relax_belt(&mut belt, r_g, w_t, brake, |t_sec| {
                let t_pri = torque_pri_nm(r_g, t_sec, loss, w_t);
                let a_out = self
                    .vehicle_stage(mode.motion, t_sec, w_out, brake)
                    .accel_out_rad_s2;
                let w_reg = self.tc_control.slip_regularisation_speed_rad_s;
                regularised_slip_rate_per_s(
                    w_reg,
                    r_g,
                    r_g_rate,
                    w_t,
                    accel_turbine(t_pri),
                    w_out,
                    a_out,
                )
            });
        }
        let (t_pri, t_sec) = (belt.torque_pri_nm, belt.torque_sec_nm);
        let veh = self.vehicle_stage(mode.motion, t_sec, w_out, brake);

        // Shaft accelerations and the lock-up torque.
        let (dw_e, dw_t, t_lu) = match (locked, held) {
            (false, false) => (
                (t_eng - ct.pump_nm - coulomb_lu) / j_e,
                accel_turbine(t_pri),
                coulomb_lu,
            ),
            (false, true) => (
                (t_eng - ct.pump_nm - coulomb_lu) / j_e,
                if belt_slipping {
                    accel_turbine(t_pri)
                } else {
                    0.0
                },
                coulomb_lu,
            ),
            (true, false) => {
                let a = accel_turbine(t_pri);
                (a, a, t_eng - ct.pump_nm - j_e * a)
            }
            // Locked on a held car: the engine is held with it.
            (true, true) => (0.0, 0.0, t_eng - ct.pump_nm),
        };

        // Control: engine torque (feedforward + PI on the output torque, idle governor as
        // the floor), ratio on the operating line, clamping by the safety factor.
        let k = &self.slip_controller;
        let t_d = sp.torque_out_demand_nm;
        let to_engine = r_g / (ct.torque_ratio * tc.variator_efficiency);
        // The PI works on a driving demand; it fades out below the zero-demand threshold
        // (continuously, so the right-hand side has no jump), and its integral then decays.
        let weight = (t_d / k.zero_demand_threshold_nm).clamp(0.0, 1.0);
        let err_eng = weight * (t_d - t_sec) * to_engine;
        let track_s = self.speed_controller.tracking_time_constant_s;
        let raw_drive = t_d.max(0.0) * to_engine + tc.torque_kp * err_eng + x[I_TQ];
        let w_idle = e.idle_speed_rad_s;
        let raw_idle = tc.idle_kp_nm_s_per_rad * (w_idle - w_e) + x[I_ENG];
        // The belt's protection: the command is held to what keeps the belt within its
        // share of the capacity at the maximum clamping (see `belt_torque_limit_nm`).
        // The torque that moves the primary side's inertia with the ratio
        // (`w_pri = w_out / r_w` changes at `-w_out/r_G² dr_G/dt` for a given output speed):
        // positive in an upshift, where the slowing primary adds it to the belt's load.
        let j_primary = if engaged { j_e + j_t } else { j_t };
        let t_upshift_inertia = j_primary * w_out * belt.ratio_rate_free_per_s / (r_g * r_g);
        let t_shift_inertia = t_upshift_inertia.abs();
        let radius_pri_m = r_g * belt.radius_sec_m;
        // The torque the turbine and the lock-up bring into the primary now.
        let t_present = (ct.turbine_nm + t_lu).abs();
        let (t_min, t_max_engine) = limits_nm;
        let budget_nm = tc
            .belt_protection
            .then(|| self.belt_budget_nm(belt.mu_max, radius_pri_m));
        let t_max = match budget_nm {
            Some(budget_nm) => {
                let t_belt_limit = self.belt_torque_limit_nm(
                    budget_nm,
                    ct.torque_ratio,
                    t_present + t_upshift_inertia.max(0.0),
                    belt.torque_loss_nm,
                );
                t_max_engine.min(t_belt_limit.max(t_min))
            }
            None => t_max_engine,
        };
        let raw = raw_drive.max(raw_idle);
        // Never `clamp`: a trial stage far off the solution may carry NaN limits.
        let cmd = raw.max(t_min).min(t_max);
        // Back-calculation against the engine's limits only (continuous: a switch on which
        // of drive command and idle governor is in force made the right-hand side jump,
        // and the implicit method failed on it).
        let rate_tq = tc.torque_ki_per_s * err_eng
            + (raw_drive.max(t_min).min(t_max) - raw_drive) / track_s
            - (1.0 - weight) * x[I_TQ] / track_s;
        // The governor's integral stays within [0, full load]: above idle it rests at 0,
        // so it neither fights the drive command nor winds up against it.
        let i_idle = x[I_ENG];
        let rate_idle = tc.idle_ki_nm_per_rad * (w_idle - w_e)
            + (i_idle.max(0.0).min(t_max) - i_idle) / track_s;

        let w_target = self.tc_engine_speed_target_rad_s(sp, w_out, mode);
        let r_d = (w_out / w_target).max(var.ratio_min).min(var.ratio_max);
        let thrust_wanted = tc.ratio_gain_n * (r_d - r_g);
        // The belt's protection also holds the upshift to what the belt's budget leaves
        // room for (see `upshift_thrust_max_n`).
        let upshift_max_n = budget_nm.and_then(|budget_nm| {
            self.upshift_thrust_max_n(
                budget_nm,
                t_present - belt.torque_loss_nm,
                j_primary,
                r_g,
                w_out,
                veh.accel_out_rad_s2,
                w_t,
            )
        });
        let thrust_wanted = match upshift_max_n {
            Some(max_n) => thrust_wanted.min(max_n),
            None => thrust_wanted,
        };
        // And a downshift to what the torque into the primary leaves for the primary side's
        // run-up: its inertia torque comes out of what the converter (and, locked, the
        // lock-up) bring in, and at most `downshift_torque_share` of that (less the torque
        // loss) goes to it, the rest reaching the car. A transmission controller shifts a
        // kickdown as fast as the engine's torque can run it up; at the ratio gain alone the
        // run-up drew on the car (locked, default US06 at 298 s: -132 N m at the output for
        // 290 N m demanded, three times in 2 s as the engine hunted; with the full-load
        // torques at 0.6, 26 s of the cycle pulling back under a demand above 100 N m,
        // 10.3 L/100 km and 109 s off the trace, now 9.1 L/100 km and 77 s). Unlocked the
        // primary side is the turbine's, and the same run-up made it overrun the engine: the
        // converter then brakes the car (a converter without lock-up on US06 at 298 s and
        // 576 s: -342 to -450 N m for +300 to +380 N m demanded, 1 s in all). Unlocked the
        // limit comes in with the driver's demand over the zero-demand threshold (as the
        // torque PI does, continuously): coasting to a stop the downshift must reach the low
        // stop whatever the turbine's torque, and there the run-up only helps the brake.
        let downshift_max_n = self.thrust_for_primary_inertia_n(
            tc.downshift_torque_share * (t_present - belt.torque_loss_nm).max(0.0),
            j_primary,
            r_g,
            w_out,
            -veh.accel_out_rad_s2,
            w_t,
        );
        let thrust_wanted = match downshift_max_n {
            Some(max_n) => {
                let limited = thrust_wanted.max(-max_n);
                if engaged {
                    limited
                } else {
                    thrust_wanted + weight * (limited - thrust_wanted)
                }
            }
            None => thrust_wanted,
        };
        let thrust = match mode.ratio {
            RatioStop::Free => thrust_wanted,
            RatioStop::AtMin => thrust_wanted.max(0.0),
            RatioStop::AtMax => thrust_wanted.min(0.0),
        };
        // The safety factor covers the torque into the primary and, while the ratio moves,
        // the torque that moves the primary side's inertia with it: MODEL.md §13 names
        // the turbine torque only, and a kickdown's fast downshift then slipped the belt
        // grossly (1.2 s of US06 above 6 %) while the engine and turbine were run up.
        // Once locked, the engine's torque reaches the belt directly, and a driver's tip-in
        // raised it faster (the engine torque's 50 ms lag) than the clamping followed it
        // (the 30 ms hydraulics, after the torque): US06 slipped the belt past 6 % at
        // four tip-ins from a light cruise. While locked the clamping also covers the torque
        // the belt will carry once the engine torque has reached its command, `cmd - T_e`
        // more, as a transmission controller clamps on the engine's torque request (the
        // GN-CVT's feedforward clamps on the demand in the same way). At a steady command
        // it is the present torque: the command itself would also clamp for the torque
        // that accelerates the engine's own inertia (0.1 s slower to 100 km/h).
        let t_requested = if engaged {
            (ct.turbine_nm + t_lu + (cmd - t_eng)).abs()
        } else {
            0.0
        };
        let t_into_primary = t_present.max(t_requested) + t_shift_inertia;
        // The clamping for that torque at the primary's radius, with the safety factor.
        let f_clamp = control::clamp_force_for_torque_n(
            tc.safety_factor * t_into_primary,
            var.cos_beta,
            belt.mu_max,
            radius_pri_m,
        )
        .max(tc.clamp_force_min_n)
        .min(k.clamp_force_max_n);
        let (f_pri_ref, f_sec_ref) = control::interchange_forces_n(f_clamp, belt.kappa, thrust);

        // Powers: the loss terms are non-negative by construction (MODEL.md §10).
        let p_conv = ct.pump_nm * w_e - ct.turbine_nm * w_t;
        let p_lockup = if locked {
            0.0
        } else {
            (coulomb_lu * (w_e - w_t)).max(0.0)
        };
        let p_slip = t_sec * (r_g * w_t - w_out);
        let p_tloss = if held && !belt_slipping {
            0.0
        } else {
            belt.torque_loss_nm * w_t.abs()
        };
        let v = &self.vehicle;
        let fuel_rate_g_s = self.fuel.rate_g_s(e, w_e, t_eng);
        let mut sample = Sample {
            engine_speed_rad_s: w_e,
            engine_speed_setpoint_rad_s: w_target,
            output_speed_rad_s: w_out,
            secondary_speed_rad_s: w_out,
            vehicle_speed_m_s: v.speed_m_s(w_out),
            vehicle_accel_m_s2: v.speed_m_s(veh.accel_out_rad_s2),
            ratio_geometric: r_g,
            ratio_speed: if w_t.abs() > 1e-9 {
                w_out / w_t
            } else {
                r_g * (1.0 - s)
            },
            slip: s,
            slip_measured: s,
            slip_setpoint: 0.0,
            mu_eff: belt.mu_eff,
            torque_engine_nm: t_eng,
            torque_in_nm: ct.pump_nm + t_lu,
            torque_primary_nm: t_pri,
            torque_secondary_nm: t_sec,
            torque_out_nm: t_sec,
            torque_out_demand_nm: t_d,
            torque_loss_nm: belt.torque_loss_nm,
            torque_brake_nm: veh.torque_brake_nm,
            torque_road_nm: veh.torque_road_nm,
            force_primary_n: belt.force_pri_n,
            force_secondary_n: belt.force_sec_n,
            force_clamp_ref_n: f_clamp,
            pressure_primary_pa: x[P_PRI] * PA_PER_STATE,
            pressure_secondary_pa: x[P_SEC] * PA_PER_STATE,
            brake: veh.brake,
            power_engine_w: t_eng * w_e,
            power_primary_w: t_pri * w_t,
            power_secondary_w: t_sec * w_out,
            power_chain_w: 0.0,
            power_out_w: t_sec * w_out,
            power_loss_slip_w: p_slip,
            power_loss_torque_w: p_tloss,
            power_road_w: veh.torque_road_nm * w_out,
            power_brake_w: veh.torque_brake_nm * w_out,
            mode: 2.0,
            torque_clutch_c1_nm: 0.0,
            torque_clutch_c2_nm: 0.0,
            slip_speed_clutch_c1_rad_s: 0.0,
            slip_speed_clutch_c2_rad_s: 0.0,
            power_loss_clutch_w: p_lockup,
            fuel_rate_g_s,
            capacity_clutch_c1_nm: 0.0,
            capacity_clutch_c2_nm: 0.0,
            vehicle_speed_target_m_s: 0.0,
            turbine_speed_rad_s: w_t,
            torque_turbine_nm: ct.turbine_nm,
            torque_pump_nm: ct.pump_nm,
            power_loss_converter_w: p_conv,
            lockup: if locked { 1.0 } else { 0.0 },
            torque_lockup_nm: t_lu,
            capacity_lockup_nm: cap_lu,
        };

        let mut d = [0.0; N_STATES];
        d[W_IN] = dw_e;
        d[W_TURB] = dw_t;
        d[W_OUT] = veh.accel_out_rad_s2;
        let p_pri_ref = var.pressure_ref_pa(&var.cylinder_pri, f_pri_ref, w_t);
        let p_sec_ref = var.pressure_ref_pa(&var.cylinder_sec, f_sec_ref, w_out);
        self.variator_rates(&mut d, mode.ratio, &belt, x, (p_pri_ref, p_sec_ref));
        d[T_ENG] = e.torque_rate_nm_s(x[T_ENG], cmd);
        d[I_ENG] = rate_idle;
        d[I_TQ] = rate_tq;
        d[CAP_C1] = (self.lockup_commanded_nm(mode.clutches.command[0], t_s) / NM_PER_STATE
            - x[CAP_C1])
            / self.clutches.time_constant_s;
        // The drive is saturated where the drive command asks for more than full load or
        // the belt's protection allows (see `IntegralRate::under`).
        let saturated = weight > 0.0 && raw_drive > t_max;
        super::dynamics::quadratures(&mut d, &mut sample, sp, driver_integral, saturated);
        Point {
            sample,
            unhold_margin_nm: veh.unhold_margin_nm,
            ratio_rate_free_per_s: belt.ratio_rate_free_per_s,
            shift_thrust_n: thrust_wanted,
            // Set by `Model::point` for a locked lock-up.
            lockup_hold_nm: f64::INFINITY,
            derivative: d,
        }
    }

    /// The TC-CVT at rest at t = 0: engine idling against the converter's stall load with
    /// the idle governor in equilibrium, lock-up open, turbine and car standing, the ratio
    /// on its low stop (where the operating line's `r_d = w_out / w_e,d = 0` puts it), the
    /// pressures at their references.
    pub(super) fn initial_state_tc(&self, sp: &Setpoints) -> (State, Mode) {
        let (e, var) = (&self.engine, &self.variator);
        let mut x = [0.0; N_STATES];
        let w_e = e.idle_speed_rad_s;
        x[W_IN] = w_e;
        x[R_G] = var.ratio_min;
        let mut mode = Mode {
            motion: Motion::Held,
            ratio: RatioStop::AtMin,
            clutches: Clutches::TC_OPEN,
        };
        let t_pump = self.converter.torques(w_e, 0.0).pump_nm;
        let t_eng = t_pump.max(e.torque_min_nm(w_e)).min(e.torque_max_nm(w_e));
        x[T_ENG] = t_eng;
        x[I_ENG] = t_eng;
        // The pressures at their references (two passes: the references depend on them
        // only through the clamping's minimum and the belt's static torque).
        for _ in 0..3 {
            let p = self.point(0.0, &x, sp, mode, 0.0);
            let f_clamp = p.sample.force_clamp_ref_n;
            let (f_pri, f_sec) =
                control::interchange_forces_n(f_clamp, var.shift.kappa(var.ratio_min), 0.0);
            x[P_PRI] = var.pressure_ref_pa(&var.cylinder_pri, f_pri, 0.0) / PA_PER_STATE;
            x[P_SEC] = var.pressure_ref_pa(&var.cylinder_sec, f_sec, 0.0) / PA_PER_STATE;
        }
        let probe = self.point(0.0, &x, sp, mode, 0.0);
        mode.motion = self.motion_from_standstill(&probe);
        (x, mode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MODEL.md §13's regularisation speed (the default).
    const W_REG: f64 = 1.0;

    #[test]
    fn the_belt_protection_reaches_its_budget_and_lifts_on_an_unloaded_belt() {
        let mut p = crate::params::Parameters::default();
        p.driveline.kind = crate::params::DrivelineKind::TcCvt;
        let m = Model::try_from(&p).unwrap();
        let (mu_max, radius_pri_m, loss) = (0.09, 0.03, 12.0);
        let capacity = 2.0 * mu_max * radius_pri_m * 45_000.0 / m.variator.cos_beta;
        let budget = 0.97 * capacity;
        assert!((m.belt_budget_nm(mu_max, radius_pri_m) - budget).abs() < 1e-12 * budget);
        for tr in [1.0, 1.6, 2.0] {
            let limit = |load: f64| {
                let budget_nm = m.belt_budget_nm(mu_max, radius_pri_m);
                m.belt_torque_limit_nm(budget_nm, tr, load, loss)
            };
            // At the budget (the traction `load - loss` equal to it) the engine torque brings
            // exactly the budget and the loss into the primary, whatever the gain.
            assert!((limit(budget + loss) * tr - (budget + loss)).abs() < 1e-9);
            // An unloaded belt lets the engine run up at twice the budget (gain 2)...
            assert!((limit(loss) * tr - (2.0 * budget + loss)).abs() < 1e-9);
            // ...and past the budget the limit falls below the steady one.
            assert!(limit(budget + loss + 10.0) * tr < budget + loss);
        }
        // Gain 1 is the steady limit at every load.
        let mut p1 = p.clone();
        p1.tc_cvt_control.belt_protection_gain = 1.0;
        let m1 = Model::try_from(&p1).unwrap();
        for load in [0.0, 50.0, budget, 2.0 * budget] {
            let l =
                m1.belt_torque_limit_nm(m1.belt_budget_nm(mu_max, radius_pri_m), 2.0, load, loss);
            assert!((l * 2.0 - (budget + loss)).abs() < 1e-9, "{load}");
        }
    }

    #[test]
    fn the_upshift_limit_slows_the_primary_by_the_budgets_room_alone() {
        let mut p = crate::params::Parameters::default();
        p.driveline.kind = crate::params::DrivelineKind::TcCvt;
        let m = Model::try_from(&p).unwrap();
        let k_r = m.variator.shift.gain_per_n_rad;
        let (budget, j, r_g, w_out, a_out) = (300.0, 0.25, 0.5, 200.0, 3.0);
        let w_pri = w_out / r_g;
        // The primary side's inertia torque at the limit's rate, `k_r |w_pri| thrust`.
        let inertia = |traction: f64| {
            let thrust = m
                .upshift_thrust_max_n(budget, traction, j, r_g, w_out, a_out, w_pri)
                .unwrap();
            let rate = k_r * w_pri * thrust;
            j * (w_out * rate / (r_g * r_g) - a_out / r_g)
        };
        for traction in [-20.0, 0.0, 120.0, 299.0] {
            let room = budget - f64::max(traction, 0.0);
            assert!(
                (inertia(traction) - room).abs() < 1e-9 * budget,
                "{traction}"
            );
        }
        // No room: the thrust that holds the primary's speed as the car accelerates.
        for traction in [300.0, 450.0] {
            assert!(inertia(traction).abs() < 1e-9, "{traction}");
        }
        // Decelerating without room: no upshift at all (never a thrust towards Low).
        let t = m.upshift_thrust_max_n(budget, 400.0, j, r_g, w_out, -2.0, w_pri);
        assert_eq!(t, Some(0.0));
        // Standing output or primary: no limit.
        assert_eq!(
            m.upshift_thrust_max_n(budget, 0.0, j, r_g, 0.0, a_out, w_pri),
            None
        );
        assert_eq!(
            m.upshift_thrust_max_n(budget, 0.0, j, r_g, w_out, a_out, 0.0),
            None
        );
    }

    #[test]
    fn the_downshift_limit_runs_the_primary_up_within_its_room() {
        let mut p = crate::params::Parameters::default();
        p.driveline.kind = crate::params::DrivelineKind::TcCvt;
        let m = Model::try_from(&p).unwrap();
        let k_r = m.variator.shift.gain_per_n_rad;
        let (j, r_g, w_out) = (0.25, 0.9, 150.0);
        let w_pri = w_out / r_g;
        // The primary side's inertia torque at the limit's rate (a downshift, `-k_r |w_pri|
        // thrust`): the room, whatever the car's acceleration.
        for (room, a_out) in [(40.0, 2.0), (80.0, -3.0), (10.0, 0.0)] {
            let thrust = m
                .thrust_for_primary_inertia_n(room, j, r_g, w_out, -a_out, w_pri)
                .unwrap();
            let rate = -k_r * w_pri * thrust;
            let inertia = j * (-w_out * rate / (r_g * r_g) + a_out / r_g);
            assert!((inertia - room).abs() < 1e-9 * room, "{room} {a_out}");
        }
        // No room while the car accelerates: no downshift.
        assert_eq!(
            m.thrust_for_primary_inertia_n(0.0, j, r_g, w_out, -2.0, w_pri),
            Some(0.0)
        );
        assert_eq!(
            m.thrust_for_primary_inertia_n(10.0, j, r_g, 0.0, -2.0, w_pri),
            None
        );
    }

    #[test]
    fn the_regularised_slip_rate_matches_a_finite_difference() {
        // Moving (r_G w_t above the regularisation speed) and creeping (below it).
        for (r_g, w_t, w_out) in [(0.8, 120.0, 95.0), (0.4, 1.5, 0.5)] {
            let (dr, a_t, a_out) = (0.3, -20.0, 4.0);
            let s_at =
                |t: f64| regularised_slip(W_REG, r_g + dr * t, w_t + a_t * t, w_out + a_out * t);
            let h = 1e-7;
            let fd = (s_at(h) - s_at(-h)) / (2.0 * h);
            let rate = regularised_slip_rate_per_s(W_REG, r_g, dr, w_t, a_t, w_out, a_out);
            assert!((rate - fd).abs() < 1e-6 * fd.abs().max(1.0), "{rate} {fd}");
        }
    }

    #[test]
    fn a_car_rolling_back_feels_the_loss_regularised_near_rest() {
        // Continuous through rest (the primary reversing), the full Coulomb loss from the
        // regularisation speed on, and the loss power `L share |w|` never negative.
        assert_eq!(rolling_back_loss_share(W_REG, 0.0), 0.0);
        assert_eq!(rolling_back_loss_share(W_REG, -W_REG), 1.0);
        assert_eq!(rolling_back_loss_share(W_REG, 3.0 * W_REG), 1.0);
        let half = rolling_back_loss_share(W_REG, 0.5 * W_REG);
        assert!((half - 0.5).abs() < 1e-12);
        for w in [-2.0, -1e-3, 0.0, 1e-3, 0.7] {
            let t_pri_loss = crate::variator::loss::torque_pri_nm(
                0.4,
                0.0,
                14.0 * rolling_back_loss_share(W_REG, w),
                w,
            );
            assert!(t_pri_loss * w >= 0.0, "{w}");
            assert!((t_pri_loss - 14.0 * (w / W_REG).clamp(-1.0, 1.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn a_standing_variator_holds_within_its_friction_band() {
        let (t_loss, r_g) = (11.6, 0.38);
        let (lo, hi) = ((62.4 - t_loss) / r_g, (62.4 + t_loss) / r_g);
        // On the flat: the loss against the turbine's push (Eq. 9 as for a forward start),
        // nothing passed while the push is within the friction, and the mirror image.
        assert_eq!(held_torque_sec_nm(62.4, t_loss, r_g, 0.0), lo);
        assert_eq!(held_torque_sec_nm(5.0, t_loss, r_g, 0.0), 0.0);
        assert_eq!(held_torque_sec_nm(-62.4, t_loss, r_g, 0.0), -lo);
        // On a grade: what holds the car, up to the band's upper end (the torque a car
        // rolling back gets, where the loss opposes the primary turning backwards).
        assert_eq!(held_torque_sec_nm(62.4, t_loss, r_g, 165.0), 165.0);
        assert_eq!(held_torque_sec_nm(62.4, t_loss, r_g, 400.0), hi);
        let rolling_back = crate::variator::loss::torque_pri_nm(r_g, hi, t_loss, -1.0);
        assert!((rolling_back - 62.4).abs() < 1e-12);
    }
}
