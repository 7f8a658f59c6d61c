//! Engine speed chosen as a powertrain controller does (`"auto"`, MODEL.md §12): the
//! operating line from the driver's demanded power, clamped to what the ratio range allows,
//! the shift-rate floor, and the power cap with its run-up reserve.

use crate::engine::Engine;
use crate::error::{Range, ValidationError};
use crate::params::OperatingLineParams;
use crate::table::Table1;

/// The validated operating line with its power envelope precomputed.
#[derive(Debug, Clone)]
pub struct OperatingLine {
    pub full_load_fraction: f64,
    pub driveline_efficiency: f64,
    pub power_cap_fraction: f64,
    pub run_up_time_s: f64,
    pub run_up_reserve_max_share: f64,
    /// The lowest speed that delivers a power: the inverse of the envelope (the most power
    /// the line's fraction of full load gives at a speed or below), see [`Self::new`].
    speed_for_power: Table1,
}

impl OperatingLine {
    pub const FULL_LOAD_FRACTION: Range = Range::new(0.1, 1.0);
    pub const DRIVELINE_EFFICIENCY: Range = Range::new(0.3, 1.0);
    pub const POWER_CAP_FRACTION: Range = Range::new(0.1, 1.0);
    pub const RUN_UP_TIME_S: Range = Range::new(0.01, 10.0);
    pub const RUN_UP_RESERVE_MAX_SHARE: Range = Range::new(0.0, 1.0);
    /// Grid points of the power envelope between idle and the top speed.
    const GRID: usize = 256;

    pub fn new(p: &OperatingLineParams, engine: &Engine) -> Result<Self, ValidationError> {
        let full_load_fraction =
            Self::FULL_LOAD_FRACTION.check("full_load_fraction", p.full_load_fraction)?;
        let (speed_rad_s, power_envelope_w) = Self::power_envelope(engine, full_load_fraction);
        let speed_for_power = inverse_envelope(&speed_rad_s, &power_envelope_w);
        Ok(Self {
            full_load_fraction,
            driveline_efficiency: Self::DRIVELINE_EFFICIENCY
                .check("driveline_efficiency", p.driveline_efficiency)?,
            power_cap_fraction: Self::POWER_CAP_FRACTION
                .check("power_cap_fraction", p.power_cap_fraction)?,
            run_up_time_s: Self::RUN_UP_TIME_S.check("run_up_time_s", p.run_up_time_s)?,
            run_up_reserve_max_share: Self::RUN_UP_RESERVE_MAX_SHARE
                .check("run_up_reserve_max_share", p.run_up_reserve_max_share)?,
            speed_for_power,
        })
    }

