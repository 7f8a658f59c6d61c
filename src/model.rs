//! The validated model: a [`Parameters`] set checked field by field and turned into the
//! physics objects the simulator evaluates. Nothing else builds a [`Model`], so a value of
//! this type cannot hold a negative mass, a belt that does not fit or a GN point outside the
//! ratio range.

use crate::engine::{Engine, SpeedController};
use crate::error::ValidationError;
use crate::gearset::GearSet;
use crate::params::Parameters;
use crate::table::Table1;
use crate::variator::geometry::{BeltGeometry, RadiusMap};
use crate::variator::hydraulics::PulleyCylinder;
use crate::variator::loss::LossMap;
use crate::variator::shift::ShiftModel;
use crate::variator::traction::TractionMap;
use crate::vehicle::{RoadLoad, Vehicle};

/// Everything the right-hand side needs, precomputed.
#[derive(Debug, Clone)]
pub struct Model {
    pub gear: GearSet,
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
    pub engine: Engine,
    pub speed_controller: SpeedController,
    pub vehicle: Vehicle,
    pub inertia_out_kg_m2: f64,
    pub road: RoadLoad,
    pub params: Parameters,
}

/// Field checks, each naming the full path of what it checks.
struct Check<'a> {
    prefix: &'a str,
}

impl Check<'_> {
    fn path(&self, name: &str) -> String {
        format!("{}.{}", self.prefix, name)
    }

    fn finite(&self, name: &str, v: f64) -> Result<f64, ValidationError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(ValidationError::new(
                self.path(name),
                "must be a finite number",
            ))
        }
    }

    fn positive(&self, name: &str, v: f64) -> Result<f64, ValidationError> {
        if self.finite(name, v)? > 0.0 {
            Ok(v)
        } else {
            Err(ValidationError::new(self.path(name), "must be > 0"))
        }
    }

    fn non_negative(&self, name: &str, v: f64) -> Result<f64, ValidationError> {
        if self.finite(name, v)? >= 0.0 {
            Ok(v)
        } else {
            Err(ValidationError::new(self.path(name), "must be >= 0"))
        }
    }

    fn within(&self, name: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ValidationError> {
        if (lo..=hi).contains(&self.finite(name, v)?) {
            Ok(v)
        } else {
            Err(ValidationError::new(
                self.path(name),
                format!("must be within [{lo}, {hi}]"),
            ))
        }
    }

    fn greater(&self, name: &str, v: f64, other: &str, bound: f64) -> Result<f64, ValidationError> {
        if self.finite(name, v)? > bound {
            Ok(v)
        } else {
            Err(ValidationError::new(
                self.path(name),
                format!("must be > {other} ({bound})"),
            ))
        }
    }
}

