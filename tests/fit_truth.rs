//! Truth recovery on the synthetic bench data (issue 3): Eq. 9, the no-slip ratio, the loss
//! and the traction plateau against the truth the data were generated from, the coverage of
//! the reported 95 % intervals, and the assembled tables.

use gncvt::fit::{FitDocument, ModelChoice, bench, fit_csv, fit_operating_points};
use gncvt::variator::loss::{LossMap, LossTruth};
use gncvt::variator::traction::{TractionMap, TractionTruth};

fn assert_recovers_truth(doc: &FitDocument) {
    assert_eq!(doc.operating_points.len(), 27);
    for p in &doc.operating_points {
        let r = p.ratio_geometric;
        let at = format!("r_G={r} F={} w={}", p.force_sec_n, p.omega_pri_rad_s);
        assert!(
            (p.r_torque / r - 1.0).abs() < 0.01,
            "{at}: r_T = {}",
            p.r_torque
        );
        assert!(
            (p.chosen.r_speed_no_slip / r - 1.0).abs() < 0.001,
            "{at}: r_w0 = {}",
            p.chosen.r_speed_no_slip
        );
        let loss = LossTruth::torque_loss_nm(r, p.force_sec_n);
        assert!(
            (p.torque_loss_nm - loss).abs() < 4.0 * p.torque_loss_nm_stderr,
            "{at}: T_loss = {} ± {} vs {loss}",
            p.torque_loss_nm,
            p.torque_loss_nm_stderr
        );
        let mu_max = TractionTruth::mu_max(r);
        assert!(
            (p.chosen.mu_max / mu_max - 1.0).abs() < 0.015,
            "{at}: mu_max = {}",
            p.chosen.mu_max
        );
        let s_sat = TractionTruth::slip_saturation(r);
        assert!(
            (p.chosen.slip_saturation / s_sat - 1.0).abs() < 0.05,
            "{at}: s_sat = {}",
            p.chosen.slip_saturation
        );
        assert!(p.chosen.r2 > 0.999, "{at}: R² = {}", p.chosen.r2);
        // Every family is reported under auto, each with its own statistics.
        assert_eq!(p.families.len(), 3, "{at}: {:?}", p.failed);
    }
}

#[test]
fn default_dataset_recovers_the_truth() {
    let doc = fit_csv(&bench::dataset_csv(bench::DEFAULT_SEED), ModelChoice::Auto).unwrap();
    assert_recovers_truth(&doc);
    // The data are tanh; AICc should see that at every point.
    assert!(
        doc.operating_points
            .iter()
            .all(|p| p.chosen.model == gncvt::fit::Family::Tanh)
    );
    // MODEL.md §4: best efficiency at about 2.5 % slip in Low, 1–1.5 % in Medium and OD.
    for p in &doc.operating_points {
        let expected = if p.ratio_geometric < 0.5 {
            0.025
        } else {
            0.0095
        };
        assert!(
            (p.chosen.slip_eta_max - expected).abs() < 0.003,
            "{}: {}",
            p.ratio_geometric,
            p.chosen.slip_eta_max
        );
        assert!(p.chosen.eta_max > 0.8 && p.chosen.eta_max < 1.0);
    }
}

#[test]
fn fresh_seeds_recover_the_truth() {
    for seed in [1, 2, 3] {
        assert_recovers_truth(&fit_csv(&bench::dataset_csv(seed), ModelChoice::Auto).unwrap());
    }
}

/// Monte Carlo over 200 noise draws of one operating point (Medium, 8 kN, 225 rad/s):
/// the reported 95 % intervals must hold the truth in 90–98 % of 200 draws.
#[test]
fn ninety_five_percent_intervals_cover_the_truth() {
    const DRAWS: u64 = 200;
    let (r, f, w) = (1.0, 8_000.0, 225.0);
    let (mut mu_hits, mut rw0_hits, mut s0_hits) = (0, 0, 0);
    for seed in 0..DRAWS {
        let rows = bench::operating_point_rows(r, f, w, 1_000 + seed);
        let p = &fit_operating_points(&rows, ModelChoice::Tanh).unwrap()[0].chosen;
        let inside = |ci: [f64; 2], truth: f64| usize::from(ci[0] <= truth && truth <= ci[1]);
        mu_hits += inside(p.params["mu_max"].ci95, TractionTruth::mu_max(r));
        s0_hits += inside(p.params["s0"].ci95, TractionTruth::slip_scale(r));
        let half = p.r_speed_no_slip_stderr * gncvt::fit::lsq::student_t_975(rows.len() - 3);
        rw0_hits += usize::from((p.r_speed_no_slip - r).abs() <= half);
    }
    for (name, hits) in [("mu_max", mu_hits), ("s0", s0_hits), ("r_w0", rw0_hits)] {
        let coverage = hits as f64 / DRAWS as f64;
        println!("{name}: {coverage}");
        assert!(
            (0.90..=0.98).contains(&coverage),
            "{name}: coverage {coverage}"
        );
    }
}

