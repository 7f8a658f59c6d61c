//! The TC-CVT baseline (MODEL.md §13, issue 10): stall against the hand calculation from the
//! K table, the lock-up on every launch of WLTC class 3b within the trace bounds, invariants
//! and energy balance with the converter heat in it, the comparison with the GN-CVT on
//! `stall_compare` (the physics, not a preferred winner), and what only the GN-CVT can do
//! refused by name, and a hill start that the standing variator's friction holds.

mod cycle_bounds;

use cycle_bounds::{assert_follows_trace, run_checked, run_cycle};
use gncvt::params::DrivelineKind;
use gncvt::sim::compare::{Threads, compare};
use gncvt::sim::dynamics::N_STATES;
use gncvt::sim::events::ModeEventKind;
use gncvt::sim::signals::Signal;
use gncvt::sim::{SimulationRequest, simulate};
use serde_json::json;

fn tc(name: &str) -> SimulationRequest {
    let mut r = SimulationRequest::named(name);
    r.parameters.driveline.kind = DrivelineKind::TcCvt;
    r
}

#[test]
fn stall_matches_the_k_table() {
    // 400 N m at the output through r_G = 0.38 needs about 152 N m at the turbine, 76 N m at
    // the pump at SR = 0 (K = 15): about 1250 rpm and 10 kW (MODEL.md §13).
    let r = simulate(&tc("stall_compare")).unwrap();
    let s = &r.summary;
    let rpm = s.stall_engine_speed_rad_s.unwrap() * 30.0 / std::f64::consts::PI;
    let heat_kw = s.stall_heat_power_w.unwrap() / 1e3;
    assert!((1000.0..=1600.0).contains(&rpm), "stall at {rpm} rpm");
    assert!((6.0..=14.0).contains(&heat_kw), "stall heat {heat_kw} kW");
    assert!(s.stall_torque_out_nm.unwrap() >= 0.95 * 400.0);
    // The stall figures are the steady stall's (its last 0.5 s, to the release at 4 s): the
    // converter's run-up overshoot (about 454 N m at 2.6 s) is over and the torque
    // correction holds the demand. From 0.5 s after the demand on, the mean was 415 N m.
    let stall_torque = s.stall_torque_out_nm.unwrap();
    assert!(
        (stall_torque - 400.0).abs() < 4.0,
        "steady stall torque {stall_torque}"
    );
    let t = r.signals.column(Signal::Time);
    let j = t.iter().position(|&t| t >= 3.99).unwrap();
    let w_e = r.signals.column(Signal::EngineSpeed)[j];
    let w_stall = s.stall_engine_speed_rad_s.unwrap();
    assert!(
        (w_stall - w_e).abs() < 0.005 * w_e,
        "{w_stall} against {w_e} at 3.99 s"
    );
    // Held, the belt sticks and the turbine stands: the converter alone slips.
    let (w_t, held) = (
        r.signals.column(Signal::TurbineSpeed),
        r.signals.column(Signal::Time),
    );
    let i = held.iter().position(|&t| t >= 3.5).unwrap();
    assert_eq!(w_t[i], 0.0);
    assert!(r.signals.column(Signal::PowerLossConverter)[i] > 5e3);
    assert!(s.lockups >= 1, "the launch ends locked");
    assert!(
        r.diagnostics.invariants.ok,
        "{:?}",
        r.diagnostics.invariants
    );
    assert!(r.diagnostics.energy_residual_rel < 1e-6);
}

#[test]
fn stall_compare_reports_both_drivelines() {
    let run = |threads| {
        compare(
            &SimulationRequest::named("stall_compare"),
            false,
            None,
            threads,
        )
        .unwrap()
    };
    let c = run(Threads::Two);
    // The two runs side by side give what they give one after the other.
    let one = run(Threads::One);
    assert_eq!(one.gn_cvt.summary, c.gn_cvt.summary);
    assert_eq!(one.tc_cvt.summary, c.tc_cvt.summary);
    assert_eq!(one.differences, c.differences);
    let (gn, tc) = (&c.gn_cvt.summary, &c.tc_cvt.summary);
    for s in [gn, tc] {
        assert!(s.stall_torque_out_nm.unwrap() >= 0.95 * 400.0, "{s:?}");
        assert!(s.time_0_50_kmh_s.is_some());
    }
    // The converter's heat at stall exceeds the variator's loss at stall.
    let gn_variator_w = gn.stall_heat_power_w.unwrap();
    let tc_converter_w = tc.stall_heat_power_w.unwrap();
    assert!(
        tc_converter_w > gn_variator_w,
        "{tc_converter_w} W vs {gn_variator_w} W"
    );
    // Slip control clamps at the traction curve's plateau for the belt torque the demand
    // needs; the TC-CVT clamps at a safety factor over the plateau for the converter's
    // multiplied turbine torque: over the same run it commands less clamping force.
    let (gn_clamp_n, tc_clamp_n) = (
        gn.force_clamp_ref_mean_n.unwrap(),
        tc.force_clamp_ref_mean_n.unwrap(),
    );
    assert!(gn_clamp_n < tc_clamp_n, "{gn_clamp_n} N vs {tc_clamp_n} N");
    for s in [gn, tc] {
        assert!(s.force_pulley_max_n >= s.force_secondary_mean_n.unwrap());
    }
    let d = |name: &str| c.differences.iter().find(|d| d.figure == name).unwrap();
    let heat = d("stall_heat_power_w");
    assert_eq!(heat.difference, Some(tc_converter_w - gn_variator_w));
    assert!(d("trace_time_off_s").difference.is_none(), "no trace here");
    assert!(c.gn_cvt.signals.is_none());
    // A comparison sets the driveline itself.
    let mut r = SimulationRequest::named("stall_compare");
    r.parameters.driveline.kind = DrivelineKind::TcCvt;
    let e = compare(&r, false, None, Threads::Two)
        .unwrap_err()
        .to_string();
    assert!(e.contains("parameters.driveline.kind"), "{e}");
}

