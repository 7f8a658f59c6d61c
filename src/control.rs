//! The variator controller of the paper's Fig. 7 (MODEL.md §6): clamp-force feedforward
//! from the output-torque demand, a slip P-controller that acts by shifting, and the force
//! interchanger that puts the shift force on one pulley or the other.

use crate::error::{Fields, Range, ValidationError};
use crate::params::ControllerParams;

/// The slip controller's settings, validated: only [`SlipController::try_from`] makes one,
/// so its fields (read through `Deref`) are within their bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct SlipController(ControllerParams);

impl std::ops::Deref for SlipController {
    type Target = ControllerParams;

    fn deref(&self) -> &ControllerParams {
        &self.0
    }
}

impl SlipController {
    /// Admissible slip setpoints (here, in scenarios and in live changes).
    pub const SLIP_SETPOINT: Range = Range::new(1e-4, 0.2);
    /// Admissible shares of the ratio-rate feedforward (0 = none, 1 = the full rate).
    pub const RATIO_FEEDFORWARD: Range = Range::new(0.0, 1.0);
    /// Admissible shares of the largest shift rate for the engine's run-up or run-down.
    pub const ENGINE_RATE_SHIFT_SHARE: Range = Range::new(0.05, 1.0);
    /// Admissible engine speed bands of the ratio feedforward's engine part (rad/s; 0 = in
    /// full at any error).
    pub const RATIO_FEEDFORWARD_ENGINE_BAND_RAD_S: Range = Range::new(0.0, 100.0);
    /// Admissible slip margins past the target before the engine's load blends to the
    /// smaller one (unit slip).
    pub const ENGINE_TORQUE_SLIP_MARGIN: Range = Range::new(0.0, 0.1);
    /// Admissible widths of that blend (unit slip).
    pub const ENGINE_TORQUE_SLIP_BAND: Range = Range::new(1e-4, 0.1);

    /// Weight in `[0, 1]` of the smaller load in the coordinated engine control's torque
    /// window (see `ControllerParams::engine_torque_slip_margin`): 0 while the measured
    /// slip's magnitude is within the target's plus the margin, 1 past the band beyond it.
    #[inline]
    pub fn slip_excess_weight(&self, slip_measured: f64, slip_target: f64) -> f64 {
        ((slip_measured.abs() - slip_target.abs() - self.engine_torque_slip_margin)
            / self.engine_torque_slip_band)
            .clamp(0.0, 1.0)
    }

    /// Weight in `[0, 1]` of the ratio feedforward's engine-acceleration part at an engine
    /// speed error `speed_error_rad_s` (setpoint minus speed): `|e| / band`, at most 1
    /// (see `ControllerParams::ratio_feedforward_engine_band_rad_s`).
    #[inline]
    pub fn engine_feedforward_weight(&self, speed_error_rad_s: f64) -> f64 {
        let band = self.ratio_feedforward_engine_band_rad_s;
        if band == 0.0 {
            return 1.0;
        }
        (speed_error_rad_s.abs() / band).min(1.0)
    }

    /// Shift thrust that makes the geometric ratio follow a speed ratio changing at
    /// `ratio_speed_rate_per_s` with the slip held at `slip_target` (`s = 1 - r_w / r_G`,
    /// so `dr_G/dt = (dr_w/dt) / (1 - s*)`), through the shift model's
    /// `dr_G/dt = k_r |w_pri| dF`; `share` is the mode's feedforward share.
    #[inline]
    pub fn ratio_feedforward_thrust_n(
        share: f64,
        ratio_speed_rate_per_s: f64,
        slip_target: f64,
        shift_gain_per_n_rad: f64,
        omega_pri_rad_s: f64,
    ) -> f64 {
        if share == 0.0 {
            return 0.0;
        }
        // The engine never runs below its stall speed in a moving car; the floor only keeps
        // a far-off trial stage finite.
        share * ratio_speed_rate_per_s
            / ((1.0 - slip_target) * shift_gain_per_n_rad * omega_pri_rad_s.abs().max(1.0))
    }

