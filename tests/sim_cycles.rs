//! Drive cycles with the driver model (MODEL.md §12, issue 10): the shipped traces load with
//! their published figures, a user's trace is validated element by element, and the GN-CVT
//! follows WLTC class 3b, UDDS, HWFET and US06 within the bounds on distance, speed
//! error, time off the trace, macro slip and fuel, with its invariants and energy balance.

mod cycle_bounds;

use cycle_bounds::{assert_follows_trace, run_checked, run_cycle, trace_decel_max_m_s2};
use gncvt::params::DrivelineKind;
use gncvt::sim::events::ModeEventKind;
use gncvt::sim::signals::Signal;
use gncvt::sim::{SimulationRequest, simulate};
use serde_json::json;

/// A run of `req` whose invariants hold and whose macro slip is below `macro_slip_max_s`.
fn run_within(req: serde_json::Value, macro_slip_max_s: f64) -> gncvt::sim::SimulationResult {
    let r = run_checked(&req);
    assert!(
        r.summary.time_macro_slip_s < macro_slip_max_s,
        "{req}: macro slip {} s",
        r.summary.time_macro_slip_s
    );
    r
}

#[test]
fn wltc_class3b_is_followed_on_the_operating_line() {
    let r = run_cycle("cycle_wltc_class3b", DrivelineKind::GnCvt);
    let s = &r.summary;
    let trace_m = s.trace_distance_m.unwrap();
    assert!(
        (trace_m - 23_266.0).abs() < 0.001 * 23_266.0,
        "trace {trace_m} m"
    );
    assert_follows_trace("WLTC class 3b", &r);
    // It shifts into High and back on the way, and stands still where the trace does.
    assert!(
        s.shifts_up >= 5 && s.shifts_down >= 5,
        "{} up, {} down",
        s.shifts_up,
        s.shifts_down
    );
    let (v, target) = (
        r.signals.column(Signal::VehicleSpeed),
        r.signals.column(Signal::VehicleSpeedTarget),
    );
    assert_eq!(v[0], 0.0);
    assert_eq!(*v.last().unwrap(), 0.0, "held at the end, as the trace");
    assert!(target.iter().all(|x| (0.0..40.0).contains(x)));
}

#[test]
fn udds_is_followed_on_the_operating_line() {
    assert_follows_trace("UDDS", &run_cycle("cycle_udds", DrivelineKind::GnCvt));
}

#[test]
fn hwfet_is_followed_on_the_operating_line() {
    assert_follows_trace("HWFET", &run_cycle("cycle_hwfet", DrivelineKind::GnCvt));
}

/// The issue allows US06 to miss the trace where the car lacks power; with the defaults it
/// does not (1.2 % of the cycle off the trace, all of it on the steepest accelerations).
#[test]
fn us06_is_followed_on_the_operating_line() {
    assert_follows_trace("US06", &run_cycle("cycle_us06", DrivelineKind::GnCvt));
}

