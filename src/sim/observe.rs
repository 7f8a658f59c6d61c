//! Summary figures observed on the integrator's own steps, not on the output grid, so they
//! do not depend on `sample_interval_s`: peaks and extremes at every accepted step, the
//! times a launch takes to 90 % torque and to 30/50/100 km/h located by Brent's method on
//! the dense output, the time in macro slip between located crossings, and the stall means
//! integrated over the last [`STALL_WINDOW_S`] of the braked standstill under demand that
//! precedes the launch (the steady stall).

use std::collections::VecDeque;

use super::dynamics::Point;

/// Settling time after the first demand before the stall window opens.
pub const STALL_SETTLE_S: f64 = 0.5;
/// The stall figures are the steady stall's: means over the last this long of the stall
/// window (all of it when it is shorter). A converter takes 1–2 s to settle at stall (its
/// engine runs up and its torque correction overshoots, 454 N m for 400 on `stall_compare`),
/// so a window from the settling time on reported the TC-CVT 4 % above its steady torque.
pub const STALL_WINDOW_S: f64 = 0.5;
/// Launch speeds whose times are reported (km/h).
pub const LAUNCH_SPEEDS_KMH: [f64; 3] = [30.0, 50.0, 100.0];
/// The index of 50 km/h in [`LAUNCH_SPEEDS_KMH`] (the launch heat's window ends there).
pub const TO_50_KMH: usize = 1;
/// Window of the mean launch acceleration.
pub const LAUNCH_WINDOW_S: f64 = 2.0;
/// Below this speed magnitude (m/s) the vehicle has no direction of motion for the peak
/// acceleration and deceleration (a stop or a start is located to about 1e-12 m/s).
pub const AT_REST_M_S: f64 = 1e-6;

/// Integrals over the steady stall ([`STALL_WINDOW_S`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StallIntegrals {
    pub duration_s: f64,
    pub torque_out_nm_s: f64,
    pub slip_abs_s: f64,
    pub power_variator_j: f64,
    pub power_engine_j: f64,
    pub engine_speed_rad_s_s: f64,
    /// Heat of the launch device: variator slip and torque loss, clutches, converter.
    pub heat_j: f64,
}

impl StallIntegrals {
    /// The trapezoid of `a` and `b`'s values over `dt_s`.
    fn add(&mut self, a: &StallValues, b: &StallValues, dt_s: f64) {
        let trap = |i: usize| 0.5 * (a.0[i] + b.0[i]) * dt_s;
        self.duration_s += dt_s;
        self.torque_out_nm_s += trap(0);
        self.slip_abs_s += trap(1);
        self.power_variator_j += trap(2);
        self.power_engine_j += trap(3);
        self.engine_speed_rad_s_s += trap(4);
        self.heat_j += trap(5);
    }

    /// The mean of an integral over the window, if it has any length.
    pub fn mean(&self, integral: f64) -> Option<f64> {
        mean_over(integral, self.duration_s)
    }
}

/// What the stall figures average, at one instant (in [`StallIntegrals`]' order).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct StallValues([f64; 6]);

impl StallValues {
    fn of(p: &Point) -> Self {
        let s = &p.sample;
        Self([
            s.torque_out_nm,
            s.slip.abs(),
            s.power_secondary_w.abs(),
            s.power_engine_w,
            s.engine_speed_rad_s,
            launch_device_heat_w(p),
        ])
    }

    /// The value on the straight line from `a` at `t0` to `b` at `t1`, at `t`.
    fn between(a: &Self, b: &Self, t0: f64, t1: f64, t: f64) -> Self {
        let f = (t - t0) / (t1 - t0);
        Self(std::array::from_fn(|i| a.0[i] + f * (b.0[i] - a.0[i])))
    }
}

/// The stall window's accepted steps (in the window, from its opening), as far back as the
/// steady stall reaches from the latest one: `(t0, t1, values at t0, values at t1)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StallWindow {
    pieces: VecDeque<(f64, f64, StallValues, StallValues)>,
}

impl StallWindow {
    fn push(&mut self, t0: f64, a: &Point, t1: f64, b: &Point) {
        self.pieces
            .push_back((t0, t1, StallValues::of(a), StallValues::of(b)));
        while self
            .pieces
            .front()
            .is_some_and(|&(_, end, _, _)| end <= t1 - STALL_WINDOW_S)
        {
            self.pieces.pop_front();
        }
    }

