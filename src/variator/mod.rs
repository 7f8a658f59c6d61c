//! The push-belt variator: geometry, traction, torque loss, hydraulic clamping and shifting.

pub mod geometry;
pub mod hydraulics;
pub mod loss;
pub mod shift;
pub mod traction;

use crate::error::{Fields, Range, ValidationError};

/// What is wrong where a traction or torque-loss table's ratio axis starts at or below zero
/// (the axis increases, so its first point bounds it).
pub(crate) const RATIO_AXIS_NOT_POSITIVE: &str =
    "must be > 0: a geometric ratio is a ratio of pulley radii";
use crate::params::VariatorParams;
use geometry::{BeltGeometry, GeometryError, RadiusMap};
use hydraulics::PulleyCylinder;
use loss::LossMap;
use shift::ShiftModel;
use traction::TractionMap;

/// The validated variator: ratio range, belt radii, traction and loss maps, the two
/// hydraulic cylinders and the shift model.
#[derive(Debug, Clone)]
pub struct Variator {
    pub ratio_min: f64,
    pub ratio_max: f64,
    pub cos_beta: f64,
    pub radius: RadiusMap,
    pub traction: TractionMap,
    pub loss: LossMap,
    pub cylinder_pri: PulleyCylinder,
    pub cylinder_sec: PulleyCylinder,
    pub pressure_min_pa: f64,
    pub pressure_max_pa: f64,
    pub hydraulic_time_constant_s: f64,
    pub shift: ShiftModel,
    /// See [`traction::relaxed_torque_sec_nm`]; 0 is the rigid belt.
    pub slip_relaxation_time_s: f64,
    pub macro_slip_threshold: f64,
}

impl Variator {
    /// Admissible sheave half angle `beta`.
    pub const SHEAVE_HALF_ANGLE_RAD: Range = Range::new(0.01, 0.5);
    /// Admissible hydraulic time constant.
    pub const HYDRAULIC_TIME_CONSTANT_S: Range = Range::new(1e-3, 10.0);
    /// Admissible micro-slip relaxation time (0: the paper's rigid belt).
    pub const SLIP_RELAXATION_TIME_S: Range = Range::new(0.0, 0.5);
    /// A macro-slip threshold is a slip magnitude, of a belt that saturates at 1–2.5 %.
    pub const MACRO_SLIP_THRESHOLD: Range = Range::new(0.001, 1.0);
    /// Admissible shift gain `k_r`.
    pub const SHIFT_GAIN_PER_N_RAD: Range = Range::new(1e-12, 1e-3);
    /// Smallest thrust ratio `kappa` the shift model may reach within the ratio range.
    pub const KAPPA_MIN: f64 = 0.1;

    /// The ratio the stops hold it within.
    pub fn clamp_ratio(&self, ratio_geometric: f64) -> f64 {
        ratio_geometric.clamp(self.ratio_min, self.ratio_max)
    }

    /// Pressure for a clamping force at pulley speed `w`, within the supply range.
    #[inline]
    pub fn pressure_ref_pa(
        &self,
        cylinder: &PulleyCylinder,
        force_n: f64,
        omega_rad_s: f64,
    ) -> f64 {
        cylinder
            .pressure_for_pa(force_n, omega_rad_s)
            .clamp(self.pressure_min_pa, self.pressure_max_pa)
    }
}

fn cylinder(v: &VariatorParams, pri: bool) -> Result<PulleyCylinder, ValidationError> {
    let (area, centrifugal, spring, names) = if pri {
        (
            v.area_pri_m2,
            v.centrifugal_pri_n_s2,
            v.spring_pri_n,
            ["area_pri_m2", "centrifugal_pri_n_s2", "spring_pri_n"],
        )
    } else {
        (
            v.area_sec_m2,
            v.centrifugal_sec_n_s2,
            v.spring_sec_n,
            ["area_sec_m2", "centrifugal_sec_n_s2", "spring_sec_n"],
        )
    };
    Ok(PulleyCylinder {
        area_m2: Fields::positive(names[0], area)?,
        centrifugal_n_s2: Fields::non_negative(names[1], centrifugal)?,
        spring_n: Fields::non_negative(names[2], spring)?,
    })
}