    /// Engine speeds from idle to the top setpoint and, at each, the most power the line's
    /// fraction of full load gives at that speed or below (non-decreasing, so "the lowest
    /// speed that delivers P" is its inverse).
    fn power_envelope(engine: &Engine, full_load_fraction: f64) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = (engine.idle_speed_rad_s, engine.speed_max_rad_s);
        let speed_rad_s: Vec<f64> = (0..Self::GRID)
            .map(|k| lo + (hi - lo) * k as f64 / (Self::GRID - 1) as f64)
            .collect();
        let mut best = 0.0f64;
        let power_envelope_w = speed_rad_s
            .iter()
            .map(|&w| {
                best = best.max(full_load_fraction * engine.torque_max_nm(w) * w);
                best
            })
            .collect();
        (speed_rad_s, power_envelope_w)
    }

    /// The lowest engine speed at which the line delivers `power_w` (idle for none, the
    /// maximum-power speed where no speed can).
    pub fn speed_for_power_rad_s(&self, power_w: f64) -> f64 {
        self.speed_for_power.eval(power_w)
    }

    /// The operating-line speed for an output-torque demand at output speed `w_out`
    /// (MODEL.md §12): `P_d = T_out,d w_out / eta` (only what drives the car counts).
    pub fn line_speed_rad_s(&self, torque_out_demand_nm: f64, omega_out_rad_s: f64) -> f64 {
        let p_d = (torque_out_demand_nm * omega_out_rad_s).max(0.0) / self.driveline_efficiency;
        self.speed_for_power_rad_s(p_d)
    }

    /// Largest output-torque demand magnitude the engine can carry at `w_in` with its
    /// run-up reserve towards `w_set` (MODEL.md §12), at output speed `w_out` (no cap at
    /// standstill).
    ///
    /// The reserve is at most `run_up_reserve_max_share` of the full-load torque, beyond
    /// MODEL.md: a setpoint far above the engine's speed made the reserve exceed the
    /// full-load torque and the cap zero, so a launch lost its demand as soon as the car
    /// moved, stopped, had it back at rest, and so on (`kickdown` with a 2 % slip setpoint:
    /// the shift-rate floor at about 4300 rpm, 225 N m of reserve against 149 N m at 1050
    /// rpm; the run exhausted its step budget at 1.17 s). Capped at half, the engine runs
    /// up in about 1 s instead of 0.3 s there; the named runs but `kickdown` (8.774 ->
    /// 8.764 s to 100 km/h) and the cycles do not change.
    pub fn torque_cap_nm(
        &self,
        engine: &Engine,
        omega_in_rad_s: f64,
        speed_setpoint_rad_s: f64,
        omega_out_rad_s: f64,
    ) -> f64 {
        if omega_out_rad_s == 0.0 {
            return f64::INFINITY;
        }
        let full_nm = engine.torque_max_nm(omega_in_rad_s);
        let reserve_nm = (engine.inertia_kg_m2 * (speed_setpoint_rad_s - omega_in_rad_s).max(0.0)
            / self.run_up_time_s)
            .min(self.run_up_reserve_max_share * full_nm);
        ((self.power_cap_fraction * (full_nm - reserve_nm)).max(0.0) * omega_in_rad_s
            / omega_out_rad_s.abs())
        .max(0.0)
    }
}

