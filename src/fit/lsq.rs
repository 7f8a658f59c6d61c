//! Nonlinear least squares through the `levenberg-marquardt` crate (a MINPACK port) and the
//! statistics of the solution: covariance `s² (JᵀJ)⁻¹`, standard errors, correlations, RMSE,
//! R² and AICc.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use statrs::distribution::{ContinuousCDF, StudentsT};

use super::models::CurveModel;

/// Why a curve fit gave no usable estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurveFitError {
    #[error("{points} points cannot determine {params} parameters")]
    TooFewPoints { points: usize, params: usize },
    /// `reason` completes the sentence (why the minimiser stopped, in words).
    #[error("the minimiser stopped without converging: {reason}")]
    NotConverged { reason: String },
    #[error("the parameters are not identifiable from these data (JᵀJ is singular)")]
    Singular,
    /// The caller's cancel flag was raised during the fit.
    #[error("the fit was cancelled")]
    Cancelled,
}

/// The least-squares problem of one curve: residuals `f(x_i; p) - y_i`, Jacobian `df/dp`.
///
/// The models give value and gradient from one evaluation (they share the expensive
/// transcendental functions), and MINPACK asks for the Jacobian at the point whose residuals
/// it has just accepted: so `residuals` fills the Jacobian too and keeps it for that call.
struct Problem<'a, M> {
    model: &'a M,
    x: &'a [f64],
    y: &'a [f64],
    p: DVector<f64>,
    /// The Jacobian at `p` from the last `residuals` call, if `p` has not moved since.
    jacobian_at_p: RefCell<Option<DMatrix<f64>>>,
    /// Raised by the caller: every later evaluation fails, which stops the minimiser.
    cancel: &'a AtomicBool,
}

impl<M: CurveModel> Problem<'_, M> {
    /// Residuals and Jacobian at `p` in one pass; `None` if any is not finite or the fit
    /// was cancelled.
    fn evaluate(&self) -> Option<(DVector<f64>, DMatrix<f64>)> {
        if self.cancel.load(Ordering::Relaxed) {
            return None;
        }
        let n = self.p.len();
        let mut r = DVector::zeros(self.x.len());
        let mut jac = DMatrix::zeros(self.x.len(), n);
        let mut grad = vec![0.0; n];
        let p = self.p.as_slice();
        for (i, (&x, &y)) in self.x.iter().zip(self.y).enumerate() {
            r[i] = self.model.eval(x, p, &mut grad) - y;
            for (j, &g) in grad.iter().enumerate() {
                jac[(i, j)] = g;
            }
        }
        (r.iter().all(|v| v.is_finite()) && jac.iter().all(|v| v.is_finite())).then_some((r, jac))
    }
}

impl<M: CurveModel> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, M> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        if *p != self.p {
            self.jacobian_at_p.get_mut().take();
        }
        self.p.copy_from(p);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let (r, jac) = self.evaluate()?;
        *self.jacobian_at_p.borrow_mut() = Some(jac);
        Some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        match self.jacobian_at_p.borrow_mut().take() {
            Some(jac) => Some(jac),
            None => self.evaluate().map(|(_, jac)| jac),
        }
    }
}

/// A converged least-squares estimate and its statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveFit {
    pub names: Vec<&'static str>,
    pub params: Vec<f64>,
    /// `s² (JᵀJ)⁻¹` at the solution, `s² = RSS / (n - p)`.
    pub covariance: DMatrix<f64>,
    /// Observed minus fitted.
    pub residuals: Vec<f64>,
    /// Total sum of squares of `y` about its mean (for R²).
    total_sum_of_squares: f64,
}

impl CurveFit {
    pub fn residual_sum_of_squares(&self) -> f64 {
        self.residuals.iter().map(|r| r * r).sum()
    }

    pub fn degrees_of_freedom(&self) -> usize {
        self.residuals.len() - self.params.len()
    }

    pub fn stderr(&self, i: usize) -> f64 {
        self.covariance[(i, i)].sqrt()
    }

