//! MODEL.md §10 on every sample of the reference runs, energy balance, convergence, the
//! brake's stiction, incremental runs and bad input.

use gncvt::params::{Method, Parameters};
use gncvt::scenario::Channel;
use gncvt::sim::integrate::ModeEventKind;
use gncvt::sim::signals::Signal;
use gncvt::sim::{SimulationRequest, SimulationResult, simulate};

const REFERENCE: &[&str] = &["paper_fig8", "reverse_launch"];

fn sig<'a>(r: &'a SimulationResult, name: &str) -> &'a [f64] {
    r.signals.get(name).unwrap()
}

#[test]
fn invariants_hold_on_every_sample() {
    for name in REFERENCE {
        let r = simulate(&SimulationRequest::named(name)).unwrap();
        let p = &r.parameters.transmission;
        let (rho, r_gn) = (p.planetary_ratio, (1.0 + p.planetary_ratio) * p.chain_ratio);
        let n = r.signals.len();
        assert_eq!(n, 1501);
        for i in 0..n {
            let (w_in, w_out, r_w) = (
                sig(&r, "engine_speed_rad_s")[i],
                sig(&r, "output_speed_rad_s")[i],
                sig(&r, "ratio_speed")[i],
            );
            assert!(
                (w_out - w_in * (r_gn - r_w) / rho).abs() <= 1e-12 * w_in,
                "Eq. 1 at sample {i}"
            );
            let t_sec = sig(&r, "torque_secondary_nm")[i];
            assert!(
                (sig(&r, "torque_out_nm")[i] + rho * t_sec).abs() <= 1e-12 * (1.0 + t_sec.abs())
            );
            let t_in = sig(&r, "torque_primary_nm")[i] - r_gn * t_sec;
            assert!((sig(&r, "torque_in_nm")[i] - t_in).abs() <= 1e-12 * (1.0 + t_in.abs()));
            assert!(sig(&r, "power_loss_slip_w")[i] >= 0.0);
            assert!(sig(&r, "power_loss_torque_w")[i] >= 0.0);
            assert!(
                sig(&r, "power_brake_w")[i] >= 0.0,
                "the brake never accelerates"
            );
            // The ratio stops are hard: a ratio that leaves a stop and is pushed straight
            // back meets it again (it once ran through the OD stop to 3.19 in reverse_launch),
            // and a sample between two steps is never past a stop either (the dense output's
            // cubic put a ratio on the stop 1 ulp past it, in 17 samples of paper_fig8).
            let ratio = sig(&r, "ratio_geometric")[i];
            let v = &r.parameters.variator;
            assert!(
                ratio >= v.ratio_min && ratio <= v.ratio_max,
                "{name}: r_G = {ratio} at sample {i}"
            );
            for (name, col) in r.signals.columns() {
                assert!(col[i].is_finite(), "{name} at {i}");
            }
        }
        assert!(
            r.diagnostics.invariants.ok,
            "{name}: {:?}",
            r.diagnostics.invariants
        );
        assert!(
            r.diagnostics.energy_residual_rel < 1e-4,
            "{name}: {}",
            r.diagnostics.energy_residual_rel
        );
        // Uniform grid.
        let t = sig(&r, "time_s");
        assert!(t.windows(2).all(|w| ((w[1] - w[0]) - 0.01).abs() < 1e-12));
    }
}

fn with_solver(name: &str, rtol: f64, method: Method) -> SimulationResult {
    let mut req = SimulationRequest::named(name);
    req.parameters.solver.rtol = Some(rtol);
    req.parameters.solver.atol = Some(rtol * 1e-2);
    req.parameters.solver.method = method;
    simulate(&req).unwrap()
}

/// `name` with `parameters.solver.lag_tolerance_factor` at `factor`, which must take fewer
/// steps than `steps_at_one`.
fn with_lag_factor(name: &str, factor: f64, steps_at_one: usize) -> SimulationResult {
    let mut req = SimulationRequest::named(name);
    req.parameters.solver.lag_tolerance_factor = factor;
    let r = simulate(&req).unwrap();
    let steps = r.diagnostics.stats.steps;
    assert!(
        steps < steps_at_one * 9 / 10,
        "{name}: {steps} vs {steps_at_one} steps"
    );
    assert_eq!(r.parameters.solver.lag_tolerance_factor, factor);
    r
}

