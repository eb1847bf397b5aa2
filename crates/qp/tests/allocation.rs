//! `solve` allocates nothing after construction: counted by a global allocator around every
//! solve, cold and warm, solved and cut off, and for refused input.

mod common;
#[path = "../../ocp/tests/common/counting.rs"]
mod counting;

use common::{Shape, decomposed::decomposed_qp, random_qp};
use counting::counting;
use nmpc_qp::{Settings, Solution, Status, WarmStart, Workspace, solve};

#[test]
fn solve_does_not_allocate() {
    let qp = decomposed_qp(3, 2);
    let qp2 = decomposed_qp(3, 5);
    let mut ws = Workspace::new(qp.dims(), Settings::default()).expect("settings");
    let mut sol = Solution::new(qp.dims());
    for warm in [
        WarmStart::None,
        WarmStart::Primal,
        WarmStart::Dual,
        WarmStart::PrimalDual,
    ] {
        ws.set_settings(Settings {
            warm_start: warm,
            ..Settings::default()
        })
        .expect("settings");
        for q in [&qp, &qp2] {
            let (status, n) = counting(|| solve(&mut ws, q, &mut sol));
            assert_eq!(status, Status::Solved);
            assert_eq!(n, 0, "{warm:?}: {n} allocations");
        }
    }
    // Cut off by the iteration cap and the deadline, and refused.
    ws.set_settings(Settings {
        max_iter: 3,
        ..Settings::default()
    })
    .expect("settings");
    let (status, n) = counting(|| solve(&mut ws, &qp, &mut sol));
    assert_eq!((status, n), (Status::MaxIterations, 0));
    ws.set_settings(Settings {
        time_limit: Some(std::time::Duration::ZERO),
        ..Settings::default()
    })
    .expect("settings");
    let (status, n) = counting(|| solve(&mut ws, &qp, &mut sol));
    assert_eq!((status, n), (Status::DeadlineHit, 0));
    let mut bad = qp.clone();
    bad.stages[2].q[0] = f64::NAN;
    let (status, n) = counting(|| solve(&mut ws, &bad, &mut sol));
    assert_eq!((status, n), (Status::InvalidData, 0));
    // Random shapes too (per-stage sizes, soft rows, infinite sides).
    for seed in 0..5 {
        let qp = random_qp(&Shape::default(), seed);
        let mut ws = Workspace::new(qp.dims(), Settings::default()).expect("settings");
        let mut sol = Solution::new(qp.dims());
        let (status, n) = counting(|| solve(&mut ws, &qp, &mut sol));
        assert_eq!((status, n), (Status::Solved, 0), "seed {seed}");
    }
}