fn shift_model(
    v: &VariatorParams,
    ratio_min: f64,
    ratio_max: f64,
) -> Result<ShiftModel, ValidationError> {
    let shift = ShiftModel {
        gain_per_n_rad: Variator::SHIFT_GAIN_PER_N_RAD
            .check("shift_gain_per_n_rad", v.shift_gain_per_n_rad)?,
        kappa_log_coefficient: Fields::finite("kappa_log_coefficient", v.kappa_log_coefficient)?,
    };
    for (end, r) in [("ratio_min", ratio_min), ("ratio_max", ratio_max)] {
        let (kappa, min) = (shift.kappa(r), Variator::KAPPA_MIN);
        if kappa <= min {
            // The coefficient and the end of the ratio range make the fault together.
            return Err(ValidationError::new(
                "kappa_log_coefficient",
                format!("gives a thrust ratio kappa = {kappa} <= {min} at {end} = {r}"),
            )
            .or_at(
                end,
                format!(
                    "is {r}, where the thrust ratio kappa = 1 + kappa_log_coefficient ln(r_G) \
                     = {kappa} <= {min}"
                ),
            ));
        }
    }
    Ok(shift)
}

impl TryFrom<&VariatorParams> for Variator {
    type Error = ValidationError;

    fn try_from(v: &VariatorParams) -> Result<Self, ValidationError> {
        let ratio_min = Fields::positive("ratio_min", v.ratio_min)?;
        let ratio_max = Fields::greater("ratio_max", v.ratio_max, "ratio_min", ratio_min)?;
        let beta =
            Self::SHEAVE_HALF_ANGLE_RAD.check("sheave_half_angle_rad", v.sheave_half_angle_rad)?;
        let geometry = BeltGeometry {
            center_distance_m: Fields::positive("center_distance_m", v.center_distance_m)?,
            belt_length_m: Fields::positive("belt_length_m", v.belt_length_m)?,
        };
        let radius = RadiusMap::new(&geometry, ratio_min, ratio_max).map_err(|e| {
            // The belt, the centre distance and the end of the ratio range it failed at.
            let GeometryError::DoesNotFit { ratio, .. } = e;
            let end = if ratio - ratio_min < ratio_max - ratio {
                "ratio_min"
            } else {
                "ratio_max"
            };
            let message = e.to_string();
            ValidationError::caused_by("belt_length_m", e)
                .or_at("center_distance_m", message.clone())
                .or_at(end, message)
        })?;
        let traction = TractionMap::new(&v.traction)
            .map_err(|e| ValidationError::caused_within("traction", e.location(), e))?;
        let loss = LossMap::new(&v.torque_loss)
            .map_err(|e| ValidationError::caused_within("torque_loss", e.location(), e))?;
        let pressure_min_pa = Fields::non_negative("pressure_min_pa", v.pressure_min_pa)?;
        Ok(Self {
            ratio_min,
            ratio_max,
            cos_beta: beta.cos(),
            radius,
            traction,
            loss,
            cylinder_pri: cylinder(v, true)?,
            cylinder_sec: cylinder(v, false)?,
            pressure_min_pa,
            pressure_max_pa: Fields::greater(
                "pressure_max_pa",
                v.pressure_max_pa,
                "pressure_min_pa",
                pressure_min_pa,
            )?,
            hydraulic_time_constant_s: Self::HYDRAULIC_TIME_CONSTANT_S
                .check("hydraulic_time_constant_s", v.hydraulic_time_constant_s)?,
            shift: shift_model(v, ratio_min, ratio_max)?,
            slip_relaxation_time_s: Self::SLIP_RELAXATION_TIME_S
                .check("slip_relaxation_time_s", v.slip_relaxation_time_s)?,
            macro_slip_threshold: Self::MACRO_SLIP_THRESHOLD
                .check("macro_slip_threshold", v.macro_slip_threshold)?,
        })
    }
}