#[test]
fn a_user_trace_is_validated_and_driven() {
    let bad = |trace: serde_json::Value| {
        let req = json!({"scenario": {"speed_trace": trace}});
        SimulationRequest::from_json(&req.to_string())
            .and_then(|r| r.start().map(|_| ()))
            .expect_err("refused")
            .field
    };
    // One form or the other, whole, and nothing else.
    assert_eq!(
        bad(json!({"cycle": "udds", "extra": 1})),
        "scenario.speed_trace.extra"
    );
    assert_eq!(
        bad(json!({"time_s": [0, 10, 20]})),
        "scenario.speed_trace.speed_m_s"
    );
    assert_eq!(
        bad(json!({"cycle": "udds", "speed_m_s": [0, 30, 0]})),
        "scenario.speed_trace.cycle"
    );
    assert_eq!(bad(json!({})), "scenario.speed_trace");
    let mut t: Vec<f64> = (0..30).map(f64::from).collect();
    t[17] = 16.0;
    assert_eq!(
        bad(json!({"time_s": t, "speed_m_s": vec![1.0; 30]})),
        "scenario.speed_trace.time_s[17]"
    );
    assert_eq!(
        bad(json!({"time_s": [0, 1, 2], "speed_m_s": [0, -1, 0]})),
        "scenario.speed_trace.speed_m_s[1]"
    );
    assert_eq!(bad(json!({"cycle": "nedc"})), "scenario.speed_trace.cycle");
    // The car starts at rest: a trace that starts moving is refused, not followed from rest.
    assert_eq!(
        bad(json!({"time_s": [0, 10], "speed_m_s": [20, 20]})),
        "scenario.speed_trace.speed_m_s[0]"
    );
    // A short trace: up to 36 km/h and back to rest; the run ends with the trace.
    let req = json!({"scenario": {"speed_trace": {"time_s": [0, 2, 12, 22, 30], "speed_m_s": [0, 0, 10, 10, 0]}},
                     "sample_interval_s": 0.05});
    let r = simulate(&SimulationRequest::from_json(&req.to_string()).unwrap()).unwrap();
    assert_eq!(*r.signals.column(Signal::Time).last().unwrap(), 30.0);
    assert!(r.summary.trace_speed_error_rms_m_s.unwrap() < 0.5);
    assert!((r.summary.distance_m - r.summary.trace_distance_m.unwrap()).abs() < 3.0);
    // The echo states the end that ran (the trace's, the request having left it out).
    assert_eq!(r.scenario.t_end_s, 30.0);
}

#[test]
fn what_the_driver_sets_on_a_speed_trace_is_refused_not_ignored() {
    let trace = json!({"time_s": [0, 10, 20, 30], "speed_m_s": [0, 10, 10, 0]});
    let start = |extra: serde_json::Value| {
        let mut sc = json!({"speed_trace": trace});
        for (k, v) in extra.as_object().unwrap() {
            sc[k] = v.clone();
        }
        SimulationRequest::from_json(&json!({ "scenario": sc }).to_string())
            .unwrap()
            .start()
    };
    let refused = |extra: serde_json::Value| start(extra).err().expect("refused").field;
    // The driver model's demand and brake, the operating line's engine speed.
    assert_eq!(
        refused(json!({"steps": [{"t_s": 5, "torque_out_demand_nm": 800}]})),
        "scenario.steps[0].torque_out_demand_nm"
    );
    assert_eq!(
        refused(json!({"steps": [{"t_s": 5, "brake": true}]})),
        "scenario.steps[0].brake"
    );
    assert_eq!(
        refused(json!({"steps": [{"t_s": 5, "engine_speed_setpoint_rad_s": 400}]})),
        "scenario.steps[0].engine_speed_setpoint_rad_s"
    );
    assert_eq!(
        refused(json!({"initial": {"brake": false}})),
        "scenario.initial.brake"
    );
    assert_eq!(
        refused(json!({"initial": {"torque_out_demand_nm": 50}})),
        "scenario.initial.torque_out_demand_nm"
    );
    assert_eq!(
        refused(json!({"initial": {"engine_speed_setpoint_rad_s": 400}})),
        "scenario.initial.engine_speed_setpoint_rad_s"
    );
    // What applies: a slip setpoint step, inside the trace's end (before, the steps were
    // checked against the unset t_end_s, "within [0, 0] s"); "auto"; and the driver's own
    // values at rest, which a shipped cycle's echo carries.
    assert!(start(json!({"steps": [{"t_s": 15, "slip_setpoint": 0.02}]})).is_ok());
    assert!(start(json!({"steps": [{"t_s": 15, "engine_speed_setpoint_rad_s": "auto"}]})).is_ok());
    assert!(start(json!({"initial": {"torque_out_demand_nm": 0, "brake": true}})).is_ok());
    let echo = simulate(&SimulationRequest::named("cycle_hwfet"))
        .map(|r| r.scenario)
        .unwrap();
    let again = json!({ "scenario": echo }).to_string();
    assert!(
        SimulationRequest::from_json(&again)
            .unwrap()
            .start()
            .is_ok()
    );
    // A trace past the longest run names its last point.
    let long = json!({"scenario": {"speed_trace":
        {"time_s": [0, 10, 20, 4000], "speed_m_s": [0, 10, 10, 0]}}});
    let e = SimulationRequest::from_json(&long.to_string())
        .unwrap()
        .start()
        .err()
        .unwrap();
    assert_eq!(e.field, "scenario.speed_trace.time_s[3]", "{e}");
}

