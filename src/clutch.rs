//! The mode clutches and the synchronous shift strategy's settings (MODEL.md §11).

use crate::error::{Fields, Range, ValidationError};
use crate::params::{ClutchParams, ModeShiftParams};
use crate::sim::mode::CapacityCommand;

/// Both clutches' capacities and lag, and the shift timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClutchSet {
    /// Full capacity of C1 and C2 (N m).
    pub capacity_nm: [f64; 2],
    pub time_constant_s: f64,
    pub handover_s: f64,
    pub hold_off_s: f64,
    pub shift_back_accel_m_s2: f64,
    /// The share of a driving demand the output keeps in the overlap (see
    /// [`ModeShiftParams::overlap_torque_share`]).
    pub overlap_torque_share: f64,
}

impl ClutchSet {
    pub const TIME_CONSTANT_S: Range = Range::new(1e-3, 1.0);
    pub const HANDOVER_S: Range = Range::new(0.01, 5.0);
    pub const HOLD_OFF_S: Range = Range::new(0.0, 60.0);
    pub const SHIFT_BACK_ACCEL_M_S2: Range = Range::new(0.0, 100.0);
    pub const OVERLAP_TORQUE_SHARE: Range = Range::new(0.0, 1.0);

    pub fn new(c: &ClutchParams, s: &ModeShiftParams) -> Result<Self, ValidationError> {
        let clutches =
            |name: &str, v: f64| Fields::positive(name, v).map_err(|e| e.under("clutches"));
        let shift =
            |name: &str, v: f64, r: Range| r.check(name, v).map_err(|e| e.under("mode_shift"));
        Ok(Self {
            capacity_nm: [
                clutches("capacity_c1_nm", c.capacity_c1_nm)?,
                clutches("capacity_c2_nm", c.capacity_c2_nm)?,
            ],
            time_constant_s: Self::TIME_CONSTANT_S
                .check("time_constant_s", c.time_constant_s)
                .map_err(|e| e.under("clutches"))?,
            handover_s: shift("handover_s", s.handover_s, Self::HANDOVER_S)?,
            hold_off_s: shift("hold_off_s", s.hold_off_s, Self::HOLD_OFF_S)?,
            shift_back_accel_m_s2: shift(
                "shift_back_accel_m_s2",
                s.shift_back_accel_m_s2,
                Self::SHIFT_BACK_ACCEL_M_S2,
            )?,
            overlap_torque_share: shift(
                "overlap_torque_share",
                s.overlap_torque_share,
                Self::OVERLAP_TORQUE_SHARE,
            )?,
        })
    }

    /// The capacity clutch `i` (0: C1, 1: C2) is commanded to at `t_s`.
    #[inline]
    pub fn commanded_nm(&self, i: usize, command: CapacityCommand, t_s: f64) -> f64 {
        command.capacity_nm(self.capacity_nm[i], t_s, self.handover_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_step_and_ramp() {
        let c = ClutchSet::new(&ClutchParams::default(), &ModeShiftParams::default()).unwrap();
        assert_eq!(c.commanded_nm(0, CapacityCommand::Full, 3.0), 1500.0);
        assert_eq!(c.commanded_nm(1, CapacityCommand::Zero, 3.0), 0.0);
        let ramp = CapacityCommand::RampDown { from_s: 2.0 };
        assert_eq!(c.commanded_nm(0, ramp, 2.0), 1500.0);
        assert!((c.commanded_nm(0, ramp, 2.1) - 750.0).abs() < 1e-9);
        assert_eq!(c.commanded_nm(0, ramp, 2.5), 0.0);
        let bad = ClutchParams {
            capacity_c2_nm: 0.0,
            ..ClutchParams::default()
        };
        let e = ClutchSet::new(&bad, &ModeShiftParams::default()).unwrap_err();
        assert_eq!(e.field, "clutches.capacity_c2_nm");
    }
}
