//! Stiffness probe: the right-hand side's Jacobian (finite differences) and its eigenvalues
//! along a run, once per second. `cargo run --release --example stiffness -- REQUEST.json`
use gncvt::sim::SimulationRequest;
use gncvt::sim::dynamics::N_STATES;
use nalgebra::DMatrix;

fn main() {
    let path = std::env::args().nth(1).expect("request file");
    let every: f64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let req = SimulationRequest::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut sim = req.start().unwrap();
    let mut t = 0.0;
    while t < sim.t_end_s() {
        t += every;
        if sim.advance_to(t.min(sim.t_end_s())).is_err() {
            break;
        }
        let (x, mode, ts) = (*sim.state(), sim.mode(), sim.time_s());
        let sp = sim.setpoints_at(ts);
        let m = sim.model();
        let f0 = m.point(ts, &x, &sp, mode, 0.0).derivative;
        let mut j = DMatrix::<f64>::zeros(N_STATES, N_STATES);
        for c in 0..N_STATES {
            let h = 1e-7 * x[c].abs().max(1e-3);
            let mut xp = x;
            xp[c] += h;
            let f1 = m.point(ts, &xp, &sp, mode, 0.0).derivative;
            for r in 0..N_STATES {
                j[(r, c)] = (f1[r] - f0[r]) / h;
            }
        }
        let mut ev: Vec<_> = j.complex_eigenvalues().iter().cloned().collect();
        ev.sort_by(|a, b| b.norm().partial_cmp(&a.norm()).unwrap());
        let mut diag: Vec<(usize, f64)> = (0..N_STATES).map(|i| (i, j[(i, i)])).collect();
        diag.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
        println!(
            "t {ts:7.2} {:?} ev {} diag {}",
            mode.drive(),
            ev.iter()
                .take(3)
                .map(|e| format!("{:.0}{:+.0}i", e.re, e.im))
                .collect::<Vec<_>>()
                .join(" "),
            diag.iter()
                .take(3)
                .map(|(i, d)| format!("x{i}:{d:.0}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
}
