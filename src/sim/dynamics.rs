//! The driveline's right-hand side (MODEL.md §3–6): two inertias linked by the GN-CVT,
//! with the controller, hydraulics and engine in the loop, as a hybrid system.
//!
//! Continuous state (SI): engine speed, output speed, geometric ratio, the two pulley
//! pressures, engine torque, the engine PI integrator, and five energy quadratures for the
//! energy balance of MODEL.md §10. Discrete mode: whether the vehicle is held at standstill
//! (brake and rolling-resistance stiction) or moving in a direction, and whether the ratio
//! rests on a limit. Mode changes are events found by the integrator, so `w_out` is exactly
//! 0 while held and the ratio exactly at its stop while resting there.

use crate::control;
use crate::model::Model;
use crate::scenario::Setpoints;
use crate::variator::hydraulics::pressure_rate_pa_s;
use crate::variator::loss::torque_pri_nm;
use crate::variator::traction::{slip, torque_sec_nm};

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
pub const N_STATES: usize = 12;

/// Pressures are integrated in bar so that all states share one absolute tolerance scale.
pub const PA_PER_STATE: f64 = 1e5;
/// Energies are integrated in kJ for the same reason.
pub const J_PER_STATE: f64 = 1e3;

pub type State = [f64; N_STATES];

/// How the output shaft moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Held at exactly zero speed by the brake and rolling-resistance stiction.
    Held,
    /// Moving (or just leaving standstill) in direction `+1` forward / `-1` reverse; the
    /// friction torques act against this direction.
    Moving(i8),
}

/// Whether the ratio rests on a mechanical stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RatioStop {
    Free,
    AtMin,
    AtMax,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode {
    pub motion: Motion,
    pub ratio: RatioStop,
}

