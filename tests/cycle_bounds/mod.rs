//! The trace bounds of issue 10, shared by the GN-CVT's and the TC-CVT's cycle tests: distance
//! within 1 % of the trace's, speed-error RMS < 1.5 km/h, less than 3 % of the cycle more than
//! 2 km/h off the trace, macro slip (|s| > 6 %) for less than 0.5 s in total, fuel within
//! 4–9 L/100 km, energy residual < 1e-4 and every invariant on every sample; and the car
//! brakes as a driver does, never more than 1 m/s² harder than the trace's steepest
//! deceleration (a full brake at walking speed at every stop made every cycle's peak
//! deceleration 12–13 m/s²).

use gncvt::params::DrivelineKind;
use gncvt::sim::{SimulationRequest, SimulationResult, simulate};

/// Runs a shipped cycle on `driveline`, sampled every 0.1 s.
pub fn run_cycle(name: &str, driveline: DrivelineKind) -> SimulationResult {
    let mut req = SimulationRequest::named(name);
    req.parameters.driveline.kind = driveline;
    req.sample_interval_s = Some(0.1);
    simulate(&req).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Runs the request `req`; the run must succeed and hold every invariant on every sample
/// (MODEL.md §10). The messages name the request.
pub fn run_checked(req: &serde_json::Value) -> SimulationResult {
    let r = simulate(&SimulationRequest::from_json(&req.to_string()).unwrap())
        .unwrap_or_else(|e| panic!("{req}: {e}"));
    assert!(
        r.diagnostics.invariants.ok,
        "{req}: {:?}",
        r.diagnostics.invariants
    );
    r
}

/// Asserts every bound; the message names the cycle and the figure.
pub fn assert_follows_trace(name: &str, r: &SimulationResult) {
    let s = &r.summary;
    // A cycle has no demand step and its launches follow the trace: the step-response and
    // launch figures are null, not a number that reads like one (the TC-CVT's creep made
    // its time to 90 % torque 0 s; UDDS "reached 50 km/h" 90 s after its first launch).
    assert_eq!(
        (
            s.time_to_90pct_torque_s,
            s.time_0_50_kmh_s,
            s.launch_accel_mean_m_s2
        ),
        (None, None, None),
        "{name}"
    );
    let duration_s = *r
        .signals
        .column(gncvt::sim::signals::Signal::Time)
        .last()
        .unwrap();
    let trace_m = s.trace_distance_m.unwrap();
    assert!(
        (s.distance_m - trace_m).abs() < 0.01 * trace_m,
        "{name}: drove {} m of {trace_m} m",
        s.distance_m
    );
    let rms_kmh = s.trace_speed_error_rms_m_s.unwrap() * 3.6;
    assert!(rms_kmh < 1.5, "{name}: speed error RMS {rms_kmh} km/h");
    let off = s.trace_time_off_s.unwrap();
    assert!(
        off < 0.03 * duration_s,
        "{name}: {off} s of {duration_s} s off the trace"
    );
    assert!(
        s.time_macro_slip_s < 0.5,
        "{name}: {} s of macro slip",
        s.time_macro_slip_s
    );
    let fuel = s.fuel_l_per_100km.unwrap();
    assert!((4.0..=9.0).contains(&fuel), "{name}: {fuel} L/100 km");
    assert!(
        r.diagnostics.energy_residual_rel < 1e-4,
        "{name}: residual {}",
        r.diagnostics.energy_residual_rel
    );
    let trace_decel_m_s2 = trace_decel_max_m_s2(r);
    assert!(
        s.peak_decel_m_s2 < trace_decel_m_s2 + 1.0,
        "{name}: peak deceleration {} m/s², the trace's {trace_decel_m_s2} m/s²",
        s.peak_decel_m_s2
    );
    assert!(
        r.diagnostics.invariants.ok,
        "{name}: {:?}",
        r.diagnostics.invariants
    );
    assert_forces_match_the_signals(name, r);
    // The GN-CVT's upshifts can still pull back under a forward demand (README, known
    // limitations): checked on the TC-CVT, whose kickdowns did.
    if r.parameters.driveline.kind == gncvt::params::DrivelineKind::TcCvt {
        assert_a_driving_demand_never_pulls_back(name, r, 0.0);
    }
    // The engine idles steadily through every stop: its speed control keeps the load it
    // carries. With back-calculation the GN-CVT's integrator had taken up the proportional
    // part of a long saturation braking to WLTC's stop at 567 s, and when the setpoint fell
    // to idle at rest the command fell to the drag: 605 rpm (UDDS 1096 s: 703 rpm).
    let idle_rad_s = r.parameters.engine.idle_speed_rad_s;
    let engine = r.signals.column(gncvt::sim::signals::Signal::EngineSpeed);
    let lowest = engine.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        lowest > 0.9 * idle_rad_s,
        "{name}: the engine sagged to {lowest} rad/s, idle {idle_rad_s} rad/s"
    );
    // The delivered torque stays within the full-load and drag curves at the present speed
    // (the lagged torque state alone ran 5 % past the full-load curve on US06).
    let curves = gncvt::engine::Engine::try_from(&r.parameters.engine).unwrap();
    let torque = r.signals.column(gncvt::sim::signals::Signal::TorqueEngine);
    for (w, t) in engine.iter().zip(torque) {
        let (drag_nm, full_load_nm) = curves.torque_limits_nm(*w);
        assert!(
            *t <= full_load_nm + 1e-9 && *t >= drag_nm - 1e-9,
            "{name}: {t} N m at {w} rad/s, curves [{drag_nm}, {full_load_nm}]"
        );
    }
}