    /// Integrals over the last [`STALL_WINDOW_S`] of the window (all of it if shorter), the
    /// step the window starts in cut there on its trapezoid's straight line.
    pub fn steady(&self) -> StallIntegrals {
        let mut total = StallIntegrals::default();
        let Some(&(_, end, _, _)) = self.pieces.back() else {
            return total;
        };
        let start = end - STALL_WINDOW_S;
        for (t0, t1, a, b) in &self.pieces {
            if *t0 >= start {
                total.add(a, b, t1 - t0);
            } else if *t1 > start {
                total.add(&StallValues::between(a, b, *t0, *t1, start), b, t1 - start);
            }
        }
        total
    }
}

/// `f`'s trapezoid over a step of `dt_s` from `a` to `b`.
fn trapezoid(a: &Point, b: &Point, dt_s: f64, f: impl Fn(&Point) -> f64) -> f64 {
    0.5 * (f(a) + f(b)) * dt_s
}

/// An integral's mean over a duration, if it has any length.
fn mean_over(integral: f64, duration_s: f64) -> Option<f64> {
    (duration_s > 0.0).then(|| integral / duration_s)
}

/// Time integrals of the pulley forces over the whole run (trapezoids on the accepted
/// steps), for their means: what slip control saves on clamping and what the shifts add.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ForceIntegrals {
    pub duration_s: f64,
    /// The clamping force the controller commands (`force_clamp_ref_n`).
    pub clamp_ref_n_s: f64,
    /// The secondary pulley's force, on which the torque loss depends (MODEL.md §4).
    pub secondary_n_s: f64,
}

impl ForceIntegrals {
    fn add(&mut self, a: &Point, b: &Point, dt_s: f64) {
        self.duration_s += dt_s;
        self.clamp_ref_n_s += trapezoid(a, b, dt_s, |p| p.sample.force_clamp_ref_n);
        self.secondary_n_s += trapezoid(a, b, dt_s, |p| p.sample.force_secondary_n);
    }

    /// The mean of an integral over the run, if it has any length.
    pub fn mean(&self, integral: f64) -> Option<f64> {
        mean_over(integral, self.duration_s)
    }
}

/// What the summary needs of the run, updated at every accepted step.
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// When the output-torque demand first became non-zero, and its sign then.
    pub first_demand: Option<(f64, f64)>,
    /// The run follows setpoints (a scripted launch), not a speed trace.
    scripted: bool,
    /// When the vehicle first left standstill after it (or 0 when it starts moving).
    pub launch_s: Option<f64>,
    pub time_to_90pct_torque_s: Option<f64>,
    /// Times from the launch to each of [`LAUNCH_SPEEDS_KMH`].
    pub time_to_speed_s: [Option<f64>; 3],
    /// `|v|` at the end of the launch window, and when.
    pub launch_window_end: Option<(f64, f64)>,
    pub stall: StallWindow,
    /// Whether the stall window has closed (the launch happened).
    pub stall_closed: bool,
    pub peak_power_variator_w: f64,
    pub peak_power_engine_w: f64,
    pub peak_accel_m_s2: f64,
    pub peak_decel_m_s2: f64,
    pub max_abs_slip: f64,
    pub min_ratio_geometric: f64,
    /// Largest force on either pulley.
    pub force_pulley_max_n: f64,
    pub forces: ForceIntegrals,
    pub time_macro_slip_s: f64,
    /// Largest `|v - v_ref|` against a speed trace (0 without one).
    pub trace_error_max_m_s: f64,
    /// Time with `|v - v_ref|` above `thresholds.trace_off_m_s`.
    pub trace_time_off_s: f64,
    /// Heat of the launch device from the first launch to the end of the launch phase
    /// (GN-CVT: the first upshift; TC-CVT: the lock-up locking), and whether it ended.
    pub launch_heat_j: f64,
    /// The same heat from the launch to 50 km/h, while that speed is not reached.
    pub launch_heat_to_50_kmh_j: f64,
    pub launch_phase_over: bool,
    pub thresholds: Thresholds,
}

/// Where the time-above figures count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Slip magnitude beyond which the belt is in macro slip (`variator.macro_slip_threshold`,
    /// damage expected, MODEL.md §4).
    pub macro_slip: f64,
    /// A vehicle this far from its trace counts as off it (`driver.trace_off_speed_m_s`,
    /// 2 km/h in MODEL.md §12).
    pub trace_off_m_s: f64,
}

