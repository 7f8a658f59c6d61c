//! The TC-CVT baseline's torque converter, lock-up clutch and control settings (MODEL.md
//! §13), validated.
//!
//! The converter is a quasi-static hydrodynamic coupling: with the speed ratio
//! `SR = w_t / w_p`, the pump absorbs `T_p = C(SR) w_p²` and the turbine delivers
//! `T_t = TR(SR) T_p`; `C = 1/K²`. In overrun (`SR > 1`, the vehicle drives the engine)
//! `T_p = -C(2 - SR) w_t²` and `TR = 1`. Its heat `T_p w_p - T_t w_t` is never negative
//! for a table with `TR(SR) SR <= 1`, which is checked.

use crate::error::{Fields, Range, ValidationError};
use crate::params::{TcCvtControlParams, TorqueConverterParams};
use crate::table::Table1;

/// The validated converter and lock-up clutch.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueConverter {
    /// `K(SR)` ((rad/s)/sqrt(N m)).
    k_factor: Table1,
    torque_ratio: Table1,
    /// The last tabulated speed ratio and `C` there; `C` falls linearly to 0 at `SR = 1`.
    sr_last: f64,
    c_last: f64,
    pub turbine_inertia_kg_m2: f64,
    pub lockup_capacity_nm: f64,
    pub lockup_engage_speed_m_s: f64,
    pub lockup_speed_ratio: f64,
    pub lockup_release_speed_m_s: f64,
    pub lockup_ramp_s: f64,
    pub lockup_engine_speed_min_rad_s: f64,
    pub lockup_release_engine_speed_rad_s: f64,
}

/// The converter's torques at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConverterTorques {
    pub speed_ratio: f64,
    pub pump_nm: f64,
    pub turbine_nm: f64,
    pub torque_ratio: f64,
}

impl TorqueConverter {
    pub const TURBINE_INERTIA_KG_M2: Range = Range::new(1e-3, 10.0);
    /// Tabulated speed ratios lie below coupling (`SR = 1`).
    pub const SPEED_RATIO: Range = Range::new(0.0, 0.99);
    pub const K_FACTOR: Range = Range::new(1.0, 1000.0);
    pub const TORQUE_RATIO: Range = Range::new(1.0, 10.0);
    pub const LOCKUP_SPEED_RATIO: Range = Range::new(0.0, 0.99);
    pub const LOCKUP_RAMP_S: Range = Range::new(0.01, 10.0);
    pub const LOCKUP_SPEED_M_S: Range = Range::new(0.0, 100.0);

    /// `C(SR)` of the forward direction (`0 <= SR <= 1`).
    #[inline]
    fn capacity_factor(&self, sr: f64) -> f64 {
        if sr <= self.sr_last {
            let k = self.k_factor.eval(sr);
            1.0 / (k * k)
        } else if sr < 1.0 {
            self.c_last * (1.0 - sr) / (1.0 - self.sr_last)
        } else {
            0.0
        }
    }

    /// `TR(SR)`: the table below coupling, 1 from there on.
    #[inline]
    pub fn torque_ratio(&self, sr: f64) -> f64 {
        if sr <= self.sr_last {
            self.torque_ratio.eval(sr)
        } else {
            // The table's last value (1 for a real converter) held up to coupling.
            self.torque_ratio.eval(self.sr_last)
        }
    }

    /// Pump and turbine torque at pump speed `w_p` and turbine speed `w_t`.
    #[inline]
    pub fn torques(&self, w_p: f64, w_t: f64) -> ConverterTorques {
        // The engine never turns backwards (a run fails when it stalls); a turbine turning
        // backwards (a car rolling back) is taken as SR = 0.
        let w_p = w_p.max(0.0);
        let w_t_fwd = w_t.max(0.0);
        if w_t_fwd <= w_p {
            let sr = if w_p > 0.0 { w_t_fwd / w_p } else { 0.0 };
            let pump_nm = self.capacity_factor(sr) * w_p * w_p;
            let tr = self.torque_ratio(sr);
            ConverterTorques {
                speed_ratio: sr,
                pump_nm,
                turbine_nm: tr * pump_nm,
                torque_ratio: tr,
            }
        } else {
            // Overrun: the turbine drives the pump as a fluid coupling.
            let sr = w_t_fwd / w_p.max(1e-9);
            let pump_nm = -self.capacity_factor((2.0 - sr).max(0.0)) * w_t_fwd * w_t_fwd;
            ConverterTorques {
                speed_ratio: sr,
                pump_nm,
                turbine_nm: pump_nm,
                torque_ratio: 1.0,
            }
        }
    }
}

