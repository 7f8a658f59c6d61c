//! Vehicle, road load and brake (MODEL.md §5), all referred to the output (annulus) shaft.

use crate::error::{Fields, Range, ValidationError};
use crate::params::VehicleParams;

/// The vehicle as the output shaft sees it: its parameter set, validated (only
/// [`Vehicle::try_from`] makes one, so the fields are physical).
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle(VehicleParams, GradeTrig);

/// `(cos, sin)` of the grade, taken once: the road load is evaluated at every stage of
/// every step (the grade's `sin_cos` was 3 % of a drive cycle's profile).
#[derive(Debug, Clone, Copy, PartialEq)]
struct GradeTrig {
    cos: f64,
    sin: f64,
}

impl std::ops::Deref for Vehicle {
    type Target = VehicleParams;

    fn deref(&self) -> &VehicleParams {
        &self.0
    }
}

pub const GRAVITY_M_S2: f64 = 9.80665;

impl Vehicle {
    /// Admissible `rolling_resistance_coefficient`.
    pub const ROLLING_RESISTANCE: Range = Range::new(0.0, 0.5);
    /// Admissible `grade_rad` (about ±29°).
    pub const GRADE_RAD: Range = Range::new(-0.5, 0.5);
}

impl TryFrom<&VehicleParams> for Vehicle {
    type Error = ValidationError;

    fn try_from(w: &VehicleParams) -> Result<Self, ValidationError> {
        Fields::positive("mass_kg", w.mass_kg)?;
        Fields::positive("wheel_radius_m", w.wheel_radius_m)?;
        Fields::positive("final_drive_ratio", w.final_drive_ratio)?;
        Self::ROLLING_RESISTANCE.check(
            "rolling_resistance_coefficient",
            w.rolling_resistance_coefficient,
        )?;
        Fields::non_negative("drag_area_m2", w.drag_area_m2)?;
        Fields::non_negative("air_density_kg_m3", w.air_density_kg_m3)?;
        Fields::non_negative("wheel_inertia_kg_m2", w.wheel_inertia_kg_m2)?;
        Fields::non_negative(
            "brake_torque_capacity_wheel_nm",
            w.brake_torque_capacity_wheel_nm,
        )?;
        Self::GRADE_RAD.check("grade_rad", w.grade_rad)?;
        let (sin, cos) = w.grade_rad.sin_cos();
        Ok(Self(w.clone(), GradeTrig { cos, sin }))
    }
}

impl Vehicle {
    /// `J_v = (m r_wheel² + J_wheel) / i_d²`.
    pub fn inertia_out_kg_m2(&self) -> f64 {
        (self.0.mass_kg * self.0.wheel_radius_m.powi(2) + self.0.wheel_inertia_kg_m2)
            / self.0.final_drive_ratio.powi(2)
    }

    /// Vehicle speed from output speed.
    #[inline]
    pub fn speed_m_s(&self, omega_out_rad_s: f64) -> f64 {
        omega_out_rad_s * self.0.wheel_radius_m / self.0.final_drive_ratio
    }

    /// Output speed from vehicle speed (and so an output acceleration from the vehicle's).
    #[inline]
    pub fn output_speed_rad_s(&self, v_m_s: f64) -> f64 {
        v_m_s * self.0.final_drive_ratio / self.0.wheel_radius_m
    }

    #[inline]
    fn force_to_output_nm(&self, force_n: f64) -> f64 {
        force_n * self.0.wheel_radius_m / self.0.final_drive_ratio
    }

    /// Magnitude of the rolling resistance at the output shaft, `f_r m g cos(theta) r / i_d`.
    #[inline]
    pub fn torque_rolling_nm(&self) -> f64 {
        self.force_to_output_nm(
            self.0.rolling_resistance_coefficient * self.0.mass_kg * GRAVITY_M_S2 * self.1.cos,
        )
    }

    /// Grade torque at the output shaft (positive uphill: it opposes forward motion).
    #[inline]
    pub fn torque_grade_nm(&self) -> f64 {
        self.force_to_output_nm(self.0.mass_kg * GRAVITY_M_S2 * self.1.sin)
    }