impl Observed {
    /// `scripted`: the run follows setpoints, not a speed trace.
    pub fn new(thresholds: Thresholds, scripted: bool) -> Self {
        Self {
            scripted,
            first_demand: None,
            launch_s: None,
            time_to_90pct_torque_s: None,
            time_to_speed_s: [None; 3],
            launch_window_end: None,
            stall: StallWindow::default(),
            stall_closed: false,
            peak_power_variator_w: 0.0,
            peak_power_engine_w: f64::NEG_INFINITY,
            peak_accel_m_s2: 0.0,
            peak_decel_m_s2: 0.0,
            max_abs_slip: 0.0,
            min_ratio_geometric: f64::INFINITY,
            force_pulley_max_n: 0.0,
            forces: ForceIntegrals::default(),
            time_macro_slip_s: 0.0,
            trace_error_max_m_s: 0.0,
            trace_time_off_s: 0.0,
            launch_heat_j: 0.0,
            launch_heat_to_50_kmh_j: 0.0,
            launch_phase_over: false,
            thresholds,
        }
    }
}

/// A scalar of the run at one instant, for locating where it crosses zero.
pub type Probe<'a> = dyn FnMut(f64) -> Option<Point> + 'a;

/// Where `f` crosses zero in `[t0, t1]` (it changes sign there), by Brent's method on the
/// dense output; `t1` if the location fails.
fn locate(t0: f64, t1: f64, f: impl Fn(&Point) -> f64, probe: &mut Probe) -> f64 {
    let mut g = |tau: f64| probe(tau).map_or(f64::NAN, |p| f(&p));
    let mut conv = roots::SimpleConvergency {
        eps: 1e-12 * t1.abs().max(1.0),
        max_iter: 100,
    };
    roots::find_root_brent(t0, t1, &mut g, &mut conv).unwrap_or(t1)
}

/// The vehicle's speed in km/h in the direction `sign` (the launch's: its first demand's).
/// A car that a grade rolls backwards under a forward demand is not launching: its
/// |speed| read 30 km/h at 8.17 s on `paper_fig8` at grade 0.5 rad.
fn speed_kmh(p: &Point, sign: f64) -> f64 {
    p.sample.vehicle_speed_m_s * sign * 3.6
}

impl Observed {
    /// The first instant of the run.
    pub fn start(&mut self, t_s: f64, p: &Point, moving: bool) {
        self.extremes(p);
        if p.sample.torque_out_demand_nm != 0.0 {
            self.first_demand = Some((t_s, p.sample.torque_out_demand_nm.signum()));
        }
        if moving {
            self.launch_s = Some(t_s);
        }
    }

    fn extremes(&mut self, p: &Point) {
        let s = &p.sample;
        self.peak_power_variator_w = self.peak_power_variator_w.max(s.power_secondary_w.abs());
        self.peak_power_engine_w = self.peak_power_engine_w.max(s.power_engine_w);
        // Speeding up or slowing down, in the direction the vehicle moves. At rest (the
        // instant a car stops, located on the output speed's zero) there is no direction:
        // the speed's rounding-error sign made the stop's braking a peak acceleration.
        if s.vehicle_speed_m_s.abs() > AT_REST_M_S {
            let along = s.vehicle_speed_m_s.signum() * s.vehicle_accel_m_s2;
            self.peak_accel_m_s2 = self.peak_accel_m_s2.max(along);
            self.peak_decel_m_s2 = self.peak_decel_m_s2.max(-along);
        }
        self.max_abs_slip = self.max_abs_slip.max(s.slip.abs());
        self.trace_error_max_m_s = self.trace_error_max_m_s.max(trace_error_m_s(p));
        self.min_ratio_geometric = self.min_ratio_geometric.min(s.ratio_geometric);
        self.force_pulley_max_n = self
            .force_pulley_max_n
            .max(s.force_primary_n)
            .max(s.force_secondary_n);
    }

    /// A demand that turned non-zero in the segment starting at `seg_start_s` (demand
    /// changes only at segment starts, or ramps from them).
    pub fn note_demand(&mut self, seg_start_s: f64, p: &Point) {
        if self.first_demand.is_none() && p.sample.torque_out_demand_nm != 0.0 {
            self.first_demand = Some((seg_start_s, p.sample.torque_out_demand_nm.signum()));
        }
    }

    /// The launch phase ended (the first upshift, or the lock-up locking).
    pub fn note_launch_phase_over(&mut self) {
        if self.launch_s.is_some() {
            self.launch_phase_over = true;
        }
    }

    /// The vehicle left standstill at `t_s` (an event).
    pub fn note_launch(&mut self, t_s: f64) {
        if self.launch_s.is_none() {
            self.launch_s = Some(t_s);
            self.stall_closed = true;
        }
    }