#[test]
fn wltc_class3b_on_the_tc_cvt() {
    let r = run_cycle("cycle_wltc_class3b", DrivelineKind::TcCvt);
    let s = &r.summary;
    assert_follows_trace("WLTC class 3b (TC-CVT)", &r);
    assert!(s.energy_loss_converter_j > 0.0);
    // The lock-up engages on every launch that gets past its engage speed (20 km/h):
    // between each departure and the next stop.
    let (t, v) = (
        r.signals.column(Signal::Time),
        r.signals.column(Signal::VehicleSpeed),
    );
    let v_max = |t0: f64, t1: f64| {
        t.iter()
            .zip(v)
            .filter(|(ti, _)| (t0..=t1).contains(*ti))
            .fold(0.0_f64, |m, (_, &vi)| m.max(vi))
    };
    let ev = &r.diagnostics.mode_events;
    let departures: Vec<f64> = ev
        .iter()
        .filter(|e| e.event == ModeEventKind::StandstillReleased)
        .map(|e| e.time_s)
        .collect();
    let mut fast_launches = 0;
    for (k, &t0) in departures.iter().enumerate() {
        let t1 = departures.get(k + 1).copied().unwrap_or(f64::INFINITY);
        if v_max(t0, t1) * 3.6 < 22.0 {
            continue;
        }
        fast_launches += 1;
        assert!(
            ev.iter()
                .any(|e| (t0..t1).contains(&e.time_s) && e.event == ModeEventKind::LockupLocked),
            "the launch at {t0} s never locked up"
        );
    }
    assert!(fast_launches >= 7, "{fast_launches} launches past 22 km/h");
}

/// The lock-up's engagements do not depend on the integrator's tolerance: before the
/// ratio control held the turbine at the lock-up's engine speed above the engage speed, a
/// light cruise met the engage rule only in the instant of a transient, which a looser
/// step could miss (WLTC 14-17 lock-ups between rtol 1e-4 and 1e-3, UDDS 7-8).
#[test]
fn lockup_engagements_do_not_depend_on_the_tolerance() {
    let engagements = |rtol: Option<f64>| {
        let mut req = tc("cycle_udds");
        req.sample_interval_s = Some(1.0);
        req.parameters.solver.rtol = rtol;
        req.parameters.solver.atol = rtol.map(|r| r * 1e-2);
        let r = simulate(&req).unwrap();
        let t: Vec<f64> = r
            .diagnostics
            .mode_events
            .iter()
            .filter(|e| e.event == ModeEventKind::LockupEngaging)
            .map(|e| e.time_s)
            .collect();
        (r.summary.lockups, t)
    };
    let (n_default, t_default) = engagements(None);
    let (n_loose, t_loose) = engagements(Some(1e-3));
    assert!(n_default >= 15, "{n_default} lock-ups on UDDS");
    assert_eq!(n_default, n_loose);
    assert_eq!(t_default.len(), t_loose.len(), "{t_default:?}\n{t_loose:?}");
    for (a, b) in t_default.iter().zip(&t_loose) {
        assert!((a - b).abs() < 0.05, "engaged at {a} s and at {b} s");
    }
}

/// A light cruise above the engage speed locks up, with the engine at the lock-up's speed:
/// on the operating line the turbine would run at about 810 rpm there, where the engage
/// rule (engine at 1000 rpm, speed ratio 0.85) cannot hold.
#[test]
fn a_light_cruise_locks_up() {
    let mut req: SimulationRequest = serde_json::from_value(json!({
        "scenario": {"speed_trace": {"time_s": [0.0, 12.0, 40.0], "speed_m_s": [0.0, 7.8, 7.8]}},
        "sample_interval_s": 0.5,
    }))
    .unwrap();
    req.parameters.driveline.kind = DrivelineKind::TcCvt;
    let r = simulate(&req).unwrap();
    assert_eq!(r.summary.lockups, 1, "{:?}", r.diagnostics.mode_events);
    let i = r.signals.len() - 1;
    let col = |s| r.signals.column(s)[i];
    assert_eq!(col(Signal::Lockup), 1.0);
    let rpm = col(Signal::EngineSpeed) * 60.0 / std::f64::consts::TAU;
    assert!((995.0..1100.0).contains(&rpm), "{rpm} rpm");
}

#[test]
fn a_converter_without_lock_up_never_locks_and_follows_the_trace() {
    // `lockup_capacity_nm: 0` is the plain converter car: the same light cruise never locks,
    // keeps the converter's slip and heat, and still follows the trace.
    let run = |capacity_nm: f64| {
        let mut req: SimulationRequest = serde_json::from_value(json!({
            "scenario": {"speed_trace": {"time_s": [0.0, 12.0, 40.0], "speed_m_s": [0.0, 7.8, 7.8]}},
            "sample_interval_s": 0.5,
        }))
        .unwrap();
        req.parameters.driveline.kind = DrivelineKind::TcCvt;
        req.parameters.torque_converter.lockup_capacity_nm = capacity_nm;
        simulate(&req).unwrap()
    };
    let (open, locked) = (run(0.0), run(1500.0));
    assert_eq!(
        open.summary.lockups, 0,
        "{:?}",
        open.diagnostics.mode_events
    );
    assert!(
        open.signals
            .column(Signal::Lockup)
            .iter()
            .all(|&l| l == 0.0)
    );
    assert!(
        open.signals
            .column(Signal::TorqueLockup)
            .iter()
            .all(|&t| t == 0.0)
    );
    assert!(open.diagnostics.invariants.ok && open.diagnostics.energy_residual_rel < 1e-4);
    assert!(open.summary.trace_speed_error_max_m_s.unwrap() < 0.5);
    // Cruising, the open converter slips and heats; the locked one does not.
    let last = |r: &gncvt::sim::SimulationResult, s| *r.signals.column(s).last().unwrap();
    assert!(last(&open, Signal::PowerLossConverter) > 50.0);
    assert_eq!(last(&locked, Signal::PowerLossConverter), 0.0);
    assert!(open.summary.energy_loss_converter_j > locked.summary.energy_loss_converter_j);
    let e = {
        let mut req = tc("stall_compare");
        req.parameters.torque_converter.lockup_capacity_nm = -1.0;
        req.start().err().unwrap()
    };
    assert_eq!(e.field, "parameters.torque_converter.lockup_capacity_nm");
}

#[test]
fn udds_hwfet_and_us06_on_the_tc_cvt() {
    for (name, cycle) in [
        ("UDDS (TC-CVT)", "cycle_udds"),
        ("HWFET (TC-CVT)", "cycle_hwfet"),
        ("US06 (TC-CVT)", "cycle_us06"),
    ] {
        assert_follows_trace(name, &run_cycle(cycle, DrivelineKind::TcCvt));
    }
}