impl TryFrom<&TorqueConverterParams> for TorqueConverter {
    type Error = ValidationError;

    fn try_from(p: &TorqueConverterParams) -> Result<Self, ValidationError> {
        let n = p.speed_ratio.len();
        for (name, v) in [
            ("k_factor_rad_s_per_sqrt_nm", &p.k_factor_rad_s_per_sqrt_nm),
            ("torque_ratio", &p.torque_ratio),
        ] {
            if v.len() != n {
                let len = v.len();
                return Err(ValidationError::new(
                    name,
                    format!("has {len} values; speed_ratio has {n} points and each needs one"),
                )
                .or_at(
                    "speed_ratio",
                    format!("has {n} points and {name} has {len} values: each point needs one"),
                ));
            }
        }
        for (i, &sr) in p.speed_ratio.iter().enumerate() {
            Self::SPEED_RATIO.check(&format!("speed_ratio[{i}]"), sr)?;
        }
        for (i, &k) in p.k_factor_rad_s_per_sqrt_nm.iter().enumerate() {
            Self::K_FACTOR.check(&format!("k_factor_rad_s_per_sqrt_nm[{i}]"), k)?;
        }
        for (i, &tr) in p.torque_ratio.iter().enumerate() {
            Self::TORQUE_RATIO.check(&format!("torque_ratio[{i}]"), tr)?;
        }
        let table = |name: &str, y: &[f64]| {
            Table1::named("speed_ratio", p.speed_ratio.clone(), y.to_vec())
                .map_err(|e| ValidationError::caused_within("", e.location(name), e))
        };
        let k_factor = table("k_factor_rad_s_per_sqrt_nm", &p.k_factor_rad_s_per_sqrt_nm)?;
        let torque_ratio = table("torque_ratio", &p.torque_ratio)?;
        let sr_last = p.speed_ratio[n - 1];
        let k_last = p.k_factor_rad_s_per_sqrt_nm[n - 1];
        let release =
            Self::LOCKUP_SPEED_M_S.check("lockup_release_speed_m_s", p.lockup_release_speed_m_s)?;
        let engage =
            Self::LOCKUP_SPEED_M_S.check("lockup_engage_speed_m_s", p.lockup_engage_speed_m_s)?;
        if engage <= release {
            let why = "the lock-up needs a hysteresis band or it would engage and release at \
                       one speed";
            return Err(ValidationError::new(
                "lockup_engage_speed_m_s",
                format!("must be > lockup_release_speed_m_s ({release}): {why}"),
            )
            .or_at(
                "lockup_release_speed_m_s",
                format!("must be < lockup_engage_speed_m_s ({engage}): {why}"),
            ));
        }
        let tc = Self {
            k_factor,
            torque_ratio,
            sr_last,
            c_last: 1.0 / (k_last * k_last),
            turbine_inertia_kg_m2: Self::TURBINE_INERTIA_KG_M2
                .check("turbine_inertia_kg_m2", p.turbine_inertia_kg_m2)?,
            // 0: a converter without lock-up (it never engages).
            lockup_capacity_nm: Fields::non_negative("lockup_capacity_nm", p.lockup_capacity_nm)?,
            lockup_engage_speed_m_s: engage,
            lockup_speed_ratio: Self::LOCKUP_SPEED_RATIO
                .check("lockup_speed_ratio", p.lockup_speed_ratio)?,
            lockup_release_speed_m_s: release,
            lockup_ramp_s: Self::LOCKUP_RAMP_S.check("lockup_ramp_s", p.lockup_ramp_s)?,
            lockup_engine_speed_min_rad_s: Fields::positive(
                "lockup_engine_speed_min_rad_s",
                p.lockup_engine_speed_min_rad_s,
            )?,
            lockup_release_engine_speed_rad_s: Fields::positive(
                "lockup_release_engine_speed_rad_s",
                p.lockup_release_engine_speed_rad_s,
            )?,
        };
        let (release, held) = (
            tc.lockup_release_engine_speed_rad_s,
            tc.lockup_engine_speed_min_rad_s,
        );
        if release >= held {
            let why = "the ratio control holds the engine above lockup_engine_speed_min_rad_s \
                       while locked, and the release needs room below it";
            return Err(ValidationError::new(
                "lockup_release_engine_speed_rad_s",
                format!("must be < lockup_engine_speed_min_rad_s ({held}): {why}"),
            )
            .or_at(
                "lockup_engine_speed_min_rad_s",
                format!("must be > lockup_release_engine_speed_rad_s ({release}): {why}"),
            ));
        }
        // The converter must not make energy: TR(SR) SR <= 1 everywhere (checked on a fine
        // grid, since TR SR is quadratic between the table's points).
        for k in 0..=1000 {
            let sr = k as f64 / 1000.0;
            let eff = tc.torque_ratio(sr) * sr;
            if eff > 1.0 + 1e-12 {
                let message = format!(
                    "gives a converter efficiency TR(SR) SR = {eff:.4} > 1 at SR = {sr}: the \
                     converter would make energy"
                );
                return Err(ValidationError::new("torque_ratio", message.clone())
                    .or_at("speed_ratio", message));
            }
        }
        Ok(tc)
    }
}

