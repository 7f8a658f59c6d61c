//! The engine (MODEL.md §5): full-load and drag (motoring) curves, first-order torque
//! response, and an independent PI speed controller with anti-windup.
//!
//! The engine is speed-controlled because at stall the transmission barely loads it: an
//! open throttle would run it into the limiter.

use crate::error::{Fields, Range, ValidationError};
use crate::params::EngineParams;
use crate::table::Table1;

/// Engine torque limits and response.
#[derive(Debug, Clone)]
pub struct Engine {
    pub inertia_kg_m2: f64,
    /// Full-load torque over speed; the last point is the fuel cut.
    pub full_load: Table1,
    /// Friction `T_fric = c0 + c1 |w| + c2 w²` (N m, N m s/rad, N m s²/rad²).
    pub friction_nm: [f64; 3],
    pub torque_time_constant_s: f64,
    /// Lowest speed setpoint (and the default one).
    pub idle_speed_rad_s: f64,
    /// Highest speed setpoint.
    pub speed_max_rad_s: f64,
}

impl Engine {
    /// Admissible torque time constant.
    pub const TORQUE_TIME_CONSTANT_S: Range = Range::new(1e-3, 10.0);
    /// Admissible full-load torques: not below zero (the fuel cut), and at most the bound
    /// of every sign-checked parameter, so the engine's products stay finite.
    pub const FULL_LOAD_TORQUE_NM: Range = Range::new(0.0, Fields::MAGNITUDE_MAX);
    /// Below this fraction of idle speed the engine counts as stalled and a run fails.
    pub const STALL_FRACTION_OF_IDLE: f64 = 0.25;

    /// Speed below which the engine has stalled.
    pub fn stall_speed_rad_s(&self) -> f64 {
        Self::STALL_FRACTION_OF_IDLE * self.idle_speed_rad_s
    }
}

impl TryFrom<&EngineParams> for Engine {
    type Error = ValidationError;

    fn try_from(e: &EngineParams) -> Result<Self, ValidationError> {
        let (speeds, torques) = (e.full_load_speed_rad_s.len(), e.full_load_torque_nm.len());
        if speeds != torques {
            // Two arrays, either of which the request may have left at its default.
            return Err(ValidationError::new(
                "full_load_torque_nm",
                format!(
                    "has {torques} values and full_load_speed_rad_s has {speeds} points: \
                     the curve needs one torque per speed"
                ),
            )
            .or_at(
                "full_load_speed_rad_s",
                format!(
                    "has {speeds} points and full_load_torque_nm has {torques} values: \
                     the curve needs one torque per speed"
                ),
            ));
        }
        let full_load = Table1::named(
            "full_load_speed_rad_s",
            e.full_load_speed_rad_s.clone(),
            e.full_load_torque_nm.clone(),
        )
        .map_err(|err| {
            let at = err.location("full_load_torque_nm");
            ValidationError::caused_within("", at, err)
        })?;
        for (i, &t) in e.full_load_torque_nm.iter().enumerate() {
            Self::FULL_LOAD_TORQUE_NM.check(&format!("full_load_torque_nm[{i}]"), t)?;
        }
        let idle_speed_rad_s = Fields::positive("idle_speed_rad_s", e.idle_speed_rad_s)?;
        Ok(Self {
            inertia_kg_m2: Fields::positive("inertia_kg_m2", e.inertia_kg_m2)?,
            full_load,
            friction_nm: [
                Fields::non_negative("friction_torque_nm", e.friction_torque_nm)?,
                Fields::non_negative("friction_torque_per_rad_s", e.friction_torque_per_rad_s)?,
                Fields::non_negative("friction_torque_per_rad2_s2", e.friction_torque_per_rad2_s2)?,
            ],
            torque_time_constant_s: Self::TORQUE_TIME_CONSTANT_S
                .check("torque_time_constant_s", e.torque_time_constant_s)?,
            idle_speed_rad_s,
            speed_max_rad_s: Fields::greater(
                "speed_max_rad_s",
                e.speed_max_rad_s,
                "idle_speed_rad_s",
                idle_speed_rad_s,
            )?,
        })
    }
}

impl Engine {
    /// Largest torque the engine makes at speed `w` (full load).
    #[inline]
    pub fn torque_max_nm(&self, omega_rad_s: f64) -> f64 {
        self.full_load.eval(omega_rad_s)
    }