#[test]
fn every_tc_signal_is_there_and_the_gn_cvt_reads_neutral_values() {
    let gn = simulate(&SimulationRequest::named("full_launch")).unwrap();
    let (w_t, w_e) = (
        gn.signals.column(Signal::TurbineSpeed),
        gn.signals.column(Signal::EngineSpeed),
    );
    assert_eq!(w_t, w_e);
    assert!(
        gn.signals
            .column(Signal::PowerLossConverter)
            .iter()
            .all(|&p| p == 0.0)
    );
    assert_eq!(gn.summary.energy_loss_converter_j, 0.0);
    let r = simulate(&tc("full_launch")).unwrap();
    assert!(r.diagnostics.invariants.ok);
    assert!(r.signals.column(Signal::Lockup).contains(&1.0));
    assert!(r.signals.column(Signal::Mode).iter().all(|&m| m == 2.0));
    assert!(r.summary.time_0_100_kmh_s.is_some());
    assert_eq!(N_STATES, 22);
}

#[test]
fn what_only_the_gn_cvt_does_is_refused_by_name() {
    let field = |req: serde_json::Value| {
        SimulationRequest::from_json(&req.to_string())
            .unwrap()
            .start()
            .err()
            .map(|e| e.field)
    };
    let tc = json!({"driveline": {"kind": "tc_cvt"}});
    assert_eq!(
        field(json!({"scenario": "paper_fig8", "parameters": tc})).as_deref(),
        Some("scenario.modes")
    );
    assert_eq!(
        field(
            json!({"scenario": {"t_end_s": 2, "steps": [{"t_s": 1, "slip_setpoint": 0.02}]},
            "parameters": tc})
        )
        .as_deref(),
        Some("scenario.steps[0].slip_setpoint")
    );
    assert_eq!(
        field(
            json!({"scenario": {"t_end_s": 2, "initial": {"torque_out_demand_nm": -50}},
            "parameters": tc})
        )
        .as_deref(),
        Some("scenario.initial.torque_out_demand_nm")
    );
    assert_eq!(
        field(
            json!({"parameters": {"torque_converter": {"torque_ratio": [2, 1.8, 1.5, 1.4, 1.3]}}})
        )
        .as_deref(),
        Some("parameters.torque_converter.torque_ratio")
    );
    // The GN-CVT runs them.
    assert_eq!(field(json!({"scenario": "paper_fig8"})), None);
}

/// Every field on `kind`'s list of parameters it does not read, changed at once: numbers by
/// −7 % (0 to 0.01), a table's points but its last (the coupling point) too, the seed by
/// one, flags flipped; with the paths changed.
fn change_what_is_not_read(kind: DrivelineKind) -> (serde_json::Value, Vec<String>) {
    fn change(v: &mut serde_json::Value, path: String, changed: &mut Vec<String>) {
        use serde_json::Value;
        match v {
            Value::Object(m) => {
                for (k, v) in m.iter_mut() {
                    change(v, format!("{path}.{k}"), changed);
                }
                return;
            }
            Value::Bool(b) => *b = !*b,
            Value::Number(n) if n.is_u64() => *v = json!(n.as_u64().unwrap() + 1),
            Value::Number(n) => {
                let x = n.as_f64().unwrap();
                *v = json!(if x == 0.0 { 0.01 } else { 0.93 * x });
            }
            Value::Array(a) => {
                let last = a.len() - 1;
                a[..last]
                    .iter_mut()
                    .for_each(|x| *x = json!(0.93 * x.as_f64().unwrap()));
            }
            _ => panic!("{path}: no change made for {v}"),
        }
        changed.push(path);
    }
    let mut p = serde_json::to_value(gncvt::params::Parameters::default()).unwrap();
    p["driveline"]["kind"] = json!(kind.name());
    let mut changed = Vec::new();
    for unread in kind.unread_parameters() {
        let at = unread
            .split('.')
            .try_fold(&mut p, |v, k| v.get_mut(k))
            .unwrap_or_else(|| panic!("{unread} is not a parameter"));
        change(at, format!("parameters.{unread}"), &mut changed);
    }
    changed.sort();
    (p, changed)
}

#[test]
fn what_a_driveline_does_not_read_changes_nothing_and_is_named() {
    let runs: [(DrivelineKind, &[&str]); 2] = [
        (
            DrivelineKind::TcCvt,
            &["launch_and_stop", "stall_compare", "kickdown"],
        ),
        (DrivelineKind::GnCvt, &["launch_and_stop", "stall_compare"]),
    ];
    for (kind, scenarios) in runs {
        let (changed_params, changed) = change_what_is_not_read(kind);
        assert!(changed.len() >= 2, "{changed:?}");
        for scenario in scenarios {
            let run = |parameters: serde_json::Value| {
                let req = json!({"scenario": scenario, "t_end_s": 12, "parameters": parameters});
                simulate(&SimulationRequest::from_json(&req.to_string()).unwrap()).unwrap()
            };
            let base = run(json!({"driveline": {"kind": kind.name()}}));
            let other = run(changed_params.clone());
            assert!(base.diagnostics.parameters_without_effect.is_empty());
            assert_eq!(
                other.diagnostics.parameters_without_effect, changed,
                "{kind:?} {scenario}"
            );
            let same = |r: &gncvt::sim::SimulationResult| {
                serde_json::to_string(&(&r.summary, &r.signals)).unwrap()
            };
            assert!(
                same(&base) == same(&other),
                "{kind:?} on {scenario}: a parameter it does not read changed the run"
            );
        }
    }
    // The slip's regularisation speed at rest (MODEL.md §13's 1 rad/s) is a parameter: it
    // moves a launch and a stop, within the invariants, and is bounded by name.
    let mut req = tc("launch_and_stop");
    let base = simulate(&req).unwrap();
    req.parameters
        .tc_cvt_control
        .slip_regularisation_speed_rad_s = 0.3;
    let r = simulate(&req).unwrap();
    assert!(r.diagnostics.invariants.ok && r.diagnostics.energy_residual_rel < 1e-4);
    assert_ne!(
        r.signals.column(Signal::Slip),
        base.signals.column(Signal::Slip)
    );
    req.parameters
        .tc_cvt_control
        .slip_regularisation_speed_rad_s = 0.01;
    let e = req.start().err().unwrap();
    assert_eq!(
        e.field,
        "parameters.tc_cvt_control.slip_regularisation_speed_rad_s"
    );
    // Nor does the GN-CVT's geared-neutral point bound the TC-CVT's ratio range: a range
    // below r_GN = 1.4 runs on the TC-CVT, and is refused by name on the GN-CVT and in a
    // comparison (its GN-CVT half).
    let mut req = tc("stall_compare");
    req.parameters.variator.ratio_max = 1.3;
    let r = simulate(&req).unwrap();
    assert!(r.diagnostics.invariants.ok && r.summary.min_ratio_geometric >= 0.38 - 1e-9);
    // Named at the end of the range the point lies beyond.
    req.parameters.driveline.kind = DrivelineKind::GnCvt;
    assert_eq!(
        req.start().err().unwrap().field,
        "parameters.variator.ratio_max"
    );
    req.parameters.driveline.kind = DrivelineKind::default();
    let e = compare(&req, false, None, Threads::One).err().unwrap();
    assert!(
        e.to_string().contains("parameters.variator.ratio_max"),
        "{e}"
    );
    // A field it reads is not listed, and does change the run.
    let mut req = tc("stall_compare");
    req.parameters.controller.clamp_force_max_n = 30_000.0;
    req.parameters.clutches.time_constant_s = 0.06;
    let r = simulate(&req).unwrap();
    assert!(r.diagnostics.parameters_without_effect.is_empty());
    assert_ne!(
        r.summary.stall_heat_power_w,
        simulate(&tc("stall_compare"))
            .unwrap()
            .summary
            .stall_heat_power_w
    );
}