/// Everything at one instant: the required signals, the state derivative and the event
/// functions. One function computes it, so the integrator, the output samples and the
/// invariant checks can never disagree.
#[derive(Debug, Clone, Copy, Default)]
pub struct Point {
    pub engine_speed_rad_s: f64,
    pub engine_speed_setpoint_rad_s: f64,
    pub output_speed_rad_s: f64,
    pub secondary_speed_rad_s: f64,
    pub vehicle_speed_m_s: f64,
    pub vehicle_accel_m_s2: f64,
    pub ratio_geometric: f64,
    pub ratio_speed: f64,
    pub slip: f64,
    pub slip_measured: f64,
    pub slip_setpoint: f64,
    pub mu_eff: f64,
    pub torque_engine_nm: f64,
    pub torque_in_nm: f64,
    pub torque_primary_nm: f64,
    pub torque_secondary_nm: f64,
    pub torque_out_nm: f64,
    pub torque_out_demand_nm: f64,
    pub torque_loss_nm: f64,
    pub torque_brake_nm: f64,
    pub torque_road_nm: f64,
    pub force_primary_n: f64,
    pub force_secondary_n: f64,
    pub force_clamp_ref_n: f64,
    pub pressure_primary_pa: f64,
    pub pressure_secondary_pa: f64,
    pub brake: f64,
    pub power_engine_w: f64,
    pub power_primary_w: f64,
    pub power_secondary_w: f64,
    pub power_chain_w: f64,
    pub power_out_w: f64,
    pub power_loss_slip_w: f64,
    pub power_loss_torque_w: f64,
    pub power_road_w: f64,
    pub power_brake_w: f64,
    /// Held: `|T_out - T_grade| - (T_roll + T_brake,cap)`, leaves standstill at > 0.
    pub event_unhold: f64,
    /// Unconstrained shift rate (positive towards OD).
    pub ratio_rate_free_per_s: f64,
    /// The slip controller's shift thrust before the stop drops it (positive towards OD).
    pub shift_thrust_n: f64,
    pub derivative: State,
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

impl Model {
    /// Evaluate the model at time `t`, state `x`, setpoints `sp` and `mode`, with slip
    /// sensor noise `noise` (already sampled for `t`).
    #[inline(always)]
    pub fn point(&self, x: &State, sp: &Setpoints, mode: Mode, noise: f64) -> Point {
        let gear = &self.gear;
        let w_in = x[W_IN];
        let w_out = if mode.motion == Motion::Held {
            0.0
        } else {
            x[W_OUT]
        };
        let r_g = x[R_G];
        let (p_pri, p_sec) = (x[P_PRI] * PA_PER_STATE, x[P_SEC] * PA_PER_STATE);

        // Kinematics (Eq. 1) and slip (Eq. 11).
        let r_w = gear.ratio_speed(w_in, w_out);
        let w_sec = r_w * w_in;
        let s = slip(r_w, r_g);

        // Clamping forces and traction (Eq. 13), torque loss and split (Eq. 9, §3).
        let f_pri = self.cylinder_pri.force_n(p_pri, w_in);
        let f_sec = self.cylinder_sec.force_n(p_sec, w_sec);
        let radius_sec = self.radius.radius_sec_m(r_g);
        let (mu, mu_max) = self.traction.mu_eff_and_max(r_g, s);
        let kappa = self.shift.kappa(r_g);
        let t_sec = torque_sec_nm(
            clamping_effective_n(f_pri, f_sec, kappa),
            mu,
            radius_sec,
            self.cos_beta,
        );
        let t_loss = self.loss.torque_loss_nm(r_g, f_sec);
        let t_pri = torque_pri_nm(r_g, t_sec, t_loss, w_in);
        let t_chain = gear.torque_chain(t_sec);
        let t_in = gear.torque_in(t_pri, t_sec);
        let t_out = gear.torque_out(t_sec);

        // Controller (Fig. 7): feedforward, slip P-control, interchanger, pressures.
        let k = &self.params.controller;
        let s_meas = s + self.params.sensor.slip_offset + noise;
        let f_clamp = control::clamp_force_feedforward_n(
            sp.torque_out_demand_nm,
            gear.planetary_ratio,
            self.cos_beta,
            mu_max,
            radius_sec,
            k.clamp_force_min_n,
            k.clamp_force_max_n,
        );
        let s_target = control::slip_sign(sp.torque_out_demand_nm, s_meas) * sp.slip_setpoint;
        let thrust_wanted = control::shift_thrust_n(s_target, s_meas, k.slip_gain_n);
        let thrust = thrust_wanted;
        // On a ratio stop the controller drops the thrust that pushes into the stop: it
        // cannot shift further, and holding it would only over-clamp one pulley.
        let thrust = match mode.ratio {
            RatioStop::Free => thrust,
            RatioStop::AtMin => thrust.max(0.0),
            RatioStop::AtMax => thrust.min(0.0),
        };
        let (f_pri_ref, f_sec_ref) = control::interchange_forces_n(f_clamp, kappa, thrust);
        let (p_lo, p_hi) = (self.pressure_min_pa, self.pressure_max_pa);
        let p_pri_ref = self
            .cylinder_pri
            .pressure_for_pa(f_pri_ref, w_in)
            .clamp(p_lo, p_hi);
        let p_sec_ref = self
            .cylinder_sec
            .pressure_for_pa(f_sec_ref, w_sec)
            .clamp(p_lo, p_hi);

        // Shift dynamics with the ratio stops.
        let rate_free = self.shift.rate_with_kappa_per_s(kappa, w_in, f_pri, f_sec);
        // On a stop the ratio rests until the forces move it away (an event).
        let rate = if mode.ratio == RatioStop::Free {
            rate_free
        } else {
            0.0
        };

        // Engine with its speed controller.
        let e = &self.engine;
        let t_eng = x[T_ENG];
        let ctl = self.speed_controller.control(
            sp.engine_speed_setpoint_rad_s - w_in,
            x[I_ENG],
            e.torque_min_nm(w_in),
            e.torque_max_nm(w_in),
        );
        let dw_in = (t_eng - t_in) / e.inertia_kg_m2;

        // Vehicle, road load and brake stiction.
        let veh = &self.vehicle;
        let brake_cap = veh.brake_capacity_out_nm(sp.brake);
        let (t_roll, t_grade) = (self.road.rolling_nm, self.road.grade_nm);
        let (t_road, t_brake, dw_out) = match mode.motion {
            Motion::Held => {
                let hold = t_out - t_grade;
                let roll_part = hold.clamp(-t_roll, t_roll);
                (t_grade + roll_part, hold - roll_part, 0.0)
            }
            Motion::Moving(dir) => {
                let dir = dir as f64;
                let t_road = self.road.torque_moving_nm(dir, w_out);
                let t_brake = dir * brake_cap;
                (
                    t_road,
                    t_brake,
                    (t_out - t_road - t_brake) / self.inertia_out_kg_m2,
                )
            }
        };
        let event_unhold = (t_out - t_grade).abs() - (t_roll + brake_cap);

        // Powers; the loss powers are non-negative by construction (MODEL.md §3, §10).
        let p_eng = t_eng * w_in;
        let p_slip = t_sec * r_g * s * w_in;
        let p_tloss = t_loss * w_in.abs();
        let p_road = t_road * w_out;
        let p_brake = t_brake * w_out;

        let mut d = [0.0; N_STATES];
        d[W_IN] = dw_in;
        d[W_OUT] = dw_out;
        d[R_G] = rate;
        d[P_PRI] =
            pressure_rate_pa_s(p_pri, p_pri_ref, self.hydraulic_time_constant_s) / PA_PER_STATE;
        d[P_SEC] =
            pressure_rate_pa_s(p_sec, p_sec_ref, self.hydraulic_time_constant_s) / PA_PER_STATE;
        d[T_ENG] = e.torque_rate_nm_s(t_eng, ctl.torque_cmd_nm);
        d[I_ENG] = ctl.integrator_rate_nm_s;
        d[E_ENG] = p_eng / J_PER_STATE;
        d[E_SLIP] = p_slip / J_PER_STATE;
        d[E_TLOSS] = p_tloss / J_PER_STATE;
        d[E_ROAD] = p_road / J_PER_STATE;
        d[E_BRAKE] = p_brake / J_PER_STATE;

        Point {
            engine_speed_rad_s: w_in,
            engine_speed_setpoint_rad_s: sp.engine_speed_setpoint_rad_s,
            output_speed_rad_s: w_out,
            secondary_speed_rad_s: w_sec,
            vehicle_speed_m_s: veh.speed_m_s(w_out),
            vehicle_accel_m_s2: veh.speed_m_s(dw_out),
            ratio_geometric: r_g,
            ratio_speed: r_w,
            slip: s,
            slip_measured: s_meas,
            slip_setpoint: sp.slip_setpoint,
            mu_eff: mu,
            torque_engine_nm: t_eng,
            torque_in_nm: t_in,
            torque_primary_nm: t_pri,
            torque_secondary_nm: t_sec,
            torque_out_nm: t_out,
            torque_out_demand_nm: sp.torque_out_demand_nm,
            torque_loss_nm: t_loss,
            torque_brake_nm: t_brake,
            torque_road_nm: t_road,
            force_primary_n: f_pri,
            force_secondary_n: f_sec,
            force_clamp_ref_n: f_clamp,
            pressure_primary_pa: p_pri,
            pressure_secondary_pa: p_sec,
            brake: sp.brake,
            power_engine_w: p_eng,
            power_primary_w: t_pri * w_in,
            power_secondary_w: t_sec * w_sec,
            power_chain_w: t_chain * w_in,
            power_out_w: t_out * w_out,
            power_loss_slip_w: p_slip,
            power_loss_torque_w: p_tloss,
            power_road_w: p_road,
            power_brake_w: p_brake,
            event_unhold,
            ratio_rate_free_per_s: rate_free,
            shift_thrust_n: thrust_wanted,
            derivative: d,
        }
    }

