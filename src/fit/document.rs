//! The fit document of CONTRACT.md: what the fitter hands out, and nothing of how it got there.

use std::collections::BTreeMap;

use serde::Serialize;

use super::models::Family;
use crate::variator::loss::LossTableSpec;
use crate::variator::traction::TractionTableSpec;

/// A parameter estimate with its standard error and 95 % confidence interval (Student t).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ParamEstimate {
    pub value: f64,
    pub stderr: f64,
    pub ci95: [f64; 2],
}

#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Correlation {
    pub names: Vec<&'static str>,
    pub matrix: Vec<Vec<f64>>,
}

/// One traction family fitted jointly with the no-slip ratio.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FamilyFit {
    pub model: Family,
    pub params: BTreeMap<&'static str, ParamEstimate>,
    /// `r_w0`, the speed ratio at zero torque (Eq. 11).
    pub r_speed_no_slip: f64,
    pub r_speed_no_slip_stderr: f64,
    pub mu_max: f64,
    /// Slip where `mu` reaches 95 % of `mu_max`.
    pub slip_saturation: f64,
    /// Slip of the highest `eta_var+` on the fitted curve, within the measured slip range.
    pub slip_eta_max: f64,
    pub eta_max: f64,
    pub rmse: f64,
    pub r2: f64,
    pub aicc: f64,
    pub correlation: Correlation,
    /// Observed minus fitted `mu_eff`, in sample order.
    pub residuals: Vec<f64>,
    /// The family's parameters in model order.
    #[serde(skip)]
    pub(crate) theta: Vec<f64>,
}

impl FamilyFit {
    /// The fitted curve `mu_eff(s)`.
    pub fn mu_eff(&self, slip: f64) -> f64 {
        self.model.value(slip, &self.theta)
    }
}

/// A family the minimiser could not fit at this point (skipped by `auto`).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FamilyFailure {
    pub model: Family,
    pub reason: String,
}

/// The measured curve in fitted coordinates, for plots.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Samples {
    /// `1 - r_w/r_w0` with the chosen family's `r_w0`.
    pub slip: Vec<f64>,
    /// Eq. 12.
    pub mu_eff: Vec<f64>,
    /// `T_sec w_sec / (T_pri w_pri)`.
    pub efficiency: Vec<f64>,
}

impl Samples {
    /// The smallest and largest measured slip magnitude. The fitted families are odd in the
    /// slip and the simulator reads its table at `|s|`, so samples of either sign (the
    /// primary or the secondary driving) measure the same curve.
    pub fn slip_magnitude_range(&self) -> (f64, f64) {
        let hi = self.slip.iter().fold(0.0f64, |m, s| m.max(s.abs()));
        (self.slip.iter().fold(hi, |m, s| m.min(s.abs())), hi)
    }
}

/// The chosen family's fitted curves on a slip grid over the measured range (for plots: the
/// browser draws these instead of re-implementing the model families).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Curve {
    /// The measured range of the slip's magnitude, quadratically spaced: dense at small
    /// slip, where the curves bend.
    pub slip: Vec<f64>,
    /// The fitted `mu_eff(s)`.
    pub mu_eff: Vec<f64>,
    /// `eta_var+` from the fitted traction curve and the Eq. 9 fit.
    pub efficiency: Vec<f64>,
}

/// Points of [`Curve`].
pub const CURVE_POINTS: usize = 81;

/// The fit of one operating point (CONTRACT.md fit document), the chosen family flattened in.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct OperatingPointFit {
    pub ratio_geometric: f64,
    pub force_sec_n: f64,
    pub omega_pri_rad_s: f64,
    pub n: usize,
    /// Eq. 9 slope `r_T`.
    pub r_torque: f64,
    pub r_torque_stderr: f64,
    /// Eq. 9 intercept `T_loss`.
    pub torque_loss_nm: f64,
    pub torque_loss_nm_stderr: f64,
    #[serde(flatten)]
    pub chosen: FamilyFit,
    /// Every family fitted (all three for `auto`).
    pub families: Vec<FamilyFit>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub failed: Vec<FamilyFailure>,
    pub samples: Samples,
    pub curve: Curve,
}

impl OperatingPointFit {
    /// Largest measured slip magnitude ([`Samples::slip_magnitude_range`]): a sweep at
    /// negative slip alone used to give a table that ended at its largest positive slip
    /// (0.006 for one run to -6 %) and held that value beyond, 20-59 % below the fitted
    /// `mu_max`.
    pub fn slip_max(&self) -> f64 {
        self.samples.slip_magnitude_range().1
    }
}

/// The fitted tables under the names of the fit document.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FitTables {
    pub mu_eff: TractionTableSpec,
    pub torque_loss_nm: LossTableSpec,
}

/// The partial `variator` parameter override carrying the fitted tables: a simulation
/// request with `{"parameters": {"variator": <this>}}` runs on them.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct VariatorOverride {
    pub traction: TractionTableSpec,
    pub torque_loss: LossTableSpec,
}

/// The fit document (CONTRACT.md).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FitDocument {
    pub operating_points: Vec<OperatingPointFit>,
    pub tables: FitTables,
    pub variator: VariatorOverride,
}