/// Steady cruises settle: at 50 km/h on the High slip setpoint, at 18 km/h (idle speed, the
/// clamp force at its minimum) below it, the pulley forces still. Before 2026-12-20 (at
/// 1d57ca5: the feedforward on the demand's belt torque, its engine part in full at the
/// setpoint) the 50 km/h cruise ran a 1.1 Hz limit cycle, the primary force swinging
/// between 3.3 and 5.4 kN and the slip between 1.35 and 1.81 % (BENCHMARKS.md), and this
/// test failed there.
#[test]
fn a_steady_cruise_settles_on_the_slip_setpoint() {
    let cruise = |speed_m_s: f64, band_rad_s: Option<f64>| {
        let controller = match band_rad_s {
            Some(b) => json!({"ratio_feedforward_engine_band_rad_s": b}),
            None => json!({}),
        };
        let req = json!({
            "scenario": {"speed_trace": {"time_s": [0, 20, 130], "speed_m_s": [0, speed_m_s, speed_m_s]}},
            "sample_interval_s": 0.01,
            "parameters": {"controller": controller},
        });
        let r = simulate(&SimulationRequest::from_json(&req.to_string()).unwrap()).unwrap();
        let t = r.signals.column(Signal::Time);
        let last: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= 110.0).collect();
        let span = |s: Signal| {
            let c = r.signals.column(s);
            let (lo, hi) = last
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &i| {
                    (lo.min(c[i]), hi.max(c[i]))
                });
            (lo, hi)
        };
        (span(Signal::Slip), span(Signal::ForcePrimary), r)
    };
    let ((s_lo, s_hi), (f_lo, f_hi), r) = cruise(13.9, None);
    assert!(r.diagnostics.invariants.ok);
    let setpoint = r.signals.column(Signal::SlipSetpoint)[r.signals.len() - 1];
    assert_eq!(setpoint, 0.015, "in High");
    assert!(
        s_lo > setpoint - 1e-4 && s_hi < setpoint + 1e-4,
        "slip {s_lo}..{s_hi} about {setpoint}"
    );
    assert!(f_hi - f_lo < 0.01 * f_lo, "primary force {f_lo}..{f_hi} N");
    // At 18 km/h the engine idles and the minimum clamp force keeps the slip below target.
    let ((s_lo, s_hi), (f_lo, f_hi), r) = cruise(5.0, None);
    assert!(r.diagnostics.invariants.ok);
    assert!(s_hi < setpoint && s_hi - s_lo < 1e-4, "slip {s_lo}..{s_hi}");
    assert!(f_hi - f_lo < 0.01 * f_lo, "primary force {f_lo}..{f_hi} N");
    // The engine part in full at the setpoint (band 0) settles too, on the expected belt
    // torque, but less closely.
    let ((s_lo, s_hi), (f_lo, f_hi), _) = cruise(13.9, Some(0.0));
    assert!(s_hi - s_lo < 2e-4, "slip {s_lo}..{s_hi}");
    assert!(f_hi - f_lo < 0.02 * f_lo, "primary force {f_lo}..{f_hi} N");
}