/// The TC-CVT's control settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcControl {
    pub safety_factor: f64,
    pub clamp_force_min_n: f64,
    pub ratio_gain_n: f64,
    pub variator_efficiency: f64,
    pub torque_kp: f64,
    pub torque_ki_per_s: f64,
    pub idle_kp_nm_s_per_rad: f64,
    pub idle_ki_nm_per_rad: f64,
    pub slip_regularisation_speed_rad_s: f64,
    pub belt_protection: bool,
    pub belt_capacity_share: f64,
    pub belt_protection_gain: f64,
    pub downshift_torque_share: f64,
}

impl TcControl {
    pub const SAFETY_FACTOR: Range = Range::new(1.0, 5.0);
    pub const VARIATOR_EFFICIENCY: Range = Range::new(0.5, 1.0);
    pub const TORQUE_KP: Range = Range::new(0.0, 10.0);
    pub const TORQUE_KI_PER_S: Range = Range::new(0.0, 1000.0);
    /// Below 0.05 rad/s the regularised traction's slope at rest, `mu' / W_REG` per rad/s,
    /// makes a mode faster than any step budget; above 20 rad/s the band takes in a
    /// walking pace (about 0.9 m/s at the wheel on the lowest ratio).
    pub const SLIP_REGULARISATION_SPEED_RAD_S: Range = Range::new(0.05, 20.0);
    /// Above 1 the limit lets the belt slip on its plateau; below 0.5 it takes away half of
    /// what the clamping can carry.
    pub const BELT_CAPACITY_SHARE: Range = Range::new(0.5, 1.0);
    /// 1 is the steady limit alone; far above, the engine's run-up overshoots the budget
    /// (the loop through the engine torque's lag loses its damping).
    pub const BELT_PROTECTION_GAIN: Range = Range::new(1.0, 10.0);
    /// Below 0.05 a kickdown hardly shifts; far above 1 the run-up may take the car's
    /// kinetic energy as MODEL.md §13 as written does.
    pub const DOWNSHIFT_TORQUE_SHARE: Range = Range::new(0.05, 100.0);
}

impl TryFrom<&TcCvtControlParams> for TcControl {
    type Error = ValidationError;

