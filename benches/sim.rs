//! Simulator speed on the reference scenarios (the same named runs the tests check), and the
//! integration methods compared on accuracy against a tight-tolerance reference.

use criterion::{Criterion, criterion_group, criterion_main};
use gncvt::params::{DrivelineKind, Method};
use gncvt::sim::solver::{RunKind, SolverConfig};
use gncvt::sim::{SimulationRequest, simulate};
use serde_json::json;

fn request(name: &str, method: Method, rtol: f64) -> SimulationRequest {
    let mut req = SimulationRequest::named(name);
    req.parameters.solver.method = method;
    req.parameters.solver.rtol = Some(rtol);
    req.parameters.solver.atol = Some(rtol * 1e-2);
    req
}

fn reference_runs(c: &mut Criterion) {
    for name in [
        "paper_fig8",
        "reverse_launch",
        "full_launch",
        "full_launch_auto",
    ] {
        let req = SimulationRequest::named(name);
        c.bench_function(&format!("simulate/{name}"), |b| {
            b.iter(|| simulate(&req).unwrap())
        });
    }
}

/// What the service adds to a run: the fig-8 result as JSON and as CSV (the answer bodies).
fn serialize(c: &mut Criterion) {
    let r = simulate(&SimulationRequest::named("paper_fig8")).unwrap();
    let mut buf = Vec::with_capacity(1 << 20);
    c.bench_function("serialize/paper_fig8/json", |b| {
        b.iter(|| {
            buf.clear();
            serde_json::to_writer(&mut buf, &r).unwrap();
            buf.len()
        })
    });
    c.bench_function("serialize/paper_fig8/csv", |b| {
        b.iter(|| {
            buf.clear();
            r.signals.write_csv(&mut buf).unwrap();
            buf.len()
        })
    });
}

/// What the service adds before a run: the JSON-Schema check of a request body (every
/// request passes it), on a short request, one carrying the whole parameter tree, the largest
/// custom scenario and the default bench dataset as a JSON fit request.
fn request_check(c: &mut Criterion) {
    use gncvt::api::schema_check::check;
    let defaults = gncvt::defaults_document();
    let steps: Vec<_> = (0..gncvt::scenario::CustomScenario::MAX_STEPS)
        .map(|i| json!({"t_s": i as f64 * 0.01, "torque_out_demand_nm": 100.0, "brake": false}))
        .collect();
    let csv = gncvt::fit::bench::dataset_csv(gncvt::fit::bench::DEFAULT_SEED);
    let rows: Vec<_> = csv::Reader::from_reader(csv.as_bytes())
        .deserialize::<gncvt::fit::BenchRow>()
        .map(|r| r.unwrap())
        .collect();
    let cases = [
        (
            "SimulationRequest",
            "fig8",
            json!({"scenario": "paper_fig8", "sample_interval_s": 0.01}),
        ),
        (
            "SimulationRequest",
            "full_parameters",
            json!({"scenario": "paper_fig8", "parameters": defaults["parameters"]}),
        ),
        (
            "SimulationRequest",
            "10000_steps",
            json!({"scenario": {"t_end_s": 100.0, "steps": steps}}),
        ),
        (
            "FitRequest",
            "bench_1296_rows",
            json!({"measurements": rows, "model": "auto"}),
        ),
    ];
    for (schema, name, body) in cases {
        check(schema, &body, "").unwrap();
        c.bench_function(&format!("request_check/{name}"), |b| {
            b.iter(|| check(schema, &body, ""))
        });
    }
}