/// The envelope `P(w)` (non-decreasing on the grid `w`) inverted as a table `w(P)`, linear
/// between its points, as the lowest speed delivering a power: below the first power the
/// first speed, above the top the speed where the envelope first reaches it. A flat run
/// inside (power that does not grow with speed) is a step of the inverse, from the run's
/// first speed at its power to its last one a nanowatt above (the table's axis must
/// increase). A table, because a search of the envelope was a twelfth of a drive cycle's
/// run time (the table locates by bucket, see [`Table1`]).
fn inverse_envelope(speed_rad_s: &[f64], power_envelope_w: &[f64]) -> Table1 {
    let n = power_envelope_w.len().min(speed_rad_s.len());
    let top = power_envelope_w[..n].last().copied().unwrap_or(0.0);
    let mut power = Vec::with_capacity(n + 8);
    let mut speed = Vec::with_capacity(n + 8);
    let mut i = 0;
    while i < n {
        let p = power_envelope_w[i];
        let mut j = i;
        while j + 1 < n && power_envelope_w[j + 1] <= p {
            j += 1;
        }
        power.push(p);
        speed.push(speed_rad_s[i]);
        if j > i && p < top {
            let next = power_envelope_w[j + 1];
            power.push(p + (1e-9 + 1e-12 * p.abs()).min(0.5 * (next - p)));
            speed.push(speed_rad_s[j]);
        }
        i = j + 1;
    }
    if power.len() < 2 {
        // A flat envelope: every power maps to the first speed.
        let (p0, w0) = (power[0], speed[0]);
        power = vec![p0, p0 + 1.0];
        speed = vec![w0, w0];
    }
    Table1::new(power, speed).expect("an increasing, finite envelope")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Parameters, RAD_S_PER_RPM};

    #[test]
    fn the_line_is_lowest_speed_for_the_power() {
        let p = Parameters::default();
        let engine = Engine::try_from(&p.engine).unwrap();
        let line = OperatingLine::new(&p.operating_line, &engine).unwrap();
        let idle = engine.idle_speed_rad_s;
        assert_eq!(line.speed_for_power_rad_s(0.0), idle);
        assert_eq!(line.line_speed_rad_s(400.0, 0.0), idle, "stall at idle");
        // 20 kW: the speed where 0.85 T_full(w) w = 20 kW, found on the envelope.
        let w = line.speed_for_power_rad_s(20e3);
        let p_at = 0.85 * engine.torque_max_nm(w) * w;
        assert!((p_at - 20e3).abs() < 200.0, "{w} rad/s gives {p_at} W");
        // More than the engine has: the maximum-power speed (about 6250 rpm on the default
        // curve, between its 5500 and 6500 rpm points).
        let top = line.speed_for_power_rad_s(1e6);
        let power = |w: f64| engine.torque_max_nm(w) * w;
        let best = (0..=1000)
            .map(|k| idle + (engine.speed_max_rad_s - idle) * k as f64 / 1000.0)
            .fold(idle, |a, w| if power(w) > power(a) { w } else { a });
        assert!(
            (top - best).abs() < 5.0,
            "{} vs {} rpm",
            top / RAD_S_PER_RPM,
            best / RAD_S_PER_RPM
        );
        // Monotone in power.
        let mut last = 0.0;
        for k in 0..100 {
            let w = line.speed_for_power_rad_s(k as f64 * 1e3);
            assert!(w >= last);
            last = w;
        }
        // The cap: at 4000 rpm engine, 100 rad/s output, no reserve needed.
        let w_in = 4000.0 * RAD_S_PER_RPM;
        let cap = line.torque_cap_nm(&engine, w_in, w_in, 100.0);
        assert!((cap - 0.9 * 190.0 * w_in / 100.0).abs() < 1e-9);
        assert_eq!(line.torque_cap_nm(&engine, w_in, w_in, 0.0), f64::INFINITY);
        // The reserve: 0.2 kg m2 over 0.3 s per rad/s below the setpoint, at most half the
        // full-load torque. 30 rad/s short at 4000 rpm: 20 N m; 400 rad/s short: 95 N m
        // (half of 190), not 267 N m, which would leave the cap at zero.
        let w_out = 10.0;
        let cap_nm = |w_set: f64| line.torque_cap_nm(&engine, w_in, w_set, w_out);
        let expect = |reserve_nm: f64| 0.9 * (190.0 - reserve_nm) * w_in / w_out;
        assert!((cap_nm(w_in + 30.0) - expect(0.2 * 30.0 / 0.3)).abs() < 1e-9);
        assert!((cap_nm(w_in + 400.0) - expect(95.0)).abs() < 1e-9);
    }

    /// The search the table replaces: the first envelope point at or above the power.
    fn search(speed: &[f64], env: &[f64], power_w: f64) -> f64 {
        let k = env.partition_point(|&p| p < power_w);
        if k == 0 {
            return speed[0];
        }
        if k == env.len() {
            let top = env[env.len() - 1];
            return speed[env.partition_point(|&p| p < top)];
        }
        let (p0, p1) = (env[k - 1], env[k]);
        speed[k - 1] + (speed[k] - speed[k - 1]) * (power_w - p0) / (p1 - p0)
    }

    #[test]
    fn the_inverse_table_is_the_envelope_search() {
        // An envelope with an interior flat run (a power dip) and a flat top.
        let speed: Vec<f64> = (0..12).map(|k| 100.0 + 50.0 * k as f64).collect();
        let env = [
            10.0, 20.0, 30.0, 30.0, 30.0, 45.0, 60.0, 70.0, 80.0, 80.0, 80.0, 80.0,
        ]
        .map(|p| p * 1e3);
        let table = inverse_envelope(&speed, &env);
        for k in 0..=1000 {
            let p = k as f64 * 100.0;
            let (a, b) = (table.eval(p), search(&speed, &env, p));
            assert!((a - b).abs() < 1e-9, "{p} W: {a} vs {b}");
        }
        // The default engine's envelope too.
        let pr = Parameters::default();
        let engine = Engine::try_from(&pr.engine).unwrap();
        let line = OperatingLine::new(&pr.operating_line, &engine).unwrap();
        let (speed, env) =
            OperatingLine::power_envelope(&engine, pr.operating_line.full_load_fraction);
        for k in 0..=2000 {
            let p = k as f64 * 50.0;
            let (a, b) = (line.speed_for_power_rad_s(p), search(&speed, &env, p));
            assert!((a - b).abs() < 1e-9, "{p} W: {a} vs {b}");
        }
    }
}
