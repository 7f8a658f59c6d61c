//! One operating point through MODEL.md §7 steps 1–4: Eq. 9 regression, `mu_eff` by Eq. 12,
//! the coverage check, the joint `(r_w0, traction model)` fits and the efficiency optimum.
//! The results are written into the types of [`super::document`].

use std::sync::atomic::{AtomicBool, Ordering};

use super::document::{
    CURVE_POINTS, Correlation, Curve, FamilyFailure, FamilyFit, OperatingPointFit, ParamEstimate,
    Samples,
};
use super::error::FitError;
use super::input::PointRows;
use super::lsq::{CurveFit, CurveFitError, fit_curve, fit_curve_cancellable};
use super::maximise::maximise_log;
use super::models::{Family, Line, NoSlipJoint};
use crate::error::{Range, ValidationError};
use crate::params::VariatorParams;
use crate::variator::geometry::BeltGeometry;
use crate::variator::traction::{mu_eff_from_torque, torque_sec_nm};

/// Fewest samples in micro-slip (`|mu| <= 0.5 mu_top`): they pin `r_w0` and the slope.
pub const MIN_MICRO_SLIP: usize = 4;
/// Fewest samples in saturation (slip at least 1.5 × where `mu` first reaches 90 % of its
/// top): they pin `mu_max`. A sweep that ends while the curve still rises has none.
pub const MIN_SATURATION: usize = 4;
/// The top of `mu_eff` (Eq. 12) a belt or chain variator can show: push belts and chains run
/// near 0.09-0.12, and a top outside this range is a torque or force channel in another unit
/// (torques in kN m gave 0.0001), not a variator.
pub const MU_TOP: Range = Range::new(0.01, 1.0);
/// How far the measured no-slip speed ratio `r_w0` and the Eq. 9 torque ratio `r_T` may lie
/// from the operating point's `ratio_geometric` label, as a factor either way (MODEL.md §7
/// expects both close to `r_G`; the shipped bench has them within 0.2 %). The label sets the
/// secondary radius of Eq. 12: labels swapped between Low and OD halved and doubled the
/// table's rows, unnoticed.
pub const RATIO_LABEL_FACTOR: f64 = 1.15;
const MICRO_FRACTION: f64 = 0.5;
const KNEE_FRACTION: f64 = 0.9;
const SATURATION_SLIP_FACTOR: f64 = 1.5;

/// The bench variator: the default belt, sheave angle and ratio range (MODEL.md §4).
#[derive(Debug, Clone, Copy)]
pub(crate) struct BenchVariator {
    pub geometry: BeltGeometry,
    pub cos_beta: f64,
    pub ratio_range: (f64, f64),
}

impl Default for BenchVariator {
    fn default() -> Self {
        let v = VariatorParams::default();
        Self {
            geometry: BeltGeometry {
                center_distance_m: v.center_distance_m,
                belt_length_m: v.belt_length_m,
            },
            cos_beta: v.sheave_half_angle_rad.cos(),
            ratio_range: (v.ratio_min, v.ratio_max),
        }
    }
}

/// Eq. 9 fitted at one operating point: `T_pri = r_T T_sec + T_loss`.
#[derive(Debug, Clone, Copy)]
struct TorqueLine {
    r_torque: f64,
    r_torque_stderr: f64,
    torque_loss_nm: f64,
    torque_loss_nm_stderr: f64,
}

