//! Fitting the whole default bench dataset (27 operating points × 48 samples, `auto`: all
//! three families per point plus Eq. 9 and the tables), from CSV text to the fit document.
//! Issue 3 target: <= 20 ms. Figures in BENCHMARKS.md.

use criterion::{Criterion, criterion_group, criterion_main};
use gncvt::fit::{ModelChoice, bench, fit_csv};

fn fit_default_dataset(c: &mut Criterion) {
    let csv = bench::dataset_csv(bench::DEFAULT_SEED);
    c.bench_function("fit_default_dataset_auto", |b| {
        b.iter(|| fit_csv(std::hint::black_box(&csv), ModelChoice::Auto).unwrap())
    });
    for (name, m) in [("exp", ModelChoice::Exp), ("magic", ModelChoice::Magic)] {
        c.bench_function(name, |b| {
            b.iter(|| fit_csv(std::hint::black_box(&csv), m).unwrap())
        });
    }
    c.bench_function("fit_default_dataset_tanh", |b| {
        b.iter(|| fit_csv(std::hint::black_box(&csv), ModelChoice::Tanh).unwrap())
    });
}

criterion_group!(benches, fit_default_dataset);
criterion_main!(benches);
