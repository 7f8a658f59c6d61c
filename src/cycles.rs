//! Drive cycles: speed traces `v_ref(t)` the driver model follows (MODEL.md §12). The
//! shipped regulatory traces are embedded (`data/cycles/`, with their sources and checksums);
//! a user's trace is validated element by element.

use serde::{Deserialize, Serialize};

use crate::error::ValidationError;

/// The shipped traces: name and CSV (`time_s,speed_m_s`, 1 Hz).
const SHIPPED: &[(&str, &str)] = &[
    (
        "wltc_class3b",
        include_str!("../data/cycles/wltc_class3b.csv"),
    ),
    ("udds", include_str!("../data/cycles/udds.csv")),
    ("hwfet", include_str!("../data/cycles/hwfet.csv")),
    ("us06", include_str!("../data/cycles/us06.csv")),
    ("wltc_low3", include_str!("../data/cycles/wltc_low3.csv")),
];

/// Names of the shipped traces.
pub fn names() -> impl Iterator<Item = &'static str> {
    SHIPPED.iter().map(|(n, _)| *n)
}

/// A validated speed trace: strictly increasing times from 0, speeds within
/// `[0, SPEED_MAX_M_S]`, linear between points.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    pub time_s: Vec<f64>,
    pub speed_m_s: Vec<f64>,
}

/// Summary of a trace (`GET /api/v1/cycles`, `gncvt cycles`).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct CycleInfo {
    pub name: String,
    pub points: usize,
    pub duration_s: f64,
    /// Trapezoidal distance of the trace.
    pub distance_m: f64,
    pub speed_max_m_s: f64,
}

#[derive(Deserialize)]
struct Row {
    time_s: f64,
    speed_m_s: f64,
}

/// One linear piece of a trace: `v_ref(t) = v0 + slope (t - t0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TracePiece {
    pub t0_s: f64,
    pub v0_m_s: f64,
    pub slope_m_s2: f64,
}

impl TracePiece {
    /// `v_ref(t)` and its slope.
    #[inline]
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        (
            self.v0_m_s + self.slope_m_s2 * (t_s - self.t0_s),
            self.slope_m_s2,
        )
    }
}

impl Trace {
    /// Most points a trace may have (bounds a request's work and memory).
    pub const MAX_POINTS: usize = 100_000;
    /// Highest speed a trace may ask for (250 km/h).
    pub const SPEED_MAX_M_S: f64 = 250.0 / 3.6;

    /// A shipped trace by name.
    pub fn shipped(name: &str) -> Option<Trace> {
        let (_, text) = SHIPPED.iter().find(|(n, _)| *n == name)?;
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let (mut time_s, mut speed_m_s) = (Vec::new(), Vec::new());
        for row in r.deserialize::<Row>() {
            let row = row.ok()?;
            time_s.push(row.time_s);
            speed_m_s.push(row.speed_m_s);
        }
        Trace::new(time_s, speed_m_s).ok()
    }

    /// Validates a trace; fields are named relative to the trace (`time_s[17]`).
    pub fn new(time_s: Vec<f64>, speed_m_s: Vec<f64>) -> Result<Trace, ValidationError> {
        if time_s.len() < 2 || time_s.len() > Self::MAX_POINTS {
            return Err(ValidationError::new(
                "time_s",
                format!(
                    "must have 2 to {} points, has {}",
                    Self::MAX_POINTS,
                    time_s.len()
                ),
            ));
        }
        if speed_m_s.len() != time_s.len() {
            return Err(ValidationError::new(
                "speed_m_s",
                format!(
                    "has {} points, time_s has {}",
                    speed_m_s.len(),
                    time_s.len()
                ),
            ));
        }
        if time_s[0] != 0.0 {
            return Err(ValidationError::new(
                "time_s[0]",
                "must be 0 (the trace starts with the run)",
            ));
        }
        for i in 1..time_s.len() {
            if !(time_s[i].is_finite() && time_s[i] > time_s[i - 1]) {
                return Err(ValidationError::new(
                    format!("time_s[{i}]"),
                    format!(
                        "must be finite and greater than time_s[{}] ({})",
                        i - 1,
                        time_s[i - 1]
                    ),
                ));
            }
        }
        // The run starts at rest in equilibrium (MODEL.md §10's start): a trace that starts
        // moving would be followed from rest, its first seconds not what was asked (a
        // GN-CVT's C1 could not even carry the driver's demand for it).
        if speed_m_s.first().is_some_and(|&v| v != 0.0) {
            return Err(ValidationError::new(
                "speed_m_s[0]",
                "must be 0: the car starts at rest (begin the trace with a launch to its \
                 first speed)",
            ));
        }
        if let Some(i) = speed_m_s
            .iter()
            .position(|v| !(v.is_finite() && (0.0..=Self::SPEED_MAX_M_S).contains(v)))
        {
            return Err(ValidationError::new(
                format!("speed_m_s[{i}]"),
                format!("must be within [0, {:.2}] m/s", Self::SPEED_MAX_M_S),
            ));
        }
        Ok(Trace { time_s, speed_m_s })
    }

