//! A simulation request in, a result document out (CONTRACT.md): the edge where a request
//! is validated into a [`Simulation`], and where a finished run is summarised and checked
//! against the invariants of MODEL.md §10.

use std::time::Instant;

use serde::{Deserialize, Deserializer, Serialize};

use super::dynamics::{E_BRAKE, E_ENG, E_ROAD, E_SLIP, E_TLOSS, J_PER_STATE, W_IN, W_OUT};
use super::integrate::{
    MAX_DURATION_S, MAX_SAMPLES, ModeEvent, Simulation, Stats, samples_through,
};
use super::signals::Signals;
use crate::error::{SimulationError, ValidationError};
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
                    scenario::NAMED_SCENARIOS.join(", ")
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

fn default_sample_interval() -> f64 {
    0.01
}

/// `POST /api/v1/simulations` and `gncvt simulate --request`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimulationRequest {
    #[serde(default)]
    pub scenario: ScenarioSpec,
    /// Partial overrides of the default parameter set (`GET /api/v1/defaults`).
    #[serde(default)]
    #[schema(value_type = Object)]
    pub parameters: Parameters,
    #[serde(default = "default_sample_interval")]
    pub sample_interval_s: f64,
    /// Overrides the scenario's end time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end_s: Option<f64>,
}

impl Default for SimulationRequest {
    fn default() -> Self {
        Self {
            scenario: ScenarioSpec::default(),
            parameters: Parameters::default(),
            sample_interval_s: default_sample_interval(),
            t_end_s: None,
        }
    }
}

impl SimulationRequest {
    pub fn named(name: &str) -> Self {
        Self {
            scenario: ScenarioSpec::Named(name.into()),
            ..Self::default()
        }
    }