/// A hill start: the trace stands for 5 s and ramps to 15 m/s in 10 s; the brake comes off at
/// 5 s with the engine at idle.
fn hill_start(kind: &str, grade_rad: f64) -> gncvt::sim::SimulationResult {
    hill_start_of(kind, grade_rad, 1500.0, 0.01, json!({}))
}

/// The hill start of a car of `mass_kg`, sampled every `sample_interval_s`, with its
/// invariants and energy balance checked.
fn hill_start_of(
    kind: &str,
    grade_rad: f64,
    mass_kg: f64,
    sample_interval_s: f64,
    solver: serde_json::Value,
) -> gncvt::sim::SimulationResult {
    hill_start_with(
        kind,
        grade_rad,
        mass_kg,
        sample_interval_s,
        solver,
        json!({}),
    )
}

fn hill_start_with(
    kind: &str,
    grade_rad: f64,
    mass_kg: f64,
    sample_interval_s: f64,
    solver: serde_json::Value,
    tc_cvt_control: serde_json::Value,
) -> gncvt::sim::SimulationResult {
    let req = SimulationRequest::from_json(
        &json!({
            "scenario": {"speed_trace": {"time_s": [0, 5, 15, 25, 30, 36],
                                         "speed_m_s": [0, 0, 15, 15, 0, 0]}},
            "sample_interval_s": sample_interval_s,
            "parameters": {"driveline": {"kind": kind},
                           "vehicle": {"grade_rad": grade_rad, "mass_kg": mass_kg},
                           "solver": solver, "tc_cvt_control": tc_cvt_control}
        })
        .to_string(),
    )
    .unwrap();
    let what = format!("{kind}, {mass_kg} kg on {grade_rad} rad");
    let r = simulate(&req).unwrap_or_else(|e| panic!("{what}: {e}"));
    let d = &r.diagnostics;
    assert!(d.invariants.ok, "{what}: {:?}", d.invariants);
    assert!(
        d.energy_residual_rel < 1e-4,
        "{what}: {}",
        d.energy_residual_rel
    );
    // The trace stops at 30 s: the driver brakes the car to rest, against the grade and a
    // converter's creep, and holds it. (The brake used to apply only what the stop
    // deceleration needs on the flat: on 0.3 rad down both drivelines ran through the
    // stop to 45 km/h, on 0.15 rad the TC-CVT crept on at 8 km/h.)
    let (t, v) = (
        r.signals.column(Signal::Time),
        r.signals.column(Signal::VehicleSpeed),
    );
    let rolling_after_s = t
        .iter()
        .zip(v)
        .filter(|&(_, v)| *v != 0.0)
        .map(|(t, _)| *t)
        .fold(0.0_f64, f64::max);
    assert!(
        rolling_after_s < 32.0,
        "{what}: still rolling at {rolling_after_s} s"
    );
    r
}

#[test]
fn every_grade_a_road_has_runs_on_both_drivelines() {
    // From 30 % down to 30 % up, a light, the default and a heavy car: each run completes
    // with its invariants and energy balance (the TC-CVT used to fail from 14 % up). A
    // 3000 kg TC-CVT on 30 % comes to rest rolling back with its belt slipping grossly (the
    // belt cannot carry the grade): the belt slips on at rest until it grips, which ended
    // that run with a chatter of mode changes while the held mode knew only a sticking belt.
    for kind in ["gn_cvt", "tc_cvt"] {
        for mass_kg in [800.0, 1500.0, 3000.0] {
            for k in -6..=6 {
                hill_start_of(kind, 0.05 * f64::from(k), mass_kg, 0.1, json!({}));
            }
        }
    }
}

fn slowest_m_s(r: &gncvt::sim::SimulationResult) -> f64 {
    let v = r.signals.column(Signal::VehicleSpeed);
    v.iter().fold(0.0_f64, |m, &x| m.min(x))
}

#[test]
fn hill_starts_hold_and_launch_on_both_drivelines() {
    // On 0.15 rad (15 %) the TC-CVT's creep at idle (about 134 N m at the output) is less
    // than the grade's pull less rolling resistance (152 N m); the standing variator's static
    // friction (its torque loss) holds the rest, so the car stands until the engine builds
    // torque, then follows the trace. It used to depart backwards, meet at once the larger
    // torque a variator turning backwards passes, stop, depart again, and chatter until the
    // step budget ran out. The GN-CVT's geared neutral lets it roll back by millimetres per
    // second while the slip controller takes the load, on 0.3 rad too.
    for (kind, grade_rad, roll_back_max_m_s) in [
        ("gn_cvt", 0.15, 0.05),
        ("tc_cvt", 0.15, 0.0),
        ("gn_cvt", 0.3, 0.05),
    ] {
        let r = hill_start(kind, grade_rad);
        let s = &r.summary;
        let trace_m = s.trace_distance_m.unwrap();
        assert!(
            (s.distance_m / trace_m - 1.0).abs() < 0.01,
            "{kind}: {} m",
            s.distance_m
        );
        assert!(s.trace_speed_error_rms_m_s.unwrap() * 3.6 < 1.5, "{kind}");
        let v_min = slowest_m_s(&r);
        assert!(
            v_min >= -roll_back_max_m_s,
            "{kind} rolled back at {v_min} m/s"
        );
    }
}

