//! The driveline seam: how the variator sits between the engine shaft and the output.
//!
//! The right-hand side evaluates the variator (belt torque from clamping and slip), the
//! controller and the engine the same way whatever the driveline; what differs between the
//! GN-CVT's Low mode, its High mode, the overlap between them or a conventional CVT behind
//! a torque converter is only the kinematic and torque map of this trait. A new mode or
//! driveline is a new implementation of [`PowerPath`], not a branch inside the right-hand
//! side.

use crate::gearset::GearSet;

/// Torques a power path puts on the shafts for given pulley torques (MODEL.md §11: with
/// `T_C1` the torque C1 delivers to the carrier and `T_C2` the torque C2 passes from sun to
/// annulus, `T_out = T_sec + T_C1`, `T_in = T_pri + r_F T_C1`, `T_C2 = T_sec + T_C1/(1+rho)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftTorques {
    /// What the transmission draws from the engine shaft.
    pub in_nm: f64,
    /// What it delivers to the output shaft.
    pub out_nm: f64,
    /// What the chain draws from the engine shaft (`r_F T_C1`).
    pub chain_nm: f64,
    pub c1_nm: f64,
    pub c2_nm: f64,
}

/// The kinematic and torque map of one driveline state.
pub trait PowerPath {
    /// Variator speed ratio `r_w = w_sec / w_pri` from engine and output speeds.
    fn ratio_speed(&self, omega_in_rad_s: f64, omega_out_rad_s: f64) -> f64;

    /// Rate of change of the speed ratio for engine and output accelerations.
    fn ratio_speed_rate_per_s(
        &self,
        omega_in_rad_s: f64,
        omega_out_rad_s: f64,
        accel_in_rad_s2: f64,
        accel_out_rad_s2: f64,
    ) -> f64;

    /// Output speed from engine speed and variator speed ratio (the inverse map).
    fn output_speed_rad_s(&self, omega_in_rad_s: f64, ratio_speed: f64) -> f64;

    /// Shaft and clutch torques for primary and secondary pulley torques.
    fn torques(&self, torque_pri_nm: f64, torque_sec_nm: f64) -> ShaftTorques;
}

/// The GN-CVT in Low mode (MODEL.md §1, §3): C1 locked, the variator secondary on the sun,
/// the chain on the carrier, the output on the annulus; the geared-neutral point at
/// `r_w = r_GN`. `c2_nm` is the Coulomb torque of a slipping C2 (0 while it is open).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowMode {
    pub gear: GearSet,
    pub c2_nm: f64,
}

impl PowerPath for LowMode {
    #[inline(always)]
    fn ratio_speed(&self, omega_in_rad_s: f64, omega_out_rad_s: f64) -> f64 {
        self.gear.ratio_speed(omega_in_rad_s, omega_out_rad_s)
    }

    /// `r_w = r_GN - rho w_out / w_in`.
    #[inline(always)]
    fn ratio_speed_rate_per_s(&self, w_in: f64, w_out: f64, a_in: f64, a_out: f64) -> f64 {
        -self.gear.planetary_ratio * (a_out * w_in - w_out * a_in) / (w_in * w_in)
    }

    #[inline(always)]
    fn output_speed_rad_s(&self, omega_in_rad_s: f64, ratio_speed: f64) -> f64 {
        self.gear.output_speed_rad_s(omega_in_rad_s, ratio_speed)
    }

    /// `T_C1 = (1+rho)(T_C2 - T_sec)`, so `T_out = -rho T_sec + (1+rho) T_C2` and
    /// `T_in = T_pri - r_GN T_sec + r_GN T_C2`.
    #[inline(always)]
    fn torques(&self, torque_pri_nm: f64, torque_sec_nm: f64) -> ShaftTorques {
        let g = &self.gear;
        let (rho, r_gn, t2) = (g.planetary_ratio, g.ratio_geared_neutral(), self.c2_nm);
        ShaftTorques {
            in_nm: g.torque_in_nm(torque_pri_nm, torque_sec_nm) + r_gn * t2,
            out_nm: g.torque_out_nm(torque_sec_nm) + (1.0 + rho) * t2,
            chain_nm: g.torque_chain_nm(torque_sec_nm) + r_gn * t2,
            c1_nm: (1.0 + rho) * (t2 - torque_sec_nm),
            c2_nm: t2,
        }
    }
}

/// High mode (C2 locked): the planetary turns as a block, `w_out = w_sec = r_w w_in`;
/// `c1_nm` is the Coulomb torque of a slipping C1 (0 once it is open).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighMode {
    pub gear: GearSet,
    pub c1_nm: f64,
}

