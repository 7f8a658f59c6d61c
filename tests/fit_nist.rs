//! NIST StRD Misra1a (certified nonlinear regression, lower difficulty): the fitter's least
//! squares core must reproduce the certified values from both NIST starting points.
//!
//! Misra1a is `y = b1 (1 - exp(-b2 x))`, the `exp` traction family with `mu_max = b1` and
//! `s0 = 1/b2`. It is fitted twice through the same `fit_curve` path: in the family's own
//! parameters (mapped back, the standard error by the delta method `se(b2) = se(s0)/s0²`,
//! exact for the linearised covariance) and in NIST's parameterisation.

use gncvt::fit::lsq::fit_curve;
use gncvt::fit::models::{CurveModel, Family};
use serde::Deserialize;

#[derive(Deserialize)]
struct Certified {
    value: f64,
    std_dev: f64,
}

#[derive(Deserialize)]
struct CertifiedSet {
    b1: Certified,
    b2: Certified,
    residual_sum_of_squares: f64,
    residual_std_dev: f64,
    degrees_of_freedom: usize,
}

#[derive(Deserialize)]
struct Misra1a {
    x: Vec<f64>,
    y: Vec<f64>,
    start_1: [f64; 2],
    start_2: [f64; 2],
    certified: CertifiedSet,
}

fn problem() -> Misra1a {
    serde_json::from_str(include_str!("data/nist-strd-misra1a.json")).unwrap()
}

/// `y = b1 (1 - exp(-b2 x))` in NIST's parameters.
struct Nist;

impl CurveModel for Nist {
    fn param_names(&self) -> Vec<&'static str> {
        vec!["b1", "b2"]
    }

    fn eval(&self, x: f64, p: &[f64], grad: &mut [f64]) -> f64 {
        let e = (-p[1] * x).exp();
        grad[0] = 1.0 - e;
        grad[1] = p[0] * x * e;
        p[0] * (1.0 - e)
    }
}

fn assert_rel(what: &str, got: f64, certified: f64, tol: f64) {
    let rel = (got / certified - 1.0).abs();
    assert!(
        rel < tol,
        "{what}: {got:e} vs certified {certified:e} (rel {rel:.1e})"
    );
}

#[test]
fn misra1a_exp_family_reproduces_certified_values_from_both_starts() {
    let m = problem();
    let c = &m.certified;
    for start in [m.start_1, m.start_2] {
        let fit = fit_curve(&Family::Exp, &m.x, &m.y, &[start[0], 1.0 / start[1]]).unwrap();
        let (b1, s0) = (fit.params[0], fit.params[1]);
        assert_rel("b1", b1, c.b1.value, 1e-6);
        assert_rel("b2", 1.0 / s0, c.b2.value, 1e-6);
        assert_rel("se(b1)", fit.stderr(0), c.b1.std_dev, 1e-3);
        assert_rel("se(b2)", fit.stderr(1) / (s0 * s0), c.b2.std_dev, 1e-3);
        assert_rel(
            "RSS",
            fit.residual_sum_of_squares(),
            c.residual_sum_of_squares,
            1e-6,
        );
        assert_eq!(fit.degrees_of_freedom(), c.degrees_of_freedom);
    }
}

#[test]
fn misra1a_nist_parameterisation_reproduces_certified_values_from_both_starts() {
    let m = problem();
    let c = &m.certified;
    for start in [m.start_1, m.start_2] {
        let fit = fit_curve(&Nist, &m.x, &m.y, &start).unwrap();
        assert_rel("b1", fit.params[0], c.b1.value, 1e-6);
        assert_rel("b2", fit.params[1], c.b2.value, 1e-6);
        assert_rel("se(b1)", fit.stderr(0), c.b1.std_dev, 1e-3);
        assert_rel("se(b2)", fit.stderr(1), c.b2.std_dev, 1e-3);
        let s = (fit.residual_sum_of_squares() / fit.degrees_of_freedom() as f64).sqrt();
        assert_rel("residual sd", s, c.residual_std_dev, 1e-6);
    }
}

#[test]
fn misra1a_analytic_jacobian_matches_numerical() {
    let m = problem();
    let p = [m.certified.b1.value, 1.0 / m.certified.b2.value];
    let mut grad = [0.0; 2];
    let mut scratch = [0.0; 2];
    for &x in &m.x {
        Family::Exp.eval(x, &p, &mut grad);
        for j in 0..2 {
            let h = 1e-6 * p[j];
            let (mut up, mut down) = (p, p);
            up[j] += h;
            down[j] -= h;
            let fd = (CurveModel::eval(&Family::Exp, x, &up, &mut scratch)
                - CurveModel::eval(&Family::Exp, x, &down, &mut scratch))
                / (2.0 * h);
            assert!(
                (fd / grad[j] - 1.0).abs() < 1e-6,
                "x={x} p[{j}]: {} vs {fd}",
                grad[j]
            );
        }
    }
}
