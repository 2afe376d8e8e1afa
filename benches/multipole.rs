//! Multipole mobility speed: one evaluation of the torque-free translational mobility
//! (with the lubrication correction) for bead chains of N = 12, 24, 48, 96 beads at
//! L = 2, 3, 4, 6, and the Cholesky factorisation alone (the production driver, `factor`,
//! and faer's own, `factor_faer`) with its rate in GFLOP/s against the n^3/3 count
//! (criterion reports it as "elem/s" = flop/s).
//!
//! Run: `cargo bench --bench multipole` (filter e.g. `-- mobility/L4`).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};
use fibresweep::hydro::Mobility;
use fibresweep::hydro::multipole::{Multipole, assembly, factor, tables};
use fibresweep::model::shapes::{Placement, Shape, build};
use std::time::Duration;

/// A C-shaped bead chain of `n` beads (bond 1.01 d) bent through 180 degrees in total.
fn chain(n: usize) -> Vec<f64> {
    let shape = Shape::C { alpha: (180.0 / (n - 1) as f64).to_radians(), gamma: 1f64.to_radians() };
    let place = Placement { center: [0.0; 3], azimuth: 0.0, perturbation: 1e-4 };
    build(&shape, n, &place, 7, 0).into_iter().flatten().collect()
}

fn bench(c: &mut Criterion) {
    let sizes = [12usize, 24, 48, 96];
    let orders = [2usize, 3, 4, 6];
    // With the lubrication correction, and without it to isolate its cost.
    for (name, lubrication) in [("mobility", true), ("mobility_nolub", false)] {
        let mut g = c.benchmark_group(name);
        g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
        for &l in &orders {
            for &n in &sizes {
                g.bench_with_input(BenchmarkId::new(format!("L{l}"), n), &n, |b, _| {
                    let x = chain(n);
                    let mut m = Multipole::new(l, lubrication).unwrap();
                    let mut out = Mat::zeros(0, 0);
                    b.iter(|| m.translational(&x, &mut out).unwrap())
                });
            }
        }
        g.finish();
    }

    let par = if rayon::current_num_threads() > 1 { Par::rayon(0) } else { Par::Seq };
    // The production factorisation (look-ahead driver below 2400 unknowns, faer above),
    // and faer's own in-place Cholesky on the same systems, for comparison.
    for (name, faer_only) in [("factor", false), ("factor_faer", true)] {
        let mut g = c.benchmark_group(name);
        g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
        for &l in &orders {
            for &n in &sizes {
                let dim = 3 * l * (l + 2) * n;
                g.throughput(Throughput::Elements((dim as u64).pow(3) / 3));
                g.bench_with_input(BenchmarkId::new(format!("L{l}"), n), &n, |b, _| {
                    let x = chain(n);
                    let t = tables(l).unwrap();
                    let mut a = Mat::zeros(0, 0);
                    let mut pairs = Vec::new();
                    assembly::assemble(&t, &x, &mut a, &mut pairs);
                    let mut work = a.clone();
                    let mut ws = factor::Workspace::new();
                    let mut stack = MemBuffer::new(cholesky_in_place_scratch::<f64>(dim, par, Default::default()));
                    b.iter(|| {
                        work.copy_from(&a);
                        if faer_only {
                            cholesky_in_place(
                                work.as_mut(),
                                Default::default(),
                                par,
                                MemStack::new(&mut stack),
                                Default::default(),
                            )
                            .unwrap();
                        } else {
                            factor::cholesky(work.as_mut(), &mut ws, par).unwrap();
                        }
                    })
                });
            }
        }
        g.finish();
    }

    // One lab-frame pair block (single thread).
    let mut g = c.benchmark_group("pair_block");
    g.sample_size(20).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(1));
    for &l in &orders {
        g.bench_with_input(BenchmarkId::new("L", l), &l, |b, _| {
            let t = tables(l).unwrap();
            let mut ws = assembly::PairWs::default();
            b.iter(|| assembly::lab_block(&t, [0.3, -1.1, 0.7], &mut ws))
        });
    }
    g.finish();

    // The two halves of one pair's lubrication correction (single thread).
    let mut g = c.benchmark_group("lub_pair");
    g.sample_size(20).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(1));
    g.bench_function("exact", |b| b.iter(|| fibresweep::hydro::lubrication::pair_friction([0.3, 0.95, 0.1]).unwrap()));
    for &l in &orders {
        g.bench_with_input(BenchmarkId::new("truncated_L", l), &l, |b, _| {
            let t = tables(l).unwrap();
            b.iter(|| fibresweep::hydro::multipole::pair::pair_friction_lab(&t, [0.3, 0.95, 0.1]).unwrap())
        });
    }
    g.finish();

    let mut g = c.benchmark_group("assembly");
    g.sample_size(10).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(2));
    for &l in &orders {
        for &n in &sizes {
            g.bench_with_input(BenchmarkId::new(format!("L{l}"), n), &n, |b, _| {
                let x = chain(n);
                let t = tables(l).unwrap();
                let mut a = Mat::zeros(0, 0);
                let mut pairs = Vec::new();
                b.iter(|| assembly::assemble(&t, &x, &mut a, &mut pairs))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