    /// Direction the net torque pushes a standing vehicle, from a point evaluated in the
    /// held mode.
    pub fn departure_direction(&self, held: &Point) -> i8 {
        if held.torque_out_nm - self.road.grade_nm >= 0.0 {
            1
        } else {
            -1
        }
    }

    /// What a standing vehicle does, from a point evaluated in the held mode: stays held
    /// while brake and rolling resistance can take the net torque, else departs.
    pub fn motion_from_standstill(&self, held: &Point) -> Motion {
        if held.event_unhold > 0.0 {
            Motion::Moving(self.departure_direction(held))
        } else {
            Motion::Held
        }
    }

    /// The state at rest in equilibrium with the setpoints at t = 0: engine at its
    /// setpoint, vehicle at standstill, slip at its (signed) target so the controller asks
    /// for no shift, pressures at their references and engine torque balancing the
    /// transmission, so a run starts without an artificial transient.
    pub fn initial_state(&self, sp: &Setpoints) -> (State, Mode) {
        let gear = &self.gear;
        let k = &self.params.controller;
        let w_in = sp.engine_speed_setpoint_rad_s;
        let r_w = gear.ratio_geared_neutral();
        let offset = self.params.sensor.slip_offset;
        let s_target = control::slip_sign(sp.torque_out_demand_nm, -offset) * sp.slip_setpoint;
        // s_meas = s + offset = s_target.
        let r_g = (r_w / (1.0 - (s_target - offset))).clamp(self.ratio_min, self.ratio_max);
        let radius_sec = self.radius.radius_sec_m(r_g);
        let f_clamp = control::clamp_force_feedforward_n(
            sp.torque_out_demand_nm,
            gear.planetary_ratio,
            self.cos_beta,
            self.traction.mu_max(r_g),
            radius_sec,
            k.clamp_force_min_n,
            k.clamp_force_max_n,
        );
        let (f_pri, f_sec) = control::interchange_forces_n(f_clamp, self.shift.kappa(r_g), 0.0);
        let w_sec = r_w * w_in;
        let (p_lo, p_hi) = (self.pressure_min_pa, self.pressure_max_pa);
        let mut x = [0.0; N_STATES];
        x[W_IN] = w_in;
        x[R_G] = r_g;
        x[P_PRI] = self
            .cylinder_pri
            .pressure_for_pa(f_pri, w_in)
            .clamp(p_lo, p_hi)
            / PA_PER_STATE;
        x[P_SEC] = self
            .cylinder_sec
            .pressure_for_pa(f_sec, w_sec)
            .clamp(p_lo, p_hi)
            / PA_PER_STATE;
        let ratio = if r_g <= self.ratio_min {
            RatioStop::AtMin
        } else if r_g >= self.ratio_max {
            RatioStop::AtMax
        } else {
            RatioStop::Free
        };
        let probe = self.point(
            &x,
            sp,
            Mode {
                motion: Motion::Held,
                ratio,
            },
            0.0,
        );
        let t_eng = probe.torque_in_nm.clamp(
            self.engine.torque_min_nm(w_in),
            self.engine.torque_max_nm(w_in),
        );
        x[T_ENG] = t_eng;
        x[I_ENG] = t_eng;
        let motion = self.motion_from_standstill(&probe);
        (x, Mode { motion, ratio })
    }
}