#[test]
fn an_idling_tc_cvt_rolls_back_on_a_steep_hill_and_then_climbs() {
    // On 0.25 rad the pull (272 N m less rolling resistance) is more than creep and static
    // friction can hold (195 N m): the car rolls back until the engine has run up, the
    // turbine reverses under a slipping belt, and the car climbs, short of the trace with
    // the lock-up engaged on the lowest ratio. The turbine's reversal with the loss's sign
    // flip used to stop the integrator. Short of power on the climb, the car joins the
    // trace's 54 km/h from below: the driver's integral, wound up while the engine was at
    // full load, ran it up to 60 km/h (6 km/h ahead of the trace for 5 s) before it stops
    // integrating against a saturated drive.
    let r = hill_start("tc_cvt", 0.25);
    let v_min = slowest_m_s(&r);
    assert!((-0.1..0.0).contains(&v_min), "rolled back at {v_min} m/s");
    let s = &r.summary;
    assert!(
        s.distance_m > 0.85 * s.trace_distance_m.unwrap(),
        "{} m",
        s.distance_m
    );
    let ahead_kmh = ahead_of_trace_max_kmh(&r);
    assert!(ahead_kmh < 1.0, "{ahead_kmh} km/h ahead of the trace");
}

/// How far the car ran ahead of the trace at most on the run's signal grid (km/h, 0 if it
/// never did).
fn ahead_of_trace_max_kmh(r: &gncvt::sim::SimulationResult) -> f64 {
    let v = r.signals.column(Signal::VehicleSpeed);
    let target = r.signals.column(Signal::VehicleSpeedTarget);
    v.iter()
        .zip(target)
        .map(|(a, b)| (a - b) * 3.6)
        .fold(0.0, f64::max)
}

#[test]
fn a_car_short_of_power_catches_up_without_running_ahead() {
    // 2200 kg on US06: both drivelines lack the power for its steepest accelerations. The
    // driver's integral wound up there and, once the car caught up, ran it ahead of the
    // trace while it unwound (TC-CVT 5.4 km/h ahead, 22.6 of its 56.4 s off the trace;
    // GN-CVT 2.5 km/h, 6.1 of 20.9 s). Against a saturated drive it no longer integrates.
    for (kind, off_max_s) in [(DrivelineKind::GnCvt, 19.0), (DrivelineKind::TcCvt, 40.0)] {
        let mut req = SimulationRequest::named("cycle_us06");
        req.parameters.driveline.kind = kind;
        req.parameters.vehicle.mass_kg = 2200.0;
        req.sample_interval_s = Some(0.1);
        let r = simulate(&req).unwrap();
        let what = kind.name();
        let ahead_kmh = ahead_of_trace_max_kmh(&r);
        assert!(
            ahead_kmh < 2.0,
            "{what}: {ahead_kmh} km/h ahead of the trace"
        );
        let off_s = r.summary.trace_time_off_s.unwrap();
        assert!(off_s < off_max_s, "{what}: {off_s} s off the trace");
        assert!(r.diagnostics.invariants.ok, "{what}");
    }
}

#[test]
fn a_weak_engines_kickdowns_do_not_pull_the_car_back() {
    // US06 with the full-load torques at 0.6 (a 1.2 L class engine): the TC-CVT's
    // kickdowns at the ratio gain alone ran the engine up on the car's kinetic energy,
    // 26 s of the cycle with the output pulling back under a demand above 100 N m (to
    // -202 N m), 10.3 L/100 km and 109 s off the trace; the downshift is now held to what
    // the torque into the primary leaves for the run-up (9.1 L/100 km, 77 s). (The
    // GN-CVT's upshift overlap no longer reverses the output either: tests/sim_cycles.rs.)
    for kind in [DrivelineKind::TcCvt] {
        let mut req = SimulationRequest::named("cycle_us06");
        req.parameters.driveline.kind = kind;
        for t in &mut req.parameters.engine.full_load_torque_nm {
            *t *= 0.6;
        }
        req.sample_interval_s = Some(0.1);
        let r = simulate(&req).unwrap();
        cycle_bounds::assert_a_driving_demand_never_pulls_back(kind.name(), &r, 0.0);
        assert!(r.diagnostics.invariants.ok, "{}", kind.name());
    }
}

#[test]
fn a_converter_without_lock_up_does_not_pull_the_car_back_at_a_kickdown() {
    // Unlocked, a kickdown's downshift at the ratio gain alone ran the turbine past the
    // engine and the converter braked the car: US06 without a lock-up at 298 s and 576 s,
    // -342 to -450 N m for +300 to +380 N m demanded (1.3 s of the cycle, the belt to
    // 7.7 %; at 2500 kg 3.1 s and 13.8 %). The downshift is now held to what the turbine's
    // torque leaves for its run-up while the driver asks for torque.
    for mass_kg in [1500.0, 2500.0] {
        let r = run_checked(&json!({
            "scenario": "cycle_us06",
            "sample_interval_s": 0.1,
            "parameters": {"driveline": {"kind": "tc_cvt"},
                           "torque_converter": {"lockup_capacity_nm": 0},
                           "vehicle": {"mass_kg": mass_kg}}
        }));
        let name = format!("US06 without lock-up, {mass_kg} kg");
        cycle_bounds::assert_a_driving_demand_never_pulls_back(&name, &r, 0.0);
        assert!(
            r.summary.max_abs_slip < 0.06,
            "{name}: {}",
            r.summary.max_abs_slip
        );
    }
}

#[test]
fn a_heavy_kickdown_keeps_the_belt_within_its_capacity() {
    // A 2500 kg car's full-load kickdown from rest asks the converter's multiplied torque
    // of a belt already at the 45 kN clamping limit: without the belt's protection it
    // slipped 0.37 s above 6 %, up to 25 %. The engine's torque is now held to the belt's
    // budget (97 % of its capacity at the maximum clamping).
    let mut req = tc("kickdown");
    req.parameters.vehicle.mass_kg = 2500.0;
    let r = simulate(&req).unwrap();
    assert_eq!(r.summary.time_macro_slip_s, 0.0);
    assert!(r.summary.max_abs_slip < 0.04, "{}", r.summary.max_abs_slip);
    assert!(
        r.summary.force_pulley_max_n > 44_000.0,
        "the clamping limit is reached"
    );
    assert!(r.diagnostics.invariants.ok);
    // The limit's gain lets the engine run up while the belt is below its budget: the
    // steady limit alone (gain 1) held the 1500 kg car's run-up back, 0.07 s to 50 km/h
    // against the default gain 2 (the belt's traction within 83 % and 90 % of its
    // capacity, 95 % without a limit).
    let to_50_s = |gain: f64| {
        let mut req = tc("kickdown");
        req.parameters.tc_cvt_control.belt_protection_gain = gain;
        simulate(&req).unwrap().summary.time_0_50_kmh_s.unwrap()
    };
    let (steady, default) = (to_50_s(1.0), to_50_s(2.0));
    assert!(steady > default + 0.04, "{steady} against {default} s");
}