impl TorqueLine {
    /// The Eq. 9 regression; refuses a primary torque that does not rise with the secondary
    /// (a zero or negative `r_T` gives no efficiency).
    fn fit(key: &PointRows, field: &str) -> Result<Self, FitError> {
        let torque_sec_nm: Vec<f64> = key.rows.iter().map(|r| r.torque_sec_nm).collect();
        let torque_pri_nm: Vec<f64> = key.rows.iter().map(|r| r.torque_pri_nm).collect();
        let eq9 = fit_curve(
            &Line,
            &torque_sec_nm,
            &torque_pri_nm,
            &[0.0, key.ratio_geometric],
        )
        .map_err(|source| FitError::Regression {
            regression: "Eq. 9 regression T_pri = r_T T_sec + T_loss",
            operating_point: field.to_string(),
            source,
        })?;
        let (torque_loss_nm, r_torque) = (eq9.params[0], eq9.params[1]);
        if !(r_torque.is_finite() && r_torque > 0.0) {
            return Err(ValidationError::new(
                format!("{field}.torque_pri_nm"),
                format!(
                    "does not rise with torque_sec_nm (Eq. 9 slope r_T = {r_torque:.4e}): the primary must drive \
                     the secondary; are both torques measured, in N m and of the same sign?"
                ),
            )
            .into());
        }
        Ok(Self {
            r_torque,
            r_torque_stderr: eq9.stderr(1),
            torque_loss_nm,
            torque_loss_nm_stderr: eq9.stderr(0),
        })
    }
}

/// An operating point that passed validation, with its Eq. 9 fit and starting values.
#[derive(Debug, Clone)]
pub(crate) struct PreparedPoint {
    key: PointRows,
    radius_sec_m: f64,
    force_sec_n: f64,
    ratio_speed: Vec<f64>,
    mu_eff: Vec<f64>,
    mu_top: f64,
    r_w0_start: f64,
    slope_start_per_slip: f64,
    torque_line: TorqueLine,
}

impl PreparedPoint {
    /// Eq. 12 per sample, the coverage check and Eq. 9; refuses points the models cannot
    /// pin down.
    pub fn new(key: PointRows, bench: &BenchVariator) -> Result<Self, FitError> {
        let field = key.field();
        let radius_sec_m = radius_sec_m(&key, &field, bench)?;
        let ratio_speed: Vec<f64> = key
            .rows
            .iter()
            .map(|r| r.omega_sec_rad_s / r.omega_pri_rad_s)
            .collect();
        let mu_eff: Vec<f64> = key
            .rows
            .iter()
            .map(|r| {
                mu_eff_from_torque(r.torque_sec_nm, r.force_sec_n, radius_sec_m, bench.cos_beta)
            })
            .collect();
        let force_sec_n =
            key.rows.iter().map(|r| r.force_sec_n).sum::<f64>() / key.rows.len() as f64;
        let mut top: Vec<f64> = mu_eff.iter().map(|m| m.abs()).collect();
        top.sort_by(|a, b| b.total_cmp(a));
        let mu_top = top[1]; // median of the three largest: one outlier cannot set the scale
        if !MU_TOP.contains(mu_top) {
            return Err(ValidationError::new(
                field,
                format!(
                    "reaches |mu_eff| {mu_top:.3e} (Eq. 12 from torque_sec_nm and force_sec_n), outside the \
                     {}-{} a belt's traction can have: are the torques in N m and the clamping force in N?",
                    MU_TOP.min, MU_TOP.max
                ),
            )
            .into());
        }
        let (r_w0_start, slope_start_per_slip) =
            micro_slip_start(&field, &ratio_speed, &mu_eff, mu_top)?;
        check_saturation(&field, &ratio_speed, &mu_eff, mu_top, r_w0_start)?;
        let torque_line = TorqueLine::fit(&key, &field)?;
        check_ratio_label(&key, &field, r_w0_start, torque_line.r_torque)?;
        Ok(Self {
            key,
            radius_sec_m,
            force_sec_n,
            ratio_speed,
            mu_eff,
            mu_top,
            r_w0_start,
            slope_start_per_slip,
            torque_line,
        })
    }

