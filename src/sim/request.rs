//! A simulation request (CONTRACT.md): the edge where a request is validated into a
//! [`Simulation`].

use serde::{Deserialize, Deserializer, Serialize};

use super::integrate::{Simulation, samples_in_run};
use super::solver::{RunKind, SolverConfig};
use crate::error::{Range, ValidationError};
use crate::model::Model;
use crate::params::Parameters;
use crate::scenario::{self, CustomScenario, Schedule};

/// A named scenario or a custom one.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum ScenarioSpec {
    Named(String),
    Custom(CustomScenario),
}

impl Default for ScenarioSpec {
    fn default() -> Self {
        ScenarioSpec::Named("paper_fig8".into())
    }
}

impl<'de> Deserialize<'de> for ScenarioSpec {
    // By hand rather than `untagged`, so a bad custom scenario reports its own field error.
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = ScenarioSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(
                    f,
                    "a scenario name ({}) or a custom scenario object",
                    scenario::all_names().join(", ")
                )
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<ScenarioSpec, E> {
                Ok(ScenarioSpec::Named(v.to_string()))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<ScenarioSpec, A::Error> {
                CustomScenario::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(ScenarioSpec::Custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// `POST /api/v1/simulations` and `gncvt simulate --request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimulationRequest {
    #[serde(default)]
    pub scenario: ScenarioSpec,
    /// Partial overrides of the default parameter set (`GET /api/v1/defaults`).
    #[serde(default)]
    pub parameters: Parameters,
    /// Output grid spacing: samples at `0, dt, 2 dt, ...` and, where the run's end is off
    /// that grid, one at the end. Unset, [`Self::SAMPLE_INTERVAL_DEFAULT_S`] on a scripted
    /// run and [`Self::SAMPLE_INTERVAL_SPEED_TRACE_S`] on a speed trace.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_interval_s: Option<f64>,
    /// Overrides the scenario's end time. A named scenario's steps after it are not run
    /// (the run is that scenario cut short); a scenario sent in the request must have its
    /// steps within it (422 naming the step: nothing sent is dropped).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end_s: Option<f64>,
    /// The request as it was sent, when it came as JSON: an error of a rule over several
    /// fields names the one the request set ([`ValidationError::naming_sent`]).
    #[serde(skip)]
    pub sent: Sent,
}

/// The JSON a request came as. Not part of what the request is: two requests that run the
/// same are equal however they were written.
#[derive(Debug, Clone, Default)]
pub struct Sent(Option<std::sync::Arc<serde_json::Value>>);

impl PartialEq for Sent {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl SimulationRequest {
    /// Admissible output grid spacing.
    pub const SAMPLE_INTERVAL_S: Range = Range::new(1e-4, 1.0);
    /// The grid of a scripted run (the paper's figures, stalls, launches) unless the
    /// request sets one.
    pub const SAMPLE_INTERVAL_DEFAULT_S: f64 = 0.01;
    /// The grid of a run on a speed trace unless the request sets one: the cycles' points
    /// are 1 s apart, the summary does not depend on the grid, and at 0.01 s WLTC's result
    /// was 180 001 samples, 138 MB of JSON (the dashboard and batches already sampled
    /// cycles at 0.1 s).
    pub const SAMPLE_INTERVAL_SPEED_TRACE_S: f64 = 0.1;

    pub fn named(name: &str) -> Self {
        Self {
            scenario: ScenarioSpec::Named(name.into()),
            ..Self::default()
        }
    }

    /// Parse a JSON request, naming the field of any error (`parameters.vehicle.mass_kg`).
    pub fn from_json(text: &str) -> Result<Self, ValidationError> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| ValidationError::new("request", e.to_string()))?;
        let req: Self = crate::error::deserialize_named(&value)?;
        Ok(req.sent_as(value))
    }

    /// This request, sent as `value` (see [`Self::sent`]).
    pub fn sent_as(mut self, value: serde_json::Value) -> Self {
        self.sent = Sent(Some(std::sync::Arc::new(value)));
        self
    }

    /// The scenario this request runs, with `t_end_s` applied.
    pub fn resolved_scenario(&self) -> Result<CustomScenario, ValidationError> {
        let mut sc = match &self.scenario {
            ScenarioSpec::Named(name) => {
                scenario::named_idling_at(name, self.parameters.engine.idle_speed_rad_s)
                    .ok_or_else(|| {
                        ValidationError::new(
                            "scenario",
                            format!(
                                "unknown scenario `{name}`; named scenarios are {}",
                                scenario::all_names().join(", ")
                            ),
                        )
                    })?
            }
            ScenarioSpec::Custom(c) => c.clone(),
        };
        if let Some(t) = self.t_end_s {
            let max_s = Simulation::MAX_DURATION_S;
            if !(t.is_finite() && t > 0.0 && t <= max_s) {
                return Err(ValidationError::new(
                    "t_end_s",
                    format!("must be within (0, {max_s}] s"),
                ));
            }
            sc.t_end_s = t;
            // A named scenario cut short loses its later steps; a custom one keeps them and
            // fails validation instead, since the user wrote them.
            if matches!(self.scenario, ScenarioSpec::Named(_)) {
                sc.steps.retain(|s| s.t_s <= t);
            }
        }
        Ok(sc)
    }

    /// Validate everything and set up the run.
    pub fn start(&self) -> Result<Simulation, ValidationError> {
        self.start_unnamed().map_err(|e| match &self.sent.0 {
            Some(sent) => e.naming_sent(sent),
            None => e,
        })
    }

    fn start_unnamed(&self) -> Result<Simulation, ValidationError> {
        let mut model = Model::try_from(&self.parameters)?;
        let sc = self.resolved_scenario()?;
        if sc.speed_trace.is_some() {
            model.solver = SolverConfig::resolve(&self.parameters.solver, RunKind::SpeedTrace)
                .map_err(|e| e.under("parameters.solver"))?;
        }
        let dt_default_s = if sc.speed_trace.is_some() {
            Self::SAMPLE_INTERVAL_SPEED_TRACE_S
        } else {
            Self::SAMPLE_INTERVAL_DEFAULT_S
        };
        let dt_s = Self::SAMPLE_INTERVAL_S
            .check(
                "sample_interval_s",
                self.sample_interval_s.unwrap_or(dt_default_s),
            )
            .map_err(|e| ValidationError::new(e.field, format!("{} s", e.message)))?;
        let schedule = Schedule::new(&sc, &model, "scenario", Simulation::MAX_DURATION_S)?;
        // The count the run will have (the same rounding as `Simulation::new`).
        let samples = samples_in_run(schedule.t_end_s, dt_s);
        let max = Simulation::MAX_SAMPLES;
        if samples > max {
            // Say so when the grid is the default, which the request never wrote.
            let which = if self.sample_interval_s.is_none() {
                format!(" (left out, so the default {dt_s} s)")
            } else {
                String::new()
            };
            let t_end_s = schedule.t_end_s;
            return Err(ValidationError::new(
                "sample_interval_s",
                format!(
                    "gives {samples} samples over {t_end_s} s{which}; at most {max} are allowed"
                ),
            )
            .or_at(
                "t_end_s",
                format!(
                    "makes a run of {samples} samples at sample_interval_s = {dt_s} s; at most \
                     {max} are allowed"
                ),
            ));
        }
        let mut unread = self.parameters.without_effect_on(model.driveline);
        let in_run: Vec<&str> = unread_in_run(&self.parameters, &sc)
            .into_iter()
            .map(|(path, _)| path)
            .collect();
        unread.extend(self.parameters.set_among(&in_run));
        unread.sort();
        unread.dedup();
        Ok(Simulation::new(model, schedule, dt_s).with_parameters_without_effect(unread))
    }
}

/// The parameters a run of scenario `sc` does not read whatever its driveline (beside
/// [`crate::params::DrivelineKind::unread_parameters`]), each with why, so that a value set
/// there is named in `diagnostics.parameters_without_effect` (and a batch varying one in
/// every run is refused) rather than dropped in silence:
/// - the driver model without a speed trace (it only follows traces);
/// - High mode and the shift on a `low_only` run (the paper's);
/// - the slip noise's seed and interval where its standard deviation is 0;
/// - the Willans line where a fuel-rate map is given.
pub(crate) fn unread_in_run(
    p: &Parameters,
    sc: &CustomScenario,
) -> Vec<(&'static str, &'static str)> {
    let mut unread = Vec::new();
    if sc.speed_trace.is_none() {
        unread.push(("driver", "the scenario has no speed trace"));
    }
    if sc.modes == scenario::Modes::LowOnly {
        let why = "the scenario runs in Low alone (modes low_only)";
        unread.extend(
            [
                "mode_shift",
                "clutches.capacity_c2_nm",
                "clutches.time_constant_s",
                "controller.slip_setpoint_high",
                "controller.ratio_feedforward_high",
            ]
            .map(|path| (path, why)),
        );
    }
    if p.sensor.slip_noise_std == 0.0 {
        let why = "parameters.sensor.slip_noise_std is 0";
        unread.extend([("sensor.seed", why), ("sensor.slip_noise_interval_s", why)]);
    }
    if p.fuel.fuel_rate_g_s.is_some() {
        let why = "parameters.fuel.fuel_rate_g_s (a fuel-rate map) is given";
        unread.extend([
            ("fuel.indicated_efficiency", why),
            ("fuel.lower_heating_value_j_kg", why),
        ]);
    }
    unread
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{EngineSpeed, IDLE_RAD_S};

    #[test]
    fn a_named_scenario_idles_at_the_engines_idle_speed() {
        let idle = |req: &str| {
            SimulationRequest::from_json(req)
                .unwrap()
                .resolved_scenario()
                .unwrap()
                .initial
                .engine_speed_setpoint_rad_s
        };
        let w = 900.0 * crate::params::RAD_S_PER_RPM;
        let set = format!(r#""parameters": {{"engine": {{"idle_speed_rad_s": {w}}}}}"#);
        for name in ["paper_fig8", "reverse_launch", "full_launch"] {
            assert_eq!(
                idle(&format!(r#"{{"scenario": "{name}"}}"#)),
                Some(EngineSpeed::RadS(IDLE_RAD_S))
            );
            assert_eq!(
                idle(&format!(r#"{{"scenario": "{name}", {set}}}"#)),
                Some(EngineSpeed::RadS(w)),
                "{name}"
            );
        }
        // On the operating line from the start: its own idle already.
        let auto = format!(r#"{{"scenario": "stall_compare", {set}}}"#);
        assert_eq!(idle(&auto), Some(EngineSpeed::Auto));
        assert_eq!(
            IDLE_RAD_S,
            crate::params::EngineParams::default().idle_speed_rad_s
        );
    }

    fn tolerances(json: &str) -> (f64, f64) {
        let s = SimulationRequest::from_json(json).unwrap().start().unwrap();
        (s.model().solver.rtol, s.model().solver.atol)
    }

    #[test]
    fn a_speed_trace_runs_at_its_own_default_tolerance_unless_the_request_sets_one() {
        let (rs, as_) = SolverConfig::defaults(RunKind::Scripted);
        let (rt, at) = SolverConfig::defaults(RunKind::SpeedTrace);
        assert!(rt > rs && at > as_);
        assert_eq!(tolerances(r#"{"scenario": "paper_fig8"}"#), (rs, as_));
        assert_eq!(tolerances(r#"{"scenario": "cycle_udds"}"#), (rt, at));
        let points = r#"{"speed_trace": {"time_s": [0, 10], "speed_m_s": [0, 5]}}"#;
        assert_eq!(
            tolerances(&format!(r#"{{"scenario": {points}}}"#)),
            (rt, at)
        );
        // What the request sets stays, on either kind of run.
        let set = r#""parameters": {"solver": {"rtol": 1e-7}}"#;
        assert_eq!(
            tolerances(&format!(r#"{{"scenario": "cycle_udds", {set}}}"#)),
            (1e-7, at)
        );
        assert_eq!(
            tolerances(&format!(r#"{{"scenario": "paper_fig8", {set}}}"#)),
            (1e-7, as_)
        );
        // A bad tolerance is named on a trace run too.
        let bad = r#"{"scenario": "cycle_udds", "parameters": {"solver": {"atol": 1}}}"#;
        let Err(e) = SimulationRequest::from_json(bad).unwrap().start() else {
            panic!("atol 1 accepted");
        };
        assert_eq!(e.field, "parameters.solver.atol");
    }

    #[test]
    fn an_unset_sample_interval_is_the_run_kinds_and_a_set_one_stays() {
        let dt = |json: &str| {
            SimulationRequest::from_json(json)
                .unwrap()
                .start()
                .unwrap()
                .sample_interval_s()
        };
        let scripted = SimulationRequest::SAMPLE_INTERVAL_DEFAULT_S;
        let trace = SimulationRequest::SAMPLE_INTERVAL_SPEED_TRACE_S;
        assert!(trace > scripted);
        assert_eq!(dt(r#"{"scenario": "paper_fig8"}"#), scripted);
        assert_eq!(dt(r#"{"scenario": "cycle_wltc_class3b"}"#), trace);
        let points = r#"{"speed_trace": {"time_s": [0, 10], "speed_m_s": [0, 5]}}"#;
        assert_eq!(dt(&format!(r#"{{"scenario": {points}}}"#)), trace);
        assert_eq!(
            dt(r#"{"scenario": "cycle_udds", "sample_interval_s": 0.01}"#),
            0.01
        );
        assert_eq!(
            dt(r#"{"scenario": "paper_fig8", "sample_interval_s": 0.5}"#),
            0.5
        );
        // The explicit null of a generated client is unset.
        assert_eq!(
            dt(r#"{"scenario": "cycle_udds", "sample_interval_s": null}"#),
            trace
        );
        // The result says which grid ran.
        let req = SimulationRequest::from_json(
            r#"{"scenario": {"speed_trace": {"time_s": [0, 4], "speed_m_s": [0, 2]}}}"#,
        )
        .unwrap();
        let r = crate::sim::simulate(&req).unwrap();
        assert_eq!(r.diagnostics.sample_interval_s, trace);
        assert_eq!(r.diagnostics.samples, 41);
    }

    #[test]
    fn a_result_states_the_tolerances_that_ran() {
        let (rt, at) = SolverConfig::defaults(RunKind::SpeedTrace);
        let req = SimulationRequest::from_json(
            r#"{"scenario": {"speed_trace": {"time_s": [0, 4], "speed_m_s": [0, 2]}},
                "sample_interval_s": 0.5}"#,
        )
        .unwrap();
        assert_eq!(req.parameters.solver.rtol, None);
        let r = crate::sim::simulate(&req).unwrap();
        assert_eq!(r.parameters.solver.rtol, Some(rt));
        assert_eq!(r.parameters.solver.atol, Some(at));
        assert_eq!((r.diagnostics.rtol, r.diagnostics.atol), (rt, at));
    }

    #[test]
    fn a_missing_end_and_a_default_grid_too_fine_say_so() {
        let refused = |json: &str| {
            SimulationRequest::from_json(json)
                .unwrap()
                .start()
                .err()
                .unwrap()
        };
        let e = refused(r#"{"scenario": {"initial": {"brake": true}}}"#);
        assert_eq!(e.field, "scenario.t_end_s");
        assert!(e.message.starts_with("missing"), "{e}");
        // The request set the end, not the grid: the end is what it can act on.
        let e = refused(r#"{"scenario": "full_launch", "t_end_s": 3600}"#);
        assert_eq!(e.field, "t_end_s");
        assert!(
            e.message.ends_with("(sample_interval_s is the default)"),
            "{e}"
        );
        let e = refused(r#"{"scenario": {"t_end_s": 3600, "initial": {"brake": true}}}"#);
        assert_eq!(e.field, "sample_interval_s");
        assert!(e.message.contains("the default 0.01 s"), "{e}");
        let e =
            refused(r#"{"scenario": "full_launch", "t_end_s": 3600, "sample_interval_s": 0.01}"#);
        assert_eq!(e.field, "sample_interval_s");
        assert!(!e.message.contains("default"), "{e}");
    }
}