/// The torque split with C2 locked and a given `T_C1` (High, and the overlap).
#[inline(always)]
fn locked_planetary(
    gear: &GearSet,
    torque_pri_nm: f64,
    torque_sec_nm: f64,
    c1_nm: f64,
) -> ShaftTorques {
    ShaftTorques {
        in_nm: torque_pri_nm + gear.chain_ratio * c1_nm,
        out_nm: torque_sec_nm + c1_nm,
        chain_nm: gear.chain_ratio * c1_nm,
        c1_nm,
        c2_nm: torque_sec_nm + c1_nm / (1.0 + gear.planetary_ratio),
    }
}

impl PowerPath for HighMode {
    #[inline(always)]
    fn ratio_speed(&self, omega_in_rad_s: f64, omega_out_rad_s: f64) -> f64 {
        omega_out_rad_s / omega_in_rad_s
    }

    /// `r_w = w_out / w_in`.
    #[inline(always)]
    fn ratio_speed_rate_per_s(&self, w_in: f64, w_out: f64, a_in: f64, a_out: f64) -> f64 {
        (a_out * w_in - w_out * a_in) / (w_in * w_in)
    }

    #[inline(always)]
    fn output_speed_rad_s(&self, omega_in_rad_s: f64, ratio_speed: f64) -> f64 {
        ratio_speed * omega_in_rad_s
    }

    #[inline(always)]
    fn torques(&self, torque_pri_nm: f64, torque_sec_nm: f64) -> ShaftTorques {
        locked_planetary(&self.gear, torque_pri_nm, torque_sec_nm, self.c1_nm)
    }
}

/// The overlap (both clutches locked): one degree of freedom, `w_out = r_F w_in`,
/// `r_w = r_F`. `c1_nm` is what C1 must carry, solved from the output's equation of motion
/// ([`OverlapMode::c1_torque_nm`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlapMode {
    pub gear: GearSet,
    pub c1_nm: f64,
}

impl OverlapMode {
    /// `T_C1 = T_out - T_sec` with `T_out = J_v r_F dw_in/dt + T_load` and
    /// `(J_e + r_F² J_v) dw_in/dt = T_eng - T_pri + r_F T_sec - r_F T_load` (MODEL.md §11).
    #[allow(clippy::too_many_arguments)]
    pub fn c1_torque_nm(
        gear: &GearSet,
        torque_engine_nm: f64,
        torque_pri_nm: f64,
        torque_sec_nm: f64,
        load_out_nm: f64,
        inertia_in_kg_m2: f64,
        inertia_out_kg_m2: f64,
    ) -> f64 {
        let r_f = gear.chain_ratio;
        let accel_in = (torque_engine_nm - torque_pri_nm + r_f * torque_sec_nm - r_f * load_out_nm)
            / (inertia_in_kg_m2 + r_f * r_f * inertia_out_kg_m2);
        inertia_out_kg_m2 * r_f * accel_in + load_out_nm - torque_sec_nm
    }
}

impl PowerPath for OverlapMode {
    #[inline(always)]
    fn ratio_speed(&self, _omega_in_rad_s: f64, _omega_out_rad_s: f64) -> f64 {
        self.gear.chain_ratio
    }

    /// Both clutches locked: `r_w = r_F`, fixed.
    #[inline(always)]
    fn ratio_speed_rate_per_s(&self, _w_in: f64, _w_out: f64, _a_in: f64, _a_out: f64) -> f64 {
        0.0
    }

    #[inline(always)]
    fn output_speed_rad_s(&self, omega_in_rad_s: f64, _ratio_speed: f64) -> f64 {
        self.gear.chain_ratio * omega_in_rad_s
    }

    #[inline(always)]
    fn torques(&self, torque_pri_nm: f64, torque_sec_nm: f64) -> ShaftTorques {
        locked_planetary(&self.gear, torque_pri_nm, torque_sec_nm, self.c1_nm)
    }
}