#[test]
fn summary_converges_with_tolerance_and_method() {
    for name in REFERENCE {
        let base = simulate(&SimulationRequest::named(name)).unwrap();
        for other in [
            with_solver(name, 1e-8, Method::Rkf45),
            with_solver(name, 1e-8, Method::Dop853),
            // The implicit BDF (the one that also runs the drive cycles) at the default rtol.
            with_solver(name, 1e-6, Method::Bdf),
            // The actuator lags and integrators at ten times the tolerances: fewer steps.
            with_lag_factor(name, 10.0, base.diagnostics.stats.steps),
        ] {
            let (a, b) = (&base.summary, &other.summary);
            let pairs = [
                (
                    a.stall_torque_out_nm.unwrap(),
                    b.stall_torque_out_nm.unwrap(),
                ),
                (
                    a.stall_power_variator_w.unwrap(),
                    b.stall_power_variator_w.unwrap(),
                ),
                (a.peak_power_variator_w, b.peak_power_variator_w),
                (a.peak_power_engine_w, b.peak_power_engine_w),
                (
                    a.launch_accel_mean_m_s2.unwrap(),
                    b.launch_accel_mean_m_s2.unwrap(),
                ),
                (a.max_abs_slip, b.max_abs_slip),
                (a.final_vehicle_speed_m_s, b.final_vehicle_speed_m_s),
                (a.energy_engine_j, b.energy_engine_j),
                (a.energy_loss_slip_j, b.energy_loss_slip_j),
            ];
            for (k, (x, y)) in pairs.iter().enumerate() {
                assert!(((x - y) / y).abs() < 0.005, "{name} figure {k}: {x} vs {y}");
            }
        }
    }
}

fn custom(json: &str) -> Result<SimulationResult, gncvt::error::SimulationError> {
    simulate(&SimulationRequest::from_json(json).unwrap())
}

#[test]
fn brake_holds_exactly_and_slides_past_its_capacity() {
    // Demand 400 N m at the output against 6000 N m at the wheels (1500 N m at the output).
    let held = custom(
        r#"{"scenario": {"t_end_s": 3, "steps": [{"t_s": 0.5, "torque_out_demand_nm": 400,
        "engine_speed_setpoint_rad_s": 230}]}}"#,
    )
    .unwrap();
    assert!(sig(&held, "output_speed_rad_s").iter().all(|&w| w == 0.0));
    // A weak brake (200 N m at the wheels = 50 N m at the output) cannot hold it: it slides,
    // and its torque only ever opposes the motion.
    let slid = custom(r#"{"scenario": {"t_end_s": 3, "steps": [{"t_s": 0.5, "torque_out_demand_nm": 400,
        "engine_speed_setpoint_rad_s": 230}]}, "parameters": {"vehicle": {"brake_torque_capacity_wheel_nm": 200}}}"#)
    .unwrap();
    let w = sig(&slid, "output_speed_rad_s");
    assert!(*w.last().unwrap() > 1.0);
    assert!(sig(&slid, "power_brake_w").iter().all(|&p| p >= 0.0));
    assert!(
        slid.diagnostics
            .mode_events
            .iter()
            .any(|e| e.event == ModeEventKind::StandstillReleased)
    );
    // Parked on a 10 % grade with the brake: held; released with no demand: rolls back.
    let hill = r#"{"scenario": {"t_end_s": 4, "steps": [{"t_s": 1, "brake": false}]},
        "parameters": {"vehicle": {"grade_rad": 0.0997}}}"#;
    let r = custom(hill).unwrap();
    let w = sig(&r, "output_speed_rad_s");
    assert!(w[..100].iter().all(|&x| x == 0.0));
    assert!(*w.last().unwrap() < -1.0, "rolls back downhill");
    assert!(r.diagnostics.energy_residual_rel < 1e-4);
}

#[test]
fn slip_sensor_noise_and_offset_barely_change_the_stall_torque() {
    let base = simulate(&SimulationRequest::named("paper_fig8")).unwrap();
    let mut req = SimulationRequest::named("paper_fig8");
    req.parameters.sensor.slip_noise_std = 0.002;
    req.parameters.sensor.slip_offset = 0.003;
    let noisy = simulate(&req).unwrap();
    let (a, b) = (
        base.summary.stall_torque_out_nm.unwrap(),
        noisy.summary.stall_torque_out_nm.unwrap(),
    );
    assert!(((b - a) / a).abs() < 0.03, "{a} vs {b}");
    assert!(noisy.summary.stall_slip_abs.unwrap() != base.summary.stall_slip_abs.unwrap());
    // Reproducible by seed.
    let again = simulate(&req).unwrap();
    assert_eq!(sig(&again, "slip"), sig(&noisy, "slip"));
}