    /// Parse a JSON request, naming the field of any error (`parameters.vehicle.mass_kg`).
    pub fn from_json(text: &str) -> Result<Self, ValidationError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            // A body that is not an object at all fails at its root (or its first element).
            let field = if path == "." || path.starts_with('[') {
                "request".to_string()
            } else {
                path
            };
            ValidationError::new(field, clean_serde_message(&e.inner().to_string()))
        })
    }

    /// The scenario this request runs, with `t_end_s` applied.
    pub fn resolved_scenario(&self) -> Result<CustomScenario, ValidationError> {
        let mut sc = match &self.scenario {
            ScenarioSpec::Named(name) => scenario::named(name).ok_or_else(|| {
                ValidationError::new(
                    "scenario",
                    format!(
                        "unknown scenario `{name}`; named scenarios are {}",
                        scenario::NAMED_SCENARIOS.join(", ")
                    ),
                )
            })?,
            ScenarioSpec::Custom(c) => c.clone(),
        };
        if let Some(t) = self.t_end_s {
            if !(t.is_finite() && t > 0.0 && t <= MAX_DURATION_S) {
                return Err(ValidationError::new(
                    "t_end_s",
                    format!("must be within (0, {MAX_DURATION_S}] s"),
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
        let model = Model::new(&self.parameters)?;
        let sc = self.resolved_scenario()?;
        let dt = self.sample_interval_s;
        if !(dt.is_finite() && (1e-4..=1.0).contains(&dt)) {
            return Err(ValidationError::new(
                "sample_interval_s",
                "must be within [0.0001, 1] s",
            ));
        }
        let schedule = Schedule::new(&sc, &self.parameters, "scenario", MAX_DURATION_S)?;
        // The count the run will have (the same rounding as `Simulation::new`).
        let samples = samples_through(schedule.t_end_s, dt);
        if samples > MAX_SAMPLES {
            return Err(ValidationError::new(
                "sample_interval_s",
                format!(
                    "gives {samples} samples over {} s; at most {MAX_SAMPLES} are allowed",
                    schedule.t_end_s
                ),
            ));
        }
        Ok(Simulation::new(
            model,
            schedule,
            dt,
            self.parameters.solver.method,
        ))
    }
}

/// serde's messages quote Rust types; keep what an engineer can act on.
fn clean_serde_message(msg: &str) -> String {
    msg.split(" at line ").next().unwrap_or(msg).to_string()
}

/// Figures of a run (CONTRACT.md `summary`); `None` where the run never got there.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Summary {
    /// Mean output torque while the vehicle is held against a demand (after 0.5 s settling).
    pub stall_torque_out_nm: Option<f64>,
    /// Mean |slip| in that window.
    pub stall_slip_abs: Option<f64>,
    /// Mean |variator power| (secondary) and engine power in that window.
    pub stall_power_variator_w: Option<f64>,
    pub stall_power_engine_w: Option<f64>,
    pub peak_power_variator_w: f64,
    pub peak_power_engine_w: f64,
    /// Time from the first demand step to 90 % of that demand at the output.
    pub time_to_90pct_torque_s: Option<f64>,
    /// From leaving standstill.
    pub time_0_30_kmh_s: Option<f64>,
    pub time_0_50_kmh_s: Option<f64>,
    /// Mean acceleration over the first 2 s after leaving standstill.
    pub launch_accel_mean_m_s2: Option<f64>,
    pub peak_accel_m_s2: f64,
    pub max_abs_slip: f64,
    /// Time with |slip| > 6 % (macro slip: belt damage expected).
    pub time_macro_slip_s: f64,
    pub min_ratio_geometric: f64,
    pub final_vehicle_speed_m_s: f64,
    pub energy_engine_j: f64,
    pub energy_loss_slip_j: f64,
    pub energy_loss_torque_j: f64,
    pub energy_road_j: f64,
    pub energy_brake_j: f64,
}

/// Largest deviations from the invariants of MODEL.md §10 over all samples.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Invariants {
    pub eq1_max_residual_rad_s: f64,
    pub torque_out_max_residual_nm: f64,
    pub torque_in_max_residual_nm: f64,
    pub min_power_loss_slip_w: f64,
    pub min_power_loss_torque_w: f64,
    pub min_power_brake_w: f64,
    /// How far `ratio_geometric` got outside `[ratio_min, ratio_max]` (0 when it stayed in:
    /// the stops are hard).
    pub ratio_outside_limits_max: f64,
    pub ok: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Diagnostics {
    /// |∫P_eng dt - ΔE_kin - ∫(P_slip + P_tloss + P_road + P_brake) dt| over the sum of the
    /// magnitudes of those terms.
    pub energy_residual_rel: f64,
    pub solver: String,
    pub rtol: f64,
    pub atol: f64,
    #[serde(flatten)]
    pub stats: Stats,
    pub samples: usize,
    pub mode_events: Vec<ModeEvent>,
    pub invariants: Invariants,
    pub wall_time_s: f64,
}

/// The result document of CONTRACT.md.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SimulationResult {
    pub signals: Signals,
    pub summary: Summary,
    pub diagnostics: Diagnostics,
    /// The fully resolved parameter set that ran.
    #[schema(value_type = Object)]
    pub parameters: Parameters,
    /// The scenario that ran, live changes included.
    pub scenario: CustomScenario,
}

/// Run a request to its end.
pub fn simulate(req: &SimulationRequest) -> Result<SimulationResult, SimulationError> {
    simulate_cancellable(req, None)
}

/// Run a request to its end unless `cancel` is raised first (checked every integration
/// step, so the run stops within microseconds; the result does not depend on the flag).
pub fn simulate_cancellable(
    req: &SimulationRequest,
    cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
) -> Result<SimulationResult, SimulationError> {
    let started = Instant::now();
    let scenario = req.resolved_scenario()?;
    let mut sim = req.start()?;
    if let Some(flag) = cancel {
        sim.set_cancel_flag(flag);
    }
    sim.advance_to(f64::INFINITY)?;
    Ok(finish_owned(sim, scenario, started))
}

/// Summary, diagnostics and invariants of a finished (or stopped) run, keeping the run.
pub fn finish(sim: &Simulation, scenario: CustomScenario, started: Instant) -> SimulationResult {
    let (summary, diagnostics) = report(sim, started);
    let parameters = sim.model().params.clone();
    SimulationResult {
        signals: sim.signals().clone(),
        summary,
        diagnostics,
        parameters,
        scenario,
    }
}

/// As [`finish`], consuming the run so its signals move instead of being copied.
pub fn finish_owned(
    sim: Simulation,
    scenario: CustomScenario,
    started: Instant,
) -> SimulationResult {
    let (summary, diagnostics) = report(&sim, started);
    let parameters = sim.model().params.clone();
    SimulationResult {
        signals: sim.into_signals(),
        summary,
        diagnostics,
        parameters,
        scenario,
    }
}

fn report(sim: &Simulation, started: Instant) -> (Summary, Diagnostics) {
    let model = sim.model();
    let tol = &model.params.solver;
    let sig = sim.signals();
    let diagnostics = Diagnostics {
        energy_residual_rel: energy_residual(sim),
        solver: format!(
            "differential-equations {} (adaptive, dense output, event location)",
            tol.method.name()
        ),
        rtol: tol.rtol,
        atol: tol.atol,
        stats: sim.stats().clone(),
        samples: sig.len(),
        mode_events: sim.events().to_vec(),
        invariants: invariants(model, sig),
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    (summarize(sig), diagnostics)
}

fn energy_residual(sim: &Simulation) -> f64 {
    let m = sim.model();
    let (x0, x) = (sim.initial_state(), sim.state());
    let kin = |x: &[f64]| {
        0.5 * m.engine.inertia_kg_m2 * x[W_IN].powi(2)
            + 0.5 * m.inertia_out_kg_m2 * x[W_OUT].powi(2)
    };
    let e = |i: usize| x[i] * J_PER_STATE;
    let terms = [
        e(E_ENG),
        kin(x) - kin(x0),
        e(E_SLIP),
        e(E_TLOSS),
        e(E_ROAD),
        e(E_BRAKE),
    ];
    let residual = terms[0] - terms[1..].iter().sum::<f64>();
    let scale: f64 = terms.iter().map(|v| v.abs()).sum::<f64>() + kin(x0);
    if scale > 0.0 {
        residual.abs() / scale
    } else {
        0.0
    }
}

fn invariants(model: &Model, sig: &Signals) -> Invariants {
    let col = |n: &str| sig.get(n).unwrap_or(&[]);
    let (w_in, w_out, r_w) = (
        col("engine_speed_rad_s"),
        col("output_speed_rad_s"),
        col("ratio_speed"),
    );
    let (t_sec, t_out, t_in, t_pri) = (
        col("torque_secondary_nm"),
        col("torque_out_nm"),
        col("torque_in_nm"),
        col("torque_primary_nm"),
    );
    let g = &model.gear;
    let max_abs =
        |f: &dyn Fn(usize) -> f64| (0..sig.len()).map(f).fold(0.0, |a: f64, b| a.max(b.abs()));
    let min_of = |n: &str| col(n).iter().cloned().fold(f64::INFINITY, f64::min);
    let inv = Invariants {
        eq1_max_residual_rad_s: max_abs(&|i| w_out[i] - g.output_speed(w_in[i], r_w[i])),
        torque_out_max_residual_nm: max_abs(&|i| t_out[i] - g.torque_out(t_sec[i])),
        torque_in_max_residual_nm: max_abs(&|i| {
            t_in[i] - (t_pri[i] - g.ratio_geared_neutral() * t_sec[i])
        }),
        min_power_loss_slip_w: min_of("power_loss_slip_w"),
        min_power_loss_torque_w: min_of("power_loss_torque_w"),
        min_power_brake_w: min_of("power_brake_w"),
        ratio_outside_limits_max: col("ratio_geometric")
            .iter()
            .map(|&r| (r - model.ratio_max).max(model.ratio_min - r))
            .fold(0.0, f64::max),
        ok: false,
    };
    let ok = inv.eq1_max_residual_rad_s < 1e-9 * (1.0 + max_abs(&|i| w_in[i]))
        && inv.torque_out_max_residual_nm < 1e-9 * (1.0 + max_abs(&|i| t_out[i]))
        && inv.torque_in_max_residual_nm < 1e-9 * (1.0 + max_abs(&|i| t_pri[i]))
        && inv.min_power_loss_slip_w >= 0.0
        && inv.min_power_loss_torque_w >= 0.0
        && inv.min_power_brake_w >= 0.0
        && inv.ratio_outside_limits_max <= 1e-9 * model.ratio_max;
    Invariants { ok, ..inv }
}

fn summarize(sig: &Signals) -> Summary {
    let col = |n: &str| sig.get(n).unwrap_or(&[]);
    let (t, w_out, t_out, demand) = (
        col("time_s"),
        col("output_speed_rad_s"),
        col("torque_out_nm"),
        col("torque_out_demand_nm"),
    );
    let (slip, v, a) = (
        col("slip"),
        col("vehicle_speed_m_s"),
        col("vehicle_accel_m_s2"),
    );
    let (p_var, p_eng) = (col("power_secondary_w"), col("power_engine_w"));
    let n = sig.len();
    let dt = if n > 1 { t[1] - t[0] } else { 0.0 };
    let mean = |idx: &[usize], f: &dyn Fn(usize) -> f64| {
        (!idx.is_empty()).then(|| idx.iter().map(|&i| f(i)).sum::<f64>() / idx.len() as f64)
    };

    let first_demand = (0..n).find(|&i| demand[i] != 0.0);
    let stall: Vec<usize> = match first_demand {
        Some(i0) => (i0..n)
            .filter(|&i| w_out[i] == 0.0 && demand[i] != 0.0 && t[i] >= t[i0] + 0.5)
            .collect(),
        None => Vec::new(),
    };
    let time_to_90pct_torque_s = first_demand.and_then(|i0| {
        (i0..n)
            .find(|&i| (t_out[i] * demand[i0].signum()) >= 0.9 * demand[i0].abs())
            .map(|i| t[i] - t[i0])
    });
    let launch = (1..n)
        .find(|&i| w_out[i] != 0.0 && w_out[i - 1] == 0.0)
        .or((w_out.first() != Some(&0.0)).then_some(0));
    let time_to_speed = |kmh: f64| {
        launch.and_then(|i0| {
            (i0..n)
                .find(|&i| v[i].abs() * 3.6 >= kmh)
                .map(|i| t[i] - t[i0])
        })
    };
    let launch_window: Vec<usize> = match launch {
        Some(i0) => (i0..n).filter(|&i| t[i] <= t[i0] + 2.0).collect(),
        None => Vec::new(),
    };
    let fold_max = |xs: &[f64]| xs.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    Summary {
        stall_torque_out_nm: mean(&stall, &|i| t_out[i]),
        stall_slip_abs: mean(&stall, &|i| slip[i].abs()),
        stall_power_variator_w: mean(&stall, &|i| p_var[i].abs()),
        stall_power_engine_w: mean(&stall, &|i| p_eng[i]),
        peak_power_variator_w: fold_max(p_var),
        peak_power_engine_w: p_eng.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        time_to_90pct_torque_s,
        time_0_30_kmh_s: time_to_speed(30.0),
        time_0_50_kmh_s: time_to_speed(50.0),
        launch_accel_mean_m_s2: mean(&launch_window, &|i| a[i].abs()),
        peak_accel_m_s2: fold_max(a),
        max_abs_slip: fold_max(slip),
        time_macro_slip_s: slip.iter().filter(|s| s.abs() > 0.06).count() as f64 * dt,
        min_ratio_geometric: col("ratio_geometric")
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min),
        final_vehicle_speed_m_s: v.last().copied().unwrap_or(0.0),
        energy_engine_j: integrate(t, col("power_engine_w")),
        energy_loss_slip_j: integrate(t, col("power_loss_slip_w")),
        energy_loss_torque_j: integrate(t, col("power_loss_torque_w")),
        energy_road_j: integrate(t, col("power_road_w")),
        energy_brake_j: integrate(t, col("power_brake_w")),
    }
}

/// Trapezoidal integral of sampled data (for the summary; the energy residual uses the
/// integrator's own quadratures).
fn integrate(t: &[f64], y: &[f64]) -> f64 {
    t.windows(2)
        .zip(y.windows(2))
        .map(|(t, y)| 0.5 * (y[0] + y[1]) * (t[1] - t[0]))
        .sum()
}