    /// A clamping force within `[F_min, F_max]`: with [`clamp_force_for_torque_n`] the
    /// feedforward of MODEL.md §6.
    #[inline]
    pub fn clamp_force_within_n(&self, force_n: f64) -> f64 {
        force_n.clamp(self.clamp_force_min_n, self.clamp_force_max_n)
    }
}

impl SlipController {
    /// Fraction of the slip target over which the feedforward comes in (see
    /// [`Self::clamp_force_with_sign_n`]).
    pub const SIGN_BAND: f64 = 0.1;

    /// The feedforward clamp force `force_ff_n` once the measured slip has the target's
    /// sign (MODEL.md §6): while it still has the old sign (a demand that reversed, or a
    /// start from neutral) the clamp force stays at its minimum, so the controller drives
    /// the slip through zero without a wrong-sign torque pulse. The feedforward comes in
    /// linearly over the first [`Self::SIGN_BAND`] of the target: a switch at zero slip
    /// would make the right-hand side jump where the slip crosses zero, and the integrator
    /// chatter there (seen at the end of `paper_fig8`, where the engine brakes the car and
    /// the slip returns to zero).
    #[inline]
    pub fn clamp_force_with_sign_n(
        &self,
        force_ff_n: f64,
        slip_target: f64,
        slip_measured: f64,
    ) -> f64 {
        if slip_target == 0.0 {
            return self.clamp_force_min_n;
        }
        let phi = (slip_measured / (Self::SIGN_BAND * slip_target)).clamp(0.0, 1.0);
        self.clamp_force_min_n + phi * (force_ff_n - self.clamp_force_min_n)
    }
}

impl TryFrom<&ControllerParams> for SlipController {
    type Error = ValidationError;

    fn try_from(k: &ControllerParams) -> Result<Self, ValidationError> {
        Self::SLIP_SETPOINT.check("slip_setpoint", k.slip_setpoint)?;
        Self::SLIP_SETPOINT.check("slip_setpoint_high", k.slip_setpoint_high)?;
        Fields::non_negative("zero_demand_threshold_nm", k.zero_demand_threshold_nm)?;
        Fields::positive("slip_gain_n", k.slip_gain_n)?;
        Self::RATIO_FEEDFORWARD.check("ratio_feedforward_low", k.ratio_feedforward_low)?;
        Self::RATIO_FEEDFORWARD.check("ratio_feedforward_high", k.ratio_feedforward_high)?;
        Self::ENGINE_RATE_SHIFT_SHARE
            .check("engine_rate_shift_share", k.engine_rate_shift_share)?;
        Self::RATIO_FEEDFORWARD_ENGINE_BAND_RAD_S.check(
            "ratio_feedforward_engine_band_rad_s",
            k.ratio_feedforward_engine_band_rad_s,
        )?;
        Self::ENGINE_TORQUE_SLIP_MARGIN
            .check("engine_torque_slip_margin", k.engine_torque_slip_margin)?;
        Self::ENGINE_TORQUE_SLIP_BAND
            .check("engine_torque_slip_band", k.engine_torque_slip_band)?;
        Fields::positive("clamp_force_min_n", k.clamp_force_min_n)?;
        Fields::greater(
            "clamp_force_max_n",
            k.clamp_force_max_n,
            "clamp_force_min_n",
            k.clamp_force_min_n,
        )?;
        Ok(Self(k.clone()))
    }
}

/// The feedforward's clamping force before its limits (MODEL.md §6): the secondary force
/// that would just carry the demanded belt torque at the plateau friction,
/// `F = |T_sec,d| cos(beta) / (2 mu_max(r_G) R_sec)`; the limits are
/// [`SlipController::clamp_force_within_n`]. The driveline says which belt torque an output
/// demand needs (in Low mode `T_sec,d = -T_out,d / rho`).
#[inline]
pub fn clamp_force_for_torque_n(
    torque_sec_demand_nm: f64,
    cos_beta: f64,
    mu_max: f64,
    radius_sec_m: f64,
) -> f64 {
    torque_sec_demand_nm.abs() * cos_beta / (2.0 * mu_max * radius_sec_m)
}

