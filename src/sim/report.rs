//! A finished run summarised and checked against the invariants of MODEL.md §10: the
//! result document of CONTRACT.md.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;

use super::dynamics::{
    DIST, E_BRAKE, E_CLUTCH, E_CONV, E_ENG, E_ROAD, E_SLIP, E_TLOSS, ERR2, J_PER_STATE, M_FUEL,
    W_IN, W_OUT, W_TURB,
};
use super::events::ModeEventKind;
use super::integrate::{ModeEvent, Simulation, Stats};
use super::request::SimulationRequest;
use super::signals::{Signal, Signals};
use crate::driveline::{HighMode, LowMode, OverlapMode, PowerPath, ShaftTorques};
use crate::error::SimulationError;
use crate::model::Model;
use crate::params::DrivelineKind;
use crate::params::Parameters;
use crate::scenario::CustomScenario;

/// Figures of a run (CONTRACT.md `summary`); `None` where the run never got there.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Summary {
    /// Mean output torque over the steady stall: the last 0.5 s of the braked standstill
    /// under demand that precedes the launch (from 0.5 s after the first demand on, if it
    /// is shorter).
    pub stall_torque_out_nm: Option<f64>,
    /// Mean |slip| in that window.
    pub stall_slip_abs: Option<f64>,
    /// Mean |variator power| (secondary) and engine power in that window.
    pub stall_power_variator_w: Option<f64>,
    pub stall_power_engine_w: Option<f64>,
    pub peak_power_variator_w: f64,
    pub peak_power_engine_w: f64,
    /// Time from the first demand step to 90 % of that demand at the output. `null` on a
    /// speed trace, where the demand is the driver's command and no step: the TC-CVT's
    /// creep at a stop already exceeds a cycle's first demand, which read as 0 s.
    pub time_to_90pct_torque_s: Option<f64>,
    /// From leaving standstill; `null` on a speed trace, whose launches follow the trace
    /// (UDDS "reached 50 km/h" 90 s after its first launch).
    pub time_0_30_kmh_s: Option<f64>,
    pub time_0_50_kmh_s: Option<f64>,
    /// Mean acceleration over the first 2 s after leaving standstill (speed gained / time);
    /// `null` on a speed trace.
    pub launch_accel_mean_m_s2: Option<f64>,
    /// Largest acceleration speeding up, and deceleration slowing down, in the direction
    /// the vehicle moves.
    pub peak_accel_m_s2: f64,
    pub peak_decel_m_s2: f64,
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
    /// From leaving standstill to 100 km/h; `null` on a speed trace.
    pub time_0_100_kmh_s: Option<f64>,
    /// Shifts begun Low → High and High → Low.
    pub shifts_up: usize,
    pub shifts_down: usize,
    /// Heat of the slipping mode clutches.
    pub energy_loss_clutch_j: f64,
    /// Fuel burnt, and per distance when the run drives at least 100 m.
    pub fuel_g: f64,
    pub fuel_l_per_100km: Option<f64>,
    /// Distance driven (signed: reverse counts negative).
    pub distance_m: f64,
    /// With a speed trace: its distance over the run, the speed error's RMS and maximum,
    /// and the time more than 2 km/h off it.
    pub trace_distance_m: Option<f64>,
    pub trace_speed_error_rms_m_s: Option<f64>,
    pub trace_speed_error_max_m_s: Option<f64>,
    pub trace_time_off_s: Option<f64>,
    /// TC-CVT converter heat.
    pub energy_loss_converter_j: f64,
    /// Mean engine speed and launch-device heat power (variator slip and torque loss,
    /// clutches, converter) over the stall window.
    pub stall_engine_speed_rad_s: Option<f64>,
    pub stall_heat_power_w: Option<f64>,
    /// Heat of the launch device from the first launch to the end of the launch phase:
    /// GN-CVT the first upshift, TC-CVT the lock-up locking, before either (scripted runs)
    /// the end of the demand in the launch's direction, or the run's end.
    pub launch_heat_j: Option<f64>,
    /// Heat of the driveline (variator slip and torque loss, clutches, converter) from the
    /// first launch to 50 km/h: the launch heat over one window for both drivelines
    /// (`launch_heat_j` ends at each one's own shift, the GN-CVT's upshift near 70 km/h on
    /// `stall_compare` and the TC-CVT's lock-up near 21 km/h). `null` for a run that does
    /// not launch or reach 50 km/h, and on a speed trace.
    pub launch_heat_0_50_kmh_j: Option<f64>,
    /// TC-CVT: engagements of the lock-up that locked (a clutch that sticks again while its
    /// capacity decays after a release is not a new lock-up).
    pub lockups: usize,
    /// Largest force on either pulley (clamping plus shift force).
    pub force_pulley_max_n: f64,
    /// Time mean over the run of the clamping force the controller commands (slip control:
    /// the feedforward for the demand; TC-CVT: the safety factor's).
    pub force_clamp_ref_mean_n: Option<f64>,
    /// Time mean over the run of the secondary pulley's force: the clamping force plus,
    /// while the variator shifts towards its low ratio, the shift force. The torque loss
    /// depends on it (MODEL.md §4).
    pub force_secondary_mean_n: Option<f64>,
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
    pub min_power_loss_clutch_w: f64,
    pub min_fuel_rate_g_s: f64,
    /// TC-CVT: largest `|T_t - TR(SR) T_p|` (0 for the GN-CVT).
    pub converter_torque_max_residual_nm: f64,
    pub min_power_loss_converter_w: f64,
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
    /// The output grid's spacing that ran (the request's, or its kind of run's default).
    pub sample_interval_s: f64,
    pub mode_events: Vec<ModeEvent>,
    pub invariants: Invariants,
    pub wall_time_s: f64,
    /// The request's parameters, set away from their defaults, that this run's driveline
    /// does not read (`parameters.controller.slip_gain_n` on the TC-CVT, which has no slip
    /// control; `parameters.torque_converter.*` on the GN-CVT): the run is the same without
    /// them. Empty when everything sent was used.
    pub parameters_without_effect: Vec<String>,
    /// The variator tables' axes the run went beyond, where a table holds its edge values
    /// (a fitted traction table from bench data at `r_G` 0.4–2.3 read at the Low stop's
    /// 0.38): the table's range and the run's, on the output samples. Empty when every
    /// lookup fell inside its table.
    pub tables_beyond_their_axes: Vec<TableExcursion>,
}

