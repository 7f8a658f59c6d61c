//! The traction-curve fitter (MODEL.md §7): bench measurements in, per-operating-point fits
//! and the simulator's traction and loss tables out (the fit document of CONTRACT.md).
//!
//! Every input problem is a [`ValidationError`](crate::error::ValidationError) naming the
//! field, found before any nonlinear fit runs: columns and cells, then grouping, then each
//! operating point's coverage. A fit that fails on input that passed is a [`FitError`] of
//! its own kind, not a validation error.

pub mod bench;
pub mod document;
pub mod error;
pub mod input;
pub mod lsq;
mod maximise;
pub mod models;
pub mod point;
pub mod tables;

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use document::{
    CURVE_POINTS, Curve, FamilyFit, FitDocument, FitTables, OperatingPointFit, VariatorOverride,
};
pub use error::FitError;
pub use input::BenchRow;
use input::Origin;
pub use models::{Family, ModelChoice};
use point::{BenchVariator, PreparedPoint};

/// The JSON form of a fit request (CONTRACT.md `POST /api/v1/fits`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FitRequest {
    pub measurements: Vec<BenchRow>,
    #[serde(default)]
    pub model: ModelChoice,
}

/// Fits bench CSV text.
pub fn fit_csv(text: &str, model: ModelChoice) -> Result<FitDocument, FitError> {
    fit_csv_cancellable(text, model, &AtomicBool::new(false))
}

/// Fits measurement rows (the JSON form; messages name `measurements[i].field`).
pub fn fit_rows(rows: &[BenchRow], model: ModelChoice) -> Result<FitDocument, FitError> {
    fit_rows_cancellable(rows, model, &AtomicBool::new(false))
}

/// [`fit_csv`] that stops with [`FitError::Cancelled`] soon after `cancel` is raised: the
/// flag is looked at every few thousand rows read, between the checks and the grouping, for
/// each operating point prepared and fitted, and in every pass of the nonlinear fits over an
/// operating point's data.
pub fn fit_csv_cancellable(
    text: &str,
    model: ModelChoice,
    cancel: &AtomicBool,
) -> Result<FitDocument, FitError> {
    let (rows, lines) = input::parse_csv(text, cancel)?;
    document(fit_located(&rows, Origin::Csv(&lines), model, cancel)?)
}

/// [`fit_rows`] with a cancel flag, as [`fit_csv_cancellable`].
pub fn fit_rows_cancellable(
    rows: &[BenchRow],
    model: ModelChoice,
    cancel: &AtomicBool,
) -> Result<FitDocument, FitError> {
    document(fit_located(rows, Origin::Json, model, cancel)?)
}

fn check_cancel(cancel: &AtomicBool) -> Result<(), FitError> {
    if cancel.load(Ordering::Relaxed) {
        Err(FitError::Cancelled)
    } else {
        Ok(())
    }
}

/// The per-operating-point fits alone, without tables (one operating point is enough).
pub fn fit_operating_points(
    rows: &[BenchRow],
    model: ModelChoice,
) -> Result<Vec<OperatingPointFit>, FitError> {
    fit_located(rows, Origin::Json, model, &AtomicBool::new(false))
}

fn fit_located(
    rows: &[BenchRow],
    origin: Origin,
    model: ModelChoice,
    cancel: &AtomicBool,
) -> Result<Vec<OperatingPointFit>, FitError> {
    check_cancel(cancel)?;
    input::check_rows(rows, origin)?;
    check_cancel(cancel)?;
    let bench = BenchVariator::default();
    let prepared = input::group(rows)?
        .into_iter()
        .map(|p| {
            check_cancel(cancel)?;
            PreparedPoint::new(p, &bench)
        })
        .collect::<Result<Vec<_>, _>>()?;
    // Operating points are independent: fit them on all cores (order is kept).
    prepared
        .into_par_iter()
        .map(|p| {
            check_cancel(cancel)?;
            p.fit(model.families(), &bench, cancel)
        })
        .collect()
}

fn document(operating_points: Vec<OperatingPointFit>) -> Result<FitDocument, FitError> {
    let mu_eff = tables::traction_table(&operating_points)?;
    let torque_loss_nm = tables::loss_table(&operating_points)?;
    Ok(FitDocument {
        variator: VariatorOverride {
            traction: mu_eff.clone(),
            torque_loss: torque_loss_nm.clone(),
        },
        tables: FitTables {
            mu_eff,
            torque_loss_nm,
        },
        operating_points,
    })
}