    /// Friction torque `T_fric(w) = c0 + c1 |w| + c2 w²` (MODEL.md §5).
    #[inline]
    pub fn friction_nm(&self, omega_rad_s: f64) -> f64 {
        let [c0, c1, c2] = self.friction_nm;
        c0 + c1 * omega_rad_s.abs() + c2 * omega_rad_s * omega_rad_s
    }

    /// Drag (motoring) torque at closed throttle: `-T_fric(w)`.
    #[inline]
    pub fn torque_min_nm(&self, omega_rad_s: f64) -> f64 {
        -self.friction_nm(omega_rad_s)
    }

    /// The torque the engine delivers from its lagged torque state: within
    /// the full-load and drag curves at the present speed (MODEL.md §5: the torque is
    /// limited by them). The command is limited at each instant, but the state lags it while
    /// the speed moves on, and past the torque peak the full-load curve falls with speed: the
    /// state alone ran 5 % above the curve at full load (US06, TC-CVT: 170.6 N m at 631
    /// rad/s against 161.8; peak power 107.8 kW of the curve's 102.3).
    /// `limits` are [`Self::torque_limits_nm`] at the present speed, which the caller also
    /// limits the command with.
    #[inline]
    pub fn delivered_torque_nm(torque_state_nm: f64, (min_nm, max_nm): (f64, f64)) -> f64 {
        torque_state_nm.min(max_nm).max(min_nm)
    }

    /// The drag and full-load torques at `omega_rad_s`: what the command and the delivered
    /// torque are limited to.
    #[inline]
    pub fn torque_limits_nm(&self, omega_rad_s: f64) -> (f64, f64) {
        (
            self.torque_min_nm(omega_rad_s),
            self.torque_max_nm(omega_rad_s),
        )
    }

    /// First-order torque response `dT/dt = (T_cmd - T) / tau`.
    #[inline]
    pub fn torque_rate_nm_s(&self, torque_nm: f64, torque_cmd_nm: f64) -> f64 {
        (torque_cmd_nm - torque_nm) / self.torque_time_constant_s
    }
}

/// PI speed controller with back-calculation (tracking) anti-windup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedController {
    pub kp_nm_s_per_rad: f64,
    pub ki_nm_per_rad: f64,
    /// Tracking time constant of the anti-windup.
    pub tracking_time_constant_s: f64,
}

impl SpeedController {
    /// Admissible anti-windup tracking time constant.
    pub const TRACKING_TIME_CONSTANT_S: Range = Range::new(1e-3, 100.0);
    /// How far past a limit (N m) the raw command goes before the error is no longer
    /// integrated (see [`Self::control_with_feedforward`]).
    pub const INTEGRATION_BAND_NM: f64 = 5.0;
}

impl TryFrom<&EngineParams> for SpeedController {
    type Error = ValidationError;

    fn try_from(e: &EngineParams) -> Result<Self, ValidationError> {
        Ok(Self {
            kp_nm_s_per_rad: Fields::positive("speed_kp_nm_s_per_rad", e.speed_kp_nm_s_per_rad)?,
            ki_nm_per_rad: Fields::non_negative("speed_ki_nm_per_rad", e.speed_ki_nm_per_rad)?,
            tracking_time_constant_s: Self::TRACKING_TIME_CONSTANT_S.check(
                "speed_tracking_time_constant_s",
                e.speed_tracking_time_constant_s,
            )?,
        })
    }
}

/// Controller output: the limited torque command and the integrator's rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedControlOutput {
    pub torque_cmd_nm: f64,
    pub integrator_rate_nm_s: f64,
}

impl SpeedController {
    /// Torque command for a speed error, limited to `[t_min, t_max]`, with two anti-windup
    /// terms that keep the right-hand side continuous:
    ///
    /// - *Conditional integration, faded.* The error is integrated in full while the command
    ///   is within its limits, and not at all once the raw command is [`Self::INTEGRATION_BAND_NM`]
    ///   past the limit the error pushes it to, linearly in between. A hard on/off switch
    ///   makes the integrator slide along the saturation surface and forces an adaptive
    ///   integrator into microsteps; the band makes it a smooth equilibrium instead.
    /// - *The integral's own share held in the range.* `feedforward + integrator` is pulled
    ///   back into `[t_min, t_max]` at the rate `excess / T_t` (`tracking_time_constant_s`),
    ///   for limits that move under a wound integrator.
    ///
    /// Åström's back-calculation, used before, pulled the integrator until `kp e + I` sat on
    /// the limit: under a lasting saturation with a large error (the GN-CVT braked to a stop
    /// in Low, its engine held at idle by the coordinated window while the shift-rate floor
    /// asked for 154 rad/s) the integrator took up the whole proportional part, −111 N m, and
    /// when the car came to rest and the setpoint fell to idle, the command fell to the
    /// engine's drag: the idling engine sagged from 800 to 605 rpm (WLTC at 567 s).
    #[inline]
    pub fn control(
        &self,
        error_rad_s: f64,
        integrator_nm: f64,
        t_min_nm: f64,
        t_max_nm: f64,
    ) -> SpeedControlOutput {
        self.control_with_feedforward(error_rad_s, integrator_nm, 0.0, t_min_nm, t_max_nm)
    }