    /// Steps 1–4 of MODEL.md §7 with the given families; `auto` (several) picks the lowest AICc.
    pub fn fit(
        self,
        families: &[Family],
        bench: &BenchVariator,
        cancel: &AtomicBool,
    ) -> Result<OperatingPointFit, FitError> {
        let (fitted, failed) = self.fit_families(families, bench, cancel)?;
        let Some(chosen) = fitted
            .iter()
            .min_by(|a, b| a.aicc.total_cmp(&b.aicc))
            .cloned()
        else {
            return Err(FitError::NoConvergence {
                operating_point: self.key.field(),
                failures: failed,
            });
        };
        let samples = self.samples(&chosen);
        let curve = self.curve(&chosen, &samples, bench);
        let line = self.torque_line;
        Ok(OperatingPointFit {
            ratio_geometric: self.key.ratio_geometric,
            force_sec_n: self.key.force_sec_n,
            omega_pri_rad_s: self.key.omega_pri_rad_s,
            n: self.key.rows.len(),
            r_torque: line.r_torque,
            r_torque_stderr: line.r_torque_stderr,
            torque_loss_nm: line.torque_loss_nm,
            torque_loss_nm_stderr: line.torque_loss_nm_stderr,
            chosen,
            families: fitted,
            failed,
            samples,
            curve,
        })
    }

    /// Each family jointly with `r_w0`: the ones that converged and the ones that did not.
    fn fit_families(
        &self,
        families: &[Family],
        bench: &BenchVariator,
        cancel: &AtomicBool,
    ) -> Result<(Vec<FamilyFit>, Vec<FamilyFailure>), FitError> {
        let mut fitted = Vec::new();
        let mut failed = Vec::new();
        for &family in families {
            if cancel.load(Ordering::Relaxed) {
                return Err(FitError::Cancelled);
            }
            let mut start = vec![self.r_w0_start];
            start.extend(family.start(self.mu_top, self.slope_start_per_slip));
            match fit_curve_cancellable(
                &NoSlipJoint(family),
                &self.ratio_speed,
                &self.mu_eff,
                &start,
                cancel,
            ) {
                Ok(fit) => fitted.push(self.family_fit(family, &fit, bench)),
                Err(CurveFitError::Cancelled) => return Err(FitError::Cancelled),
                Err(e) => failed.push(FamilyFailure {
                    model: family,
                    reason: e.to_string(),
                }),
            }
        }
        Ok((fitted, failed))
    }

    /// The measurements in the coordinates of the chosen family.
    fn samples(&self, chosen: &FamilyFit) -> Samples {
        Samples {
            slip: self
                .ratio_speed
                .iter()
                .map(|r| 1.0 - r / chosen.r_speed_no_slip)
                .collect(),
            mu_eff: self.mu_eff.clone(),
            efficiency: self
                .key
                .rows
                .iter()
                .map(|r| {
                    r.torque_sec_nm * r.omega_sec_rad_s / (r.torque_pri_nm * r.omega_pri_rad_s)
                })
                .collect(),
        }
    }

    /// `eta_var+` at this point where the traction curve gives `mu` at slip `s`, with the
    /// no-slip ratio `r_w0` and the Eq. 9 fit.
    fn efficiency_at(&self, s: f64, mu: f64, r_w0: f64, bench: &BenchVariator) -> f64 {
        let line = &self.torque_line;
        let t_sec_nm = torque_sec_nm(self.force_sec_n, mu, self.radius_sec_m, bench.cos_beta);
        efficiency(s, r_w0, line.r_torque, t_sec_nm, line.torque_loss_nm)
    }

    fn curve(&self, chosen: &FamilyFit, samples: &Samples, bench: &BenchVariator) -> Curve {
        // Over |s|: a sweep at negative slip, the secondary driving, is drawn on the
        // positive side as the simulator's table holds it.
        let (s_min, s_max) = samples.slip_magnitude_range();
        let slip: Vec<f64> = (0..CURVE_POINTS)
            .map(|k| s_min + (s_max - s_min) * (k as f64 / (CURVE_POINTS - 1) as f64).powi(2))
            .collect();
        let mu_eff: Vec<f64> = slip.iter().map(|&s| chosen.mu_eff(s)).collect();
        let efficiency = slip
            .iter()
            .zip(&mu_eff)
            .map(|(&s, &mu)| self.efficiency_at(s, mu, chosen.r_speed_no_slip, bench))
            .collect();
        Curve {
            slip,
            mu_eff,
            efficiency,
        }
    }