/// Accuracy vs time of the methods offered, on the fig-8 run: the error is the largest
/// deviation of engine and output speed from an rtol = 1e-11 DOP853 reference over the
/// 10 ms grid, printed once per configuration next to criterion's timing.
fn methods(c: &mut Criterion) {
    let reference = simulate(&request("paper_fig8", Method::Dop853, 1e-11)).unwrap();
    let mut group = c.benchmark_group("methods/paper_fig8");
    let configs = [Method::Rkf45, Method::Dopri5, Method::Dop853]
        .into_iter()
        .flat_map(|m| [1e-4, 1e-6, 1e-8].map(|rtol| (m, rtol)))
        .chain([(Method::CashKarp, 1e-6), (Method::Radau5, 1e-6)]);
    for (method, rtol) in configs {
        {
            let req = request("paper_fig8", method, rtol);
            let r = simulate(&req).unwrap();
            let err = ["engine_speed_rad_s", "output_speed_rad_s"]
                .iter()
                .map(|n| {
                    let (a, b) = (r.signals.get(n).unwrap(), reference.signals.get(n).unwrap());
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            eprintln!(
                "methods {} rtol={rtol:e}: max speed error {err:.3e} rad/s, {} steps, {} rhs, energy residual {:.2e}",
                method.name(),
                r.diagnostics.stats.steps,
                r.diagnostics.stats.rhs_evaluations,
                r.diagnostics.energy_residual_rel
            );
            group.bench_function(format!("{}/rtol={rtol:e}", method.name()), |b| {
                b.iter(|| simulate(&req).unwrap())
            });
        }
    }
    group.finish();
}

/// The drive cycles on both drivelines (issue 10: WLTC class 3b, 1800 s, on a 0.1 s grid)
/// at their default (speed-trace) tolerance; WLTC also at a scripted run's tolerance (the
/// default for traces until 2026-12-20) and with the micro-slip relaxation off (the paper's
/// rigid belt), for the comparisons in BENCHMARKS.md.
fn cycles(c: &mut Criterion) {
    #[derive(Clone, Copy, PartialEq)]
    enum Variant {
        Default,
        ScriptedTolerance,
        RigidBelt,
    }
    let mut group = c.benchmark_group("cycles");
    group.sample_size(10);
    let (wltc, udds) = ("cycle_wltc_class3b", "cycle_udds");
    let (gn, tc) = (DrivelineKind::GnCvt, DrivelineKind::TcCvt);
    for (name, kind, v) in [
        (wltc, gn, Variant::Default),
        (wltc, tc, Variant::Default),
        (udds, gn, Variant::Default),
        (udds, tc, Variant::Default),
        (wltc, gn, Variant::ScriptedTolerance),
        (wltc, tc, Variant::ScriptedTolerance),
        (wltc, gn, Variant::RigidBelt),
        (wltc, tc, Variant::RigidBelt),
    ] {
        let mut req = SimulationRequest::named(name);
        req.sample_interval_s = Some(0.1);
        req.parameters.driveline.kind = kind;
        let variant = match v {
            Variant::Default => kind.name().to_string(),
            Variant::ScriptedTolerance => {
                let (rtol, atol) = SolverConfig::defaults(RunKind::Scripted);
                req.parameters.solver.rtol = Some(rtol);
                req.parameters.solver.atol = Some(atol);
                format!("{}/rtol_{rtol:e}", kind.name())
            }
            Variant::RigidBelt => {
                req.parameters.variator.slip_relaxation_time_s = 0.0;
                format!("{}/rigid_belt", kind.name())
            }
        };
        let r = simulate(&req).unwrap();
        eprintln!(
            "cycles {name} {variant}: fuel {:.4} L/100km, speed-error RMS {:.4} km/h, macro slip {:.2} s; {} steps ({} rejected), {} rhs, {} restarts",
            r.summary.fuel_l_per_100km.unwrap_or(f64::NAN),
            3.6 * r.summary.trace_speed_error_rms_m_s.unwrap_or(f64::NAN),
            r.summary.time_macro_slip_s,
            r.diagnostics.stats.steps,
            r.diagnostics.stats.rejected_steps,
            r.diagnostics.stats.rhs_evaluations,
            r.diagnostics.stats.restarts,
        );
        group.bench_function(format!("{name}/{variant}"), |b| {
            b.iter(|| simulate(&req).unwrap())
        });
    }
    group.finish();
}

/// The stiffness choice for the TC-CVT (BENCHMARKS.md): each method on UDDS (1369 s),
/// with its step counts and how far its summary figures are from a tight-tolerance run.
fn tc_stiffness(c: &mut Criterion) {
    let mut base = SimulationRequest::named("cycle_udds");
    base.sample_interval_s = Some(0.1);
    base.parameters.driveline.kind = DrivelineKind::TcCvt;
    let mut tight = base.clone();
    tight.parameters.solver.rtol = Some(1e-9);
    tight.parameters.solver.atol = Some(1e-11);
    let reference = simulate(&tight).unwrap().summary;
    let mut group = c.benchmark_group("tc_stiffness/udds");
    group.sample_size(10);
    for method in [Method::Rkf45, Method::Dopri5, Method::Radau5] {
        let mut req = base.clone();
        req.parameters.solver.method = method;
        // radau5 stops at the first lock-up engagement (BENCHMARKS.md): reported, not timed.
        let r = match simulate(&req) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("tc_stiffness {}: the run fails: {e}", method.name());
                continue;
            }
        };
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        eprintln!(
            "tc_stiffness {}: {} steps ({} rejected), {} rhs; fuel {:.4} % and speed-error RMS {:.4} % off the rtol=1e-9 run",
            method.name(),
            r.diagnostics.stats.steps,
            r.diagnostics.stats.rejected_steps,
            r.diagnostics.stats.rhs_evaluations,
            100.0 * rel(r.summary.fuel_g, reference.fuel_g),
            100.0
                * rel(
                    r.summary.trace_speed_error_rms_m_s.unwrap(),
                    reference.trace_speed_error_rms_m_s.unwrap()
                ),
        );
        group.bench_function(method.name(), |b| b.iter(|| simulate(&req).unwrap()));
    }
    group.finish();
}

criterion_group!(
    benches,
    reference_runs,
    serialize,
    request_check,
    methods,
    cycles,
    tc_stiffness
);
criterion_main!(benches);
