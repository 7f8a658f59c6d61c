//! Runs one named scenario on one driveline N times, for a profiler (`perf record`):
//! `cargo build --profile bench --example profile_cycle` and then
//! `perf record -g target/release/examples/profile_cycle cycle_wltc_class3b gn_cvt 20`.

use gncvt::params::DrivelineKind;
use gncvt::sim::{SimulationRequest, simulate};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "cycle_wltc_class3b".into());
    let kind = match args.next().as_deref() {
        Some("tc_cvt") => DrivelineKind::TcCvt,
        _ => DrivelineKind::GnCvt,
    };
    let runs: usize = args.next().and_then(|n| n.parse().ok()).unwrap_or(10);
    let mut req = SimulationRequest::named(&name);
    req.sample_interval_s = Some(0.1);
    req.parameters.driveline.kind = kind;
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let t0 = std::time::Instant::now();
        let r = simulate(&req).expect("the run fails");
        best = best.min(t0.elapsed().as_secs_f64());
        std::hint::black_box(r);
    }
    let r = simulate(&req).expect("the run fails");
    println!(
        "{name} {}: best of {runs} {:.1} ms; {} steps ({} rejected), {} rhs; fuel {:.5} L/100km",
        kind.name(),
        best * 1e3,
        r.diagnostics.stats.steps,
        r.diagnostics.stats.rejected_steps,
        r.diagnostics.stats.rhs_evaluations,
        r.summary.fuel_l_per_100km.unwrap_or(f64::NAN),
    );
}