    /// Aerodynamic drag torque at the output per output speed squared,
    /// `0.5 rho_air cdA (r_wheel / i_d)³`.
    pub fn aero_coefficient_nm_s2(&self) -> f64 {
        0.5 * self.0.air_density_kg_m3
            * self.0.drag_area_m2
            * (self.0.wheel_radius_m / self.0.final_drive_ratio).powi(3)
    }

    /// Road load at the wheels moving forward at `v` (rolling resistance, grade, drag).
    pub fn road_force_n(&self, v_m_s: f64) -> f64 {
        let w = &self.0;
        w.mass_kg * GRAVITY_M_S2 * (w.rolling_resistance_coefficient * self.1.cos + self.1.sin)
            + 0.5 * w.air_density_kg_m3 * w.drag_area_m2 * v_m_s * v_m_s
    }

    /// The brake application in `[0, 1]` that gives a braking force `force_n >= 0` at the
    /// wheels (full application where the brake cannot, none without a brake).
    #[inline]
    pub fn brake_for_force(&self, force_n: f64) -> f64 {
        let cap = self.0.brake_torque_capacity_wheel_nm;
        if cap > 0.0 {
            (force_n * self.0.wheel_radius_m / cap).min(1.0)
        } else {
            0.0
        }
    }

    /// Brake capacity at the output shaft for a brake application in `[0, 1]`.
    #[inline]
    pub fn brake_capacity_out_nm(&self, brake: f64) -> f64 {
        brake * self.0.brake_torque_capacity_wheel_nm / self.0.final_drive_ratio
    }
}

/// The road-load terms at the output shaft, precomputed for the right-hand side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadLoad {
    pub rolling_nm: f64,
    pub grade_nm: f64,
    pub aero_nm_s2: f64,
}

impl RoadLoad {
    pub fn new(v: &Vehicle) -> Self {
        Self {
            rolling_nm: v.torque_rolling_nm(),
            grade_nm: v.torque_grade_nm(),
            aero_nm_s2: v.aero_coefficient_nm_s2(),
        }
    }

    /// Road load moving in direction `dir` (`±1`): rolling resistance and drag against it,
    /// the grade downhill.
    #[inline]
    pub fn torque_moving_nm(&self, dir: f64, omega_out_rad_s: f64) -> f64 {
        dir * (self.rolling_nm + self.aero_nm_s2 * omega_out_rad_s * omega_out_rad_s)
            + self.grade_nm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car() -> Vehicle {
        Vehicle::try_from(&VehicleParams {
            mass_kg: 1500.0,
            wheel_radius_m: 0.3,
            final_drive_ratio: 4.0,
            rolling_resistance_coefficient: 0.012,
            drag_area_m2: 0.7,
            air_density_kg_m3: 1.2,
            wheel_inertia_kg_m2: 2.0,
            brake_torque_capacity_wheel_nm: 6000.0,
            grade_rad: 0.0,
        })
        .unwrap()
    }

    #[test]
    fn inertia_and_speed() {
        let v = car();
        assert!((v.inertia_out_kg_m2() - (1500.0 * 0.09 + 2.0) / 16.0).abs() < 1e-12);
        assert!((v.speed_m_s(40.0) - 3.0).abs() < 1e-12);
        assert_eq!(v.brake_capacity_out_nm(1.0), 1500.0);
    }

    #[test]
    fn road_load_opposes_motion() {
        let v = car();
        let road = RoadLoad::new(&v);
        let fwd = road.torque_moving_nm(1.0, 100.0);
        let rev = road.torque_moving_nm(-1.0, -100.0);
        assert!(fwd > 0.0 && (fwd + rev).abs() < 1e-12);
        let vel = v.speed_m_s(100.0);
        let expect = (0.012 * 1500.0 * GRAVITY_M_S2 + 0.5 * 1.2 * 0.7 * vel * vel) * 0.3 / 4.0;
        assert!((fwd - expect).abs() < 1e-9);
        let hill = Vehicle::try_from(&VehicleParams {
            grade_rad: 0.1,
            ..v.0.clone()
        })
        .unwrap();
        assert!(hill.torque_grade_nm() > 0.0);
        assert!(
            (RoadLoad::new(&hill).torque_moving_nm(-1.0, -1.0)
                - (hill.torque_grade_nm() - hill.torque_rolling_nm()))
            .abs()
                < 1e-3
        );
    }
}