#[test]
fn udds_runs_where_events_met_a_guard_at_zero() {
    // 1700 kg: right after the ratio left its low stop (the guard at exactly zero), C2
    // crossed in the same step; judged on the guards' minimum the crossing was located at
    // the step's start and read as the ratio meeting its stop again: 10 000 events at 1262 s
    // (1800, 2000 and 2100 kg too). 0.34 m wheels and a 900 rpm idle: the car stopped just
    // as the trace relaunched at 766 s and rolled back for microseconds while its torque
    // reversed; the rollback's end was located at its start and "direction reversed"
    // repeated 10 000 times. A 0.05 s belt relaxation at the same instant: the held mode
    // could not hold the car backwards by 0.4 N m, but the moving mode at rest accelerated it
    // forwards (the relaxed belt's torque changes with the output's acceleration), so it
    // reversed and met rest again 10 000 times; now it stays at rest until a departure is
    // consistent with both.
    for overrides in [
        json!({"vehicle": {"mass_kg": 1700.0}}),
        json!({"vehicle": {"wheel_radius_m": 0.34}}),
        json!({"engine": {"idle_speed_rad_s": 94.2}}),
        json!({"variator": {"slip_relaxation_time_s": 0.05}}),
    ] {
        let req =
            json!({"scenario": "cycle_udds", "sample_interval_s": 1.0, "parameters": overrides});
        run_within(req, 0.5);
    }
}

#[test]
fn a_light_car_upshifts_without_macro_slip() {
    // An 800 kg car: the shift-rate floor of the engine speed (large for a small output
    // inertia) asked for 120 rad/s right after each upshift at 11 km/h, where the variator's
    // low stop allows 102: the belt slipped at up to 13 % for a second (WLTC 1.95 s of macro
    // slip in all). Driving, the floor now stays within the ratio range.
    let req = json!({"scenario": "cycle_wltc_class3b", "sample_interval_s": 0.1,
                     "parameters": {"vehicle": {"mass_kg": 800.0}}});
    let r = run_within(req, 0.5);
    let slip = r.signals.column(Signal::Slip);
    let worst = slip.iter().fold(0.0f64, |m, s| m.max(s.abs()));
    assert!(worst < 0.1, "largest slip {worst}");
}

#[test]
fn a_heavy_cars_run_up_in_high_does_not_push_a_slipping_belt() {
    // A 3000 kg car in High at idle (42 km/h, WLTC 802 s and 909 s) asked to accelerate: the
    // target engine speed jumps from 120 to 238 rad/s, the demand is capped for the run-up
    // and its clamping falls to 5 kN, while the engine's torque (full load, 50 ms lag) and
    // the downshift (30 ms hydraulics) trail: the belt slipped to 8.6 %, 0.64 s above 6 %
    // on the cycle. Past the slip target the engine's torque window now rests on the
    // smaller of the present and the demanded load.
    let req = json!({"scenario": "cycle_wltc_class3b", "sample_interval_s": 0.1,
                     "parameters": {"vehicle": {"mass_kg": 3000.0}}});
    let r = run_within(req, 0.05);
    assert!(
        r.summary.max_abs_slip < 0.07,
        "largest slip {}",
        r.summary.max_abs_slip
    );
}

#[test]
fn a_car_creeping_off_a_stop_up_a_steep_grade_runs_to_the_end() {
    // Up 7-10 % a GN-CVT's driveline settled on the margin that holds the car as the trace
    // crawled off a stop, left rest with an acceleration of 4e-8 m/s², met rest within its
    // first step and left again: 10 000 mode changes at one instant, and the run failed
    // (UDDS at 1300 kg up 7 % at 1243.97 s; 800 kg up 10 % and 1300 kg up 10 % at 766 s).
    // A car now leaves rest once the push exceeds its hold by `DEPARTURE_MARGIN_NM`.
    for (mass_kg, grade_rad) in [(1300.0, 0.07), (800.0, 0.1)] {
        let req = json!({"scenario": "cycle_udds", "sample_interval_s": 1.0,
                         "parameters": {"vehicle": {"mass_kg": mass_kg, "grade_rad": grade_rad}}});
        let r = run_checked(&req);
        assert!(r.diagnostics.energy_residual_rel < 1e-4, "{req}");
        assert!(r.diagnostics.mode_events.len() < 2000, "{req}");
    }
}