#[test]
fn a_heavy_cars_upshift_is_held_to_what_the_belt_can_carry() {
    // A 2500 kg car behind US06 at full load (engine near 6300 rpm, clamping near its
    // 45 kN limit) upshifted as the trace eased at 60 s and 147 s: the operating line's
    // target fell with the demand, the ratio swept 0.41 -> 0.62 in 0.2 s, and the slowing
    // engine's inertia alone took the belt past its capacity (0.17 s above 6 %, up to
    // 8.4 %). The belt's protection now holds the upshift's thrust to the budget's room.
    let mut req = tc("cycle_us06");
    req.parameters.vehicle.mass_kg = 2500.0;
    req.sample_interval_s = Some(0.01);
    let r = simulate(&req).unwrap();
    let s = &r.summary;
    assert_eq!(s.time_macro_slip_s, 0.0);
    assert!(s.max_abs_slip < 0.06, "{}", s.max_abs_slip);
    assert!(r.diagnostics.invariants.ok);
    // The default car's tip-out from full load at 72 km/h: the target falls to idle at once
    // (0.08 s above 6 %, up to 7.8 %, before the limit).
    let r = simulate(&tc("launch_and_stop")).unwrap();
    assert_eq!(r.summary.time_macro_slip_s, 0.0);
    assert!(r.summary.max_abs_slip < 0.04, "{}", r.summary.max_abs_slip);
}

#[test]
fn a_tip_in_while_locked_is_clamped_before_the_torque_arrives() {
    // US06's tip-ins from a light cruise at 87-103 km/h (the lock-up closed, the clamping
    // on its 2 kN minimum) raised the engine torque from 0-30 to 135 N m within 0.1 s; the
    // clamping followed the torque itself, behind the 30 ms hydraulics, and the belt
    // slipped past 6 % at four of them (0.12 s in all, UDDS 0.18 s, up to 8.5 %). While
    // locked it now also covers the commanded engine torque's pending change.
    for (cycle, slip_max) in [("cycle_us06", 0.06), ("cycle_udds", 0.04)] {
        let mut req = tc(cycle);
        req.sample_interval_s = Some(0.01);
        let r = simulate(&req).unwrap();
        let s = &r.summary;
        assert_eq!(s.time_macro_slip_s, 0.0, "{cycle}");
        assert!(s.max_abs_slip < slip_max, "{cycle}: {}", s.max_abs_slip);
        assert!(r.diagnostics.invariants.ok, "{cycle}");
    }
}

#[test]
fn both_drivelines_follow_udds_down_a_6_percent_descent() {
    // Downhill the grade pulls (0.9 kN at 6 %) and a TC-CVT's converter creeps (1.6 kN at
    // the wheels at idle): the TC-CVT rolled on at 2.3 km/h through every stop of the trace,
    // 260 s off it (19 % of the cycle). The driver now brakes to rest at the stop
    // deceleration against all of it. Within the flat cycles' bounds for the trace (fuel
    // is lower downhill and not bounded here).
    for kind in [DrivelineKind::GnCvt, DrivelineKind::TcCvt] {
        let mut req = SimulationRequest::named("cycle_udds");
        req.parameters.driveline.kind = kind;
        req.parameters.vehicle.grade_rad = -0.06;
        req.sample_interval_s = Some(0.1);
        let r = simulate(&req).unwrap();
        let s = &r.summary;
        let what = kind.name();
        let duration_s = *r.signals.column(Signal::Time).last().unwrap();
        let off_s = s.trace_time_off_s.unwrap();
        assert!(off_s < 0.03 * duration_s, "{what}: {off_s} s off the trace");
        let rms_kmh = s.trace_speed_error_rms_m_s.unwrap() * 3.6;
        assert!(rms_kmh < 1.5, "{what}: RMS {rms_kmh} km/h");
        let trace_m = s.trace_distance_m.unwrap();
        assert!(
            (s.distance_m / trace_m - 1.0).abs() < 0.01,
            "{what}: {} m",
            s.distance_m
        );
        assert!(r.diagnostics.invariants.ok, "{what}");
        assert!(r.diagnostics.energy_residual_rel < 1e-4, "{what}");
    }
}

