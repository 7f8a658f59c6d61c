//! The validated model: a [`Parameters`] set checked field by field and turned into the
//! physics objects the simulator evaluates. Each part is built by its own `TryFrom` beside
//! its type (the bounds are constants there); this only puts their fields under their
//! section's path and checks what involves two sections. Nothing reads the raw parameters
//! after this, so a value of this type cannot hold a negative mass, a belt that does not fit
//! or a GN point outside the ratio range.

use crate::clutch::ClutchSet;
use crate::control::SlipController;
use crate::converter::{TcControl, TorqueConverter};
use crate::driver::Driver;
use crate::engine::{Engine, SpeedController};
use crate::error::ValidationError;
use crate::fuel::FuelModel;
use crate::gearset::GearSet;
use crate::operating_line::OperatingLine;
use crate::params::{DrivelineKind, Parameters};
use crate::sensor::SensorModel;
use crate::sim::solver::SolverConfig;
use crate::variator::Variator;
use crate::vehicle::{RoadLoad, Vehicle};

/// Everything the right-hand side needs, precomputed.
#[derive(Debug, Clone)]
pub struct Model {
    pub gear: GearSet,
    pub variator: Variator,
    pub engine: Engine,
    pub speed_controller: SpeedController,
    pub vehicle: Vehicle,
    pub inertia_out_kg_m2: f64,
    pub road: RoadLoad,
    pub slip_controller: SlipController,
    pub sensor: SensorModel,
    pub solver: SolverConfig,
    pub clutches: ClutchSet,
    pub operating_line: OperatingLine,
    pub fuel: FuelModel,
    pub driver: Driver,
    pub driveline: DrivelineKind,
    /// The TC-CVT's converter and control (validated whatever the driveline, so a
    /// comparison of both never fails on one half).
    pub converter: TorqueConverter,
    pub tc_control: TcControl,
}

/// Builds one part from its section, naming its fields from `parameters.<section>`.
fn part<'a, P, T>(section: &str, p: &'a P) -> Result<T, ValidationError>
where
    T: TryFrom<&'a P, Error = ValidationError>,
{
    T::try_from(p).map_err(|e| e.under(&format!("parameters.{section}")))
}

impl TryFrom<&Parameters> for Model {
    type Error = ValidationError;