#[test]
fn high_mode_on_the_low_stop_while_slowing_downshifts() {
    // A High slip setpoint of 0.0075: WLTC upshifted at 378 s on a light acceleration
    // within a deceleration, met the variator's low stop past C1's synchronous point and
    // stopped in High, the belt slipping to 100 % (26 s of macro slip). High on the low stop
    // while the car slows now downshifts (at the hold-off's end).
    let req = json!({"scenario": "cycle_wltc_class3b", "sample_interval_s": 0.1,
                     "parameters": {"controller": {"slip_setpoint_high": 0.0075}}});
    let r = run_within(req, 0.5);
    assert_eq!(samples_at_rest_in_high(&r), 0, "samples at rest in High");
}

/// The signal samples at which the car stands in High mode (it should have downshifted).
fn samples_at_rest_in_high(r: &gncvt::sim::SimulationResult) -> usize {
    let (v, mode) = (
        r.signals.column(Signal::VehicleSpeed),
        r.signals.column(Signal::Mode),
    );
    (0..v.len())
        .filter(|&i| v[i] == 0.0 && mode[i] == 2.0)
        .count()
}

#[test]
fn up_a_grade_high_downshifts_past_the_synchronous_point_and_only_there() {
    // 1500 kg on a 3 % grade, WLTC's first 589 s: the car slowed in High under a 4 N m
    // demand, met the variator's low stop past C1's synchronous point at 379 s, and the
    // low-stop downshift (then undriven only) did not fire: it stopped in High and left
    // again on the slipping belt, 15.1 s of macro slip. A 900 kg car on US06 up the same
    // grade left an upshift's overlap in the shift's own deceleration, which pended the
    // downshift back; it started at the hold-off's end with the car at 75 km/h, the ratio at
    // 0.92 and C1 155 rad/s from synchronous: 21 m/s² of deceleration. A pending shift is
    // now made only if the car is still past the point.
    for (scenario, mass_kg) in [("cycle_wltc_low3", 1500.0), ("cycle_us06", 900.0)] {
        let req = json!({"scenario": scenario, "sample_interval_s": 0.1,
                         "parameters": {"vehicle": {"grade_rad": 0.03, "mass_kg": mass_kg}}});
        let r = run_within(req, 0.5);
        let s = &r.summary;
        assert_eq!(
            samples_at_rest_in_high(&r),
            0,
            "{scenario}: samples at rest in High"
        );
        let trace_decel = trace_decel_max_m_s2(&r);
        assert!(
            s.peak_decel_m_s2 < trace_decel + 1.0,
            "{scenario}: peak deceleration {} m/s², the trace's {trace_decel} m/s²",
            s.peak_decel_m_s2
        );
        let duration_s = *r.signals.column(Signal::Time).last().unwrap();
        let off_s = s.trace_time_off_s.unwrap();
        assert!(
            off_s < 0.03 * duration_s,
            "{scenario}: {off_s} s off the trace"
        );
        assert!(r.diagnostics.energy_residual_rel < 1e-4, "{scenario}");
    }
}

#[test]
fn down_a_grade_the_shift_rate_floor_follows_the_cars_acceleration() {
    // A 900 kg car on UDDS down 4 %: the grade accelerates it beyond its demand, and the
    // shift-rate floor, taken on the demand alone, left the engine too slow for the shift
    // the acceleration needs in Low (0.53 s of macro slip, up to 6.8 % while the secondary
    // force swung between 2 and 45 kN). The floor takes the demand less the road load where
    // that is larger.
    let req = json!({"scenario": "cycle_udds", "sample_interval_s": 1.0,
                     "parameters": {"vehicle": {"grade_rad": -0.04, "mass_kg": 900.0}}});
    let r = run_within(req, 0.25);
    assert!(r.diagnostics.energy_residual_rel < 1e-4);
    let off_s = r.summary.trace_time_off_s.unwrap();
    assert!(off_s < 1.0, "{off_s} s off the trace");
}

