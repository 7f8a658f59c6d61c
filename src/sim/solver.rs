//! Integration settings of a run, validated.

use crate::error::{Range, ValidationError};
pub use crate::params::Method;
use crate::params::SolverParams;
use crate::sim::dynamics::{LAG_STATES, N_STATES, State};

/// Method and tolerances of the integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig {
    pub method: Method,
    pub rtol: f64,
    pub atol: f64,
    /// The factor on both tolerances of [`LAG_STATES`].
    pub lag_tolerance_factor: f64,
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
    /// At most 100: there the cycles' peak acceleration and largest slip already move by
    /// up to 10 % (BENCHMARKS.md).
    pub const LAG_TOLERANCE_FACTOR: Range = Range::new(1.0, 100.0);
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
            lag_tolerance_factor: Self::LAG_TOLERANCE_FACTOR
                .check("lag_tolerance_factor", s.lag_tolerance_factor)?,
        })
    }

    /// The per-state `(rtol, atol)` of the error test: the run's tolerances for the speeds,
    /// the ratio and the quadratures (energies, fuel, distance, trace error), which the
    /// figures are made of, and `lag_tolerance_factor` times them for [`LAG_STATES`].
    ///
    /// Those states reach the figures only through what they drive: a pressure's error
    /// moves the clamping force by as much, and the slip (the quantity the controller
    /// regulates, the one the traction curve reads) by only about the slip times as much
    /// (`T = K F mu(s)` on the curve's rising part); an engine-torque lag's or an
    /// integrator's error is integrated into the engine speed, which is tested at the
    /// run's tolerance. Held to the speeds' tolerance, the pulley pressures and the engine
    /// torque lag set about a quarter of the GN-CVT's steps on the cycles. At 10 the GN-CVT's
    /// cycles take 23–29 % fewer evaluations and the scripted runs 20–33 % fewer; against
    /// a run at rtol 1e-7 (1e-9 scripted) most summary figures are as close as at 1, but the
    /// peaks are up to twice as far off (US06 peak acceleration 7.4 % against 3.1 %, UDDS
    /// macro slip 0.018 s against 0.014 s tight), the signals 2–5 times at their 99th
    /// percentile (WLTC: slip 3.2e-4 against 6.6e-5, pulley forces 183 against 69 N), and
    /// where the slip loop is marginally stable (a cruise at
    /// `ratio_feedforward_engine_band_rad_s` 0) the integrator's error keeps a ripple going
    /// (primary force 3.28–3.56 kN at 10, 3.29–3.30 kN at 1). So the default stays 1
    /// (BENCHMARKS.md).
    pub fn tolerances(&self) -> (State, State) {
        let mut rtol = [self.rtol; N_STATES];
        let mut atol = [self.atol; N_STATES];
        for i in LAG_STATES {
            rtol[i] *= self.lag_tolerance_factor;
            atol[i] *= self.lag_tolerance_factor;
        }
        (rtol, atol)
    }

    /// The settings as they ran, for a result's parameter set.
    pub fn as_params(&self) -> SolverParams {
        SolverParams {
            rtol: Some(self.rtol),
            atol: Some(self.atol),
            method: self.method,
            lag_tolerance_factor: self.lag_tolerance_factor,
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

    #[test]
    fn the_lag_states_alone_take_the_factor_on_both_tolerances() {
        use crate::sim::dynamics::{P_SEC, W_IN, W_OUT};
        let one = SolverConfig::resolve(&SolverParams::default(), RunKind::SpeedTrace).unwrap();
        assert_eq!(one.tolerances(), ([1e-4; N_STATES], [1e-6; N_STATES]));
        let ten = SolverConfig {
            lag_tolerance_factor: 10.0,
            ..one
        };
        let (rtol, atol) = ten.tolerances();
        for i in 0..N_STATES {
            let f = if LAG_STATES.contains(&i) { 10.0 } else { 1.0 };
            assert_eq!((rtol[i], atol[i]), (1e-4 * f, 1e-6 * f), "state {i}");
        }
        assert!(LAG_STATES.contains(&P_SEC) && !LAG_STATES.contains(&W_IN));
        assert!(!LAG_STATES.contains(&W_OUT));
        let bad = SolverParams {
            lag_tolerance_factor: 0.5,
            ..SolverParams::default()
        };
        let e = SolverConfig::resolve(&bad, RunKind::Scripted).unwrap_err();
        assert_eq!(e.field, "lag_tolerance_factor");
    }
}