/// One table axis a run read beyond (see [`Diagnostics::tables_beyond_their_axes`]).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct TableExcursion {
    /// The axis, as the request's path: `parameters.variator.traction.ratio_geometric`.
    pub axis: String,
    /// The axis's first and last points.
    pub table_range: [f64; 2],
    /// The smallest and largest values the run's samples read it at.
    pub run_range: [f64; 2],
}

/// The result document of CONTRACT.md.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SimulationResult {
    pub signals: Signals,
    pub summary: Summary,
    pub diagnostics: Diagnostics,
    /// The fully resolved parameter set that ran.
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
    cancel: Option<Arc<AtomicBool>>,
) -> Result<SimulationResult, SimulationError> {
    let started = Instant::now();
    let mut sim = req.start()?;
    let scenario = ran_scenario(req, &sim)?;
    if let Some(flag) = cancel {
        sim.set_cancel_flag(flag);
    }
    sim.advance_to(f64::INFINITY)?;
    let (summary, diagnostics) = report(&sim, started);
    let parameters = ran_parameters(req, &sim);
    Ok(SimulationResult {
        signals: sim.into_signals(),
        summary,
        diagnostics,
        parameters,
        scenario,
    })
}

/// The scenario `req` runs as `sim`, with the end that runs (a speed trace's own when the
/// request left it out, where the request's reads 0). A REST result and a live run's `done`
/// carry it (the live one with its changes added as steps).
pub fn ran_scenario(
    req: &SimulationRequest,
    sim: &Simulation,
) -> Result<CustomScenario, crate::error::ValidationError> {
    let mut scenario = req.resolved_scenario()?;
    scenario.t_end_s = sim.t_end_s();
    Ok(scenario)
}

/// The parameter set that ran `req` as `sim`: the request's, every section it left out at
/// its default, with the tolerances the run kind gave unset ones. A REST result and a live
/// run's `done` carry it.
pub fn ran_parameters(req: &SimulationRequest, sim: &Simulation) -> Parameters {
    Parameters {
        solver: sim.model().solver.as_params(),
        ..req.parameters.clone()
    }
}

/// Summary and diagnostics of a finished (or stopped) run.
pub fn report(sim: &Simulation, started: Instant) -> (Summary, Diagnostics) {
    let model = sim.model();
    let tol = &model.solver;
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
        sample_interval_s: sim.sample_interval_s(),
        mode_events: sim.events().to_vec(),
        invariants: invariants(model, sig),
        wall_time_s: started.elapsed().as_secs_f64(),
        parameters_without_effect: sim.parameters_without_effect().to_vec(),
        tables_beyond_their_axes: tables_beyond_their_axes(model, sig),
    };
    (summarize(sim), diagnostics)
}