    fn family_fit(&self, family: Family, fit: &CurveFit, bench: &BenchVariator) -> FamilyFit {
        let theta = &fit.params[1..];
        let (mu_max, slip_saturation) = family.plateau(theta);
        let r_w0 = fit.params[0];
        let slips = self.ratio_speed.iter().map(|r| 1.0 - r / r_w0);
        let (s_lo, s_hi) = slips.fold((f64::INFINITY, 0.0f64), |(lo, hi), s| {
            (lo.min(s.abs().max(1e-6)), hi.max(s.abs()))
        });
        let eta = |s: f64| self.efficiency_at(s, family.value(s, theta), r_w0, bench);
        let (slip_eta_max, eta_max) = maximise_log(eta, s_lo, s_hi.max(s_lo));
        FamilyFit {
            model: family,
            params: (1..fit.params.len())
                .map(|i| (fit.names[i], estimate(fit, i)))
                .collect(),
            r_speed_no_slip: r_w0,
            r_speed_no_slip_stderr: fit.stderr(0),
            mu_max,
            slip_saturation,
            slip_eta_max,
            eta_max,
            rmse: fit.rmse(),
            r2: fit.r2(),
            aicc: fit.aicc(),
            correlation: Correlation {
                names: fit.names.clone(),
                matrix: fit.correlation(),
            },
            residuals: fit.residuals.clone(),
            theta: theta.to_vec(),
        }
    }
}

/// The secondary pitch radius at the point's ratio, refusing ratios the variator cannot set.
fn radius_sec_m(key: &PointRows, field: &str, bench: &BenchVariator) -> Result<f64, FitError> {
    let (lo, hi) = bench.ratio_range;
    if !(lo..=hi).contains(&key.ratio_geometric) {
        return Err(ValidationError::new(
            format!("{field}.ratio_geometric"),
            format!("is outside the variator's ratio range {lo}–{hi}"),
        )
        .into());
    }
    let (radius_sec_m, _) = bench
        .geometry
        .radius_sec_and_slope_m(key.ratio_geometric)
        .map_err(|e| {
            ValidationError::new(
                format!("{field}.ratio_geometric"),
                format!("is not reachable: {e}"),
            )
        })?;
    Ok(radius_sec_m)
}

/// Refuses a `ratio_geometric` label that the measurements contradict (see
/// [`RATIO_LABEL_FACTOR`]): the speeds' no-slip ratio and the torques' ratio both tell the
/// ratio the sheaves were blocked at.
fn check_ratio_label(
    key: &PointRows,
    field: &str,
    r_w0: f64,
    r_torque: f64,
) -> Result<(), ValidationError> {
    let r_g = key.ratio_geometric;
    let off = |r: f64| !(r / r_g <= RATIO_LABEL_FACTOR && r_g / r <= RATIO_LABEL_FACTOR);
    if off(r_w0) || off(r_torque) {
        return Err(ValidationError::new(
            format!("{field}.ratio_geometric"),
            format!(
                "is {r_g}, but the measurements give a no-slip speed ratio w_sec/w_pri of {r_w0:.4} and \
                 a torque ratio T_pri/T_sec (Eq. 9) of {r_torque:.4}, more than a factor \
                 {RATIO_LABEL_FACTOR} from it: the label sets the secondary radius of mu_eff (Eq. 12); \
                 is it the ratio these rows were measured at, as w_sec/w_pri (not its inverse)?"
            ),
        ));
    }
    Ok(())
}