    /// An accepted step from `(t0, a)` to `(t1, b)` (both in the step's mode); `held` when
    /// the vehicle is held in it.
    pub fn step(
        &mut self,
        (t0, a): (f64, &Point),
        (t1, b): (f64, &Point),
        held: bool,
        probe: &mut Probe,
    ) {
        self.extremes(b);
        self.forces.add(a, b, t1 - t0);
        self.torque_crossing(t0, t1, b, probe);
        let th = self.thresholds;
        self.time_macro_slip_s +=
            time_above(t0, a, t1, b, |p| p.sample.slip.abs() - th.macro_slip, probe);
        self.trace_time_off_s += time_above(
            t0,
            a,
            t1,
            b,
            |p| trace_error_m_s(p) - th.trace_off_m_s,
            probe,
        );
        if self.launch_s.is_some() && !self.launch_phase_over {
            self.launch_heat_j += trapezoid(a, b, t1 - t0, launch_device_heat_w);
            // A scripted launch that ends before its upshift or lock-up (its demand lifted,
            // the brake on): its phase ends with the demand in the launch's direction.
            // Without this the window ran on through the stop (`launch_and_stop` at 1750 kg:
            // 43.6 kJ with 7.8 kJ of braking, against 31.2 kJ at 1500 kg, which upshifted).
            // On a speed trace the driver's demand dips to zero within a launch (the PI
            // against a creeping car), so a trace's launch phase ends at the shift alone.
            if let Some((_, sign)) = self.first_demand
                && self.scripted
                && b.sample.torque_out_demand_nm * sign <= 0.0
            {
                self.launch_phase_over = true;
            }
        }
        if let Some(tl) = self.launch_s {
            let sign = self.first_demand.map_or(1.0, |(_, sign)| sign);
            let speed_kmh = |p: &Point| speed_kmh(p, sign);
            let below_50 = self.time_to_speed_s[TO_50_KMH].is_none();
            let mut crossed_50_s = None;
            for (k, &kmh) in LAUNCH_SPEEDS_KMH.iter().enumerate() {
                if self.time_to_speed_s[k].is_none() && speed_kmh(b) >= kmh {
                    let tc = if speed_kmh(a) >= kmh {
                        t0
                    } else {
                        locate(t0, t1, |p| speed_kmh(p) - kmh, probe)
                    };
                    self.time_to_speed_s[k] = Some(tc - tl);
                    if k == TO_50_KMH {
                        crossed_50_s = Some(tc);
                    }
                }
            }
            // Up to 50 km/h: the whole step, or its part before the crossing (dense output).
            if below_50 {
                self.launch_heat_to_50_kmh_j += match crossed_50_s {
                    None => trapezoid(a, b, t1 - t0, launch_device_heat_w),
                    Some(tc) => {
                        let at =
                            probe(tc).map_or(launch_device_heat_w(b), |p| launch_device_heat_w(&p));
                        0.5 * (launch_device_heat_w(a) + at) * (tc - t0)
                    }
                };
            }
            let t_w = tl + LAUNCH_WINDOW_S;
            if self.launch_window_end.is_none() && t1 >= t_w && t0 <= t_w {
                let v =
                    probe(t_w).map_or(b.sample.vehicle_speed_m_s, |p| p.sample.vehicle_speed_m_s);
                self.launch_window_end = Some((t_w, v.abs()));
            }
        }
        if held && !self.stall_closed {
            self.stall_step(t0, a, t1, b, probe);
        }
    }

    fn torque_crossing(&mut self, t0: f64, t1: f64, b: &Point, probe: &mut Probe) {
        let Some((td, sign)) = self.first_demand else {
            return;
        };
        if self.time_to_90pct_torque_s.is_some() {
            return;
        }
        let g =
            |p: &Point| sign * p.sample.torque_out_nm - 0.9 * p.sample.torque_out_demand_nm.abs();
        if g(b) >= 0.0 && p_demand(b) {
            let t0 = t0.max(td);
            let at0 = probe(t0).map(|p| g(&p)).unwrap_or(-1.0);
            let tc = if at0 >= 0.0 {
                t0
            } else {
                locate(t0, t1, g, probe)
            };
            self.time_to_90pct_torque_s = Some(tc - td);
        }
    }

    fn stall_step(&mut self, t0: f64, a: &Point, t1: f64, b: &Point, probe: &mut Probe) {
        let Some((td, _)) = self.first_demand else {
            return;
        };
        let open = td + STALL_SETTLE_S;
        if t1 <= open || b.sample.torque_out_demand_nm == 0.0 {
            return;
        }
        if t0 < open {
            if let Some(p) = probe(open) {
                self.stall.push(open, &p, t1, b);
            }
        } else {
            self.stall.push(t0, a, t1, b);
        }
    }

