//! The summary does not depend on the output grid (issue 12): its times are located on the
//! integrator's dense output, its energies are quadrature states, its peaks and stall means
//! come from the integrator's own steps. So at 0.5 s and at 1 ms sampling it agrees within
//! 0.5 %, and its energies balance to the precision of the energy residual.

use gncvt::sim::{SimulationRequest, SimulationResult, simulate};
use serde_json::{Value, json};

fn run(name: &str, dt: f64) -> SimulationResult {
    let req = json!({"scenario": name, "sample_interval_s": dt}).to_string();
    simulate(&SimulationRequest::from_json(&req).unwrap()).unwrap()
}

#[test]
fn the_summary_agrees_between_coarse_and_fine_sampling() {
    for name in [
        "paper_fig8",
        "reverse_launch",
        "full_launch",
        "launch_and_stop",
    ] {
        let (coarse, fine) = (run(name, 0.5), run(name, 0.001));
        let (a, b) = (
            serde_json::to_value(&coarse.summary).unwrap(),
            serde_json::to_value(&fine.summary).unwrap(),
        );
        for (key, vb) in b.as_object().unwrap() {
            let va = &a[key];
            match (va, vb) {
                (Value::Null, Value::Null) => {}
                (Value::Number(x), Value::Number(y)) => {
                    let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                    let tol = 5e-3 * y.abs().max(1e-6);
                    assert!(
                        (x - y).abs() <= tol,
                        "{name}.{key}: {x} at 0.5 s vs {y} at 1 ms"
                    );
                }
                _ => panic!("{name}.{key}: {va} vs {vb}"),
            }
        }
    }
    // The located times are not grid-bound: the fig-8 launch is not a multiple of 10 ms.
    let r = run("paper_fig8", 0.01);
    let t30 = r.summary.time_0_30_kmh_s.unwrap();
    assert!(((t30 / 0.01).round() * 0.01 - t30).abs() > 1e-6, "{t30}");
    assert!(r.summary.time_to_90pct_torque_s.unwrap() > 0.0);
}

/// A run reaches its `t_end_s` whatever the grid: where the end is off the grid the last
/// sample is at the end (the run had stopped at the grid's last point before it: `paper_fig8`
/// to 14.5 s on a 0.7 s grid ended at 14.0 s with 100.1 m of its 107.4 m).
#[test]
fn a_run_off_the_grid_still_runs_to_its_end() {
    let to = |t_end: f64, dt: f64| {
        let req = json!({"scenario": "paper_fig8", "t_end_s": t_end, "sample_interval_s": dt});
        simulate(&SimulationRequest::from_json(&req.to_string()).unwrap()).unwrap()
    };
    let (off, on) = (to(14.5, 0.7), to(14.5, 0.01));
    let time = off.signals.get("time_s").unwrap();
    assert_eq!(time.len(), 22, "0, 0.7, ..., 14.0 and the end");
    assert_eq!(*time.last().unwrap(), 14.5);
    assert!((time[20] - 14.0).abs() < 1e-9);
    let (a, b) = (off.summary.distance_m, on.summary.distance_m);
    assert!((a - b).abs() < 1e-3 * b, "{a} m vs {b} m");
    let speed = |r: &SimulationResult| *r.signals.get("vehicle_speed_m_s").unwrap().last().unwrap();
    assert!((speed(&off) - speed(&on)).abs() < 1e-6);
    // Each end its own run: 2, 2.5 and 2.9 s on the default 1 s grid.
    let d: Vec<f64> = [2.0, 2.5, 2.9]
        .iter()
        .map(|&t| {
            let req = json!({"scenario": "full_launch", "t_end_s": t});
            simulate(&SimulationRequest::from_json(&req.to_string()).unwrap())
                .unwrap()
                .summary
                .energy_engine_j
        })
        .collect();
    assert!(d[0] < d[1] && d[1] < d[2], "{d:?}");
}

#[test]
fn the_summary_energies_balance_to_the_residual() {
    for name in ["paper_fig8", "full_launch", "launch_and_stop"] {
        let r = run(name, 0.5);
        let s = &r.summary;
        let p = &r.parameters;
        let j_v = (p.vehicle.mass_kg * p.vehicle.wheel_radius_m.powi(2)
            + p.vehicle.wheel_inertia_kg_m2)
            / p.vehicle.final_drive_ratio.powi(2);
        let kin = |i: usize| {
            let w_in = r.signals.get("engine_speed_rad_s").unwrap()[i];
            let w_out = r.signals.get("output_speed_rad_s").unwrap()[i];
            0.5 * p.engine.inertia_kg_m2 * w_in * w_in + 0.5 * j_v * w_out * w_out
        };
        let n = r.signals.len() - 1;
        let terms = [
            s.energy_engine_j,
            kin(n) - kin(0),
            s.energy_loss_slip_j,
            s.energy_loss_torque_j,
            s.energy_road_j,
            s.energy_brake_j,
            s.energy_loss_clutch_j,
        ];
        let residual = terms[0] - terms[1..].iter().sum::<f64>();
        let scale = terms.iter().map(|v| v.abs()).sum::<f64>() + kin(0);
        let rel = residual.abs() / scale;
        assert!(
            rel <= r.diagnostics.energy_residual_rel * 1.01 + 1e-12,
            "{name}: summary balances to {rel}, the residual says {}",
            r.diagnostics.energy_residual_rel
        );
    }
}