/// Wherever the driver demands more than 100 N m with the brake off, the output torque is
/// positive but for at most `allowed_s` of the run: the driveline never draws the car's
/// kinetic energy into a run-up under a driving demand. The TC-CVT's kickdown downshift
/// did, at the ratio gain alone (US06 at 298 s: -127 N m on a 0.05 s grid for 290 N m
/// demanded; with the full-load torques at 0.6, 26 s of the cycle).
pub fn assert_a_driving_demand_never_pulls_back(name: &str, r: &SimulationResult, allowed_s: f64) {
    use gncvt::sim::signals::Signal;
    let time = r.signals.column(Signal::Time);
    let torque = r.signals.column(Signal::TorqueOut);
    let demand = r.signals.column(Signal::TorqueOutDemand);
    let brake = r.signals.column(Signal::Brake);
    let dt_s = time[1] - time[0];
    let back: Vec<usize> = (0..time.len())
        .filter(|&i| demand[i] > 100.0 && brake[i] == 0.0 && torque[i] <= 0.0)
        .collect();
    assert!(
        back.len() as f64 * dt_s <= allowed_s,
        "{name}: the output pulls back under a driving demand for {} s, first at {} s ({} N m for {} N m)",
        back.len() as f64 * dt_s,
        time[back[0]],
        torque[back[0]],
        demand[back[0]]
    );
}

/// The trace's steepest deceleration on the run's signal grid.
pub fn trace_decel_max_m_s2(r: &SimulationResult) -> f64 {
    let target = r
        .signals
        .column(gncvt::sim::signals::Signal::VehicleSpeedTarget);
    let time = r.signals.column(gncvt::sim::signals::Signal::Time);
    (1..time.len())
        .map(|i| (target[i - 1] - target[i]) / (time[i] - time[i - 1]))
        .fold(0.0, f64::max)
}

/// The summary's pulley-force figures, taken on the integrator's steps, against the 0.1 s
/// signals: the means within 4 % of the grid's trapezoid means, the peak at least the
/// grid's largest force. The grid is the coarser quadrature here: it undersamples the
/// shift-force pulses of a tenth of a second or two (GN-CVT HWFET: the summary's mean
/// secondary force 7131.5 N, the 0.1 s grid's 6945.2 N, the 0.01 s grid's 7130.0 N).
pub fn assert_forces_match_the_signals(name: &str, r: &SimulationResult) {
    use gncvt::sim::signals::Signal;
    let s = &r.summary;
    let time = r.signals.column(Signal::Time);
    let grid_mean = |sig: Signal| {
        let y = r.signals.column(sig);
        let integral: f64 = (1..time.len())
            .map(|i| 0.5 * (y[i] + y[i - 1]) * (time[i] - time[i - 1]))
            .sum();
        integral / (time[time.len() - 1] - time[0])
    };
    for (figure, summary_n, sig) in [
        (
            "force_clamp_ref_mean_n",
            s.force_clamp_ref_mean_n,
            Signal::ForceClampRef,
        ),
        (
            "force_secondary_mean_n",
            s.force_secondary_mean_n,
            Signal::ForceSecondary,
        ),
    ] {
        let (mean, grid) = (summary_n.unwrap(), grid_mean(sig));
        assert!(
            (mean - grid).abs() < 0.04 * grid,
            "{name}: {figure} {mean} N, the 0.1 s grid's {grid} N"
        );
    }
    let grid_max = [Signal::ForcePrimary, Signal::ForceSecondary]
        .iter()
        .flat_map(|&sig| r.signals.column(sig).iter().copied())
        .fold(0.0, f64::max);
    assert!(
        s.force_pulley_max_n >= 0.99 * grid_max,
        "{name}: peak pulley force {} N, the grid's {grid_max} N",
        s.force_pulley_max_n
    );
}