#[test]
fn a_light_car_in_low_gets_its_demand_not_the_minimum_clampings_torque() {
    // 700 kg on UDDS: at light demands in Low the minimum clamping at the 3.5 % setpoint
    // carried about 65 N m at the output (64 N m for 5-9 N m demanded at 1199 s), and as the
    // ratio swept the belt slipped past 6 %: 0.82 s of macro slip. The target on the
    // minimum clamping now carries the feedforward's share in Low too. UDDS at 1700 kg up
    // 1.5 % and up 5 %: with the share in full at rest, or blended in over the first
    // 5 rad/s, the car stopped and left rest 10 000 times (956.9 s, 766 s).
    run_within(
        json!({"scenario": "cycle_udds", "sample_interval_s": 1.0,
               "parameters": {"vehicle": {"mass_kg": 700.0}}}),
        0.1,
    );
    for grade_rad in [0.015, 0.05] {
        run_within(
            json!({"scenario": "cycle_udds", "sample_interval_s": 1.0,
                   "parameters": {"vehicle": {"mass_kg": 1700.0, "grade_rad": grade_rad}}}),
            0.5,
        );
    }
}

#[test]
fn a_light_cruise_delivers_what_the_driver_demands() {
    // 36 km/h: the road takes 16.4 N m at the output, below what the minimum clamping
    // carries at the 1.5 % High setpoint. The belt delivered that floor whatever the
    // demand, and the driver's integral wound the demand down to 3 N m. On the floor the
    // slip target now carries the feedforward's share, so demand and output agree.
    let req = json!({
        "scenario": {"speed_trace": {"time_s": [0, 20, 120], "speed_m_s": [0, 10, 10]}},
        "sample_interval_s": 0.1,
    });
    let r = run_within(req, f64::INFINITY);
    let (t, demand, out, slip, setpoint) = (
        r.signals.column(Signal::Time),
        r.signals.column(Signal::TorqueOutDemand),
        r.signals.column(Signal::TorqueOut),
        r.signals.column(Signal::Slip),
        r.signals.column(Signal::SlipSetpoint),
    );
    for i in (0..t.len()).filter(|&i| t[i] >= 80.0) {
        assert!(
            (demand[i] - out[i]).abs() < 0.5,
            "t {}: demand {} N m, output {} N m",
            t[i],
            demand[i],
            out[i]
        );
        // Below the plain setpoint, and held on the scaled target.
        assert!(setpoint[i] < 0.015 && (slip[i] - setpoint[i]).abs() < 1e-4);
    }
}

#[test]
fn low_mode_reaches_the_synchronous_point() {
    // The engine speed's lower bound in Low kept the speed ratio at the stop's margin
    // (0.4066), beyond the synchronous one (the chain ratio, 0.40): C2 reached it only through
    // the slip's swings, and a 1200 / 1400 kg car ran on the low stop with the belt at
    // 6-7 % slip against 3.5 % (UDDS 0.71 / 1.26 s of macro slip).
    for mass_kg in [1200.0, 1400.0] {
        let req = json!({"scenario": "cycle_udds", "sample_interval_s": 1.0,
                         "parameters": {"vehicle": {"mass_kg": mass_kg}}});
        run_within(req, 0.3);
    }
}

#[test]
fn a_downshift_braking_to_rest_lets_the_off_going_clutch_go() {
    // NEDC's urban stop (ECE-15): 32 km/h down to 10 km/h at 0.56 m/s^2 in High at idle,
    // then to rest at 0.93 m/s^2. The downshift comes at C1's synchronous point (about
    // 9 km/h at idle). With the 0.2 s handover ramp of a shift under load the engine stayed
    // tied to the braking car for 0.35 s, fell to 74.5 rad/s, and its recovery to idle in
    // Low slipped the belt at up to 12 % (0.23 s of macro slip at each such stop, 1.82 s on
    // NEDC). Without a drive demand the off-going clutch is let go at once.
    let req = json!({
        "scenario": {"speed_trace": {
            "time_s": [0, 11, 15, 23, 25, 28, 49, 61, 85, 96, 99, 120],
            "speed_m_s": [0, 0, 4.1667, 4.1667, 2.7778, 0, 0, 8.8889, 8.8889, 2.7778, 0, 0],
        }},
        "sample_interval_s": 0.1,
    });
    let r = run_within(req, 0.05);
    let s = &r.summary;
    assert_eq!((s.shifts_up, s.shifts_down), (2, 2));
    assert!(s.max_abs_slip < 0.06, "{}", s.max_abs_slip);
    // The power-off downshift has no handover ramp to end.
    let handovers = r
        .diagnostics
        .mode_events
        .iter()
        .filter(|e| e.event == ModeEventKind::HandoverDone && e.time_s > 90.0)
        .count();
    assert_eq!(handovers, 0);
}