    /// [`Self::control`] with a torque feedforward (the load the engine is about to see)
    /// added before the limits; the PI part corrects what it misses.
    #[inline]
    pub fn control_with_feedforward(
        &self,
        error_rad_s: f64,
        integrator_nm: f64,
        feedforward_nm: f64,
        t_min_nm: f64,
        t_max_nm: f64,
    ) -> SpeedControlOutput {
        let raw = feedforward_nm + self.kp_nm_s_per_rad * error_rad_s + integrator_nm;
        // A stage far off the solution (a trial step much too long) can carry NaN speeds and
        // so NaN limits: pass the NaN on to the integrator's error test, where `clamp`
        // would panic.
        let Some(torque_cmd_nm) = (t_min_nm <= t_max_nm).then(|| raw.clamp(t_min_nm, t_max_nm))
        else {
            return SpeedControlOutput {
                torque_cmd_nm: f64::NAN,
                integrator_rate_nm_s: f64::NAN,
            };
        };
        // How far past the limit the error pushes towards (negative: inside the range).
        let past_nm = if error_rad_s > 0.0 {
            raw - t_max_nm
        } else {
            t_min_nm - raw
        };
        let weight = (1.0 - past_nm / Self::INTEGRATION_BAND_NM).clamp(0.0, 1.0);
        let share_nm = feedforward_nm + integrator_nm;
        let integrator_rate_nm_s = weight * self.ki_nm_per_rad * error_rad_s
            + (share_nm.clamp(t_min_nm, t_max_nm) - share_nm) / self.tracking_time_constant_s;
        SpeedControlOutput {
            torque_cmd_nm,
            integrator_rate_nm_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn engine() -> Engine {
        Engine {
            inertia_kg_m2: 0.2,
            full_load: Table1::new(vec![83.8, 157.1], vec![140.0, 165.0]).unwrap(),
            friction_nm: [16.0, 0.02, 3e-5],
            torque_time_constant_s: 0.05,
            idle_speed_rad_s: 83.8,
            speed_max_rad_s: 680.0,
        }
    }

    #[test]
    fn nan_limits_give_nan_not_a_panic() {
        let c = SpeedController {
            kp_nm_s_per_rad: 1.0,
            ki_nm_per_rad: 1.0,
            tracking_time_constant_s: 0.1,
        };
        assert!(
            c.control(1.0, 0.0, f64::NAN, f64::NAN)
                .torque_cmd_nm
                .is_nan()
        );
        assert_eq!(c.control(1.0, 0.0, -5.0, 5.0).torque_cmd_nm, 1.0);
    }

    #[test]
    fn limits() {
        let e = engine();
        assert!((e.torque_min_nm(100.0) + (16.0 + 2.0 + 0.3)).abs() < 1e-12);
        // MODEL.md §5: about 18 N m at idle, 30 at 4000 rpm, 40 at 6000 rpm.
        let rpm = crate::params::RAD_S_PER_RPM;
        assert!((e.friction_nm(800.0 * rpm) - 18.0).abs() < 0.2);
        assert!((e.friction_nm(4000.0 * rpm) - 30.0).abs() < 0.5);
        assert!((e.friction_nm(6000.0 * rpm) - 40.0).abs() < 0.5);
        assert_eq!(e.torque_max_nm(83.8), 140.0);
        assert_eq!(e.torque_rate_nm_s(10.0, 20.0), 200.0);
    }

    #[test]
    fn anti_windup_stops_integrating_past_the_limit() {
        let c = SpeedController {
            kp_nm_s_per_rad: 2.0,
            ki_nm_per_rad: 4.0,
            tracking_time_constant_s: 0.1,
        };
        let band = SpeedController::INTEGRATION_BAND_NM;
        // In range: plain PI.
        let out = c.control(5.0, 20.0, -10.0, 150.0);
        assert_eq!(out.torque_cmd_nm, 30.0);
        assert_eq!(out.integrator_rate_nm_s, 20.0);
        // Saturated high by the proportional part alone (a large error): the integrator
        // neither winds up nor takes up the proportional part; it stays where it was.
        let out = c.control(100.0, 0.0, -10.0, 150.0);
        assert_eq!(out.torque_cmd_nm, 150.0);
        assert_eq!(out.integrator_rate_nm_s, 0.0);
        // Within the band past the limit the integration fades linearly.
        let e = 10.0;
        let half = c.control(e, 150.0 - 2.0 * e + band / 2.0, -10.0, 150.0);
        assert_eq!(half.torque_cmd_nm, 150.0);
        assert!((half.integrator_rate_nm_s - 0.5 * 4.0 * e).abs() < 1e-9);
        // An error back towards the range is integrated in full, saturated or not.
        let out = c.control(-10.0, 200.0, -10.0, 150.0);
        assert_eq!(out.torque_cmd_nm, 150.0);
        assert!((out.integrator_rate_nm_s - (-40.0 + (150.0 - 200.0) / 0.1)).abs() < 1e-9);
        // Saturated low, symmetrically.
        let out = c.control(-100.0, 0.0, -10.0, 150.0);
        assert_eq!(out.torque_cmd_nm, -10.0);
        assert_eq!(out.integrator_rate_nm_s, 0.0);
        // Continuous through a zero error on either side of a limit.
        for i in [-50.0, 0.0, 149.0, 160.0] {
            let (lo, hi) = (
                c.control(-1e-9, i, -10.0, 150.0),
                c.control(1e-9, i, -10.0, 150.0),
            );
            assert!(
                (lo.integrator_rate_nm_s - hi.integrator_rate_nm_s).abs() < 1e-6,
                "{i}"
            );
        }
    }

    #[test]
    fn the_integral_share_is_pulled_back_into_the_limits() {
        let c = SpeedController {
            kp_nm_s_per_rad: 2.0,
            ki_nm_per_rad: 4.0,
            tracking_time_constant_s: 0.1,
        };
        // The limits fell under a wound integrator (feedforward 40 + integrator 130 against
        // a top of 150): pulled back at excess / T_t, the error's integration stopped.
        let out = c.control_with_feedforward(5.0, 130.0, 40.0, -20.0, 150.0);
        assert_eq!(out.torque_cmd_nm, 150.0);
        assert!((out.integrator_rate_nm_s - (150.0 - 170.0) / 0.1).abs() < 1e-9);
    }

    #[test]
    fn a_setpoint_falling_to_the_speed_after_a_long_saturation_keeps_the_load() {
        // The GN-CVT braked to a stop in Low (WLTC at 567 s): the engine at idle held to a
        // 2 N m top by the coordinated window while the setpoint asked for 70 rad/s more,
        // then the setpoint falls to the speed itself at rest. The back-calculation left the
        // integrator at -140 N m (the proportional part), and the command fell to the drag.
        let c = SpeedController {
            kp_nm_s_per_rad: 2.0,
            ki_nm_per_rad: 4.0,
            tracking_time_constant_s: 0.1,
        };
        let (ff, t_min, t_max) = (1.86, -17.9, 2.0);
        let mut i = 0.0;
        for _ in 0..100_000 {
            i += 1e-4
                * c.control_with_feedforward(70.0, i, ff, t_min, t_max)
                    .integrator_rate_nm_s;
        }
        assert!(i.abs() < 1e-9, "{i}");
        let at_rest = c.control_with_feedforward(0.0, i, ff, t_min, 140.0);
        assert!((at_rest.torque_cmd_nm - ff).abs() < 1e-9);
    }

    #[test]
    fn the_load_feedforward_adds_before_the_limits() {
        let c = SpeedController {
            kp_nm_s_per_rad: 2.0,
            ki_nm_per_rad: 4.0,
            tracking_time_constant_s: 0.1,
        };
        let plain = c.control(3.0, 10.0, -20.0, 150.0);
        let ff = c.control_with_feedforward(3.0, 10.0, 40.0, -20.0, 150.0);
        assert_eq!(ff.torque_cmd_nm, plain.torque_cmd_nm + 40.0);
        assert_eq!(ff.integrator_rate_nm_s, plain.integrator_rate_nm_s);
        // Past a limit by the feedforward itself: the integrator is pulled back.
        let sat = c.control_with_feedforward(3.0, 10.0, 200.0, -20.0, 150.0);
        assert_eq!(sat.torque_cmd_nm, 150.0);
        assert!(sat.integrator_rate_nm_s < 0.0);
    }
}