#[test]
fn tables_follow_the_truth_and_run_in_the_simulator_maps() {
    let doc = fit_csv(&bench::dataset_csv(bench::DEFAULT_SEED), ModelChoice::Auto).unwrap();
    let traction = TractionMap::new(&doc.variator.traction).unwrap();
    let loss = LossMap::new(&doc.variator.torque_loss).unwrap();
    assert_eq!(doc.tables.mu_eff, doc.variator.traction);
    for &r in &bench::RATIOS {
        for s in [0.001f64, 0.004, 0.01, 0.02, 0.035, 0.06, 0.15] {
            let truth = TractionTruth::mu_eff(r, s.min(0.06));
            let m = traction.mu_eff(r, s);
            assert!(
                (m / truth - 1.0).abs() < 0.02,
                "r={r} s={s}: {m} vs {truth}"
            );
            assert_eq!(traction.mu_eff(r, -s), -m);
        }
        for f in [0.0, 5_000.0, 12_000.0, 45_000.0] {
            let truth = LossTruth::torque_loss_nm(r, f);
            // The straight line through three forces extrapolates to 0 and 45 kN.
            let got = loss.torque_loss_nm(r, f);
            assert!(
                (got - truth).abs() < 0.3 + 0.05 * truth,
                "r={r} F={f}: {got} vs {truth}"
            );
        }
    }
    let row = &doc.variator.traction.mu_eff[0];
    assert!(row.windows(2).all(|w| w[1] >= w[0]), "monotone");
}

#[test]
fn fitted_curves_follow_the_chosen_model_and_peak_at_the_reported_optimum() {
    let doc = fit_csv(&bench::dataset_csv(bench::DEFAULT_SEED), ModelChoice::Auto).unwrap();
    for p in &doc.operating_points {
        let c = &p.curve;
        let at = format!("r_G={} F={}", p.ratio_geometric, p.force_sec_n);
        assert_eq!(c.slip.len(), gncvt::fit::CURVE_POINTS);
        assert!(
            c.slip.windows(2).all(|w| w[1] > w[0]),
            "{at}: slip grid not increasing"
        );
        let (lo, hi) = p
            .samples
            .slip
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
        assert!(
            (c.slip[0] - lo.max(0.0)).abs() < 1e-15
                && (c.slip[c.slip.len() - 1] - hi).abs() < 1e-15
        );
        for (s, mu) in c.slip.iter().zip(&c.mu_eff) {
            assert!(
                (mu - p.chosen.mu_eff(*s)).abs() < 1e-15,
                "{at}: mu_eff({s})"
            );
        }
        // The grid maximum of the fitted efficiency is the reported optimum, from below.
        let (k, best) =
            c.efficiency.iter().enumerate().fold(
                (0, 0.0f64),
                |(k, b), (i, &e)| if e > b { (i, e) } else { (k, b) },
            );
        assert!(
            best <= p.chosen.eta_max + 1e-12 && p.chosen.eta_max - best < 2e-3,
            "{at}: {best} vs {}",
            p.chosen.eta_max
        );
        let (a, b) = (
            c.slip[k.saturating_sub(1)],
            c.slip[(k + 1).min(c.slip.len() - 1)],
        );
        assert!(
            (a..=b).contains(&p.chosen.slip_eta_max),
            "{at}: optimum {} outside [{a}, {b}]",
            p.chosen.slip_eta_max
        );
        // The measured efficiencies scatter around the fitted curve (linear interpolation
        // on the grid; slips where the grid is fine enough for that).
        let gaps: Vec<f64> = p
            .samples
            .slip
            .iter()
            .zip(&p.samples.efficiency)
            .filter(|(s, _)| **s > 0.005 && **s < hi)
            .map(|(&s, e)| {
                let j = c
                    .slip
                    .partition_point(|&x| x <= s)
                    .clamp(1, c.slip.len() - 1);
                let w = (s - c.slip[j - 1]) / (c.slip[j] - c.slip[j - 1]);
                e - (c.efficiency[j - 1] + w * (c.efficiency[j] - c.efficiency[j - 1]))
            })
            .collect();
        let mean_gap = gaps.iter().sum::<f64>() / gaps.len() as f64;
        assert!(
            gaps.len() > 10 && mean_gap.abs() < 2e-3,
            "{at}: measured efficiency off the curve by {mean_gap} on average ({} samples)",
            gaps.len()
        );
    }
}

#[test]
fn document_has_the_contract_fields_and_its_variator_is_a_parameter_override() {
    let doc = fit_csv(&bench::dataset_csv(bench::DEFAULT_SEED), ModelChoice::Auto).unwrap();
    let json = serde_json::to_value(&doc).unwrap();
    let op = &json["operating_points"][0];
    for key in [
        "ratio_geometric",
        "force_sec_n",
        "omega_pri_rad_s",
        "n",
        "r_torque",
        "torque_loss_nm",
        "r_speed_no_slip",
        "model",
        "params",
        "mu_max",
        "slip_saturation",
        "slip_eta_max",
        "eta_max",
        "rmse",
        "r2",
    ] {
        assert!(op.get(key).is_some(), "operating point lacks {key}");
    }
    assert_eq!(op["model"], "tanh");
    assert!(op["params"]["mu_max"]["value"].is_f64() && op["params"]["s0"]["stderr"].is_f64());
    assert_eq!(
        op["residuals"].as_array().unwrap().len(),
        op["n"].as_u64().unwrap() as usize
    );
    assert_eq!(op["families"].as_array().unwrap().len(), 3);
    assert_eq!(
        op["curve"]["efficiency"].as_array().unwrap().len(),
        gncvt::fit::CURVE_POINTS
    );
    assert_eq!(op["correlation"]["matrix"][1][1], 1.0);
    assert!(json["tables"]["mu_eff"].is_object() && json["tables"]["torque_loss_nm"].is_object());
    let params: gncvt::params::Parameters =
        serde_json::from_value(serde_json::json!({"variator": json["variator"]})).unwrap();
    assert_eq!(params.variator.traction, doc.variator.traction);
    assert_eq!(
        params.variator.sheave_half_angle_rad,
        gncvt::params::VariatorParams::default().sheave_half_angle_rad
    );
}