    /// Parameter correlation matrix `cov_ij / (se_i se_j)`.
    pub fn correlation(&self) -> Vec<Vec<f64>> {
        let n = self.params.len();
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| self.covariance[(i, j)] / (self.stderr(i) * self.stderr(j)))
                    .collect()
            })
            .collect()
    }

    pub fn rmse(&self) -> f64 {
        (self.residual_sum_of_squares() / self.residuals.len() as f64).sqrt()
    }

    pub fn r2(&self) -> f64 {
        1.0 - self.residual_sum_of_squares() / self.total_sum_of_squares
    }

    /// Small-sample Akaike criterion for Gaussian errors, counting the noise variance as a
    /// parameter: `n ln(RSS/n) + 2k + 2k(k+1)/(n-k-1)` with `k = p + 1`.
    pub fn aicc(&self) -> f64 {
        let n = self.residuals.len() as f64;
        let k = self.params.len() as f64 + 1.0;
        n * (self.residual_sum_of_squares() / n).ln()
            + 2.0 * k
            + 2.0 * k * (k + 1.0) / (n - k - 1.0)
    }

    /// Half-width of the two-sided 95 % confidence interval of parameter `i` (Student t).
    pub fn half_width_95(&self, i: usize) -> f64 {
        student_t_975(self.degrees_of_freedom()) * self.stderr(i)
    }
}

/// Fits `model` to `(x, y)` from `start` with the MINPACK Levenberg–Marquardt defaults.
pub fn fit_curve<M: CurveModel>(
    model: &M,
    x: &[f64],
    y: &[f64],
    start: &[f64],
) -> Result<CurveFit, CurveFitError> {
    static NEVER: AtomicBool = AtomicBool::new(false);
    fit_curve_cancellable(model, x, y, start, &NEVER)
}

/// [`fit_curve`] that stops with [`CurveFitError::Cancelled`] at the first evaluation after
/// `cancel` is raised (one pass over the data, not a whole fit: a large bench file's family
/// fit ran on for seconds after its request had timed out).
pub fn fit_curve_cancellable<M: CurveModel>(
    model: &M,
    x: &[f64],
    y: &[f64],
    start: &[f64],
    cancel: &AtomicBool,
) -> Result<CurveFit, CurveFitError> {
    let n = start.len();
    // One more point than parameters leaves a residual variance to scale the covariance by.
    if x.len() <= n {
        return Err(CurveFitError::TooFewPoints {
            points: x.len(),
            params: n,
        });
    }
    let problem = Problem {
        model,
        x,
        y,
        p: DVector::from_column_slice(start),
        jacobian_at_p: RefCell::new(None),
        cancel,
    };
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    if cancel.load(Ordering::Relaxed) {
        return Err(CurveFitError::Cancelled);
    }
    if !report.termination.was_successful() {
        return Err(CurveFitError::NotConverged {
            reason: stop_reason(&report.termination),
        });
    }
    let residuals: Vec<f64> = problem
        .residuals()
        .ok_or(CurveFitError::Singular)?
        .iter()
        .map(|r| -r)
        .collect();
    let jac = problem.jacobian().ok_or(CurveFitError::Singular)?;
    // (JᵀJ)⁻¹ = V Σ⁻² Vᵀ from the SVD of J, refusing near rank deficiency.
    let svd = jac.svd(false, true);
    let sigma_max = svd.singular_values.max();
    if svd
        .singular_values
        .iter()
        .any(|&s| s.is_nan() || s <= 1e-10 * sigma_max)
    {
        return Err(CurveFitError::Singular);
    }
    let v_t = svd.v_t.ok_or(CurveFitError::Singular)?;
    let inv_sigma2 = DMatrix::from_diagonal(&svd.singular_values.map(|s| 1.0 / (s * s)));
    let rss: f64 = residuals.iter().map(|r| r * r).sum();
    let s2 = rss / (x.len() - n) as f64;
    let covariance = v_t.transpose() * inv_sigma2 * &v_t * s2;
    let mean_y = y.iter().sum::<f64>() / y.len() as f64;
    Ok(CurveFit {
        names: model.param_names(),
        params: problem.p.as_slice().to_vec(),
        covariance,
        residuals,
        total_sum_of_squares: y.iter().map(|v| (v - mean_y).powi(2)).sum(),
    })
}

/// Why MINPACK stopped short, as the end of a sentence.
fn stop_reason(termination: &TerminationReason) -> String {
    match termination {
        // `Problem` answers `None` exactly when a value or a gradient is not finite.
        TerminationReason::User(what) => format!("the model is not finite in the {what}"),
        TerminationReason::Numerical(what) => {
            format!("a number in the {what} became infinite or NaN")
        }
        TerminationReason::NoImprovementPossible(tolerance) => {
            format!("no step improves the fit within machine precision ({tolerance} criterion)")
        }
        TerminationReason::LostPatience => "it reached its limit of model evaluations".into(),
        TerminationReason::NoParameters => "the model has no parameters".into(),
        TerminationReason::NoResiduals => "there are no data points".into(),
        TerminationReason::WrongDimensions(what) => format!("the {what} has the wrong size"),
        TerminationReason::ResidualsZero
        | TerminationReason::Orthogonal
        | TerminationReason::Converged { .. } => "it converged".into(),
    }
}