fn energy_residual(sim: &Simulation) -> f64 {
    let m = sim.model();
    let (x0, x) = (sim.initial_state(), sim.state());
    let kin = |x: &[f64]| {
        0.5 * m.engine.inertia_kg_m2 * x[W_IN].powi(2)
            + 0.5 * m.inertia_out_kg_m2 * x[W_OUT].powi(2)
            + 0.5 * m.converter.turbine_inertia_kg_m2 * x[W_TURB].powi(2)
    };
    let e = |i: usize| x[i] * J_PER_STATE;
    let terms = [
        e(E_ENG),
        kin(x) - kin(x0),
        e(E_SLIP),
        e(E_TLOSS),
        e(E_ROAD),
        e(E_BRAKE),
        e(E_CLUTCH),
        e(E_CONV),
    ];
    let residual = terms[0] - terms[1..].iter().sum::<f64>();
    let scale: f64 = terms.iter().map(|v| v.abs()).sum::<f64>() + kin(x0);
    if scale > 0.0 {
        residual.abs() / scale
    } else {
        0.0
    }
}

fn max_abs_of(n: usize, f: impl Fn(usize) -> f64) -> f64 {
    (0..n).map(f).fold(0.0, |a: f64, b| a.max(b.abs()))
}

fn min_of(xs: &[f64]) -> f64 {
    xs.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// The variator tables' axes the samples went beyond (see
/// [`Diagnostics::tables_beyond_their_axes`]). The slip is read as its magnitude.
fn tables_beyond_their_axes(model: &Model, sig: &Signals) -> Vec<TableExcursion> {
    let range = |xs: &[f64], f: fn(f64) -> f64| {
        xs.iter()
            .map(|&x| f(x))
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], x| {
                [lo.min(x), hi.max(x)]
            })
    };
    let (traction, loss) = (model.variator.traction.table(), model.variator.loss.table());
    let ratio = range(sig.column(Signal::RatioGeometric), |x| x);
    let slip = range(sig.column(Signal::Slip), f64::abs);
    let force = range(sig.column(Signal::ForceSecondary), |x| x);
    [
        ("traction.ratio_geometric", traction.x(), ratio),
        ("traction.slip", traction.y(), slip),
        ("torque_loss.ratio_geometric", loss.x(), ratio),
        ("torque_loss.force_sec_n", loss.y(), force),
    ]
    .into_iter()
    .filter_map(|(axis, grid, run)| {
        let table_range = [grid[0], grid[grid.len() - 1]];
        // A rounding error past an edge (the ratio resting on its stop) is on it.
        let tol = 1e-9 * (table_range[1] - table_range[0]).abs().max(1.0);
        (run[0] < table_range[0] - tol || run[1] > table_range[1] + tol).then(|| TableExcursion {
            axis: format!("parameters.variator.{axis}"),
            table_range,
            run_range: run,
        })
    })
    .collect()
}