/// Sign of the slip to hold. A forward demand (`T_out,d > 0`) needs the secondary to drive
/// the belt (`s < 0`); the paper's Fig. 7 takes the sign from the measured slip, which can
/// never carry the slip through zero when the demand reverses, so the demand decides
/// whenever there is one and the measured slip only at zero demand (forward at exactly zero).
#[inline]
pub fn slip_sign(torque_out_demand_nm: f64, slip_measured: f64) -> f64 {
    if torque_out_demand_nm != 0.0 {
        -torque_out_demand_nm.signum()
    } else if slip_measured > 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// Slip P-controller: the shift thrust `dF = F_pri - kappa F_sec` it asks for. Since
/// `ds/dr_G = r_w / r_G² > 0`, a positive error (slip below the signed target) calls for an
/// upshift, i.e. positive `dF`.
#[inline]
pub fn shift_thrust_n(slip_target: f64, slip_measured: f64, gain_n: f64) -> f64 {
    gain_n * (slip_target - slip_measured)
}

/// Force interchanger. The clamping requirement `F_clamp` is expressed as a secondary force
/// (that is what Eq. 13 and the feedforward use); on the primary it corresponds to
/// `kappa F_clamp`, the thrust that holds the ratio against it. The lower of the two pulleys
/// (in those secondary-equivalent terms) gets exactly the clamping force, the other gets the
/// equilibrium offset plus the shift thrust, so `F_pri - kappa F_sec = dF` always:
/// upshift (`dF >= 0`): `F_sec = F_clamp`, `F_pri = kappa F_clamp + dF`;
/// downshift (`dF < 0`): `F_pri = kappa F_clamp`, `F_sec = F_clamp - dF / kappa`.
#[inline]
pub fn interchange_forces_n(force_clamp_n: f64, kappa: f64, shift_thrust_n: f64) -> (f64, f64) {
    if shift_thrust_n >= 0.0 {
        (kappa * force_clamp_n + shift_thrust_n, force_clamp_n)
    } else {
        (
            kappa * force_clamp_n,
            force_clamp_n - shift_thrust_n / kappa,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_engine_load_blends_to_the_smaller_past_the_slip_margin() {
        let k = SlipController::try_from(&ControllerParams::default()).unwrap();
        let (margin, band) = (k.engine_torque_slip_margin, k.engine_torque_slip_band);
        assert_eq!((margin, band), (0.005, 0.01));
        // Either sign (Low's slip is negative for a forward demand, High's positive).
        for sign in [-1.0, 1.0] {
            let w = |s: f64| k.slip_excess_weight(sign * s, sign * 0.015);
            assert_eq!(w(0.0), 0.0);
            assert_eq!(w(0.015), 0.0, "at the target");
            assert_eq!(w(0.015 + 0.999 * margin), 0.0, "up to the margin");
            assert!((w(0.015 + margin + band / 2.0) - 0.5).abs() < 1e-12);
            assert_eq!(w(0.015 + margin + 1.001 * band), 1.0);
            assert_eq!(w(0.2), 1.0);
        }
        let p = ControllerParams {
            engine_torque_slip_band: 0.0,
            ..ControllerParams::default()
        };
        let e = SlipController::try_from(&p).unwrap_err();
        assert_eq!(e.field, "engine_torque_slip_band");
    }

    #[test]
    fn feedforward_carries_demand_at_mu_max() {
        let cb = 11f64.to_radians().cos();
        let (mu, r) = (0.095, 0.05);
        let k = SlipController::try_from(&ControllerParams::default()).unwrap();
        assert_eq!(
            (k.clamp_force_min_n, k.clamp_force_max_n),
            (2000.0, 45_000.0)
        );
        let feedforward = |t: f64| k.clamp_force_within_n(clamp_force_for_torque_n(t, cb, mu, r));
        let f = feedforward(-160.0);
        let t_sec = 2.0 * f * mu * r / cb;
        assert!((t_sec - 160.0).abs() < 1e-9);
        assert_eq!(feedforward(0.0), 2000.0);
        assert_eq!(feedforward(-1e6), 45_000.0);
    }

    #[test]
    fn the_engine_feedforward_fades_in_with_the_speed_error() {
        let with_band = |band: f64| {
            SlipController::try_from(&ControllerParams {
                ratio_feedforward_engine_band_rad_s: band,
                ..ControllerParams::default()
            })
        };
        let k = with_band(4.0).unwrap();
        assert_eq!(k.engine_feedforward_weight(0.0), 0.0);
        assert_eq!(k.engine_feedforward_weight(2.0), 0.5);
        assert_eq!(k.engine_feedforward_weight(-1.0), 0.25);
        assert_eq!(k.engine_feedforward_weight(4.0), 1.0);
        assert_eq!(k.engine_feedforward_weight(-250.0), 1.0);
        // A band of 0 is the feedforward in full, at the setpoint too.
        let full = with_band(0.0).unwrap();
        assert_eq!(full.engine_feedforward_weight(0.0), 1.0);
        assert_eq!(full.engine_feedforward_weight(-2.0), 1.0);
        let e = with_band(-1.0).unwrap_err();
        assert_eq!(e.field, "ratio_feedforward_engine_band_rad_s");
    }

    #[test]
    fn slip_sign_follows_demand_then_measurement() {
        assert_eq!(slip_sign(400.0, 0.02), -1.0);
        assert_eq!(slip_sign(-400.0, -0.02), 1.0);
        assert_eq!(slip_sign(0.0, 0.01), 1.0);
        assert_eq!(slip_sign(0.0, -0.01), -1.0);
        assert_eq!(slip_sign(0.0, 0.0), -1.0);
    }

    #[test]
    fn interchanger_keeps_thrust_and_clamp() {
        for &kappa in &[0.77, 1.0, 1.2] {
            for &df in &[-3000.0, -1.0, 0.0, 2500.0] {
                let fc = 10_000.0;
                let (fp, fs) = interchange_forces_n(fc, kappa, df);
                assert!((fp - kappa * fs - df).abs() < 1e-9);
                assert!((fp / kappa).min(fs) >= fc - 1e-9);
                assert!(((fp / kappa).min(fs) - fc).abs() < 1e-9);
            }
        }
        // Forward launch with more |slip| than wanted (s = -4 % against -3.5 %): the error
        // is positive, so upshift, which raises s towards -3.5 % since ds/dr_G > 0.
        assert!(shift_thrust_n(-0.035, -0.04, 4e5) > 0.0);
    }

    #[test]
    fn the_ratio_feedforward_makes_the_ratio_follow_at_the_slip_target() {
        use crate::variator::shift::ShiftModel;
        let m = ShiftModel {
            gain_per_n_rad: 1.5e-7,
            kappa_log_coefficient: 0.25,
        };
        let (r_g, w_pri, s_target, rate) = (1.3, 150.0, 0.015, -0.4);
        let thrust_n =
            SlipController::ratio_feedforward_thrust_n(1.0, rate, s_target, 1.5e-7, w_pri);
        let kappa = m.kappa(r_g);
        let (f_pri, f_sec) = interchange_forces_n(5000.0, kappa, thrust_n);
        // d(r_G)/dt = (d(r_w)/dt) / (1 - s*): the slip s = 1 - r_w/r_G stays put.
        let r_g_rate = m.rate_with_kappa_per_s(kappa, w_pri, f_pri, f_sec);
        assert!((r_g_rate - rate / (1.0 - s_target)).abs() < 1e-12);
        // A share scales it; none is the paper's controller.
        let half = SlipController::ratio_feedforward_thrust_n(0.5, rate, s_target, 1.5e-7, w_pri);
        assert!((half - 0.5 * thrust_n).abs() < 1e-9);
        assert_eq!(
            SlipController::ratio_feedforward_thrust_n(0.0, rate, s_target, 1.5e-7, w_pri),
            0.0
        );
    }
}
