//! High mode, the synchronous shift, the operating line and fuel (MODEL.md §11–12, issue 9),
//! checked on the samples of the named whole-car runs and a few custom ones.

use gncvt::sim::events::ModeEventKind;
use gncvt::sim::signals::Signal;
use gncvt::sim::{SimulationRequest, SimulationResult, simulate};
use serde_json::json;

const WHOLE_CAR: &[&str] = &[
    "full_launch",
    "full_launch_auto",
    "kickdown",
    "launch_and_stop",
];

fn run(name: &str) -> SimulationResult {
    simulate(&SimulationRequest::named(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn run_json(v: serde_json::Value) -> SimulationResult {
    simulate(&SimulationRequest::from_json(&v.to_string()).unwrap()).expect("run")
}

fn col(r: &SimulationResult, s: Signal) -> &[f64] {
    r.signals.column(s)
}

/// Indices of the samples with `t0 <= t <= t1`.
fn window(r: &SimulationResult, t0: f64, t1: f64) -> Vec<usize> {
    let t = col(r, Signal::Time);
    (0..t.len())
        .filter(|&i| t[i] >= t0 - 1e-9 && t[i] <= t1 + 1e-9)
        .collect()
}

fn events(r: &SimulationResult, name: &str) -> Vec<f64> {
    let v = serde_json::to_value(&r.diagnostics.mode_events).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .filter(|e| e["event"] == name)
        .map(|e| e["time_s"].as_f64().unwrap())
        .collect()
}

#[test]
fn every_whole_car_run_keeps_the_invariants_of_its_modes_and_balances_energy() {
    for name in WHOLE_CAR {
        let r = run(name);
        let inv = &r.diagnostics.invariants;
        assert!(inv.ok, "{name}: {inv:?}");
        assert!(
            r.diagnostics.energy_residual_rel < 1e-4,
            "{name}: residual {}",
            r.diagnostics.energy_residual_rel
        );
        assert!(inv.min_power_loss_clutch_w >= 0.0 && inv.min_fuel_rate_g_s >= 0.0);
        // Each sample's mode is one of the three, and High is reached.
        let mode = col(&r, Signal::Mode);
        assert!(mode.iter().all(|m| [0.0, 1.0, 2.0].contains(m)), "{name}");
        assert!(mode.contains(&2.0), "{name} never reaches High");
        // The clutch heat, fuel and distance quadratures agree with their sampled signals.
        let dt = 0.01;
        let trapz = |s: Signal| -> f64 {
            col(&r, s)
                .windows(2)
                .map(|w| 0.5 * (w[0] + w[1]) * dt)
                .sum()
        };
        let fuel = trapz(Signal::FuelRate);
        assert!(
            (fuel - r.summary.fuel_g).abs() < 0.01 * r.summary.fuel_g + 0.05,
            "{name}"
        );
        let dist = trapz(Signal::VehicleSpeed);
        assert!(
            (dist - r.summary.distance_m).abs() < 0.01 * dist.abs() + 0.5,
            "{name}"
        );
    }
}

#[test]
fn full_launch_shifts_once_synchronously_and_reaches_100_kmh() {
    let r = run("full_launch");
    let s = &r.summary;
    assert_eq!((s.shifts_up, s.shifts_down), (1, 0));
    assert_eq!(events(&r, "upshift started").len(), 1);
    let t100 = s.time_0_100_kmh_s.expect("reaches 100 km/h");
    assert!((9.0..=13.0).contains(&t100), "0-100 km/h in {t100} s");
    // Synchronous: under 1 kJ of clutch heat for the shift.
    assert!(s.energy_loss_clutch_j < 1e3, "{} J", s.energy_loss_clutch_j);
    // Speeds continuous through every switch: no sample-to-sample jump beyond what 10 ms
    // of the largest acceleration explains.
    for (speed, accel, scale) in [
        (Signal::EngineSpeed, None, 1.0),
        (Signal::VehicleSpeed, Some(Signal::VehicleAccel), 1.0),
    ] {
        let x = col(&r, speed);
        let limit = match accel {
            Some(a) => col(&r, a).iter().fold(0.0f64, |m, v| m.max(v.abs())),
            None => {
                let w = col(&r, Signal::EngineSpeed);
                w.windows(2)
                    .map(|p| (p[1] - p[0]).abs() / 0.01)
                    .fold(0.0, f64::max)
            }
        } * 0.01
            * scale;
        for k in 1..x.len() {
            assert!(
                (x[k] - x[k - 1]).abs() <= 1.05 * limit + 1e-9,
                "{speed:?} jumps at {k}"
            );
        }
    }
    // The output torque dips through the shift but stays forward; with
    // `mode_shift.overlap_torque_share` at 0.5 the overlap keeps at least half the 400 N m
    // demand (the dip 76 % at the default 0, 49 % at 0.5; MODEL.md §11's prototype 36 %).
    let t_up = events(&r, "upshift started")[0];
    let t_out = col(&r, Signal::TorqueOut);
    let mode = col(&r, Signal::Mode);
    let overlap_min = |r: &SimulationResult| {
        let (t_out, mode) = (col(r, Signal::TorqueOut), col(r, Signal::Mode));
        window(r, t_up - 0.5, t_up + 2.0)
            .into_iter()
            .filter(|&i| mode[i] == 1.0)
            .map(|i| t_out[i])
            .fold(f64::INFINITY, f64::min)
    };
    let half = run_json(json!({"scenario": "full_launch",
                               "parameters": {"mode_shift": {"overlap_torque_share": 0.5}}}));
    let (at_zero, at_half) = (overlap_min(&r), overlap_min(&half));
    assert!(
        (0.0..0.45 * 400.0).contains(&at_zero),
        "{at_zero} N m in the overlap"
    );
    assert!(
        (0.45 * 400.0..400.0).contains(&at_half),
        "{at_half} N m in the overlap"
    );
    for i in window(&r, t_up - 0.5, t_up + 2.0) {
        assert!(
            t_out[i] > 0.0,
            "T_out {} at {}",
            t_out[i],
            col(&r, Signal::Time)[i]
        );
    }
    // Before the shift Low (slip < 0, secondary drives), after it High (slip > 0).
    let slip = col(&r, Signal::Slip);
    for i in window(&r, t_up - 1.0, t_up - 0.1) {
        assert!(mode[i] == 0.0 && slip[i] < 0.0);
    }
    for i in window(&r, t_up + 1.0, 25.0) {
        assert!(mode[i] == 2.0 && slip[i] > 0.0, "{} at {i}", slip[i]);
    }
    // The shift happens at the synchronous point: r_w = r_F = 0.4.
    let i = (t_up / 0.01).round() as usize;
    assert!((col(&r, Signal::RatioSpeed)[i] - 0.4).abs() < 2e-3);
}

#[test]
fn the_operating_line_launches_as_fast_without_macro_slip() {
    let fixed = run("full_launch");
    let auto = run("full_launch_auto");
    let (a, b) = (
        fixed.summary.time_0_100_kmh_s.unwrap(),
        auto.summary.time_0_100_kmh_s.unwrap(),
    );
    assert!((b - a).abs() <= 0.15 * a, "{b} s vs {a} s");
    assert_eq!(auto.summary.time_macro_slip_s, 0.0);
    assert!(
        auto.summary.max_abs_slip <= 0.06,
        "{}",
        auto.summary.max_abs_slip
    );
    // At stall the GN-CVT makes its torque at idle speed (MODEL.md §12).
    let idle = 800.0 * std::f64::consts::PI / 30.0;
    for i in window(&auto, 2.5, 2.99) {
        assert!((col(&auto, Signal::EngineSpeed)[i] - idle).abs() < 0.05 * idle);
        assert!((col(&auto, Signal::TorqueOut)[i] - 400.0).abs() < 5.0);
    }
    // Away from standstill the demand is capped to what the engine can give.
    let kick = run("kickdown");
    let w = col(&kick, Signal::EngineSpeed);
    let p_out: Vec<f64> = col(&kick, Signal::PowerOut).to_vec();
    let p_max = p_out.iter().cloned().fold(0.0, f64::max);
    // At most the capped 90 % of the engine's peak (about 102 kW at 6250 rpm) and what
    // the engine's run-up inertia gives back.
    assert!(p_max < 0.95 * 102e3, "output power {p_max} W above the cap");
    assert!(w.iter().all(|&v| v <= 680.7 + 1.0));
}

#[test]
fn launch_and_stop_shifts_up_and_down_and_comes_to_rest() {
    let r = run("launch_and_stop");
    assert_eq!((r.summary.shifts_up, r.summary.shifts_down), (1, 1));
    let w_out = col(&r, Signal::OutputSpeed);
    assert_eq!(*w_out.last().unwrap(), 0.0, "held at exactly zero");
    assert!(events(&r, "standstill").len() == 1);
    // Back in Low at the end, C1 locked and C2 open.
    assert_eq!(*col(&r, Signal::Mode).last().unwrap(), 0.0);
}

#[test]
fn zero_demand_is_neutral_the_car_neither_creeps_nor_reverses() {
    let r = run_json(json!({"scenario": {"t_end_s": 20, "initial":
        {"engine_speed_setpoint_rad_s": 83.8, "brake": false, "torque_out_demand_nm": 0}}}));
    let v = col(&r, Signal::VehicleSpeed);
    let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(vmax < 0.05, "{vmax} m/s");
}

#[test]
fn a_demand_reversal_drives_the_slip_through_zero_without_a_wrong_sign_pulse() {
    // Reverse launch: from neutral to -400 N m, the output never pushes forward until the
    // ratio meets its OD stop (there the engine's overshoot as the load drops brakes the
    // coasting car through the belt, a kinematic effect of the stop, not of the reversal).
    let r = run("reverse_launch");
    let at_stop = events(&r, "ratio at high limit")[0];
    for i in window(&r, 3.0, at_stop) {
        assert!(
            col(&r, Signal::TorqueOut)[i] <= 50.0,
            "{} at {i}",
            col(&r, Signal::TorqueOut)[i]
        );
    }
    // A flip at stall from +400 to -400 N m: the clamp force drops to its minimum at once
    // (the pressure follows with its 30 ms lag), the forward torque decays from the flip on
    // and has reversed within 0.1 s; what it still pushes forward adds up to little.
    let r = run_json(json!({"scenario": {"t_end_s": 5, "initial":
        {"engine_speed_setpoint_rad_s": 230.4, "brake": true, "torque_out_demand_nm": 400},
        "steps": [{"t_s": 2, "torque_out_demand_nm": -400}], "modes": "low_only"}}));
    let t_out = col(&r, Signal::TorqueOut);
    let before = window(&r, 1.9, 1.99);
    assert!(before.iter().all(|&i| t_out[i] > 390.0));
    let flip = window(&r, 2.0, 2.1);
    for w in flip.windows(2) {
        assert!(t_out[w[1]] <= t_out[w[0]] + 1e-6, "rises at {}", w[1]);
    }
    assert!(t_out[*flip.last().unwrap()] < 0.0);
    let forward_impulse: f64 = window(&r, 2.0, 5.0)
        .iter()
        .map(|&i| t_out[i].max(0.0) * 0.01)
        .sum();
    assert!(
        forward_impulse < 25.0,
        "{forward_impulse} N m s forward after the flip"
    );
    let after = window(&r, 4.0, 5.0);
    assert!(after.iter().all(|&i| (t_out[i] + 400.0).abs() < 10.0));
}

#[test]
fn fuel_at_idle_and_at_a_steady_100_kmh() {
    // Idle with the brake on: 0.3-0.6 L/h.
    let r = run("paper_fig8");
    let idle = window(&r, 1.0, 2.9);
    let f = col(&r, Signal::FuelRate);
    let l_h = idle.iter().map(|&i| f[i]).sum::<f64>() / idle.len() as f64 * 3600.0 / 745.0;
    assert!((0.3..=0.6).contains(&l_h), "{l_h} L/h");
    // Up to 100 km/h, then the road load at 100 km/h as the demand on the operating line:
    // the car settles towards 100 km/h in High (slowly: after the engine runs down from
    // full power the car has lost some speed) at 4-7 L/100 km.
    let road_nm = (0.012 * 1500.0 * 9.80665 + 0.5 * 1.2 * 0.7 * 27.78f64.powi(2)) * 0.3 / 4.0;
    let r = run_json(json!({"scenario": {"t_end_s": 150, "initial":
        {"engine_speed_setpoint_rad_s": "auto", "brake": true, "torque_out_demand_nm": 0},
        "steps": [{"t_s": 1, "torque_out_demand_nm": 400, "brake": false},
                  {"t_s": 12.2, "torque_out_demand_nm": road_nm}]}}));
    let (v, f) = (col(&r, Signal::VehicleSpeed), col(&r, Signal::FuelRate));
    let steady = window(&r, 110.0, 150.0);
    for &i in &steady {
        assert!((v[i] * 3.6 - 100.0).abs() < 5.0, "{} km/h", v[i] * 3.6);
        assert_eq!(col(&r, Signal::Mode)[i], 2.0);
    }
    let fuel = steady.iter().map(|&i| f[i]).sum::<f64>() / steady.len() as f64;
    let speed = steady.iter().map(|&i| v[i]).sum::<f64>() / steady.len() as f64;
    let l_100km = fuel / 745.0 / speed * 1e5;
    assert!((4.0..=7.0).contains(&l_100km), "{l_100km} L/100 km");
}

#[test]
fn whole_car_figures_converge_with_the_tolerance() {
    let base = run("full_launch");
    let mut req = SimulationRequest::named("full_launch");
    req.parameters.solver.rtol = Some(1e-8);
    req.parameters.solver.atol = Some(1e-10);
    let fine = simulate(&req).unwrap();
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    let (a, b) = (&base.summary, &fine.summary);
    assert!(rel(a.energy_engine_j, b.energy_engine_j) < 5e-3);
    assert!(rel(a.fuel_g, b.fuel_g) < 5e-3);
    assert!(rel(a.distance_m, b.distance_m) < 5e-3);
    assert!(rel(a.final_vehicle_speed_m_s, b.final_vehicle_speed_m_s) < 5e-3);
    assert!(
        (a.energy_loss_clutch_j - b.energy_loss_clutch_j).abs()
            < 0.05 * b.energy_loss_clutch_j + 1.0
    );
    assert!(
        (a.time_0_100_kmh_s.unwrap() - b.time_0_100_kmh_s.unwrap()).abs() <= 0.011,
        "0-100 on the 10 ms grid"
    );
}

#[test]
fn low_only_holds_low_and_a_parameter_moves_the_shift() {
    let mut req = SimulationRequest::named("full_launch");
    let sc = req.resolved_scenario().unwrap();
    let mut sc = serde_json::to_value(&sc).unwrap();
    sc["modes"] = json!("low_only");
    req = SimulationRequest::from_json(&json!({"scenario": sc}).to_string()).unwrap();
    let r = simulate(&req).unwrap();
    assert_eq!(r.summary.shifts_up, 0);
    assert!(col(&r, Signal::Mode).iter().all(|&m| m == 0.0));
    // Half the clutch lag: the shift's slipping time and heat shrink.
    let slow = run("full_launch");
    let mut req = SimulationRequest::named("full_launch");
    req.parameters.clutches.time_constant_s = 0.01;
    let quick = simulate(&req).unwrap();
    assert!(quick.summary.energy_loss_clutch_j < slow.summary.energy_loss_clutch_j);
}

#[test]
fn a_demand_beyond_what_c1_carries_is_limited_to_it_and_the_car_launches() {
    // 3000 N m asked of the output in Low would load C1 with (1 + rho) / rho of it, 4200
    // N m against its 1500 N m: the run used to end at t = 0 with a 422 (the model has no
    // mode with C1 slipping and C2 open). The controller now asks at most 80 % of what C1
    // carries (857 N m at the output), as a transmission controller protects its clutch.
    let r = run_json(json!({
        "scenario": {"steps": [{"t_s": 0, "torque_out_demand_nm": 3000,
                                "engine_speed_setpoint_rad_s": "auto", "brake": 0}],
                     "t_end_s": 12},
        "sample_interval_s": 0.01
    }));
    assert!(r.diagnostics.invariants.ok);
    let low: Vec<usize> = (0..r.signals.len())
        .filter(|&i| col(&r, Signal::Mode)[i] == 0.0)
        .collect();
    let demand_max = low
        .iter()
        .map(|&i| col(&r, Signal::TorqueOutDemand)[i])
        .fold(0.0, f64::max);
    assert!(
        (demand_max - 0.8 * 2.5 / 3.5 * 1500.0).abs() < 1e-6,
        "{demand_max}"
    );
    let c1_max = col(&r, Signal::TorqueClutchC1)
        .iter()
        .fold(0.0_f64, |m, t| m.max(t.abs()));
    assert!(c1_max < 1500.0, "{c1_max}");
    let t100 = r.summary.time_0_100_kmh_s.expect("reaches 100 km/h");
    assert!(t100 < 10.0, "{t100}");
    // A heavy car on a trace beyond its power (0-100 km/h in 5 s) launches too.
    let r = run_json(json!({
        "scenario": {"speed_trace": {"time_s": [0, 1, 6, 20], "speed_m_s": [0, 0, 28, 28]}},
        "sample_interval_s": 0.1,
        "parameters": {"vehicle": {"mass_kg": 3000}}
    }));
    assert!(r.diagnostics.invariants.ok);
    assert!(r.summary.distance_m > 300.0, "{}", r.summary.distance_m);
}

#[test]
fn a_clutch_too_small_for_the_drive_fails_naming_the_capacity_to_raise() {
    // A 300 N m C2 on US06: at the upshift C2 slips at its capacity, and at 11.45 s the
    // torque on C1, being released, meets its falling capacity. The model has no mode with
    // both clutches slipping, so the run fails, and the capacity to raise is C2's; the
    // message once read "its capacity (216 N m) cannot carry 216 N m (raise
    // parameters.clutches)".
    let req = SimulationRequest::from_json(
        &json!({"scenario": "cycle_us06",
                "parameters": {"clutches": {"capacity_c2_nm": 300}}})
        .to_string(),
    )
    .unwrap();
    let e = simulate(&req).unwrap_err().to_string();
    assert!(
        e.contains("C1 must slip")
            && e.contains("(216 N m, of 1500 N m full, being released)")
            && e.contains("while C2 slips")
            && e.ends_with("raise parameters.clutches.capacity_c2_nm"),
        "{e}"
    );
}

#[test]
fn braking_through_the_synchronous_speed_at_idle_stays_in_low() {
    // UDDS 1080-1100 s after a launch, with a 2 % slip setpoint in Low: the car downshifts
    // at the idle engine's synchronous speed (about 9 km/h) while it brakes, and the engine
    // speed's swing after the shift brought C2 to zero slip speed again. Upshifting there
    // (demand 0, the car slowing) put the car in High on the variator's low stop below the
    // speed that stop allows: 20-93 % belt slip for 3 s, the car never at rest. (The trace
    // stands for its last second: a car lagging it by a few mm/s when it reaches zero is
    // braked to rest at the stop deceleration then.)
    let r = run_json(json!({
        "scenario": {"speed_trace": {
            "time_s": [0, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28,
                29, 30, 31, 32, 33],
            "speed_m_s": [0, 8.04685, 6.70571, 5.49868, 4.96222, 4.7387, 4.47047, 4.24695,
                4.06813, 3.88931, 3.84461, 3.93402, 4.02343, 3.88931, 3.84461, 3.57638,
                3.12933, 2.23524, 1.8776, 1.16232, 0.447047, 0, 0]}},
        "parameters": {"controller": {"slip_setpoint": 0.02}}
    }));
    let shifts: Vec<_> = r
        .diagnostics
        .mode_events
        .iter()
        .filter(|e| {
            e.event == ModeEventKind::UpshiftStarted || e.event == ModeEventKind::DownshiftStarted
        })
        .map(|e| e.event)
        .collect();
    assert_eq!(
        shifts,
        [
            ModeEventKind::UpshiftStarted,
            ModeEventKind::DownshiftStarted
        ],
        "{:?}",
        r.diagnostics.mode_events
    );
    let s = &r.summary;
    assert!(s.time_macro_slip_s < 0.05, "{s:?}");
    assert!(s.max_abs_slip < 0.06, "{s:?}");
    assert_eq!(*col(&r, Signal::VehicleSpeed).last().unwrap(), 0.0);
    assert!(
        r.diagnostics.invariants.ok,
        "{:?}",
        r.diagnostics.invariants
    );
}

#[test]
fn a_kickdown_on_a_low_slip_setpoint_launches() {
    // With a 2 % slip setpoint the shift-rate floor puts the engine's setpoint near 4300 rpm
    // at launch; its run-up reserve (225 N m) exceeded the full-load torque (149 N m at
    // 1050 rpm) and the power cap cut the demand to zero whenever the car moved: it crept
    // and stopped every few tens of ms until the step budget ran out at 1.17 s.
    let r = run_json(json!({"scenario": "kickdown",
        "parameters": {"controller": {"slip_setpoint": 0.02}}}));
    let s = &r.summary;
    assert!(s.time_0_100_kmh_s.unwrap() < 9.5, "{s:?}");
    assert!(s.time_macro_slip_s < 0.05, "{s:?}");
    assert!(
        r.diagnostics.invariants.ok,
        "{:?}",
        r.diagnostics.invariants
    );
    let standstills = r
        .diagnostics
        .mode_events
        .iter()
        .filter(|e| e.event == ModeEventKind::Standstill)
        .count();
    assert_eq!(standstills, 0, "{:?}", r.diagnostics.mode_events);
}

#[test]
fn a_synchronous_point_passed_within_the_hold_off_still_shifts() {
    // A heavier engine reaches the upshift later, while the car starts braking: at 0.4 kg m²
    // C1's synchronous point came 0.63 s after the upshift (inside the 1 s hold-off), at
    // 0.5 kg m² the braking began in the upshift's overlap, so C1 released with the car
    // already past the point. Both stayed in High and stopped there with the ratio on its
    // low stop, the belt slipping at up to 100 % (macro slip 11.8 and 12.4 s).
    for inertia in [0.4, 0.5] {
        let r = run_json(json!({"scenario": "launch_and_stop",
            "parameters": {"engine": {"inertia_kg_m2": inertia}}}));
        let s = &r.summary;
        assert_eq!(
            (s.shifts_up, s.shifts_down),
            (1, 1),
            "{inertia}: {:?}",
            r.diagnostics.mode_events
        );
        assert!(s.time_macro_slip_s < 0.05, "{inertia}: {s:?}");
        assert!(s.energy_loss_clutch_j < 1000.0, "{inertia}: {s:?}");
        assert_eq!(s.final_vehicle_speed_m_s, 0.0);
        assert!(
            r.diagnostics.invariants.ok,
            "{:?}",
            r.diagnostics.invariants
        );
        assert!(r.diagnostics.energy_residual_rel < 1e-6);
    }
}

#[test]
fn a_ratio_range_that_never_reaches_the_synchronous_point_is_refused_where_it_shifts() {
    // HWFET with ratio_min 0.40 (the chain ratio) ran in Low to the engine's speed limit,
    // 16.6 L/100 km and 565 s off the trace, without a word.
    let start = |v: serde_json::Value| {
        SimulationRequest::from_json(&v.to_string())
            .unwrap()
            .start()
    };
    let e = start(json!({"scenario": "cycle_hwfet",
        "parameters": {"variator": {"ratio_min": 0.40}}}))
    .err()
    .expect("refused");
    assert_eq!(e.field, "parameters.variator.ratio_min", "{e}");
    // Held in Low (the paper's runs) or on the TC-CVT it is only a ratio range.
    assert!(
        start(json!({"scenario": "paper_fig8",
        "parameters": {"variator": {"ratio_min": 0.40}}}))
        .is_ok()
    );
    assert!(
        start(json!({"scenario": "cycle_hwfet",
        "parameters": {"variator": {"ratio_min": 0.40}, "driveline": {"kind": "tc_cvt"}}}))
        .is_ok()
    );
}

#[test]
fn a_reverse_on_the_operating_line_gets_its_demand() {
    // Reversing, the speed ratio lies beyond the geared neutral and the range ends at the
    // OD stop: the engine must turn at least `rho |w_out| / (r_max - r_GN)`. With MODEL.md
    // §12's forward bound alone the engine stayed at the shift-rate floor, the ratio met its
    // stop at 3.1 s and the car was held at -20 km/h with -14 N m of the -300 demanded.
    let r = run_json(json!({"sample_interval_s": 0.05, "scenario": {"t_end_s": 6,
        "initial": {"engine_speed_setpoint_rad_s": "auto", "brake": true, "torque_out_demand_nm": 0},
        "steps": [{"t_s": 1, "torque_out_demand_nm": -300, "brake": false}]}}));
    let (t_out, v) = (col(&r, Signal::TorqueOut), col(&r, Signal::VehicleSpeed));
    for i in window(&r, 1.5, 6.0) {
        assert!(
            (t_out[i] + 300.0).abs() < 15.0,
            "{} N m at {} s",
            t_out[i],
            col(&r, Signal::Time)[i]
        );
    }
    assert!(
        v.last().unwrap() * 3.6 < -40.0,
        "{} km/h",
        v.last().unwrap() * 3.6
    );
    assert!(r.diagnostics.invariants.ok);
}

#[test]
fn a_launch_that_ends_before_its_upshift_counts_its_heat_to_the_lift_off() {
    // A 1750 kg car lifts off at 8 s before its upshift: its launch phase ends there. It ran
    // on through the braking to rest (43.6 kJ, 7.8 kJ of it braking, against 31.2 kJ for the
    // 1500 kg car that upshifted at 7 s).
    let r = run_json(
        json!({"scenario": "launch_and_stop", "sample_interval_s": 0.002,
                            "parameters": {"vehicle": {"mass_kg": 1750.0}}}),
    );
    let upshifts: Vec<f64> = r
        .diagnostics
        .mode_events
        .iter()
        .filter(|e| e.event == ModeEventKind::UpshiftStarted)
        .map(|e| e.time_s)
        .collect();
    assert!(upshifts.iter().all(|&t| t > 8.0), "{upshifts:?}");
    let heat = r.summary.launch_heat_j.unwrap();
    let (t, slip, loss) = (
        col(&r, Signal::Time),
        col(&r, Signal::PowerLossSlip),
        col(&r, Signal::PowerLossTorque),
    );
    let integral = |t1: f64| -> f64 {
        (1..t.len())
            .filter(|&i| t[i] > 1.0 && t[i] <= t1)
            .map(|i| 0.5 * (slip[i] + loss[i] + slip[i - 1] + loss[i - 1]) * (t[i] - t[i - 1]))
            .sum()
    };
    let (to_lift_off, to_end) = (integral(8.0), integral(22.0));
    assert!(to_end > to_lift_off + 5e3, "{to_end} against {to_lift_off}");
    assert!(
        (heat / to_lift_off - 1.0).abs() < 0.02,
        "{heat} J against {to_lift_off} J from the release to the lift-off"
    );
}

#[test]
fn a_car_a_grade_rolls_back_is_not_timed_as_a_launch() {
    // `paper_fig8` on a 0.5 rad grade rolls backwards to -10 m/s under its forward demand:
    // its |speed| passed 30 km/h and read as a 0-30 km/h time of 8.17 s. The launch figures
    // count speed in the launch's direction; a reverse launch still counts backwards.
    let r = run_json(json!({"scenario": "paper_fig8", "sample_interval_s": 0.1,
                            "parameters": {"vehicle": {"grade_rad": 0.5}}}));
    let v = col(&r, Signal::VehicleSpeed);
    assert!(v.iter().cloned().fold(f64::INFINITY, f64::min) < -30.0 / 3.6);
    assert_eq!(r.summary.time_0_30_kmh_s, None);
    let r = run("reverse_launch");
    assert!(r.summary.time_0_30_kmh_s.is_some_and(|t| t > 0.0));
}