    pub fn duration_s(&self) -> f64 {
        *self.time_s.last().unwrap_or(&0.0)
    }

    /// Index of the segment holding `t_s` (clamped to the trace).
    #[inline]
    fn segment(&self, t_s: f64) -> usize {
        let k = self.time_s.partition_point(|&t| t <= t_s);
        k.clamp(1, self.time_s.len() - 1) - 1
    }

    /// `v_ref(t)` and its slope, linear between points, held after the end.
    #[inline]
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        self.at_since(t_s, t_s)
    }

    /// [`Trace::at`] on the piece that holds `t_from_s`, extended to `t_s`: within an
    /// integration segment starting at `t_from_s` (segments end at the points) the target is
    /// one smooth line up to and including the segment's end, where the next piece's slope
    /// would otherwise already apply. (It did: every step that ended on a point saw the next
    /// slope in its last stage, was rejected and halved towards the point, 40 % of all steps.)
    #[inline]
    pub fn at_since(&self, t_s: f64, t_from_s: f64) -> (f64, f64) {
        self.piece_since(t_from_s).at(t_s)
    }

    /// The line the target follows from `t_from_s` on (to the next point): what an
    /// integration segment evaluates, looked up once for the segment instead of at every
    /// evaluation of the right-hand side (the search was an eighth of a cycle's run time).
    pub fn piece_since(&self, t_from_s: f64) -> TracePiece {
        if t_from_s >= self.duration_s() {
            let v = *self.speed_m_s.last().unwrap_or(&0.0);
            return TracePiece {
                t0_s: t_from_s,
                v0_m_s: v,
                slope_m_s2: 0.0,
            };
        }
        let k = self.segment(t_from_s);
        let (t0, t1) = (self.time_s[k], self.time_s[k + 1]);
        let (v0, v1) = (self.speed_m_s[k], self.speed_m_s[k + 1]);
        TracePiece {
            t0_s: t0,
            v0_m_s: v0,
            slope_m_s2: (v1 - v0) / (t1 - t0),
        }
    }

    /// Trapezoidal distance up to `t_s`; past the last point the target holds its last
    /// speed (as the driver follows it), and so does the distance (a run longer than its
    /// trace reported only the trace's own distance while the car drove on behind it).
    pub fn distance_to_m(&self, t_s: f64) -> f64 {
        let mut d = 0.0;
        for k in 1..self.time_s.len() {
            let (t0, t1) = (self.time_s[k - 1], self.time_s[k].min(t_s));
            if t1 <= t0 {
                break;
            }
            let (v0, _) = self.at(t0);
            let (v1, _) = self.at(t1);
            d += 0.5 * (v0 + v1) * (t1 - t0);
        }
        let t_last_s = self.duration_s();
        if t_s > t_last_s {
            d += self.at(t_last_s).0 * (t_s - t_last_s);
        }
        d
    }

    pub fn info(&self, name: &str) -> CycleInfo {
        CycleInfo {
            name: name.to_string(),
            points: self.time_s.len(),
            duration_s: self.duration_s(),
            distance_m: self.distance_to_m(self.duration_s()),
            speed_max_m_s: self.speed_m_s.iter().cloned().fold(0.0, f64::max),
        }
    }

    /// The trace as CSV (`time_s,speed_m_s`).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("time_s,speed_m_s\n");
        for (t, v) in self.time_s.iter().zip(&self.speed_m_s) {
            s.push_str(&format!("{t},{v}\n"));
        }
        s
    }
}

