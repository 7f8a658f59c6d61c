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
///
/// One flat, column-major buffer: column `c` holds its samples at
/// `data[c * stride .. c * stride + len]`, `stride` being the capacity per column. A sample is
/// then 37 stores at a fixed stride instead of 37 `Vec` pushes (each loading its own pointer,
/// length and capacity), which had made recording the output a tenth of a run.
#[derive(Debug, Clone)]
pub struct Signals {
    data: Vec<f64>,
    stride: usize,
    len: usize,
}

impl Default for Signals {
    fn default() -> Self {
        Self::with_capacity(0)
    }
}

impl PartialEq for Signals {
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len && self.columns().zip(other.columns()).all(|(a, b)| a.1 == b.1)
    }
}

impl Signals {
    pub fn with_capacity(samples: usize) -> Self {
        let stride = samples.max(1);
        Self {
            data: vec![0.0; SIGNAL_NAMES.len() * stride],
            stride,
            len: 0,
        }
    }

    pub fn push(&mut self, t: f64, p: &Point) {
        if self.len == self.stride {
            self.grow();
        }
        let k = self.len;
        for (col, v) in self.data.chunks_exact_mut(self.stride).zip(row(t, p)) {
            col[k] = v;
        }
        self.len += 1;
    }

    /// Doubles the capacity per column (a run reserves its exact sample count, so only
    /// callers that push beyond it get here).
    #[cold]
    fn grow(&mut self) {
        let mut bigger = Self::with_capacity(2 * self.stride);
        for (to, from) in bigger
            .data
            .chunks_exact_mut(bigger.stride)
            .zip(self.data.chunks_exact(self.stride))
        {
            to[..self.len].copy_from_slice(&from[..self.len]);
        }
        bigger.len = self.len;
        *self = bigger;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn column(&self, i: usize) -> &[f64] {
        &self.data[i * self.stride..i * self.stride + self.len]
    }

    /// Column by name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        SIGNAL_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.column(i))
    }

    /// Samples `from..` as a new set of columns (a live frame).
    pub fn tail(&self, from: usize) -> Signals {
        self.range(from, self.len)
    }

    /// Samples `from..to` (clamped to what there is) as a new set of columns.
    pub fn range(&self, from: usize, to: usize) -> Signals {
        let to = to.min(self.len);
        let from = from.min(to);
        let mut out = Signals::with_capacity(to - from);
        for (i, dst) in out.data.chunks_exact_mut(out.stride).enumerate() {
            dst[..to - from].copy_from_slice(&self.column(i)[from..to]);
        }
        out.len = to - from;
        out
    }

    /// Drops the samples from `len` on.
    pub fn truncate(&mut self, len: usize) {
        self.len = self.len.min(len);
    }

    pub fn columns(&self) -> impl Iterator<Item = (&'static str, &[f64])> {
        SIGNAL_NAMES
            .iter()
            .copied()
            .zip((0..SIGNAL_NAMES.len()).map(|i| self.column(i)))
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
        for i in 0..self.len {
            for c in 0..SIGNAL_NAMES.len() {
                w.write_field(buf.format(self.data[c * self.stride + i]))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn point(k: usize) -> Point {
        Point {
            torque_out_nm: -(k as f64),
            ..Point::default()
        }
    }

    #[test]
    fn columns_grow_past_the_reserve_and_frames_are_tails() {
        let mut s = Signals::with_capacity(2);
        for k in 0..5 {
            s.push(0.01 * k as f64, &point(k));
        }
        assert_eq!(s.len(), 5);
        assert_eq!(s.get("time_s").unwrap(), &[0.0, 0.01, 0.02, 0.03, 0.04]);
        assert_eq!(
            s.get("torque_out_nm").unwrap(),
            &[0.0, -1.0, -2.0, -3.0, -4.0]
        );
        assert!(s.get("no_such_signal").is_none());
        let tail = s.tail(3);
        assert_eq!(tail.len(), 2);
        assert_eq!(tail.get("torque_out_nm").unwrap(), &[-3.0, -4.0]);
        assert!(s.tail(9).is_empty());
        assert_eq!(s.range(1, 3).get("torque_out_nm").unwrap(), &[-1.0, -2.0]);
        assert!(s.range(4, 2).is_empty());
        let mut cut = s.clone();
        cut.truncate(2);
        assert_eq!(cut, s.range(0, 2));
        cut.push(0.02, &point(2));
        assert_eq!(cut, s.range(0, 3));
        assert_eq!(s.columns().count(), SIGNAL_NAMES.len());
        assert!(s.columns().all(|(_, c)| c.len() == 5));

        // Equal samples are equal signals, whatever the reserve.
        let mut t = Signals::with_capacity(100);
        for k in 0..5 {
            t.push(0.01 * k as f64, &point(k));
        }
        assert_eq!(s, t);
        t.push(0.05, &point(5));
        assert_ne!(s, t);
        let mut csv = Vec::new();
        s.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert_eq!(text.lines().count(), 6);
        assert!(text.lines().nth(2).unwrap().starts_with("0.01,"));
    }
}