fn invariants(model: &Model, sig: &Signals) -> Invariants {
    let col = |s: Signal| sig.column(s);
    let (w_in, w_out, r_w) = (
        col(Signal::EngineSpeed),
        col(Signal::OutputSpeed),
        col(Signal::RatioSpeed),
    );
    let (t_sec, t_out, t_in, t_pri) = (
        col(Signal::TorqueSecondary),
        col(Signal::TorqueOut),
        col(Signal::TorqueIn),
        col(Signal::TorquePrimary),
    );
    let (mode, c1, c2) = (
        col(Signal::Mode),
        col(Signal::TorqueClutchC1),
        col(Signal::TorqueClutchC2),
    );
    // The expected output speed and shaft torques of sample `i` from the path of the mode
    // it is in (MODEL.md §10): Low Eq. 1 and `T_out = -rho T_sec` (+ a slipping C2's
    // share), High `w_out = r_w w_in`, overlap `w_out = r_F w_in`, and in every mode
    // `T_out = T_sec + T_C1`, `T_in = T_pri + r_F T_C1`.
    let gear = model.gear;
    let tc = model.driveline == DrivelineKind::TcCvt;
    let (w_t, t_p, t_t, t_lu) = (
        col(Signal::TurbineSpeed),
        col(Signal::TorquePump),
        col(Signal::TorqueTurbine),
        col(Signal::TorqueLockup),
    );
    // TC-CVT (MODEL.md §10): `w_out = r_w w_turbine`, `T_out = T_sec`, the engine shaft
    // gives the pump and the lock-up what they take.
    let expected_tc = |i: usize| -> (f64, ShaftTorques) {
        (
            r_w[i] * w_t[i],
            ShaftTorques {
                in_nm: t_p[i] + t_lu[i],
                out_nm: t_sec[i],
                chain_nm: 0.0,
                c1_nm: 0.0,
                c2_nm: 0.0,
            },
        )
    };
    let expected_gn = |i: usize| -> (f64, ShaftTorques) {
        let (w, t) = (w_in[i], (t_pri[i], t_sec[i]));
        match mode[i] as u8 {
            0 => {
                let p = LowMode { gear, c2_nm: c2[i] };
                (p.output_speed_rad_s(w, r_w[i]), p.torques(t.0, t.1))
            }
            1 => {
                let p = OverlapMode { gear, c1_nm: c1[i] };
                (p.output_speed_rad_s(w, r_w[i]), p.torques(t.0, t.1))
            }
            _ => {
                let p = HighMode { gear, c1_nm: c1[i] };
                (p.output_speed_rad_s(w, r_w[i]), p.torques(t.0, t.1))
            }
        }
    };
    let expected = |i: usize| if tc { expected_tc(i) } else { expected_gn(i) };
    let var = &model.variator;
    let n = sig.len();
    let inv = Invariants {
        eq1_max_residual_rad_s: max_abs_of(n, |i| w_out[i] - expected(i).0),
        torque_out_max_residual_nm: max_abs_of(n, |i| t_out[i] - expected(i).1.out_nm),
        torque_in_max_residual_nm: max_abs_of(n, |i| t_in[i] - expected(i).1.in_nm),
        min_power_loss_clutch_w: min_of(col(Signal::PowerLossClutch)),
        min_fuel_rate_g_s: min_of(col(Signal::FuelRate)),
        converter_torque_max_residual_nm: if tc {
            max_abs_of(n, |i| {
                t_t[i] - model.converter.torques(w_in[i], w_t[i]).torque_ratio * t_p[i]
            })
        } else {
            0.0
        },
        min_power_loss_converter_w: min_of(col(Signal::PowerLossConverter)),
        min_power_loss_slip_w: min_of(col(Signal::PowerLossSlip)),
        min_power_loss_torque_w: min_of(col(Signal::PowerLossTorque)),
        min_power_brake_w: min_of(col(Signal::PowerBrake)),
        ratio_outside_limits_max: col(Signal::RatioGeometric)
            .iter()
            .map(|&r| (r - var.ratio_max).max(var.ratio_min - r))
            .fold(0.0, f64::max),
        ok: false,
    };
    let inv_scale_w = max_abs_of(n, |i| col(Signal::PowerEngine)[i]);
    let ok = inv.eq1_max_residual_rad_s < 1e-9 * (1.0 + max_abs_of(n, |i| w_in[i]))
        && inv.torque_out_max_residual_nm < 1e-9 * (1.0 + max_abs_of(n, |i| t_out[i]))
        && inv.torque_in_max_residual_nm < 1e-9 * (1.0 + max_abs_of(n, |i| t_pri[i]))
        && inv.min_power_loss_slip_w >= 0.0
        && inv.min_power_loss_torque_w >= 0.0
        && inv.min_power_brake_w >= 0.0
        && inv.min_power_loss_clutch_w >= 0.0
        && inv.min_fuel_rate_g_s >= 0.0
        && inv.converter_torque_max_residual_nm < 1e-9 * (1.0 + max_abs_of(n, |i| t_t[i]))
        && inv.min_power_loss_converter_w >= -1e-9 * (1.0 + inv_scale_w)
        && inv.ratio_outside_limits_max <= 1e-9 * var.ratio_max;
    Invariants { ok, ..inv }
}

/// The lock-up engagements among `events` that locked (each counted once).
fn lockups(events: &[ModeEvent]) -> usize {
    let mut engaged = false;
    let mut n = 0;
    for e in events {
        match e.event {
            ModeEventKind::LockupEngaging => engaged = true,
            ModeEventKind::LockupReleased => engaged = false,
            ModeEventKind::LockupLocked if engaged => {
                n += 1;
                engaged = false;
            }
            _ => {}
        }
    }
    n
}