    /// The mean launch acceleration: the speed gained over the launch window (or up to
    /// `t_end_s`, with `v_end` there, if the run ends first) over its length.
    pub fn launch_accel_mean_m_s2(&self, t_end_s: f64, v_end_m_s: f64) -> Option<f64> {
        let tl = self.launch_s?;
        let (t, v) = self.launch_window_end.unwrap_or((t_end_s, v_end_m_s.abs()));
        (t > tl).then(|| v / (t - tl))
    }
}

/// `|v - v_ref|` (just `|v|` without a trace: the caller only reports it with one).
fn trace_error_m_s(p: &Point) -> f64 {
    (p.sample.vehicle_speed_m_s - p.sample.vehicle_speed_target_m_s).abs()
}

/// Time of the step `[t0, t1]` in which `f > 0`, its crossings located on the dense output.
fn time_above(
    t0: f64,
    a: &Point,
    t1: f64,
    b: &Point,
    f: impl Fn(&Point) -> f64 + Copy,
    probe: &mut Probe,
) -> f64 {
    match (f(a) > 0.0, f(b) > 0.0) {
        (true, true) => t1 - t0,
        (false, true) => t1 - locate(t0, t1, f, probe),
        (true, false) => locate(t0, t1, f, probe) - t0,
        (false, false) => 0.0,
    }
}

/// The heat the launch device makes: the variator's slip and torque loss, the clutches
/// and the converter (MODEL.md §13).
pub fn launch_device_heat_w(p: &Point) -> f64 {
    let s = &p.sample;
    s.power_loss_slip_w + s.power_loss_torque_w + s.power_loss_clutch_w + s.power_loss_converter_w
}

fn p_demand(p: &Point) -> bool {
    p.sample.torque_out_demand_nm != 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stall_figures_are_the_last_half_second_of_the_window() {
        // The output torque falls linearly from 460 N m at t = 2.5 s to 400 at 3.5 s, then
        // holds to 4.0 s, in steps of 0.3 s (so one straddles the steady window's start).
        let at = |t: f64| {
            let mut p = Point::default();
            p.sample.torque_out_nm = if t < 3.5 {
                460.0 - 60.0 * (t - 2.5)
            } else {
                400.0
            };
            p.sample.engine_speed_rad_s = 100.0 * t;
            p
        };
        let mut w = StallWindow::default();
        assert_eq!(w.steady(), StallIntegrals::default(), "no step, no window");
        let ts = [2.5, 2.8, 3.1, 3.4, 3.7, 4.0];
        for k in 1..ts.len() {
            w.push(ts[k - 1], &at(ts[k - 1]), ts[k], &at(ts[k]));
        }
        // Older steps are dropped: only those reaching into [3.5, 4.0] stay.
        assert_eq!(w.pieces.len(), 2);
        let st = w.steady();
        assert!((st.duration_s - 0.5).abs() < 1e-12);
        // The straddling step [3.4, 3.7] (406 to 400 N m) is cut at 3.5 on its trapezoid's
        // line, at 404 N m: the step's own values, not the signal's 400 there.
        let line_3_5 = 406.0 + (400.0 - 406.0) * (0.1 / 0.3);
        let expect = 0.5 * (line_3_5 + 400.0) * 0.2 + 400.0 * 0.3;
        assert!(
            (st.torque_out_nm_s - expect).abs() < 1e-9,
            "{}",
            st.torque_out_nm_s
        );
        // A linear signal's mean over the window is its midpoint value.
        assert!((st.mean(st.engine_speed_rad_s_s).unwrap() - 375.0).abs() < 1e-9);
        // A window shorter than the steady one counts whole.
        let mut short = StallWindow::default();
        short.push(2.5, &at(2.5), 2.8, &at(2.8));
        assert!((short.steady().duration_s - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_force_means_are_trapezoids_over_the_steps() {
        // A ramp of the secondary force over two steps of unequal length, a constant clamping
        // reference: the means are the ramp's midpoint and the constant.
        let at = |f_sec: f64| {
            let mut p = Point::default();
            p.sample.force_secondary_n = f_sec;
            p.sample.force_clamp_ref_n = 3000.0;
            p
        };
        let mut f = ForceIntegrals::default();
        assert_eq!(f.mean(f.secondary_n_s), None, "no time, no mean");
        f.add(&at(1000.0), &at(2000.0), 0.25);
        f.add(&at(2000.0), &at(5000.0), 0.75);
        assert!((f.duration_s - 1.0).abs() < 1e-15);
        assert!((f.mean(f.secondary_n_s).unwrap() - (375.0 + 2625.0)).abs() < 1e-9);
        assert!((f.mean(f.clamp_ref_n_s).unwrap() - 3000.0).abs() < 1e-9);
    }
}
