//! Columnar signals of a run, named as CONTRACT.md, in a fixed order.

use serde::ser::{Serialize, SerializeMap, Serializer};

use super::dynamics::Point;

/// Every signal a result carries, in output order: the CONTRACT.md set first, then extras.
pub const SIGNAL_NAMES: &[&str] = &[
    "time_s",
    "engine_speed_rad_s",
    "engine_speed_setpoint_rad_s",
    "output_speed_rad_s",
    "secondary_speed_rad_s",
    "vehicle_speed_m_s",
    "vehicle_accel_m_s2",
    "ratio_geometric",
    "ratio_speed",
    "slip",
    "slip_setpoint",
    "mu_eff",
    "torque_engine_nm",
    "torque_in_nm",
    "torque_primary_nm",
    "torque_secondary_nm",
    "torque_out_nm",
    "torque_out_demand_nm",
    "torque_loss_nm",
    "torque_brake_nm",
    "torque_road_nm",
    "force_primary_n",
    "force_secondary_n",
    "force_clamp_ref_n",
    "power_engine_w",
    "power_primary_w",
    "power_secondary_w",
    "power_chain_w",
    "power_out_w",
    "power_loss_slip_w",
    "power_loss_torque_w",
    // Beyond the contract.
    "slip_measured",
    "brake",
    "pressure_primary_pa",
    "pressure_secondary_pa",
    "power_road_w",
    "power_brake_w",
];

/// Values of [`SIGNAL_NAMES`] at one sample, in the same order.
pub fn row(t: f64, p: &Point) -> [f64; SIGNAL_NAMES.len()] {
    [
        t,
        p.engine_speed_rad_s,
        p.engine_speed_setpoint_rad_s,
        p.output_speed_rad_s,
        p.secondary_speed_rad_s,
        p.vehicle_speed_m_s,
        p.vehicle_accel_m_s2,
        p.ratio_geometric,
        p.ratio_speed,
        p.slip,
        p.slip_setpoint,
        p.mu_eff,
        p.torque_engine_nm,
        p.torque_in_nm,
        p.torque_primary_nm,
        p.torque_secondary_nm,
        p.torque_out_nm,
        p.torque_out_demand_nm,
        p.torque_loss_nm,
        p.torque_brake_nm,
        p.torque_road_nm,
        p.force_primary_n,
        p.force_secondary_n,
        p.force_clamp_ref_n,
        p.power_engine_w,
        p.power_primary_w,
        p.power_secondary_w,
        p.power_chain_w,
        p.power_out_w,
        p.power_loss_slip_w,
        p.power_loss_torque_w,
        p.slip_measured,
        p.brake,
        p.pressure_primary_pa,
        p.pressure_secondary_pa,
        p.power_road_w,
        p.power_brake_w,
    ]
}

/// Signals as columns of equal length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Signals {
    columns: Vec<Vec<f64>>,
}

impl Signals {
    pub fn with_capacity(samples: usize) -> Self {
        Self {
            columns: SIGNAL_NAMES
                .iter()
                .map(|_| Vec::with_capacity(samples))
                .collect(),
        }
    }

    pub fn push(&mut self, t: f64, p: &Point) {
        for (col, v) in self.columns.iter_mut().zip(row(t, p)) {
            col.push(v);
        }
    }

    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Column by name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        SIGNAL_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// Samples `from..` as a new set of columns (a live frame).
    pub fn tail(&self, from: usize) -> Signals {
        Signals {
            columns: self
                .columns
                .iter()
                .map(|c| c[from.min(c.len())..].to_vec())
                .collect(),
        }
    }

    pub fn columns(&self) -> impl Iterator<Item = (&'static str, &[f64])> {
        SIGNAL_NAMES
            .iter()
            .copied()
            .zip(self.columns.iter().map(Vec::as_slice))
    }

    /// CSV: a header of the signal names, one row per sample.
    pub fn write_csv<W: std::io::Write>(&self, out: W) -> csv::Result<()> {
        // Numbers and the fixed signal names never need quotes: skip the per-field scan.
        let mut w = csv::WriterBuilder::new()
            .quote_style(csv::QuoteStyle::Never)
            .from_writer(out);
        w.write_record(SIGNAL_NAMES)?;
        // Shortest round-trip text by zmij (what serde_json uses, so CSV and JSON print the
        // same digits): std's Display of f64 made formatting most of the CSV path.
        let mut buf = zmij::Buffer::new();
        for i in 0..self.len() {
            for col in &self.columns {
                w.write_field(buf.format(col[i]))?;
            }
            w.write_record(None::<&[u8]>)?;
        }
        w.flush()?;
        Ok(())
    }
}

impl Serialize for Signals {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(SIGNAL_NAMES.len()))?;
        for (name, col) in self.columns() {
            m.serialize_entry(name, col)?;
        }
        m.end()
    }
}

/// Schema: an object of equal-length number arrays, one per name of [`SIGNAL_NAMES`].
impl utoipa::PartialSchema for Signals {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
        let column = || ArrayBuilder::new().items(ObjectBuilder::new().schema_type(Type::Number));
        let obj = SIGNAL_NAMES.iter().fold(
            ObjectBuilder::new().description(Some(
                "Columnar signals on a uniform time grid, equal lengths, SI units.",
            )),
            |b, name| b.property(*name, column()).required(*name),
        );
        obj.into()
    }
}

impl utoipa::ToSchema for Signals {}