/// The summary from the integrator's own figures: quadrature states for the energies,
/// fuel and distance, and the step-level observations of
/// [`Observed`](super::observe::Observed) for the times, peaks and stall means, so it does
/// not depend on the output grid.
pub fn summarize(sim: &Simulation) -> Summary {
    let x = sim.state();
    let o = sim.observed();
    let count = |k: ModeEventKind| sim.events().iter().filter(|e| e.event == k).count();
    let e = |i: usize| x[i] * J_PER_STATE;
    let distance_m = x[DIST];
    let fuel_g = x[M_FUEL];
    let density = sim.model().fuel.density_kg_l;
    // The last sample is the run's end (the grid's last point is integrated exactly to it).
    let v_end = sim
        .signals()
        .column(Signal::VehicleSpeed)
        .last()
        .copied()
        .unwrap_or(0.0);
    let st = o.stall.steady();
    let trace = sim.trace();
    let t_end_s = sim.time_s().max(1e-9);
    // Step-response and launch figures, for scripted runs only.
    let scripted = |x: Option<f64>| x.filter(|_| trace.is_none());
    Summary {
        stall_torque_out_nm: st.mean(st.torque_out_nm_s),
        stall_slip_abs: st.mean(st.slip_abs_s),
        stall_power_variator_w: st.mean(st.power_variator_j),
        stall_power_engine_w: st.mean(st.power_engine_j),
        peak_power_variator_w: o.peak_power_variator_w,
        peak_power_engine_w: o.peak_power_engine_w,
        time_to_90pct_torque_s: scripted(o.time_to_90pct_torque_s),
        time_0_30_kmh_s: scripted(o.time_to_speed_s[0]),
        time_0_50_kmh_s: scripted(o.time_to_speed_s[1]),
        launch_accel_mean_m_s2: scripted(o.launch_accel_mean_m_s2(sim.time_s(), v_end)),
        peak_accel_m_s2: o.peak_accel_m_s2,
        peak_decel_m_s2: o.peak_decel_m_s2,
        max_abs_slip: o.max_abs_slip,
        time_macro_slip_s: o.time_macro_slip_s,
        min_ratio_geometric: o.min_ratio_geometric,
        final_vehicle_speed_m_s: v_end,
        energy_engine_j: e(E_ENG),
        energy_loss_slip_j: e(E_SLIP),
        energy_loss_torque_j: e(E_TLOSS),
        energy_road_j: e(E_ROAD),
        energy_brake_j: e(E_BRAKE),
        time_0_100_kmh_s: scripted(o.time_to_speed_s[2]),
        shifts_up: count(ModeEventKind::UpshiftStarted),
        shifts_down: count(ModeEventKind::DownshiftStarted),
        energy_loss_clutch_j: e(E_CLUTCH),
        fuel_g,
        // g / (kg/L · 1000 g/kg) per (m / 100 km).
        fuel_l_per_100km: (distance_m.abs() >= 100.0)
            .then(|| fuel_g / (density * 1e3) / (distance_m.abs() / 1e5)),
        distance_m,
        trace_distance_m: trace.map(|t| t.distance_to_m(t_end_s)),
        trace_speed_error_rms_m_s: trace.map(|_| (x[ERR2] / t_end_s).sqrt()),
        trace_speed_error_max_m_s: trace.map(|_| o.trace_error_max_m_s),
        trace_time_off_s: trace.map(|_| o.trace_time_off_s),
        energy_loss_converter_j: e(E_CONV),
        stall_engine_speed_rad_s: st.mean(st.engine_speed_rad_s_s),
        stall_heat_power_w: st.mean(st.heat_j),
        launch_heat_j: o.launch_s.map(|_| o.launch_heat_j),
        launch_heat_0_50_kmh_j: scripted(
            o.time_to_speed_s[super::observe::TO_50_KMH].map(|_| o.launch_heat_to_50_kmh_j),
        ),
        lockups: lockups(sim.events()),
        force_pulley_max_n: o.force_pulley_max_n,
        force_clamp_ref_mean_n: o.forces.mean(o.forces.clamp_ref_n_s),
        force_secondary_mean_n: o.forces.mean(o.forces.secondary_n_s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lockup_counts_once_per_engagement_that_locks() {
        use ModeEventKind::*;
        let ev = |t: f64, event| ModeEvent { time_s: t, event };
        let events = [
            ev(1.0, LockupEngaging),
            ev(1.1, LockupLocked),
            ev(1.6, LockupRampDone),
            ev(9.0, LockupReleased),
            ev(9.3, LockupSlipping),
            // Sticks again while its capacity decays: not a lock-up.
            ev(9.4, LockupLocked),
            ev(9.5, LockupSlipping),
            // An engagement released before it locked.
            ev(20.0, LockupEngaging),
            ev(20.2, LockupReleased),
            ev(30.0, LockupEngaging),
            ev(30.1, LockupLocked),
            ev(30.2, LockupSlipping),
            ev(30.3, LockupLocked),
        ];
        assert_eq!(lockups(&events), 2);
        assert_eq!(lockups(&[]), 0);
    }
}