    fn try_from(p: &TcCvtControlParams) -> Result<Self, ValidationError> {
        Ok(Self {
            safety_factor: Self::SAFETY_FACTOR.check("safety_factor", p.safety_factor)?,
            clamp_force_min_n: Fields::positive("clamp_force_min_n", p.clamp_force_min_n)?,
            ratio_gain_n: Fields::positive("ratio_gain_n", p.ratio_gain_n)?,
            variator_efficiency: Self::VARIATOR_EFFICIENCY
                .check("variator_efficiency", p.variator_efficiency)?,
            torque_kp: Self::TORQUE_KP.check("torque_kp", p.torque_kp)?,
            torque_ki_per_s: Self::TORQUE_KI_PER_S.check("torque_ki_per_s", p.torque_ki_per_s)?,
            idle_kp_nm_s_per_rad: Fields::positive("idle_kp_nm_s_per_rad", p.idle_kp_nm_s_per_rad)?,
            idle_ki_nm_per_rad: Fields::non_negative("idle_ki_nm_per_rad", p.idle_ki_nm_per_rad)?,
            slip_regularisation_speed_rad_s: Self::SLIP_REGULARISATION_SPEED_RAD_S.check(
                "slip_regularisation_speed_rad_s",
                p.slip_regularisation_speed_rad_s,
            )?,
            belt_protection: p.belt_protection,
            belt_capacity_share: Self::BELT_CAPACITY_SHARE
                .check("belt_capacity_share", p.belt_capacity_share)?,
            belt_protection_gain: Self::BELT_PROTECTION_GAIN
                .check("belt_protection_gain", p.belt_protection_gain)?,
            downshift_torque_share: Self::DOWNSHIFT_TORQUE_SHARE
                .check("downshift_torque_share", p.downshift_torque_share)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tc() -> TorqueConverter {
        TorqueConverter::try_from(&TorqueConverterParams::default()).unwrap()
    }

    #[test]
    fn stall_point_matches_the_hand_calculation() {
        // MODEL.md §13: 400 N m at the output through r_G = 0.38 needs T_t = 152 N m, so
        // T_p = 76 N m at SR = 0 with K = 15: w_p = 15 sqrt(76) = 130.8 rad/s (1249 rpm),
        // heat T_p w_p = 9.94 kW.
        let c = tc();
        let w_p = 15.0 * 76.0_f64.sqrt();
        let t = c.torques(w_p, 0.0);
        assert!((t.pump_nm - 76.0).abs() < 1e-9, "{t:?}");
        assert!((t.turbine_nm - 152.0).abs() < 1e-9);
        assert!((t.pump_nm * w_p - 9940.0).abs() < 10.0);
    }

    #[test]
    fn tables_interpolate_and_couple_at_one() {
        let c = tc();
        // Between 0.75 (K 16, TR 1.15) and 0.9 (K 18, TR 1.0).
        let t = c.torques(100.0, 82.5);
        let k: f64 = 17.0;
        assert!((t.pump_nm - 1e4 / (k * k)).abs() < 1e-9);
        assert!((t.torque_ratio - 1.075).abs() < 1e-12);
        // C falls to 0 at coupling, continuously from both sides.
        assert_eq!(c.torques(100.0, 100.0).pump_nm, 0.0);
        let below = c.torques(100.0, 99.999).pump_nm;
        let above = c.torques(100.0, 100.001).pump_nm;
        assert!(below > 0.0 && above < 0.0 && below.abs() < 1e-2 && above.abs() < 1e-2);
    }

    #[test]
    fn the_converter_never_makes_heat_negative() {
        let c = tc();
        for i in 0..=300 {
            let w_t = i as f64;
            let t = c.torques(150.0, w_t);
            let heat = t.pump_nm * 150.0 - t.turbine_nm * w_t;
            assert!(heat >= -1e-9, "SR {} heat {heat}", w_t / 150.0);
        }
    }

    #[test]
    fn bad_tables_name_the_field() {
        let bad = TorqueConverterParams {
            torque_ratio: vec![2.0, 1.8, 1.5, 1.4, 1.3],
            ..TorqueConverterParams::default()
        };
        let e = TorqueConverter::try_from(&bad).unwrap_err();
        assert_eq!(e.field, "torque_ratio");
        assert!(e.message.contains("make energy"), "{e}");
        let bad = TorqueConverterParams {
            k_factor_rad_s_per_sqrt_nm: vec![15.0, 15.0],
            ..TorqueConverterParams::default()
        };
        assert_eq!(
            TorqueConverter::try_from(&bad).unwrap_err().field,
            "k_factor_rad_s_per_sqrt_nm"
        );
        let bad = TorqueConverterParams {
            lockup_release_speed_m_s: 10.0,
            ..TorqueConverterParams::default()
        };
        assert_eq!(
            TorqueConverter::try_from(&bad).unwrap_err().field,
            "lockup_engage_speed_m_s"
        );
    }
}
