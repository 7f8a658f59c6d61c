//! Fuel (MODEL.md §12): a Willans line on the indicated torque, or a user's fuel-rate map.

use crate::engine::Engine;
use crate::error::{Range, ValidationError};
use crate::params::FuelParams;
use crate::table::Table2;

/// How fuel rate follows from engine speed and torque.
#[derive(Debug, Clone)]
pub enum FuelMap {
    /// `m_f = max(0, T_eng + T_fric(w)) w / (e H_l)`: motoring burns nothing (fuel cut).
    Willans {
        indicated_efficiency: f64,
        lower_heating_value_j_kg: f64,
    },
    /// `fuel_rate_g_s(w, T_eng)`, clamped at the table's edges, never below 0.
    Table(Table2),
}

/// The validated fuel model.
#[derive(Debug, Clone)]
pub struct FuelModel {
    pub map: FuelMap,
    pub density_kg_l: f64,
}

impl FuelModel {
    /// Admissible indicated efficiency of the Willans line.
    pub const INDICATED_EFFICIENCY: Range = Range::new(0.05, 0.6);
    /// The fuel's lower heating value (J/kg): from below any engine fuel's (methanol 20
    /// MJ/kg) to above hydrogen's (120 MJ/kg). A positive value alone let 5e-324 through,
    /// and the fuel rate became infinite in a run answered 200 (schemathesis).
    pub const LOWER_HEATING_VALUE_J_KG: Range = Range::new(1e6, 2e8);
    /// The fuel's density (kg/L), for the volumes: liquids (LPG 0.51, gasoline 0.745, diesel
    /// 0.83) and gases compressed in a tank (hydrogen at 700 bar 0.042); a tiny positive
    /// value made the litres infinite.
    pub const DENSITY_KG_L: Range = Range::new(0.01, 2.0);
}

impl TryFrom<&FuelParams> for FuelModel {
    type Error = ValidationError;

    fn try_from(f: &FuelParams) -> Result<Self, ValidationError> {
        let map = match &f.fuel_rate_g_s {
            Some(t) => {
                if let Some((i, j)) = t
                    .fuel_rate_g_s
                    .iter()
                    .enumerate()
                    .find_map(|(i, row)| row.iter().position(|&v| v < 0.0).map(|j| (i, j)))
                {
                    return Err(ValidationError::new(
                        format!("fuel_rate_g_s.fuel_rate_g_s[{i}][{j}]"),
                        "must be >= 0",
                    ));
                }
                FuelMap::Table(
                    Table2::new(
                        "speed_rad_s",
                        t.speed_rad_s.clone(),
                        "torque_nm",
                        t.torque_nm.clone(),
                        &t.fuel_rate_g_s,
                    )
                    .map_err(|e| {
                        let at = e.location("fuel_rate_g_s");
                        ValidationError::caused_within("fuel_rate_g_s", at, e)
                    })?,
                )
            }
            None => FuelMap::Willans {
                indicated_efficiency: Self::INDICATED_EFFICIENCY
                    .check("indicated_efficiency", f.indicated_efficiency)?,
                lower_heating_value_j_kg: Self::LOWER_HEATING_VALUE_J_KG
                    .check("lower_heating_value_j_kg", f.lower_heating_value_j_kg)?,
            },
        };
        Ok(Self {
            map,
            density_kg_l: Self::DENSITY_KG_L.check("density_kg_l", f.density_kg_l)?,
        })
    }
}

impl FuelModel {
    /// Fuel mass rate (g/s) at engine speed `w` and engine (brake) torque `T_eng`.
    #[inline]
    pub fn rate_g_s(&self, engine: &Engine, omega_rad_s: f64, torque_engine_nm: f64) -> f64 {
        match &self.map {
            FuelMap::Willans {
                indicated_efficiency,
                lower_heating_value_j_kg,
            } => {
                let t_ind = torque_engine_nm + engine.friction_nm(omega_rad_s);
                1e3 * t_ind.max(0.0) * omega_rad_s.abs()
                    / (indicated_efficiency * lower_heating_value_j_kg)
            }
            FuelMap::Table(t) => t.eval(omega_rad_s, torque_engine_nm).max(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Parameters, RAD_S_PER_RPM};

    #[test]
    fn willans_idles_near_half_a_litre_an_hour_and_cuts_fuel_when_motoring() {
        let p = Parameters::default();
        let engine = Engine::try_from(&p.engine).unwrap();
        let fuel = FuelModel::try_from(&p.fuel).unwrap();
        let idle = 800.0 * RAD_S_PER_RPM;
        // At idle with no load the engine makes just its friction: ≈ 0.44 L/h (MODEL.md §12).
        let l_h = fuel.rate_g_s(&engine, idle, 0.0) * 3600.0 / 1e3 / fuel.density_kg_l;
        assert!((0.40..0.48).contains(&l_h), "{l_h} L/h");
        assert_eq!(
            fuel.rate_g_s(&engine, idle, engine.torque_min_nm(idle)),
            0.0
        );
        // BSFC at full load, 4000 rpm: about 255 g/kWh.
        let w = 4000.0 * RAD_S_PER_RPM;
        let t = engine.torque_max_nm(w);
        let bsfc = fuel.rate_g_s(&engine, w, t) * 3600.0 / (t * w / 1e3);
        assert!((240.0..270.0).contains(&bsfc), "{bsfc} g/kWh");
    }

    #[test]
    fn a_fuel_map_replaces_the_line_and_is_validated() {
        let mut p = Parameters::default();
        p.fuel.fuel_rate_g_s = Some(crate::params::FuelTableSpec {
            speed_rad_s: vec![80.0, 700.0],
            torque_nm: vec![-50.0, 200.0],
            fuel_rate_g_s: vec![vec![0.0, 2.0], vec![0.0, 8.0]],
        });
        let engine = Engine::try_from(&p.engine).unwrap();
        let fuel = FuelModel::try_from(&p.fuel).unwrap();
        assert!((fuel.rate_g_s(&engine, 390.0, 75.0) - 2.5).abs() < 1e-12);
        assert_eq!(fuel.rate_g_s(&engine, 390.0, -50.0), 0.0);
        if let Some(t) = p.fuel.fuel_rate_g_s.as_mut() {
            t.fuel_rate_g_s[1][0] = -1.0;
        }
        let e = FuelModel::try_from(&p.fuel).unwrap_err();
        assert_eq!(e.field, "fuel_rate_g_s.fuel_rate_g_s[1][0]");
        p.fuel.fuel_rate_g_s = None;
        p.fuel.indicated_efficiency = 0.9;
        let e = FuelModel::try_from(&p.fuel).unwrap_err();
        assert_eq!(e.field, "indicated_efficiency");
    }
}