#[test]
fn the_time_above_figures_count_from_their_parameters() {
    // MODEL.md's 6 % macro slip and 2 km/h off the trace are the defaults; a request moves
    // them, and the figures count the time above what it set.
    let run = |extra: serde_json::Value| {
        let mut req = json!({"scenario": "cycle_udds", "t_end_s": 120, "sample_interval_s": 1.0});
        req["parameters"] = extra;
        simulate(&SimulationRequest::from_json(&req.to_string()).unwrap()).unwrap()
    };
    let base = run(json!({}));
    let tight = run(json!({"variator": {"macro_slip_threshold": 0.02},
        "driver": {"trace_off_speed_m_s": 0.05}}));
    let (b, t) = (&base.summary, &tight.summary);
    assert!(
        t.time_macro_slip_s > b.time_macro_slip_s + 1.0,
        "{} against {}",
        t.time_macro_slip_s,
        b.time_macro_slip_s
    );
    let (off_b, off_t) = (b.trace_time_off_s.unwrap(), t.trace_time_off_s.unwrap());
    assert!(off_t > off_b + 1.0, "{off_t} against {off_b}");
    // The run itself is the same.
    assert_eq!(
        base.signals.column(Signal::VehicleSpeed),
        tight.signals.column(Signal::VehicleSpeed)
    );
}

#[test]
fn an_upshift_overlap_under_a_driving_demand_does_not_reverse_the_output() {
    // With both clutches locked the engine is tied to the car. Where the upshift lifts
    // Low's engine-speed bound the speed controller throttled the engine towards its drag
    // and braked the car through the clutches under a forward demand (WLTC at 516 s: -58 N m
    // for 150 N m demanded; UDDS with 0.3 s clutches -66 N m, 4.6 s of the cycle and 516 C1
    // slip reversals). The engine's command is now held at least at the torque that leaves
    // the output at zero: it dips to 0 and does not reverse (MODEL.md §11).
    let cases = [
        (
            "WLTC",
            json!({"scenario": "cycle_wltc_class3b", "sample_interval_s": 0.05}),
        ),
        (
            "UDDS",
            json!({"scenario": "cycle_udds", "sample_interval_s": 0.05}),
        ),
        (
            "UDDS, 0.3 s clutches",
            json!({"scenario": "cycle_udds", "sample_interval_s": 0.05,
                   "parameters": {"clutches": {"time_constant_s": 0.3}}}),
        ),
    ];
    for (name, req) in cases {
        let r = run_checked(&req);
        let col = |s| r.signals.column(s);
        let (mode, torque, demand, brake) = (
            col(Signal::Mode),
            col(Signal::TorqueOut),
            col(Signal::TorqueOutDemand),
            col(Signal::Brake),
        );
        let overlap: Vec<usize> = (0..mode.len())
            .filter(|&i| mode[i] == 1.0 && demand[i] > 20.0 && brake[i] == 0.0)
            .collect();
        assert!(!overlap.is_empty(), "{name}: no upshift under a demand");
        let lowest = overlap
            .iter()
            .map(|&i| torque[i])
            .fold(f64::INFINITY, f64::min);
        assert!(
            lowest > -5.0,
            "{name}: the output reaches {lowest} N m in the overlap"
        );
        let reversals = r
            .diagnostics
            .mode_events
            .iter()
            .filter(|e| e.event == ModeEventKind::C1SlipReversed)
            .count();
        assert!(
            reversals < 20,
            "{name}: C1's slip reversed {reversals} times"
        );
    }
}