/// Every shipped trace's summary.
pub fn shipped_infos() -> Vec<CycleInfo> {
    names()
        .filter_map(|n| Trace::shipped(n).map(|t| t.info(n)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_keeps_its_piece_up_to_its_end() {
        let tr = Trace::shipped("udds").unwrap();
        // Between points: the same as `at`.
        assert_eq!(tr.at_since(20.5, 20.0), tr.at(20.5));
        // At the segment's end (the next point) the value is the point's, the slope still
        // the piece's, where `at` has the next piece's.
        let (v, slope) = tr.at_since(21.0, 20.0);
        assert!((v - tr.at(21.0).0).abs() < 1e-12);
        assert_eq!(slope, tr.at(20.5).1);
    }

    #[test]
    fn a_run_past_the_trace_counts_the_held_speed() {
        let tr = Trace::new(vec![0.0, 10.0], vec![0.0, 10.0]).unwrap();
        assert_eq!(tr.distance_to_m(5.0), 12.5);
        assert_eq!(tr.distance_to_m(10.0), 50.0);
        // The target holds 10 m/s after the last point, as the explicit [0, 10, 20] trace.
        assert_eq!(tr.distance_to_m(20.0), 150.0);
        let held = Trace::new(vec![0.0, 10.0, 20.0], vec![0.0, 10.0, 10.0]).unwrap();
        assert_eq!(held.distance_to_m(20.0), tr.distance_to_m(20.0));
    }

    #[test]
    fn shipped_traces_have_their_published_distances() {
        // data/cycles/README.md: distance km (trapezoid), duration, max km/h.
        let published = [
            ("hwfet", 16.507, 765.0, 96.4),
            ("udds", 11.990, 1369.0, 91.3),
            ("us06", 12.888, 600.0, 129.2),
            ("wltc_class3b", 23.266, 1800.0, 131.3),
            ("wltc_low3", 3.095, 589.0, 56.5),
        ];
        for (name, km, duration, kmh) in published {
            let info = Trace::shipped(name).unwrap().info(name);
            assert!(
                (info.distance_m / 1e3 - km).abs() < 1e-3 * km,
                "{name}: {info:?}"
            );
            assert_eq!(info.duration_s, duration, "{name}");
            assert!((info.speed_max_m_s * 3.6 - kmh).abs() < 0.1, "{name}");
        }
        assert_eq!(shipped_infos().len(), 5);
    }

    #[test]
    fn a_user_trace_is_checked_element_by_element() {
        let bad = |t: Vec<f64>, v: Vec<f64>| Trace::new(t, v).unwrap_err().field;
        assert_eq!(bad(vec![0.0, 1.0, 1.0], vec![0.0; 3]), "time_s[2]");
        assert_eq!(bad(vec![0.0, 1.0], vec![0.0, -1.0]), "speed_m_s[1]");
        assert_eq!(bad(vec![0.0, 1.0], vec![20.0, 20.0]), "speed_m_s[0]");
        assert_eq!(bad(vec![0.0, 1.0], vec![f64::NAN, 0.0]), "speed_m_s[0]");
        assert_eq!(bad(vec![0.0, 1.0], vec![0.0, f64::NAN]), "speed_m_s[1]");
        assert_eq!(bad(vec![1.0, 2.0], vec![0.0, 1.0]), "time_s[0]");
        assert_eq!(bad(vec![0.0], vec![0.0]), "time_s");
        assert_eq!(bad(vec![0.0, 1.0], vec![0.0]), "speed_m_s");
        let t = Trace::new(vec![0.0, 2.0, 4.0], vec![0.0, 4.0, 4.0]).unwrap();
        assert_eq!(t.at(1.0), (2.0, 2.0));
        assert_eq!(t.at(3.0), (4.0, 0.0));
        assert_eq!(t.at(9.0), (4.0, 0.0));
        assert_eq!(t.distance_to_m(4.0), 4.0 + 8.0);
    }
}