#[test]
fn incremental_run_matches_and_live_sets_change_the_trajectory() {
    let req = SimulationRequest::named("paper_fig8");
    let whole = simulate(&req).unwrap();
    let mut sim = req.start().unwrap();
    let mut t = 0.0;
    while !sim.is_done() {
        t += 0.37;
        sim.advance_to(t).unwrap();
    }
    // Whole segments each time: a run in pieces takes exactly the steps of a run in one.
    assert_eq!(&whole.signals, sim.signals());
    assert_eq!(whole.diagnostics.stats, *sim.stats());

    // A live change at sample 601 (6.01 s) after the run was computed past it: the run
    // goes back to the segment start before it and integrates again, and ends up exactly
    // where the scenario with that step written in it does.
    let mut sim = req.start().unwrap();
    sim.keep_restarts();
    sim.advance_to(6.005).unwrap();
    assert_eq!(
        sim.time_s(),
        7.0,
        "whole segments (at most 1 s): computed ahead"
    );
    let applied = sim
        .set_from_sample(601, Channel::TorqueDemand, 200.0)
        .unwrap();
    assert!((applied - 6.01).abs() < 1e-12);
    sim.advance_to(f64::INFINITY).unwrap();
    let mut scenario = req.resolved_scenario().unwrap();
    scenario.steps.push(
        serde_json::from_value(serde_json::json!({"t_s": applied, "torque_out_demand_nm": 200.0}))
            .unwrap(),
    );
    let replay = simulate(
        &SimulationRequest::from_json(&serde_json::json!({"scenario": scenario}).to_string())
            .unwrap(),
    )
    .unwrap();
    assert_eq!(&replay.signals, sim.signals());
    assert_eq!(replay.diagnostics.stats, *sim.stats());
    let i = 750; // t = 7.5 s
    let (t_live, t_whole) = (
        sim.signals().column(Signal::TorqueOut)[i],
        sig(&whole, "torque_out_nm")[i],
    );
    assert!(t_live < 0.6 * t_whole, "{t_live} vs {t_whole}");
    assert!(sim.set(Channel::Brake, 3.0).is_err());

    // Stopped at sample 800: the run ends there, integrated exactly to 7.99 s, as a
    // scenario ending there would.
    let mut sim = req.start().unwrap();
    sim.keep_restarts();
    sim.advance_to(8.5).unwrap();
    sim.end_at_sample(800).unwrap();
    assert!(sim.is_done() && sim.signals().len() == 800);
    assert!((sim.time_s() - 7.99).abs() < 1e-12);
    let short = simulate(
        &SimulationRequest::from_json(r#"{"scenario": "paper_fig8", "t_end_s": 7.99}"#).unwrap(),
    )
    .unwrap();
    assert_eq!(&short.signals, sim.signals());
    assert_eq!(short.diagnostics.stats, *sim.stats());
}

#[test]
fn bad_requests_name_the_field() {
    let field = |json: &str| match SimulationRequest::from_json(json) {
        Err(e) => e.field,
        Ok(req) => match simulate(&req) {
            Err(gncvt::error::SimulationError::Invalid(e)) => e.field,
            other => panic!("{json}: {:?}", other.map(|_| ())),
        },
    };
    assert_eq!(
        field(r#"{"parameters": {"vehicle": {"mass_kg": -1}}}"#),
        "parameters.vehicle.mass_kg"
    );
    assert_eq!(
        field(r#"{"parameters": {"vehicle": {"masss_kg": 1}}}"#),
        "parameters.vehicle.masss_kg"
    );
    assert_eq!(field(r#"{"scenario": "nope"}"#), "scenario");
    assert_eq!(field(r#"{"sample_interval_s": 0}"#), "sample_interval_s");
    assert_eq!(
        field(r#"{"sample_interval_s": 0.0001, "t_end_s": 600}"#),
        "sample_interval_s"
    );
    assert_eq!(field(r#"{"t_end_s": 1e9}"#), "t_end_s");
    assert_eq!(
        field(r#"{"scenario": {"t_end_s": 5, "steps": [{"t_s": 9, "brake": 0}]}}"#),
        "scenario.steps[0].t_s"
    );
    // The request's own end time cuts a named scenario short, but a step the request sent
    // after it is refused, not dropped.
    assert_eq!(
        field(
            r#"{"scenario": {"t_end_s": 9, "steps": [{"t_s": 6, "brake": false}]}, "t_end_s": 5}"#
        ),
        "scenario.steps[0].t_s"
    );
    // A magnitude past any physical value (1e308 kg made the first evaluation infinite).
    assert_eq!(
        field(r#"{"parameters": {"vehicle": {"mass_kg": 1e308}}}"#),
        "parameters.vehicle.mass_kg"
    );
    assert_eq!(field(r#"{"bogus": 1}"#), "bogus");
    assert_eq!(field("[1, 2"), "request");
    assert_eq!(
        field(r#"{"parameters": {"variator": {"ratio_min": 1.5}}}"#),
        "parameters.variator.ratio_min"
    );
    // Defaults are what they say.
    assert_eq!(
        SimulationRequest::from_json("{}").unwrap().parameters,
        Parameters::default()
    );
}

#[test]
fn a_run_that_cannot_be_integrated_fails_instead_of_emitting_nan() {
    // A 1 g m² engine on a 400 N m launch: far too stiff for an explicit method, so the run
    // is refused once its step budget is spent, with a hint, rather than hanging or
    // returning NaN.
    let req = SimulationRequest::from_json(
        r#"{"scenario": "paper_fig8", "t_end_s": 4, "parameters": {"engine": {"inertia_kg_m2": 0.00001,
            "speed_kp_nm_s_per_rad": 50}}}"#,
    )
    .unwrap();
    match simulate(&req) {
        Err(gncvt::error::SimulationError::Numerical { reason, .. }) => {
            assert!(
                reason.contains("integration steps") && reason.contains("\"bdf\""),
                "{reason}"
            )
        }
        Err(other) => panic!("unexpected error {other}"),
        Ok(r) => {
            for (name, col) in r.signals.columns() {
                assert!(
                    col.iter().all(|v| v.is_finite()),
                    "{name} has non-finite values"
                );
            }
        }
    }
}

#[test]
fn a_free_vehicle_with_no_friction_leaves_standstill_when_torque_comes() {
    // No rolling resistance, no brake, zero demand at the start: the standstill guard starts
    // at exactly zero and must still fire when the demand arrives.
    let r = custom(r#"{"scenario": {"t_end_s": 3, "initial": {"brake": false},
        "steps": [{"t_s": 1, "torque_out_demand_nm": 200}]},
        "parameters": {"vehicle": {"rolling_resistance_coefficient": 0}, "controller": {"clamp_force_min_n": 1}}}"#)
    .unwrap();
    let w = sig(&r, "output_speed_rad_s");
    assert!(*w.last().unwrap() > 1.0, "{:?}", r.diagnostics.mode_events);
    assert!(r.diagnostics.energy_residual_rel < 1e-4);
}

/// The loosest tolerances a request may set give a result or a numerical error naming the
/// time, never a panic: a trial stage far off the solution carries NaN speeds, and the
/// right-hand side's bounds must pass them to the error test (a `clamp` on NaN bounds
/// panicked).
#[test]
fn the_loosest_tolerances_never_panic() {
    for kind in ["gn_cvt", "tc_cvt"] {
        let json = format!(
            r#"{{"scenario": "cycle_us06", "t_end_s": 300, "sample_interval_s": 1,
                "parameters": {{"driveline": {{"kind": "{kind}"}},
                                "solver": {{"rtol": 1e-2, "atol": 1e-2}}}}}}"#
        );
        let req = SimulationRequest::from_json(&json).unwrap();
        match std::panic::catch_unwind(|| simulate(&req)) {
            Ok(Ok(r)) => assert!(r.diagnostics.energy_residual_rel.is_finite()),
            Ok(Err(e)) => assert!(e.to_string().contains("t ="), "{kind}: {e}"),
            Err(_) => panic!("{kind}: the run panicked"),
        }
    }
}

#[test]
fn what_a_run_does_not_read_changes_nothing_and_is_named() {
    let run = |req: serde_json::Value| {
        simulate(&SimulationRequest::from_json(&req.to_string()).unwrap()).unwrap()
    };
    let same = |a: &gncvt::sim::SimulationResult, b: &gncvt::sim::SimulationResult| {
        serde_json::to_string(&(&a.summary, &a.signals)).unwrap()
            == serde_json::to_string(&(&b.summary, &b.signals)).unwrap()
    };
    // The paper's run: no trace (no driver), Low only (no High, no shift), no slip noise.
    let unread = serde_json::json!({
        "driver": {"kp_n_s_per_m": 2000.0, "trace_off_speed_m_s": 1.0},
        "mode_shift": {"hold_off_s": 2.0},
        "clutches": {"capacity_c2_nm": 500.0, "time_constant_s": 0.08},
        "controller": {"slip_setpoint_high": 0.02, "ratio_feedforward_high": 0.5},
        "sensor": {"seed": 7, "slip_noise_interval_s": 0.01},
    });
    let base = run(serde_json::json!({"scenario": "paper_fig8", "t_end_s": 6}));
    let other =
        run(serde_json::json!({"scenario": "paper_fig8", "t_end_s": 6, "parameters": unread}));
    assert!(base.diagnostics.parameters_without_effect.is_empty());
    assert!(
        same(&base, &other),
        "a parameter the paper's run does not read changed it"
    );
    assert_eq!(
        other.diagnostics.parameters_without_effect,
        [
            "parameters.clutches.capacity_c2_nm",
            "parameters.clutches.time_constant_s",
            "parameters.controller.ratio_feedforward_high",
            "parameters.controller.slip_setpoint_high",
            "parameters.driver.kp_n_s_per_m",
            "parameters.driver.trace_off_speed_m_s",
            "parameters.mode_shift.hold_off_s",
            "parameters.sensor.seed",
            "parameters.sensor.slip_noise_interval_s",
        ]
    );
    // With slip noise the seed is read, and on a trace the driver is.
    let noisy = run(serde_json::json!({"scenario": "paper_fig8", "t_end_s": 6,
        "parameters": {"sensor": {"slip_noise_std": 0.001, "seed": 7}}}));
    assert!(noisy.diagnostics.parameters_without_effect.is_empty());
    let trace = serde_json::json!({"speed_trace": {"time_s": [0, 5, 10], "speed_m_s": [0, 5, 5]}});
    let driven = run(serde_json::json!({"scenario": trace,
        "parameters": {"driver": {"kp_n_s_per_m": 2000.0}}}));
    assert!(driven.diagnostics.parameters_without_effect.is_empty());
    // A fuel-rate map replaces the Willans line and its two numbers.
    let map = serde_json::json!({"speed_rad_s": [80.0, 700.0], "torque_nm": [-50.0, 200.0],
        "fuel_rate_g_s": [[0.1, 2.0], [0.5, 10.0]]});
    let mapped = run(serde_json::json!({"scenario": "full_launch", "t_end_s": 6,
        "parameters": {"fuel": {"fuel_rate_g_s": map}}}));
    let both = run(serde_json::json!({"scenario": "full_launch", "t_end_s": 6,
        "parameters": {"fuel": {"fuel_rate_g_s": map, "indicated_efficiency": 0.3}}}));
    assert!(same(&mapped, &both));
    assert_eq!(
        both.diagnostics.parameters_without_effect,
        ["parameters.fuel.indicated_efficiency"]
    );
}

#[test]
fn a_table_read_beyond_its_axes_is_reported() {
    // The default tables cover the ratio range, the clamping forces and 20 % of slip.
    let r = simulate(&SimulationRequest::named("paper_fig8")).unwrap();
    assert_eq!(r.diagnostics.tables_beyond_their_axes, []);
    // A traction table from 0.39 on (a fitted one starts where the bench did): the Low
    // stop's 0.38 is read at the table's edge, and the run says so.
    let mut req = SimulationRequest::named("paper_fig8");
    req.parameters.variator.traction.ratio_geometric[0] = 0.39;
    let r = simulate(&req).unwrap();
    let found = &r.diagnostics.tables_beyond_their_axes;
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(
        found[0].axis,
        "parameters.variator.traction.ratio_geometric"
    );
    assert_eq!(found[0].table_range[0], 0.39);
    assert!((found[0].run_range[0] - 0.38).abs() < 1e-9, "{found:?}");
}
