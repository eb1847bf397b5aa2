//! criterion benchmarks of the QP solver: the stage kernels of the Riccati recursion at the
//! decomposed OCP's sizes (nx = 12, nu = 3, nv = 15), hand-written (`nmpc_qp::linalg`) against
//! nalgebra's in-place routines, which chose the kernels (`docs/qp.md`); and whole solves, ours
//! against Clarabel on identical QPs: the decomposed QP, against the horizon N (5..100) and
//! against the state size nx (3..25). The distributions (p99, statuses, warm starts) and the
//! curves of `docs/benchmarks.md` come from `benches/benches/qp.rs`.
//!
//! `cargo bench -p nmpc-benches --bench qp_kernels`

#[path = "../../crates/qp/tests/common/mod.rs"]
mod common;

use clarabel::solver::IPSolver;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use nmpc_qp::linalg::{cholesky_partial, gemm_nn_block, gemm_nn_lower_add};
use nmpc_qp::{Settings, Solution, Workspace, solve};
use std::hint::black_box;

fn spd(n: usize) -> DMatrix<f64> {
    let g = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 13) % 11) as f64 - 5.0);
    &g * g.transpose() + DMatrix::identity(n, n) * (n as f64)
}

fn kernels(c: &mut Criterion) {
    let (nx, nv) = (12, 15);
    let p = spd(nx);
    let ba = DMatrix::from_fn(nx, nv, |i, j| (i as f64 - j as f64) * 0.1);
    let bat = ba.transpose();
    let mut pba = DMatrix::zeros(nx, nv);
    let mut m = spd(nv);
    let mut g = c.benchmark_group("qp/kernels");
    g.bench_function("P*BA hand", |b| {
        b.iter(|| gemm_nn_block(black_box(&p), 0, black_box(&ba), &mut pba))
    });
    g.bench_function("P*BA nalgebra gemm", |b| {
        b.iter(|| pba.gemm(1.0, black_box(&p), black_box(&ba), 0.0))
    });
    g.bench_function("BA'*PBA lower hand", |b| {
        b.iter(|| gemm_nn_lower_add(black_box(&bat), black_box(&pba), &mut m))
    });
    g.bench_function("BA'*PBA nalgebra gemm_tr", |b| {
        b.iter(|| m.gemm_tr(1.0, black_box(&ba), black_box(&pba), 1.0))
    });
    let m0 = spd(nv);
    let mut f = m0.clone();
    g.bench_function("partial Cholesky hand (3 of 15)", |b| {
        b.iter(|| {
            f.copy_from(&m0);
            cholesky_partial(&mut f, 3)
        })
    });
    g.bench_function("full Cholesky hand (15)", |b| {
        b.iter(|| {
            f.copy_from(&m0);
            cholesky_partial(&mut f, 15)
        })
    });
    g.bench_function("full Cholesky nalgebra (15, allocates)", |b| {
        b.iter(|| nalgebra::Cholesky::new(black_box(m0.clone())))
    });
    g.finish();
}

fn whole(c: &mut Criterion) {
    let qp = common::decomposed::decomposed_qp(2, 1);
    let mut g = c.benchmark_group("qp/decomposed");
    let mut ws = Workspace::new(qp.dims(), Settings::default()).expect("settings");
    let mut sol = Solution::new(qp.dims());
    g.bench_function("nmpc-qp", |b| b.iter(|| solve(&mut ws, black_box(&qp), &mut sol)));
    let (mut solver, _) = common::clarabel_solver(&qp, 1e-8);
    g.bench_function("Clarabel", |b| b.iter(|| solver.solve()));
    g.finish();
}

fn sweeps(c: &mut Criterion) {
    let mut g = c.benchmark_group("qp/horizon");
    g.sample_size(20);
    for n in [5, 10, 20, 50, 100] {
        let qp = common::decomposed::decomposed_qp_grid(2, n, 0, 1);
        let mut ws = Workspace::new(qp.dims(), Settings::default()).expect("settings");
        let mut sol = Solution::new(qp.dims());
        g.bench_function(format!("nmpc-qp N={n}"), |b| {
            b.iter(|| solve(&mut ws, black_box(&qp), &mut sol))
        });
        let (mut solver, _) = common::clarabel_solver(&qp, 1e-8);
        g.bench_function(format!("Clarabel N={n}"), |b| b.iter(|| solver.solve()));
    }
    g.finish();
    let mut g = c.benchmark_group("qp/states");
    g.sample_size(20);
    for nx in [3, 6, 12, 18, 25] {
        let shape = common::Shape {
            n: 15,
            nx: Some(nx),
            nu: Some(3),
            free_x0: false,
            ng: 6,
            ..common::Shape::default()
        };
        let qp = common::random_qp(&shape, 1);
        let mut ws = Workspace::new(qp.dims(), Settings::default()).expect("settings");
        let mut sol = Solution::new(qp.dims());
        g.bench_function(format!("nmpc-qp nx={nx}"), |b| {
            b.iter(|| solve(&mut ws, black_box(&qp), &mut sol))
        });
        let (mut solver, _) = common::clarabel_solver(&qp, 1e-8);
        g.bench_function(format!("Clarabel nx={nx}"), |b| b.iter(|| solver.solve()));
    }
    g.finish();
}

criterion_group!(benches, kernels, whole, sweeps);
criterion_main!(benches);