/// 97.5 % quantile of Student's t with `dof` degrees of freedom (NaN for none).
pub fn student_t_975(dof: usize) -> f64 {
    StudentsT::new(0.0, 1.0, dof as f64).map_or(f64::NAN, |t| t.inverse_cdf(0.975))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::models::Line;

    #[test]
    fn t_quantile_matches_tables() {
        // Reference values: t_{0.975} for 1, 3, 5, 10, 30, 100 dof (to the 6 decimals given).
        for (dof, t) in [
            (1, 12.706_205),
            (3, 3.182_446),
            (5, 2.570_582),
            (10, 2.228_139),
            (30, 2.042_272),
            (100, 1.983_972),
        ] {
            assert!(
                (student_t_975(dof) - t).abs() < 1e-6,
                "{dof}: {}",
                student_t_975(dof)
            );
        }
        assert!(student_t_975(0).is_nan());
    }

    /// A line whose evaluation raises the cancel flag after `after` points.
    struct RaisesCancel<'a> {
        flag: &'a AtomicBool,
        after: usize,
        evaluated: std::cell::Cell<usize>,
    }

    impl CurveModel for RaisesCancel<'_> {
        fn param_names(&self) -> Vec<&'static str> {
            Line.param_names()
        }
        fn eval(&self, x: f64, p: &[f64], grad: &mut [f64]) -> f64 {
            let n = self.evaluated.get() + 1;
            self.evaluated.set(n);
            if n == self.after {
                self.flag.store(true, Ordering::Relaxed);
            }
            // A curve the line cannot fit in one step, so the minimiser iterates.
            grad[0] = 1.0;
            grad[1] = x;
            p[0] + p[1] * x
        }
    }

    #[test]
    fn a_raised_flag_stops_the_minimiser_within_one_evaluation() {
        let x: Vec<f64> = (0..50).map(|i| i as f64 / 10.0).collect();
        let y: Vec<f64> = x.iter().map(|&v| (3.0 * v).sin() + 0.5 * v).collect();
        let flag = AtomicBool::new(false);
        let model = RaisesCancel {
            flag: &flag,
            after: 75,
            evaluated: std::cell::Cell::new(0),
        };
        let e = fit_curve_cancellable(&model, &x, &y, &[10.0, -5.0], &flag).unwrap_err();
        assert_eq!(e, CurveFitError::Cancelled);
        // The pass that raised it finishes, then nothing more is evaluated.
        assert_eq!(model.evaluated.get(), 100);
        // Unraised, the same fit converges.
        let flag = AtomicBool::new(false);
        let model = RaisesCancel {
            flag: &flag,
            after: 0,
            evaluated: std::cell::Cell::new(0),
        };
        assert!(fit_curve_cancellable(&model, &x, &y, &[10.0, -5.0], &flag).is_ok());
    }

    #[test]
    fn straight_line_matches_the_closed_form() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0];
        let y = [1.1, 2.9, 5.2, 6.8, 9.1];
        let fit = fit_curve(&Line, &x, &y, &[0.0, 0.0]).unwrap();
        // Textbook: slope = Sxy/Sxx = 19.9/10, intercept = ybar - slope xbar.
        assert!((fit.params[1] - 1.99).abs() < 1e-10);
        assert!((fit.params[0] - (5.02 - 1.99 * 2.0)).abs() < 1e-10);
        let s2 = fit.residual_sum_of_squares() / 3.0;
        assert!((fit.stderr(1) - (s2 / 10.0).sqrt()).abs() < 1e-10);
        assert_eq!(fit.degrees_of_freedom(), 3);
        assert!(fit.r2() > 0.99);
    }

    #[test]
    fn stop_reasons_are_sentences() {
        let e = CurveFitError::NotConverged {
            reason: stop_reason(&TerminationReason::LostPatience),
        };
        assert_eq!(
            e.to_string(),
            "the minimiser stopped without converging: it reached its limit of model evaluations"
        );
        assert_eq!(
            stop_reason(&TerminationReason::Numerical("jacobian")),
            "a number in the jacobian became infinite or NaN"
        );
    }

    #[test]
    fn too_few_points_and_singular_problems_are_errors() {
        assert_eq!(
            fit_curve(&Line, &[1.0, 2.0], &[1.0, 2.0], &[0.0, 0.0]).unwrap_err(),
            CurveFitError::TooFewPoints {
                points: 2,
                params: 2
            }
        );
        assert_eq!(
            fit_curve(&Line, &[1.0; 4], &[1.0, 2.0, 3.0, 4.0], &[0.0, 0.0]).unwrap_err(),
            CurveFitError::Singular
        );
    }
}