/// The secondary belt torque that delivers `torque_out_nm` at the output when the variator
/// carries the power flow of `high` (High: `T_sec = T_out`) or Low (`T_sec = -T_out/rho`):
/// what the clamp-force feedforward must carry.
#[inline(always)]
pub fn torque_sec_for_output_nm(gear: &GearSet, high: bool, torque_out_nm: f64) -> f64 {
    if high {
        torque_out_nm
    } else {
        -torque_out_nm / gear.planetary_ratio
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GEAR: GearSet = GearSet {
        planetary_ratio: 2.5,
        chain_ratio: 0.4,
    };

    #[test]
    fn low_mode_is_the_gear_set_and_c2_adds_its_torque() {
        let low = LowMode {
            gear: GEAR,
            c2_nm: 0.0,
        };
        let (w_in, w_out) = (300.0, 42.0);
        let r_w = low.ratio_speed(w_in, w_out);
        assert!((low.output_speed_rad_s(w_in, r_w) - w_out).abs() < 1e-12);
        assert_eq!(low.ratio_speed(w_in, 0.0), GEAR.ratio_geared_neutral());
        let t = low.torques(-50.0, -60.0);
        assert_eq!(t.out_nm, 150.0);
        assert!((t.chain_nm - GEAR.ratio_geared_neutral() * 60.0).abs() < 1e-12);
        assert!((t.c1_nm - 3.5 * 60.0).abs() < 1e-12);
        // The general split of MODEL.md §11 holds with C2 slipping too.
        let slip = LowMode {
            gear: GEAR,
            c2_nm: 30.0,
        }
        .torques(-50.0, -60.0);
        assert!((slip.out_nm - (-60.0 + slip.c1_nm)).abs() < 1e-9);
        assert!((slip.in_nm - (-50.0 + 0.4 * slip.c1_nm)).abs() < 1e-9);
        assert!((slip.c2_nm - (-60.0 + slip.c1_nm / 3.5)).abs() < 1e-9);
        // The belt torque the feedforward asks for delivers the demand.
        let t_sec = torque_sec_for_output_nm(&GEAR, false, 400.0);
        assert!((low.torques(0.0, t_sec).out_nm - 400.0).abs() < 1e-12);
        assert_eq!(torque_sec_for_output_nm(&GEAR, true, 400.0), 400.0);
    }

    #[test]
    fn high_and_overlap_share_the_locked_split_and_meet_at_the_synchronous_point() {
        let high = HighMode {
            gear: GEAR,
            c1_nm: 0.0,
        };
        assert_eq!(high.ratio_speed(300.0, 150.0), 0.5);
        let t = high.torques(55.0, 100.0);
        assert_eq!((t.out_nm, t.in_nm, t.c2_nm), (100.0, 55.0, 100.0));
        // At r_w = r_F both modes give the same output speed.
        let low = LowMode {
            gear: GEAR,
            c2_nm: 0.0,
        };
        let over = OverlapMode {
            gear: GEAR,
            c1_nm: 0.0,
        };
        let w_in = 400.0;
        for path in [&low as &dyn PowerPath, &high, &over] {
            assert!((path.output_speed_rad_s(w_in, 0.4) - 160.0).abs() < 1e-9);
        }
        // The overlap's C1 torque makes both equations of motion agree.
        let (j_e, j_v, t_eng, t_pri, t_sec, load) = (0.2, 8.5, 150.0, 40.0, 90.0, 60.0);
        let c1 = OverlapMode::c1_torque_nm(&GEAR, t_eng, t_pri, t_sec, load, j_e, j_v);
        let t = OverlapMode {
            gear: GEAR,
            c1_nm: c1,
        }
        .torques(t_pri, t_sec);
        let (a_in, a_out) = ((t_eng - t.in_nm) / j_e, (t.out_nm - load) / j_v);
        assert!(
            (a_out - 0.4 * a_in).abs() < 1e-9,
            "{a_out} vs {}",
            0.4 * a_in
        );
    }

    #[test]
    fn the_ratio_rate_is_the_derivative_of_the_speed_ratio() {
        let (w_in, w_out, a_in, a_out) = (180.0, 95.0, 35.0, -12.0);
        let h = 1e-6;
        let low = LowMode {
            gear: GEAR,
            c2_nm: 0.0,
        };
        let high = HighMode {
            gear: GEAR,
            c1_nm: 0.0,
        };
        let fd = |p: &dyn Fn(f64, f64) -> f64| {
            (p(w_in + a_in * h, w_out + a_out * h) - p(w_in - a_in * h, w_out - a_out * h))
                / (2.0 * h)
        };
        let low_fd = fd(&|a, b| low.ratio_speed(a, b));
        let high_fd = fd(&|a, b| high.ratio_speed(a, b));
        assert!((low.ratio_speed_rate_per_s(w_in, w_out, a_in, a_out) - low_fd).abs() < 1e-7);
        assert!((high.ratio_speed_rate_per_s(w_in, w_out, a_in, a_out) - high_fd).abs() < 1e-7);
        let overlap = OverlapMode {
            gear: GEAR,
            c1_nm: 0.0,
        };
        assert_eq!(
            overlap.ratio_speed_rate_per_s(w_in, w_out, a_in, a_out),
            0.0
        );
    }
}