#[test]
fn a_belt_that_arrives_at_rest_slipping_slips_on_until_it_grips() {
    // 3000 kg on 0.3 rad: the TC-CVT's belt carries at most 639 N m at the output against
    // the grade's 652 N m. Without the belt's protection (MODEL.md §13 as written) the
    // engine runs to full load, the car rolls back with the belt slipping and its turbine
    // at 80 rad/s, comes to rest on the brake-free stiction and stands there with the belt
    // slipping (about 20 kW of slip heat, the turbine turning) until the demand falls.
    // At a scripted run's tolerance: the residual then shows the booking at the grip
    // (1e-7 without it), not the trace default's integration error (3e-8).
    let solver = json!({"rtol": 1e-6, "atol": 1e-8});
    let r = hill_start_with(
        "tc_cvt",
        0.3,
        3000.0,
        0.05,
        solver.clone(),
        json!({"belt_protection": false}),
    );
    let (t, w_t, v) = (
        r.signals.column(Signal::Time),
        r.signals.column(Signal::TurbineSpeed),
        r.signals.column(Signal::VehicleSpeed),
    );
    let at = |ts: f64| t.iter().position(|&x| (x - ts).abs() < 1e-9).unwrap();
    let i = at(20.0);
    assert_eq!(v[i], 0.0, "the car stands");
    assert!(
        w_t[i] > 50.0,
        "the belt slips at rest: turbine at {} rad/s",
        w_t[i]
    );
    assert!(r.signals.column(Signal::PowerLossSlip)[i] > 1e4);
    // As the trace slows, the engine and turbine slow: the belt grips at the edge of the
    // slip's regularisation band (where its traction still carries the grade) and the car
    // stands on the gripping belt until the falling demand lets it roll back to the brake.
    let ev = serde_json::to_value(&r.diagnostics.mode_events).unwrap();
    let grips: Vec<f64> = ev
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["event"] == "belt grips")
        .map(|e| e["time_s"].as_f64().unwrap())
        .collect();
    assert_eq!(grips.len(), 1, "{ev}");
    assert!(grips[0] > 25.0 && grips[0] < 30.0, "{grips:?}");
    // The turbine's energy at the grip is booked as slip heat: the balance stays closed.
    let residual = r.diagnostics.energy_residual_rel;
    assert!(residual < 1e-8, "{residual}");

    // With the protection (the default) the engine is held to the belt's budget: the
    // turbine stays near rest, the car creeps back on the grade it cannot climb (by
    // millimetres per second, on the slip's regularisation) with tens of watts of slip
    // heat instead of 20 kW, and no belt slips at rest.
    let r = hill_start_of("tc_cvt", 0.3, 3000.0, 0.05, solver);
    let (t, w_t, v) = (
        r.signals.column(Signal::Time),
        r.signals.column(Signal::TurbineSpeed),
        r.signals.column(Signal::VehicleSpeed),
    );
    let i = t.iter().position(|&x| (x - 20.0).abs() < 1e-9).unwrap();
    assert!(w_t[i].abs() < 1.0, "turbine at {} rad/s", w_t[i]);
    assert!(v[i] < 0.0 && v[i] > -0.01, "{} m/s", v[i]);
    assert!(r.signals.column(Signal::PowerLossSlip)[i] < 100.0);
    let ev = serde_json::to_value(&r.diagnostics.mode_events).unwrap();
    assert!(
        !ev.as_array()
            .unwrap()
            .iter()
            .any(|e| e["event"] == "belt grips"),
        "{ev}"
    );
}

#[test]
fn the_tc_cvt_driver_brakes_against_the_creep() {
    // The converter creeps at zero demand (up to 120 N m at the output near rest). With
    // MODEL.md §12's brake alone the TC-CVT reached every stop of UDDS about 2.7 km/h behind
    // the trace: 27.6 s off it (> 2 km/h), and 45.7 s with a 900 rpm idle, past issue 10's
    // 3 % of the cycle. The driver now brakes the creep off as well, the whole push once
    // the law asks for a twentieth of it: up to as much again as the law's application, a
    // light car (900 kg, where the creep weighs most) was 2 km/h behind every stop, 4.9 s
    // off (now 0.0 s), the default car 2.8 s (0.0 s), the 900 rpm idle 10.9 s (3.4 s).
    for (mass, idle, off_max_s) in [
        (None, None, 0.5),
        (Some(900.0), None, 0.5),
        (None, Some(94.2), 6.0),
    ] {
        let mut params = json!({"driveline": {"kind": "tc_cvt"}});
        if let Some(w) = idle {
            params["engine"] = json!({"idle_speed_rad_s": w});
        }
        if let Some(m) = mass {
            params["vehicle"] = json!({"mass_kg": m});
        }
        let req = json!({"scenario": "cycle_udds", "sample_interval_s": 0.1, "parameters": params});
        let r = run_checked(&req);
        let s = &r.summary;
        let off = s.trace_time_off_s.unwrap();
        assert!(off < off_max_s, "{params}: {off} s off the trace");
        // At the stops: the car is never more than 2.5 km/h above a standing trace.
        let (v, target) = (
            r.signals.column(Signal::VehicleSpeed),
            r.signals.column(Signal::VehicleSpeedTarget),
        );
        if idle.is_none() {
            let worst = (0..v.len())
                .filter(|&i| target[i] == 0.0)
                .map(|i| v[i])
                .fold(0.0f64, f64::max);
            assert!(
                worst * 3.6 < 2.5,
                "{} km/h at a standing trace",
                worst * 3.6
            );
        }
    }
}

#[test]
fn a_rigid_belt_tc_cvt_leaves_rest() {
    // `slip_relaxation_time_s` 0: the belt sticks at rest with the turbine standing and a
    // moving evaluation from there carries no belt torque, so a departure check on it held
    // the car at rest for a whole WLTC (the rigid TC-CVT belt is exempt from the check).
    let req = json!({
        "scenario": {"speed_trace": {"time_s": [0, 2, 12, 30], "speed_m_s": [0, 0, 10, 10]}},
        "sample_interval_s": 0.1,
        "parameters": {"driveline": {"kind": "tc_cvt"}, "variator": {"slip_relaxation_time_s": 0.0}},
    });
    let r = run_checked(&req);
    let (d, d_ref) = (r.summary.distance_m, r.summary.trace_distance_m.unwrap());
    assert!((d - d_ref).abs() < 0.02 * d_ref, "{d} m against {d_ref} m");
}

#[test]
fn a_tc_cvt_crawls_stop_and_go_at_walking_pace() {
    // Pulses to 1-2 km/h every 6 s, the brake taking the converter's creep at each stop.
    // Held, the brake was the driver's own application, moving twice that (it takes the
    // push), and the relaxed belt's rigid torque came from a linearisation on the wrong
    // side of the brake's kink: the car stopped and left again at one instant until the
    // step budget ran out (29.86 s; on a longer crawl "too many mode changes" at 72 s).
    let time_s: Vec<f64> = (0..=26).map(|k| 3.0 * k as f64).collect();
    let peaks = [
        0.23, 0.41, 0.55, 0.55, 0.55, 0.49, 0.4, 0.58, 0.45, 0.44, 0.44, 0.37, 0.24,
    ];
    let speed_m_s: Vec<f64> = (0..=26)
        .map(|k| if k % 2 == 1 { peaks[k / 2] } else { 0.0 })
        .collect();
    let req = json!({
        "scenario": {"speed_trace": {"time_s": time_s, "speed_m_s": speed_m_s}},
        "sample_interval_s": 0.1,
        "parameters": {"driveline": {"kind": "tc_cvt"}},
    });
    let r = run_checked(&req);
    assert!(r.diagnostics.energy_residual_rel < 1e-6);
    // At most a stop and a release per pulse, and the trace followed within 3 km/h.
    let events = r.diagnostics.mode_events.len();
    assert!(events <= 2 * 14, "{events} mode events");
    let worst = r.summary.trace_speed_error_max_m_s.unwrap();
    assert!(worst * 3.6 < 3.0, "{} km/h off the trace", worst * 3.6);
}