impl Model {
    /// Validate a parameter set (fields named from `parameters.`) and build the model.
    pub fn new(params: &Parameters) -> Result<Self, ValidationError> {
        let p = params;
        let c = Check {
            prefix: "parameters.transmission",
        };
        let gear = GearSet {
            planetary_ratio: c.within(
                "planetary_ratio",
                p.transmission.planetary_ratio,
                0.1,
                20.0,
            )?,
            chain_ratio: c.within("chain_ratio", p.transmission.chain_ratio, 0.01, 10.0)?,
        };
        let r_gn = gear.ratio_geared_neutral();

        let v = &p.variator;
        let c = Check {
            prefix: "parameters.variator",
        };
        let ratio_min = c.positive("ratio_min", v.ratio_min)?;
        let ratio_max = c.greater("ratio_max", v.ratio_max, "ratio_min", ratio_min)?;
        if !(ratio_min < r_gn && r_gn < ratio_max) {
            return Err(ValidationError::new(
                "parameters.variator.ratio_min",
                format!(
                    "ratio limits [{ratio_min}, {ratio_max}] must contain the geared-neutral ratio \
                     r_GN = (1 + planetary_ratio) chain_ratio = {r_gn}"
                ),
            ));
        }
        let beta = c.within("sheave_half_angle_rad", v.sheave_half_angle_rad, 0.01, 0.5)?;
        let geometry = BeltGeometry {
            center_distance_m: c.positive("center_distance_m", v.center_distance_m)?,
            belt_length_m: c.positive("belt_length_m", v.belt_length_m)?,
        };
        let radius = RadiusMap::new(&geometry, ratio_min, ratio_max).map_err(|e| {
            ValidationError::new("parameters.variator.belt_length_m", e.to_string())
        })?;
        let traction = TractionMap::new(&v.traction)
            .map_err(|e| ValidationError::new("parameters.variator.traction", e.to_string()))?;
        let loss = LossMap::new(&v.torque_loss)
            .map_err(|e| ValidationError::new("parameters.variator.torque_loss", e.to_string()))?;
        let cylinder_pri = PulleyCylinder {
            area_m2: c.positive("area_pri_m2", v.area_pri_m2)?,
            centrifugal_n_s2: c.non_negative("centrifugal_pri_n_s2", v.centrifugal_pri_n_s2)?,
            spring_n: c.non_negative("spring_pri_n", v.spring_pri_n)?,
        };
        let cylinder_sec = PulleyCylinder {
            area_m2: c.positive("area_sec_m2", v.area_sec_m2)?,
            centrifugal_n_s2: c.non_negative("centrifugal_sec_n_s2", v.centrifugal_sec_n_s2)?,
            spring_n: c.non_negative("spring_sec_n", v.spring_sec_n)?,
        };
        let pressure_min_pa = c.non_negative("pressure_min_pa", v.pressure_min_pa)?;
        let pressure_max_pa = c.greater(
            "pressure_max_pa",
            v.pressure_max_pa,
            "pressure_min_pa",
            pressure_min_pa,
        )?;
        let hydraulic_time_constant_s = c.within(
            "hydraulic_time_constant_s",
            v.hydraulic_time_constant_s,
            1e-3,
            10.0,
        )?;
        let shift = ShiftModel {
            gain_per_n_rad: c.within(
                "shift_gain_per_n_rad",
                v.shift_gain_per_n_rad,
                1e-12,
                1e-3,
            )?,
            kappa_log_coefficient: c.finite("kappa_log_coefficient", v.kappa_log_coefficient)?,
        };
        for r in [ratio_min, ratio_max] {
            if shift.kappa(r) <= 0.1 {
                return Err(ValidationError::new(
                    "parameters.variator.kappa_log_coefficient",
                    format!(
                        "gives a thrust ratio kappa = {} <= 0.1 at ratio {r}",
                        shift.kappa(r)
                    ),
                ));
            }
        }

        let e = &p.engine;
        let c = Check {
            prefix: "parameters.engine",
        };
        let full_load = Table1::new(
            e.full_load_speed_rad_s.clone(),
            e.full_load_torque_nm.clone(),
        )
        .map_err(|err| {
            ValidationError::new("parameters.engine.full_load_speed_rad_s", err.to_string())
        })?;
        if let Some(i) = e.full_load_torque_nm.iter().position(|&t| t < 0.0) {
            return Err(ValidationError::new(
                format!("parameters.engine.full_load_torque_nm[{i}]"),
                "must be >= 0",
            ));
        }
        let engine = Engine {
            inertia_kg_m2: c.positive("inertia_kg_m2", e.inertia_kg_m2)?,
            full_load,
            drag_torque_nm: c.non_negative("drag_torque_nm", e.drag_torque_nm)?,
            drag_torque_per_rad_s: c
                .non_negative("drag_torque_per_rad_s", e.drag_torque_per_rad_s)?,
            torque_time_constant_s: c.within(
                "torque_time_constant_s",
                e.torque_time_constant_s,
                1e-3,
                10.0,
            )?,
        };
        let idle = c.positive("idle_speed_rad_s", e.idle_speed_rad_s)?;
        c.greater(
            "speed_max_rad_s",
            e.speed_max_rad_s,
            "idle_speed_rad_s",
            idle,
        )?;
        let speed_controller = SpeedController {
            kp_nm_s_per_rad: c.positive("speed_kp_nm_s_per_rad", e.speed_kp_nm_s_per_rad)?,
            ki_nm_per_rad: c.non_negative("speed_ki_nm_per_rad", e.speed_ki_nm_per_rad)?,
            tracking_time_constant_s: c.within(
                "speed_tracking_time_constant_s",
                e.speed_tracking_time_constant_s,
                1e-3,
                100.0,
            )?,
        };

        let w = &p.vehicle;
        let c = Check {
            prefix: "parameters.vehicle",
        };
        let vehicle = Vehicle {
            mass_kg: c.positive("mass_kg", w.mass_kg)?,
            wheel_radius_m: c.positive("wheel_radius_m", w.wheel_radius_m)?,
            final_drive_ratio: c.positive("final_drive_ratio", w.final_drive_ratio)?,
            rolling_resistance_coefficient: c.within(
                "rolling_resistance_coefficient",
                w.rolling_resistance_coefficient,
                0.0,
                0.5,
            )?,
            drag_area_m2: c.non_negative("drag_area_m2", w.drag_area_m2)?,
            air_density_kg_m3: c.non_negative("air_density_kg_m3", w.air_density_kg_m3)?,
            wheel_inertia_kg_m2: c.non_negative("wheel_inertia_kg_m2", w.wheel_inertia_kg_m2)?,
            brake_torque_capacity_wheel_nm: c.non_negative(
                "brake_torque_capacity_wheel_nm",
                w.brake_torque_capacity_wheel_nm,
            )?,
            grade_rad: c.within("grade_rad", w.grade_rad, -0.5, 0.5)?,
        };

        let k = &p.controller;
        let c = Check {
            prefix: "parameters.controller",
        };
        c.within("slip_setpoint", k.slip_setpoint, 1e-4, 0.2)?;
        c.positive("slip_gain_n", k.slip_gain_n)?;
        let f_min = c.positive("clamp_force_min_n", k.clamp_force_min_n)?;
        c.greater(
            "clamp_force_max_n",
            k.clamp_force_max_n,
            "clamp_force_min_n",
            f_min,
        )?;

        let s = &p.sensor;
        let c = Check {
            prefix: "parameters.sensor",
        };
        c.within("slip_offset", s.slip_offset, -0.1, 0.1)?;
        c.within("slip_noise_std", s.slip_noise_std, 0.0, 0.1)?;
        c.within("slip_noise_interval_s", s.slip_noise_interval_s, 1e-3, 1.0)?;

        let c = Check {
            prefix: "parameters.solver",
        };
        c.within("rtol", p.solver.rtol, 1e-12, 1e-2)?;
        c.within("atol", p.solver.atol, 1e-14, 1e-2)?;

        Ok(Self {
            gear,
            ratio_min,
            ratio_max,
            cos_beta: beta.cos(),
            radius,
            traction,
            loss,
            cylinder_pri,
            cylinder_sec,
            pressure_min_pa,
            pressure_max_pa,
            hydraulic_time_constant_s,
            shift,
            engine,
            speed_controller,
            inertia_out_kg_m2: vehicle.inertia_out_kg_m2(),
            road: RoadLoad::new(&vehicle),
            vehicle,
            params: params.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(json: &str) -> ValidationError {
        let p: Parameters = serde_json::from_str(json).unwrap();
        Model::new(&p).unwrap_err()
    }

    #[test]
    fn defaults_build() {
        let m = Model::new(&Parameters::default()).unwrap();
        assert!((m.gear.ratio_geared_neutral() - 1.4).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_field() {
        let e = err_of(r#"{"vehicle": {"mass_kg": 0}}"#);
        assert_eq!(e.field, "parameters.vehicle.mass_kg");
        assert_eq!(e.to_string(), "parameters.vehicle.mass_kg must be > 0");
        assert_eq!(
            err_of(r#"{"variator": {"ratio_max": 0.3}}"#).field,
            "parameters.variator.ratio_max"
        );
        // r_GN = 3.5 * 0.4 = 1.4 outside [0.4, 1.2].
        let e = err_of(r#"{"variator": {"ratio_max": 1.2}}"#);
        assert!(e.message.contains("geared-neutral"), "{e}");
        assert_eq!(
            err_of(r#"{"variator": {"belt_length_m": 0.2}}"#).field,
            "parameters.variator.belt_length_m"
        );
        assert_eq!(
            err_of(r#"{"engine": {"inertia_kg_m2": -1}}"#).field,
            "parameters.engine.inertia_kg_m2"
        );
        assert_eq!(
            err_of(r#"{"engine": {"full_load_torque_nm": [1, 2]}}"#).field,
            "parameters.engine.full_load_speed_rad_s"
        );
        assert_eq!(
            err_of(r#"{"controller": {"slip_setpoint": 0.5}}"#).field,
            "parameters.controller.slip_setpoint"
        );
        let e = err_of(
            r#"{"variator": {"traction": {"ratio_geometric": [0.4, 2.3], "slip": [0, 0.1], "mu_eff": [[0, 0.1], [0, -0.1]]}}}"#,
        );
        assert_eq!(e.field, "parameters.variator.traction");
        assert!(e.message.contains("row 1"), "{e}");
    }
}
