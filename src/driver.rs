//! The driver model that follows a speed trace (MODEL.md §12): wheel force from the
//! trace's acceleration and road load (feedforward) plus PI on the speed error with a
//! clamped, back-calculated integral; a positive force is an output-torque demand, a
//! negative one the friction brake. At a standstill of the trace the brake holds the car once
//! it is at rest (MODEL.md: "`v_ref = 0` and `v` ≈ 0 → brake held"); a car still rolling when
//! the trace has stopped (it lags the trace by a few km/h at most) is braked to rest at
//! `stop_decel_m_s2`, not with the full brake: the hold's full application at walking speed
//! decelerated it at 12–13 m/s² at every stop of the cycles, which was every cycle's peak
//! deceleration. That deceleration is the car's, whatever else acts on it: the brake takes
//! what the driveline (a torque converter's creep), the grade and the road load leave, as a
//! driver presses the pedal until the car stops. A fixed application of `m_eff a_stop` (the
//! rule before) stopped a car on the flat, but on a 6 % descent a TC-CVT's creep (1.6 kN at
//! the wheels) and the grade (0.9 kN) outweighed it and the car rolled on at 2.3 km/h
//! through every stop of UDDS (260 s off the trace).

use crate::error::{Fields, Range, ValidationError};
use crate::params::DriverParams;
use crate::vehicle::Vehicle;

/// The validated driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Driver {
    pub kp_n_s_per_m: f64,
    pub ki_n_per_m: f64,
    pub integral_max_n: f64,
    pub tracking_time_constant_s: f64,
    pub stop_decel_m_s2: f64,
    /// Where the summary counts the car off its trace (`|v - v_ref|` above it).
    pub trace_off_speed_m_s: f64,
}

/// What the driver does at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverOutput {
    pub torque_out_demand_nm: f64,
    /// Brake application in `[0, 1]` (bringing a rolling car to rest: the application
    /// for the deceleration alone, with nothing else acting).
    pub brake: f64,
    /// Bringing a car still rolling at a trace standstill to rest: the deceleration the
    /// brake holds whatever else acts on the car (the vehicle stage sets its application).
    pub stop_decel_m_s2: Option<f64>,
    /// The speed-error integral's rate.
    pub integral: IntegralRate,
}

/// The rate of the driver's speed-error integral and the speed error in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegralRate {
    /// With the clamp's back-calculation (m/s).
    pub rate_m_s: f64,
    /// The speed error `v_ref - v` the rate integrates (0 at a trace standstill, where the
    /// integral only decays).
    pub error_m_s: f64,
}

impl IntegralRate {
    /// The rate when the driveline's drive is `saturated` (it cannot give the demand: the
    /// GN-CVT's power cap or clutch protection cut it, the TC-CVT's engine is at full
    /// load): a speed error that asks for more drive is not integrated (conditional
    /// integration), the clamp's back-calculation stays. Integrated, it wound the integral
    /// up to its clamp wherever a car lacked the power, and the car ran ahead of the trace
    /// once it caught up, while the integral unwound at `K_i e` (a 2200 kg TC-CVT on US06:
    /// 22.6 of its 56.4 s off the trace ahead of it).
    pub fn under(self, saturated: bool) -> f64 {
        if saturated && self.error_m_s > 0.0 {
            self.rate_m_s - self.error_m_s
        } else {
            self.rate_m_s
        }
    }
}

impl Driver {
    pub const TRACKING_TIME_CONSTANT_S: Range = Range::new(0.01, 100.0);
    /// Admissible decelerations for braking to rest at a trace standstill (m/s²).
    pub const STOP_DECEL_M_S2: Range = Range::new(0.1, 10.0);
    /// From a walking pace's tenth to 100 km/h off the trace.
    pub const TRACE_OFF_SPEED_M_S: Range = Range::new(0.01, 100.0 / 3.6);

    /// The driver's command for target speed and slope `(v_ref, a_ref)` at vehicle speed
    /// `v` with the speed-error integral `e_int` (m); `at_rest`: the car stands still (held
    /// by its brake), not merely passing through zero speed.
    pub fn command(
        &self,
        vehicle: &Vehicle,
        (v_ref, a_ref): (f64, f64),
        v_m_s: f64,
        e_int_m: f64,
        at_rest: bool,
    ) -> DriverOutput {
        let raw_i = self.ki_n_per_m * e_int_m;
        let i_term = raw_i.clamp(-self.integral_max_n, self.integral_max_n);
        let error_m_s = v_ref - v_m_s;
        let integral = IntegralRate {
            rate_m_s: error_m_s
                + (i_term - raw_i) / (self.ki_n_per_m.max(1e-9) * self.tracking_time_constant_s),
            error_m_s,
        };
        let m_eff = vehicle.mass_kg + vehicle.wheel_inertia_kg_m2 / vehicle.wheel_radius_m.powi(2);
        if v_ref <= 0.0 && a_ref <= 0.0 {
            // The trace stands still: the brake holds the car at rest and brings a car still
            // rolling to rest at the stop deceleration (the brake opposes the motion either
            // way); the integral decays, it has nothing to track.
            let (brake, stop_decel_m_s2) = if at_rest {
                (1.0, None)
            } else {
                (
                    vehicle.brake_for_force(m_eff * self.stop_decel_m_s2),
                    Some(self.stop_decel_m_s2),
                )
            };
            return DriverOutput {
                torque_out_demand_nm: 0.0,
                brake,
                stop_decel_m_s2,
                integral: IntegralRate {
                    rate_m_s: -e_int_m / self.tracking_time_constant_s,
                    error_m_s: 0.0,
                },
            };
        }
        let force_n = m_eff * a_ref
            + vehicle.road_force_n(v_ref)
            + self.kp_n_s_per_m * (v_ref - v_m_s)
            + i_term;
        let to_out = vehicle.wheel_radius_m / vehicle.final_drive_ratio;
        if force_n >= 0.0 {
            DriverOutput {
                torque_out_demand_nm: force_n * to_out,
                brake: 0.0,
                stop_decel_m_s2: None,
                integral,
            }
        } else {
            DriverOutput {
                torque_out_demand_nm: 0.0,
                brake: vehicle.brake_for_force(-force_n),
                stop_decel_m_s2: None,
                integral,
            }
        }
    }
}

