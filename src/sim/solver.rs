//! Integration settings of a run, validated.

use crate::error::{Range, ValidationError};
pub use crate::params::Method;
use crate::params::SolverParams;

/// Method and tolerances of the integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig {
    pub method: Method,
    pub rtol: f64,
    pub atol: f64,
}

/// What a run is driven by, which sets the tolerances a request leaves unset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// Setpoint steps and ramps (the paper's runs, stalls, launches).
    Scripted,
    /// A driver following a speed trace (drive cycles).
    SpeedTrace,
}

impl SolverConfig {
    pub const RTOL: Range = Range::new(1e-12, 1e-2);
    pub const ATOL: Range = Range::new(1e-14, 1e-2);
    /// Scripted runs: the tolerance the paper's figures are checked at.
    pub const RTOL_DEFAULT: f64 = 1e-6;
    pub const ATOL_DEFAULT: f64 = 1e-8;
    /// Speed traces: the published cycles are 1 Hz points to 0.1 km/h, and the driver
    /// follows them to 0.07–0.56 km/h RMS. At 1e-4 the four cycles' summaries are those at
    /// 1e-6 to within 0.003 % of fuel and 0.001 km/h of trace error RMS, the energy
    /// residual stays below 3e-7, and WLTC takes 0.46x (GN-CVT) and 0.63x (TC-CVT) the
    /// evaluations (BENCHMARKS.md).
    pub const RTOL_SPEED_TRACE: f64 = 1e-4;
    pub const ATOL_SPEED_TRACE: f64 = 1e-6;

    /// The defaults `(rtol, atol)` of a kind of run.
    pub fn defaults(kind: RunKind) -> (f64, f64) {
        match kind {
            RunKind::Scripted => (Self::RTOL_DEFAULT, Self::ATOL_DEFAULT),
            RunKind::SpeedTrace => (Self::RTOL_SPEED_TRACE, Self::ATOL_SPEED_TRACE),
        }
    }

    /// The settings of `s` with unset tolerances from `kind`'s defaults.
    pub fn resolve(s: &SolverParams, kind: RunKind) -> Result<Self, ValidationError> {
        let (rtol, atol) = Self::defaults(kind);
        Ok(Self {
            rtol: Self::RTOL.check("rtol", s.rtol.unwrap_or(rtol))?,
            atol: Self::ATOL.check("atol", s.atol.unwrap_or(atol))?,
            method: s.method,
        })
    }

    /// The settings as they ran, for a result's parameter set.
    pub fn as_params(&self) -> SolverParams {
        SolverParams {
            rtol: Some(self.rtol),
            atol: Some(self.atol),
            method: self.method,
        }
    }
}

impl TryFrom<&SolverParams> for SolverConfig {
    type Error = ValidationError;

    /// A scripted run's settings (a speed trace's: [`SolverConfig::resolve`]).
    fn try_from(s: &SolverParams) -> Result<Self, ValidationError> {
        Self::resolve(s, RunKind::Scripted)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unset_tolerances_take_the_run_kinds_defaults_and_set_ones_stay() {
        let unset = SolverParams::default();
        let c = SolverConfig::resolve(&unset, RunKind::Scripted).unwrap();
        assert_eq!((c.rtol, c.atol), (1e-6, 1e-8));
        let c = SolverConfig::resolve(&unset, RunKind::SpeedTrace).unwrap();
        assert_eq!((c.rtol, c.atol), (1e-4, 1e-6));
        let set = SolverParams {
            rtol: Some(1e-7),
            ..SolverParams::default()
        };
        let c = SolverConfig::resolve(&set, RunKind::SpeedTrace).unwrap();
        assert_eq!((c.rtol, c.atol), (1e-7, 1e-6));
        assert_eq!(c.as_params().rtol, Some(1e-7));
        let bad = SolverParams {
            atol: Some(0.5),
            ..SolverParams::default()
        };
        let e = SolverConfig::resolve(&bad, RunKind::SpeedTrace).unwrap_err();
        assert_eq!(e.field, "atol");
    }
}