/// Starting `(r_w0, dmu/ds)` from the micro-slip samples, which are nearly linear:
/// `r_w = r_w0 - (r_w0/k) mu` with `k = dmu/ds`.
fn micro_slip_start(
    field: &str,
    ratio_speed: &[f64],
    mu_eff: &[f64],
    mu_top: f64,
) -> Result<(f64, f64), ValidationError> {
    let micro: Vec<usize> = (0..mu_eff.len())
        .filter(|&i| mu_eff[i].abs() <= MICRO_FRACTION * mu_top)
        .collect();
    if micro.len() < MIN_MICRO_SLIP {
        return Err(ValidationError::new(
            field,
            format!(
                "has {} samples in micro-slip (|mu_eff| <= {:.4}, half its top), at least {MIN_MICRO_SLIP} are needed \
                 to find the no-slip ratio and the initial slope: extend the sweep towards zero slip",
                micro.len(),
                MICRO_FRACTION * mu_top
            ),
        ));
    }
    let xs: Vec<f64> = micro.iter().map(|&i| mu_eff[i]).collect();
    let ys: Vec<f64> = micro.iter().map(|&i| ratio_speed[i]).collect();
    let line = fit_curve(&Line, &xs, &ys, &[ys[0], 0.0]).map_err(|e| {
        ValidationError::new(
            field,
            format!("micro-slip samples do not fix the no-slip ratio: {e}"),
        )
    })?;
    let (r_w0_start, slope) = (line.params[0], -line.params[0] / line.params[1]);
    if !(slope.is_finite() && slope > 0.0) {
        return Err(ValidationError::new(
            field,
            "mu_eff does not grow with slip in micro-slip (is the secondary slower than the no-slip ratio, \
             and torque_sec_nm of the sign of the drive?)",
        ));
    }
    Ok((r_w0_start, slope))
}

/// Refuses a sweep with too few samples where the curve has levelled off.
fn check_saturation(
    field: &str,
    ratio_speed: &[f64],
    mu_eff: &[f64],
    mu_top: f64,
    r_w0_start: f64,
) -> Result<(), ValidationError> {
    let slip: Vec<f64> = ratio_speed
        .iter()
        .map(|r| (1.0 - r / r_w0_start).abs())
        .collect();
    let knee = (0..slip.len())
        .filter(|&i| mu_eff[i].abs() >= KNEE_FRACTION * mu_top)
        .map(|i| slip[i])
        .fold(f64::INFINITY, f64::min);
    let saturated = slip
        .iter()
        .filter(|&&s| s >= SATURATION_SLIP_FACTOR * knee)
        .count();
    if saturated < MIN_SATURATION {
        return Err(ValidationError::new(
            field,
            format!(
                "has {saturated} samples in saturation (slip >= {:.4}, 1.5 x where mu_eff first reaches 90 % of its top), \
                 at least {MIN_SATURATION} are needed to find mu_max: the curve has not levelled off, extend the sweep \
                 to larger slip",
                SATURATION_SLIP_FACTOR * knee
            ),
        ));
    }
    Ok(())
}

/// `eta_var+ = T_sec w_sec / (T_pri w_pri)` (MODEL.md §4) with Eq. 9 for `T_pri` and Eq. 11
/// for `w_sec = (1 - s) r_w0 w_pri`: `(1 - s) r_w0 T_sec / (r_T T_sec + T_loss)`.
pub fn efficiency(
    slip: f64,
    r_w0: f64,
    r_torque: f64,
    torque_sec_nm: f64,
    torque_loss_nm: f64,
) -> f64 {
    (1.0 - slip) * r_w0 * torque_sec_nm / (r_torque * torque_sec_nm + torque_loss_nm)
}

/// Parameter `i` of `fit` with its standard error and 95 % interval.
fn estimate(fit: &CurveFit, i: usize) -> ParamEstimate {
    let (value, half) = (fit.params[i], fit.half_width_95(i));
    ParamEstimate {
        value,
        stderr: fit.stderr(i),
        ci95: [value - half, value + half],
    }
}
