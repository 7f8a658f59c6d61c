//! One request on both drivelines (MODEL.md §13): the GN-CVT under slip control and the
//! TC-CVT baseline on the same engine, vehicle, variator and scenario, with the figures
//! the paper's claims rest on side by side.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::report::{Diagnostics, Summary, simulate_cancellable};
use super::request::SimulationRequest;
use super::signals::Signals;
use crate::error::{SimulationError, ValidationError};
use crate::params::DrivelineKind;

/// One driveline's run in a comparison.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct DrivelineRun {
    pub summary: Summary,
    pub diagnostics: Diagnostics,
    /// The signals, when asked for (`include_signals`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub signals: Option<Signals>,
}

/// One compared figure: both drivelines' values and `tc_cvt - gn_cvt` (null where either
/// run has no value, e.g. no stall in the scenario).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Difference {
    /// The summary figure's name.
    pub figure: &'static str,
    pub gn_cvt: Option<f64>,
    pub tc_cvt: Option<f64>,
    pub difference: Option<f64>,
}

/// `POST /api/v1/comparisons` and `gncvt compare`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Comparison {
    pub gn_cvt: DrivelineRun,
    pub tc_cvt: DrivelineRun,
    /// The figures of MODEL.md §13, in this order.
    pub differences: Vec<Difference>,
}

/// How a compared figure is read from a summary.
pub type Figure = fn(&Summary) -> Option<f64>;

/// The figures compared (MODEL.md §13) and how to read them from a summary.
pub const COMPARED: &[(&str, Figure)] = &[
    ("time_to_90pct_torque_s", |s| s.time_to_90pct_torque_s),
    ("stall_torque_out_nm", |s| s.stall_torque_out_nm),
    ("stall_engine_speed_rad_s", |s| s.stall_engine_speed_rad_s),
    ("stall_heat_power_w", |s| s.stall_heat_power_w),
    ("time_0_50_kmh_s", |s| s.time_0_50_kmh_s),
    ("time_0_100_kmh_s", |s| s.time_0_100_kmh_s),
    ("launch_heat_j", |s| s.launch_heat_j),
    ("launch_heat_0_50_kmh_j", |s| s.launch_heat_0_50_kmh_j),
    ("fuel_g", |s| Some(s.fuel_g)),
    ("fuel_l_per_100km", |s| s.fuel_l_per_100km),
    ("distance_m", |s| Some(s.distance_m)),
    ("trace_speed_error_rms_m_s", |s| s.trace_speed_error_rms_m_s),
    ("trace_time_off_s", |s| s.trace_time_off_s),
    ("energy_engine_j", |s| Some(s.energy_engine_j)),
    ("energy_loss_torque_j", |s| Some(s.energy_loss_torque_j)),
    ("force_clamp_ref_mean_n", |s| s.force_clamp_ref_mean_n),
    ("force_secondary_mean_n", |s| s.force_secondary_mean_n),
];

/// The difference table of two summaries.
pub fn differences(gn: &Summary, tc: &Summary) -> Vec<Difference> {
    COMPARED
        .iter()
        .map(|&(figure, get)| {
            let (a, b) = (get(gn), get(tc));
            Difference {
                figure,
                gn_cvt: a,
                tc_cvt: b,
                difference: a.zip(b).map(|(a, b)| b - a),
            }
        })
        .collect()
}

/// The scenario of a comparison whose request names none (`{}`), as `gncvt compare`
/// without `--scenario`: the default scenario of a simulation (`paper_fig8`) holds Low
/// mode, which the TC-CVT does not have.
pub const DEFAULT_SCENARIO: &str = "stall_compare";

/// A comparison's request from its JSON (`value`, already parsed as `req`): a request
/// without a scenario runs [`DEFAULT_SCENARIO`], and one that names a driveline at all
/// (`gn_cvt` included, the simulation default) is refused, since the comparison sets it.
pub fn comparison_request(
    value: &serde_json::Value,
    mut req: SimulationRequest,
) -> Result<SimulationRequest, ValidationError> {
    if !value["parameters"]["driveline"]["kind"].is_null() {
        return Err(driveline_named());
    }
    if value["scenario"].is_null() {
        req.scenario = super::request::ScenarioSpec::Named(DEFAULT_SCENARIO.into());
    }
    Ok(req)
}

/// A comparison's request names a driveline, which the comparison sets itself.
fn driveline_named() -> ValidationError {
    ValidationError::new(
        "parameters.driveline.kind",
        "must be left out of a comparison: it runs both drivelines",
    )
}

/// How a comparison uses the cores it may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Threads {
    /// Both runs on the caller's thread, one after the other.
    One,
    /// The TC-CVT's run on a second thread beside the GN-CVT's: the answer comes in the
    /// time of the longer run instead of the sum (the results are the same).
    Two,
}

/// Run `req` on both drivelines. The request must leave `parameters.driveline.kind` unset:
/// a comparison sets it itself. A failed run fails the comparison with its driveline named
/// (the GN-CVT's failure first when both fail).
pub fn compare(
    req: &SimulationRequest,
    include_signals: bool,
    cancel: Option<Arc<AtomicBool>>,
    threads: Threads,
) -> Result<Comparison, SimulationError> {
    if req.parameters.driveline.kind != DrivelineKind::default() {
        return Err(driveline_named().into());
    }
    let run = |kind: DrivelineKind| -> Result<DrivelineRun, SimulationError> {
        let mut r = req.clone();
        r.parameters.driveline.kind = kind;
        let result = simulate_cancellable(&r, cancel.clone()).map_err(|e| e.on(kind.name()))?;
        Ok(DrivelineRun {
            summary: result.summary,
            diagnostics: result.diagnostics,
            signals: include_signals.then_some(result.signals),
        })
    };
    let (gn_cvt, tc_cvt) = match threads {
        Threads::One => (run(DrivelineKind::GnCvt)?, run(DrivelineKind::TcCvt)?),
        Threads::Two => std::thread::scope(|scope| {
            let tc = scope.spawn(|| run(DrivelineKind::TcCvt));
            let gn = run(DrivelineKind::GnCvt);
            // A run does not panic (the simulator returns its errors); if one did, the
            // comparison passes the panic on as a one-thread run would.
            let tc = tc.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
            Ok::<_, SimulationError>((gn?, tc?))
        })?,
    };
    Ok(Comparison {
        differences: differences(&gn_cvt.summary, &tc_cvt.summary),
        gn_cvt,
        tc_cvt,
    })
}