#[test]
fn a_heavy_cars_samples_never_put_the_ratio_past_its_stop() {
    // Leaving the low stop fast (UDDS at 1260.5 s), the dense output's cubic between two step
    // ends on the right side of the stop undershot it by 3.4e-7, and the run's invariants
    // read as broken (a sweep over the mass found it at 2500 kg).
    let r = run_checked(&json!({
        "scenario": "cycle_udds",
        "parameters": {"driveline": {"kind": "tc_cvt"}, "vehicle": {"mass_kg": 2500}}
    }));
    assert_eq!(r.diagnostics.invariants.ratio_outside_limits_max, 0.0);
}

#[test]
fn a_lock_up_smaller_than_the_engines_torque_slips_instead_of_chattering() {
    // A lock-up of 100-200 N m meets its capacity at kickdowns and upshifts. The control
    // switched its inertia and limits with the stick state and the lock-up chattered
    // between locked and slipping at one instant (US06 at 200 N m, 142 s; WLTC at 150 N m,
    // 1722 s), and at 150 N m `launch_and_stop` slipped both ways 6 000 times in its
    // upshift until the steps ran out: now the controller takes a lock-up holding its full
    // command as engaged, and a locked one sticks while slipping would turn straight back.
    for (name, capacity_nm) in [
        ("cycle_us06", 200.0),
        ("cycle_us06", 100.0),
        ("cycle_wltc_class3b", 150.0),
        ("launch_and_stop", 150.0),
        ("kickdown", 150.0),
    ] {
        let r = run_checked(&json!({
            "scenario": name,
            "parameters": {"driveline": {"kind": "tc_cvt"},
                           "torque_converter": {"lockup_capacity_nm": capacity_nm}}
        }));
        let events = r.diagnostics.mode_events.len();
        assert!(
            events < 400,
            "{name} at {capacity_nm} N m: {events} mode events"
        );
        let lockup = r.signals.column(Signal::TorqueLockup);
        let over_nm = lockup
            .iter()
            .fold(0.0_f64, |m, t| m.max(t.abs() - capacity_nm));
        assert!(
            over_nm < 1.0,
            "{name}: the lock-up carries {over_nm} N m past its capacity"
        );
    }
}

#[test]
fn an_idle_at_or_above_the_lock_up_release_is_refused_naming_the_field_sent() {
    // The idle governor holds the engine at idle: a lock-up releasing only below it stayed
    // closed on every coast-down, and the governor drove the car against the brake (UDDS:
    // 6.89 L/100 km at a 94 rad/s idle, below the release; 7.17 at 100, 7.97 at 105).
    let run = |params: serde_json::Value| {
        let body = json!({"scenario": "cycle_udds", "parameters": params}).to_string();
        simulate(&SimulationRequest::from_json(&body).unwrap())
    };
    let e = run(json!({"driveline": {"kind": "tc_cvt"}, "engine": {"idle_speed_rad_s": 100.0}}))
        .unwrap_err();
    let gncvt::error::SimulationError::Invalid(e) = e else {
        panic!("{e}")
    };
    assert_eq!(e.field, "parameters.engine.idle_speed_rad_s", "{e}");
    assert!(
        e.message
            .contains("lockup_release_engine_speed_rad_s = 94.2"),
        "{e}"
    );
    let e = run(json!({"driveline": {"kind": "tc_cvt"},
                       "torque_converter": {"lockup_release_engine_speed_rad_s": 80.0}}))
    .unwrap_err();
    let gncvt::error::SimulationError::Invalid(e) = e else {
        panic!("{e}")
    };
    assert_eq!(
        e.field, "parameters.torque_converter.lockup_release_engine_speed_rad_s",
        "{e}"
    );
    // Raised with the idle it runs, and so do the GN-CVT (which has no converter) and a
    // converter without lock-up.
    for params in [
        json!({"driveline": {"kind": "tc_cvt"}, "engine": {"idle_speed_rad_s": 100.0},
               "torque_converter": {"lockup_release_engine_speed_rad_s": 110.0,
                                    "lockup_engine_speed_min_rad_s": 120.0}}),
        json!({"engine": {"idle_speed_rad_s": 100.0}}),
        json!({"driveline": {"kind": "tc_cvt"}, "engine": {"idle_speed_rad_s": 100.0},
               "torque_converter": {"lockup_capacity_nm": 0.0}}),
    ] {
        let body = json!({"scenario": "full_launch_auto", "t_end_s": 3.0, "parameters": params})
            .to_string();
        simulate(&SimulationRequest::from_json(&body).unwrap()).unwrap();
    }
}

#[test]
fn the_launch_heat_to_50_kmh_is_the_driveline_heat_over_one_window_for_both() {
    // `launch_heat_j` ends at each driveline's own shift (the GN-CVT's upshift near 70 km/h,
    // the TC-CVT's lock-up near 21 km/h on `stall_compare`); the 0-50 km/h figure is the
    // same heat from the launch to 50 km/h on both: the integral of the loss signals.
    for kind in ["gn_cvt", "tc_cvt"] {
        let body = json!({"scenario": "stall_compare", "sample_interval_s": 0.002,
                          "parameters": {"driveline": {"kind": kind}}})
        .to_string();
        let r = simulate(&SimulationRequest::from_json(&body).unwrap()).unwrap();
        let s = &r.summary;
        let col = |sig| r.signals.column(sig);
        let (t, v) = (col(Signal::Time), col(Signal::VehicleSpeed));
        let heat_w: Vec<f64> = (0..t.len())
            .map(|i| {
                col(Signal::PowerLossSlip)[i]
                    + col(Signal::PowerLossTorque)[i]
                    + col(Signal::PowerLossClutch)[i]
                    + col(Signal::PowerLossConverter)[i]
            })
            .collect();
        let launch = (0..t.len()).find(|&i| t[i] > 4.0 && v[i] > 0.0).unwrap() - 1;
        let t50 = t[launch] + s.time_0_50_kmh_s.unwrap();
        let integral: f64 = (launch + 1..t.len())
            .filter(|&i| t[i] <= t50)
            .map(|i| 0.5 * (heat_w[i] + heat_w[i - 1]) * (t[i] - t[i - 1]))
            .sum();
        let figure = s.launch_heat_0_50_kmh_j.unwrap();
        assert!(
            (figure / integral - 1.0).abs() < 0.01,
            "{kind}: {figure} J against {integral} J"
        );
        assert!(
            figure > 1e3 && figure < s.energy_engine_j,
            "{kind}: {figure}"
        );
    }
}