    /// Validate a parameter set (fields named from `parameters.`) and build the model.
    fn try_from(p: &Parameters) -> Result<Self, ValidationError> {
        let gear: GearSet = part("transmission", &p.transmission)?;
        let variator: Variator = part("variator", &p.variator)?;
        let r_gn = gear.ratio_geared_neutral();
        let (ratio_min, ratio_max) = (variator.ratio_min, variator.ratio_max);
        // The geared-neutral point is the GN-CVT's; the TC-CVT has no epicyclic gear
        // (`DrivelineKind::unread_parameters`), and its ratio range is its own. A comparison
        // still meets the check on its GN-CVT half.
        if p.driveline.kind == DrivelineKind::GnCvt && !(ratio_min < r_gn && r_gn < ratio_max) {
            // The end of the range the point lies beyond, and the gearing that puts it there.
            let (end, side) = if r_gn <= ratio_min {
                ("ratio_min", "at or above")
            } else {
                ("ratio_max", "at or below")
            };
            let gearing = format!(
                "gives the geared-neutral ratio r_GN = (1 + planetary_ratio) chain_ratio = {r_gn}, \
                 outside the variator's ratio limits [{ratio_min}, {ratio_max}]"
            );
            return Err(ValidationError::new(
                format!("parameters.variator.{end}"),
                format!(
                    "is {side} the geared-neutral ratio r_GN = (1 + planetary_ratio) chain_ratio \
                     = {r_gn}: the ratio limits [{ratio_min}, {ratio_max}] must contain it"
                ),
            )
            .or_at("parameters.transmission.chain_ratio", gearing.clone())
            .or_at("parameters.transmission.planetary_ratio", gearing));
        }
        let engine: Engine = part("engine", &p.engine)?;
        let operating_line = OperatingLine::new(&p.operating_line, &engine)
            .map_err(|e| e.under("parameters.operating_line"))?;
        let speed_controller = part("engine", &p.engine)?;
        let vehicle: Vehicle = part("vehicle", &p.vehicle)?;
        let converter: TorqueConverter = part("torque_converter", &p.torque_converter)?;
        // The TC-CVT's idle governor holds the engine at its idle: a lock-up that releases
        // only below idle never releases on a coast-down, and the governor drives the car
        // against the driver's brake through it (UDDS: 6.89 L/100 km at a 94 rad/s idle,
        // below the 94.25 release; 7.17 at 100 and 7.97 at 105, the brake taking 3.17 MJ
        // against 2.20).
        let (release, idle) = (
            converter.lockup_release_engine_speed_rad_s,
            engine.idle_speed_rad_s,
        );
        if p.driveline.kind == DrivelineKind::TcCvt
            && converter.lockup_capacity_nm > 0.0
            && release <= idle
        {
            let why = "the idle governor holds the engine at idle, so the lock-up would never \
                       release on a coast-down and the engine would push the car against the brake";
            return Err(ValidationError::new(
                "parameters.torque_converter.lockup_release_engine_speed_rad_s",
                format!(
                    "must be above the engine's idle (parameters.engine.idle_speed_rad_s = {idle}): \
                     {why}; raise it (and lockup_engine_speed_min_rad_s above it)"
                ),
            )
            .or_at(
                "parameters.engine.idle_speed_rad_s",
                format!(
                    "must be below the TC-CVT's lock-up release engine speed \
                     (parameters.torque_converter.lockup_release_engine_speed_rad_s = {release}): \
                     {why}; raise that (and lockup_engine_speed_min_rad_s above it) with the idle"
                ),
            ));
        }
        Ok(Self {
            gear,
            variator,
            engine,
            speed_controller,
            inertia_out_kg_m2: vehicle.inertia_out_kg_m2(),
            road: RoadLoad::new(&vehicle),
            vehicle,
            slip_controller: part("controller", &p.controller)?,
            sensor: part("sensor", &p.sensor)?,
            solver: part("solver", &p.solver)?,
            clutches: ClutchSet::new(&p.clutches, &p.mode_shift)
                .map_err(|e| e.under("parameters"))?,
            operating_line,
            fuel: part("fuel", &p.fuel)?,
            driver: part("driver", &p.driver)?,
            driveline: p.driveline.kind,
            converter,
            tc_control: part("tc_cvt_control", &p.tc_cvt_control)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(json: &str) -> ValidationError {
        let p: Parameters = serde_json::from_str(json).unwrap();
        Model::try_from(&p).unwrap_err()
    }

    #[test]
    fn defaults_build() {
        let m = Model::try_from(&Parameters::default()).unwrap();
        assert!((m.gear.ratio_geared_neutral() - 1.4).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_field() {
        let e = err_of(r#"{"vehicle": {"mass_kg": 0}}"#);
        assert_eq!(e.field, "parameters.vehicle.mass_kg");
        assert_eq!(e.to_string(), "parameters.vehicle.mass_kg must be > 0");
        // r_GN = 3.5 * 0.4 = 1.4 outside [0.4, 1.2].
        let e = err_of(r#"{"variator": {"ratio_max": 1.2}}"#);
        assert!(e.message.contains("geared-neutral"), "{e}");
        for (json, field) in [
            (r#"{"variator": {"ratio_max": 0.3}}"#, "variator.ratio_max"),
            (
                r#"{"variator": {"belt_length_m": 0.2}}"#,
                "variator.belt_length_m",
            ),
            (
                r#"{"engine": {"inertia_kg_m2": -1}}"#,
                "engine.inertia_kg_m2",
            ),
            // Without the request's JSON, a rule over two fields names its own.
            (
                r#"{"engine": {"full_load_torque_nm": [1, 2]}}"#,
                "engine.full_load_torque_nm",
            ),
            (
                r#"{"engine": {"full_load_torque_nm": [1, 2, 3, 4, 5, 6, -1]}}"#,
                "engine.full_load_torque_nm[6]",
            ),
            (
                r#"{"controller": {"slip_setpoint": 0.5}}"#,
                "controller.slip_setpoint",
            ),
            (
                r#"{"sensor": {"slip_noise_std": 1}}"#,
                "sensor.slip_noise_std",
            ),
            (r#"{"solver": {"rtol": 1}}"#, "solver.rtol"),
            (
                r#"{"transmission": {"chain_ratio": 0}}"#,
                "transmission.chain_ratio",
            ),
        ] {
            assert_eq!(err_of(json).field, format!("parameters.{field}"), "{json}");
        }
        // The geometry fault keeps its type under the field.
        let e = err_of(r#"{"variator": {"belt_length_m": 0.2}}"#);
        assert!(
            matches!(e.cause, Some(crate::error::DomainError::Geometry(_))),
            "{e:?}"
        );
        let e = err_of(
            r#"{"variator": {"traction": {"ratio_geometric": [0.4, 2.3], "slip": [0, 0.1], "mu_eff": [[0, 0.1], [0, -0.1]]}}}"#,
        );
        assert_eq!(e.field, "parameters.variator.traction.mu_eff[1][1]");
        assert_eq!(e.message, "must be >= 0");
        assert!(
            matches!(e.cause, Some(crate::error::DomainError::Traction(_))),
            "{e:?}"
        );
    }
}
