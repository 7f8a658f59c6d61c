//! Fit → simulate (issue 3): `paper_fig8` on the variator fitted from the default bench
//! dataset matches the run on the default tables within 3 % in stall output torque and
//! launch acceleration, through the request form CONTRACT.md promises.

use gncvt::fit::{ModelChoice, bench, fit_csv};
use gncvt::sim::{SimulationRequest, simulate};

#[test]
fn paper_fig8_on_the_fitted_variator_matches_the_defaults() {
    let doc = fit_csv(&bench::dataset_csv(bench::DEFAULT_SEED), ModelChoice::Auto).unwrap();
    let request: SimulationRequest = serde_json::from_value(serde_json::json!({
        "scenario": "paper_fig8",
        "parameters": {"variator": serde_json::to_value(&doc.variator).unwrap()},
    }))
    .unwrap();
    let fitted = simulate(&request).unwrap().summary;
    let default = simulate(&SimulationRequest::named("paper_fig8"))
        .unwrap()
        .summary;
    let stall = (
        fitted.stall_torque_out_nm.unwrap(),
        default.stall_torque_out_nm.unwrap(),
    );
    let launch = (
        fitted.launch_accel_mean_m_s2.unwrap(),
        default.launch_accel_mean_m_s2.unwrap(),
    );
    println!("stall {stall:?} launch {launch:?}");
    assert!(
        (stall.0 / stall.1 - 1.0).abs() < 0.03,
        "stall output torque {stall:?}"
    );
    assert!(
        (launch.0 / launch.1 - 1.0).abs() < 0.03,
        "launch acceleration {launch:?}"
    );
}