impl TryFrom<&DriverParams> for Driver {
    type Error = ValidationError;

    fn try_from(d: &DriverParams) -> Result<Self, ValidationError> {
        Ok(Self {
            kp_n_s_per_m: Fields::non_negative("kp_n_s_per_m", d.kp_n_s_per_m)?,
            ki_n_per_m: Fields::non_negative("ki_n_per_m", d.ki_n_per_m)?,
            integral_max_n: Fields::non_negative("integral_max_n", d.integral_max_n)?,
            tracking_time_constant_s: Self::TRACKING_TIME_CONSTANT_S
                .check("tracking_time_constant_s", d.tracking_time_constant_s)?,
            stop_decel_m_s2: Self::STOP_DECEL_M_S2.check("stop_decel_m_s2", d.stop_decel_m_s2)?,
            trace_off_speed_m_s: Self::TRACE_OFF_SPEED_M_S
                .check("trace_off_speed_m_s", d.trace_off_speed_m_s)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{DriverParams, VehicleParams};

    #[test]
    fn the_driver_drives_brakes_and_holds() {
        let v = Vehicle::try_from(&VehicleParams::default()).unwrap();
        let d = Driver::try_from(&DriverParams::default()).unwrap();
        // On target at 20 m/s, no acceleration: just the road load as demand.
        let out = d.command(&v, (20.0, 0.0), 20.0, 0.0, false);
        let road = v.road_force_n(20.0);
        assert!((out.torque_out_demand_nm - road * 0.3 / 4.0).abs() < 1e-9);
        assert_eq!(out.brake, 0.0);
        // Decelerating hard: the brake, no demand.
        let out = d.command(&v, (20.0, -3.0), 20.0, 0.0, false);
        assert_eq!(out.torque_out_demand_nm, 0.0);
        assert!(out.brake > 0.0 && out.brake < 1.0);
        // The trace stands still: held at rest ...
        let out = d.command(&v, (0.0, 0.0), 0.0, 0.0, true);
        assert_eq!((out.torque_out_demand_nm, out.brake), (0.0, 1.0));
        // ... and a car still rolling is braked to rest at the stop deceleration, whichever
        // way it rolls: the brake force is the effective mass times it.
        let m_eff = 1500.0 + 2.0 / 0.09;
        for v_m_s in [0.7, 0.0, -0.3] {
            let out = d.command(&v, (0.0, 0.0), v_m_s, 0.0, false);
            assert_eq!(out.torque_out_demand_nm, 0.0);
            let force_n = out.brake * v.brake_torque_capacity_wheel_nm / 0.3;
            assert!((force_n - m_eff * 1.5).abs() < 1e-9, "{v_m_s}: {force_n}");
        }
        // The integral's term is clamped and its state pulled back.
        let out = d.command(&v, (20.0, 0.0), 20.0, 100.0, false);
        assert!(out.integral.rate_m_s < 0.0);
        assert!((out.torque_out_demand_nm - (road + 3000.0) * 0.3 / 4.0).abs() < 1e-9);
    }

    #[test]
    fn a_saturated_drive_stops_the_integral_only_where_it_asks_for_more() {
        let v = Vehicle::try_from(&VehicleParams::default()).unwrap();
        let d = Driver::try_from(&DriverParams::default()).unwrap();
        // Behind the trace by 1 m/s: the rate is the error, unless the drive is saturated.
        let out = d.command(&v, (20.0, 0.0), 19.0, 0.0, false);
        assert_eq!(out.integral.error_m_s, 1.0);
        assert_eq!(out.integral.under(false), 1.0);
        assert_eq!(out.integral.under(true), 0.0);
        // Ahead of it, saturated or not, the error unwinds the integral.
        let out = d.command(&v, (20.0, 0.0), 21.0, 0.0, false);
        assert_eq!(out.integral.under(true), -1.0);
        // Past the clamp the back-calculation still pulls the integral back.
        let out = d.command(&v, (20.0, 0.0), 19.0, 100.0, false);
        let back = out.integral.rate_m_s - 1.0;
        assert!(back < 0.0);
        assert_eq!(out.integral.under(true), back);
        // A trace standstill: the integral decays either way.
        let out = d.command(&v, (0.0, 0.0), 0.0, 2.0, true);
        assert_eq!(out.integral.under(true), out.integral.under(false));
    }
}
