//! Property: whatever a caller does through the C API — goals that jump every few cycles,
//! unreachable goals, obstacles that teleport (also onto the arm), height bands that change,
//! measurements far from the command or NaN, NaN times, and (background mode) cycles that come
//! faster than the solver thread — every command the library emits keeps the position bounds and
//! the velocity, acceleration and jerk limits in discrete differences at the cycle.
//!
//! The stream checked is exactly what a robot would receive: the command of every call that
//! returned OK or DEGRADED and, for a NaN measurement (NMPC_ERR_INVALID_INPUT, outputs untouched),
//! the command read with `nmpc_controller_command`, which the stream continues with.

mod common;

use common::*;
use nalgebra::{Matrix3, Rotation3, Vector3};
use nmpc_decomp::NmpcSphere;
use nmpc_decomp::NmpcStatus::*;
use nmpc_kinematics::Robot;
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Measured {
    Ideal,
    Far([f64; 6]),
    Nan(usize),
}

#[derive(Debug, Clone)]
enum Op {
    Step(Measured),
    /// Without waiting for the solver thread (background mode: may miss).
    Hurry(Measured),
    Goal {
        p: [f64; 3],
        tilt: [f64; 3],
        duration: f64,
    },
    Obstacles(Vec<([f64; 3], [f64; 3], f64)>),
    Band(f64, f64),
    NanTime,
}

fn measured() -> impl Strategy<Value = Measured> {
    prop_oneof![
        6 => Just(Measured::Ideal),
        1 => prop::array::uniform6(-3.0..3.0f64).prop_map(Measured::Far),
        1 => (0..6usize).prop_map(Measured::Nan),
    ]
}

fn op() -> impl Strategy<Value = Op> {
    let goal = (
        prop::array::uniform3(-0.9..0.9f64),
        prop::array::uniform3(-0.6..0.6f64),
        prop_oneof![Just(0.0), 0.2..2.0f64],
    )
        .prop_map(|(p, tilt, duration)| Op::Goal {
            p: [p[0].abs().max(0.15), p[1], p[2] * 0.7 - 0.2],
            tilt,
            duration,
        });
    let sphere = (
        prop::array::uniform3(-0.9..0.9f64),
        prop::array::uniform3(-1.0..1.0f64),
        0.0..0.25f64,
    );
    prop_oneof![
        30 => measured().prop_map(Op::Step),
        6 => measured().prop_map(Op::Hurry),
        2 => goal,
        2 => prop::collection::vec(sphere, 0..4).prop_map(Op::Obstacles),
        1 => (-1.0..0.0f64, 0.0..1.2f64).prop_map(|(lo, w)| Op::Band(lo, lo + w)),
        1 => Just(Op::Band(f64::NEG_INFINITY, f64::INFINITY)),
        1 => Just(Op::NanTime),
    ]
}

fn pose(p: [f64; 3], tilt: [f64; 3]) -> [f64; 16] {
    let r = Rotation3::new(Vector3::from(tilt)).matrix() * Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0));
    [
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        p[0], //
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        p[1], //
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
        p[2], //
        0.0,
        0.0,
        0.0,
        1.0,
    ]
}

fn run(mode: &str, ops: &[Op]) -> Result<(), TestCaseError> {
    let background = mode == "background";
    let mut ctl = Ctl::new(&format!("mode = \"{mode}\"\n")).map_err(|e| TestCaseError::fail(e.1))?;
    let q0 = start_q();
    let s = ctl.reset(0.0, &q0);
    // NMPC_NO_PLAN (background): the first solve failed on a loaded machine; step() holds.
    prop_assert!(matches!(s, NMPC_OK | NMPC_NO_PLAN), "{:?}", s);
    prop_assert_eq!(ctl.goal(&tool_down(GOAL), 0.1, 0.0), NMPC_OK);
    let h = 0.004;
    let (mut i, mut q) = (0usize, q0);
    let mut stream = Vec::new();
    for op in ops {
        let t = i as f64 * h;
        let step = |m: &Measured, q: &[f64; 6]| match m {
            Measured::Ideal => *q,
            Measured::Far(d) => std::array::from_fn(|j| q[j] + d[j]),
            Measured::Nan(j) => {
                let mut bad = *q;
                bad[*j] = f64::NAN;
                bad
            }
        };
        match op {
            Op::Step(m) | Op::Hurry(m) => {
                if background && matches!(op, Op::Step(_)) {
                    // The solver thread gets up to 5 real cycles to extend the plans; after a
                    // hostile set-up it may not manage (a miss), which the envelope must absorb.
                    ctl.wait_lead_at_most(PACE, 0.02);
                }
                let (s, cmd, _) = ctl.step(t, &step(m, &q));
                let cmd = match (s, m) {
                    (NMPC_OK | NMPC_DEGRADED, _) => cmd,
                    (NMPC_ERR_INVALID_INPUT, Measured::Nan(_)) => {
                        prop_assert!(cmd[0].is_nan(), "outputs untouched");
                        ctl.command()
                    }
                    _ => return Err(TestCaseError::fail(format!("step: {s:?} {}", ctl.error()))),
                };
                stream.push(cmd);
                q = cmd;
                i += 1;
            }
            Op::Goal { p, tilt, duration } => {
                let s = ctl.goal(&pose(*p, *tilt), t, *duration);
                prop_assert!(
                    matches!(s, NMPC_OK | NMPC_ERR_UNREACHABLE | NMPC_ERR_PLANNER),
                    "goal: {:?} {}",
                    s,
                    ctl.error()
                );
            }
            Op::Obstacles(list) => {
                let spheres: Vec<NmpcSphere> = list
                    .iter()
                    .map(|(c, v, r)| NmpcSphere {
                        center: *c,
                        velocity: *v,
                        radius: *r,
                    })
                    .collect();
                prop_assert_eq!(ctl.obstacles(t, &spheres), NMPC_OK);
            }
            Op::Band(lo, hi) => prop_assert_eq!(ctl.band(*lo, *hi), NMPC_OK),
            Op::NanTime => {
                let (s, cmd, _) = ctl.step(f64::NAN, &q);
                prop_assert!(s == NMPC_ERR_INVALID_INPUT && cmd[0].is_nan());
            }
        }
    }
    check_limits(Robot::staubli_tx2_90().limits(), h, &q0, &stream).map_err(TestCaseError::fail)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, max_shrink_iters: 20, ..ProptestConfig::default() })]

    #[test]
    fn every_command_keeps_the_limits_synchronous(ops in prop::collection::vec(op(), 100..220)) {
        run("synchronous", &ops)?;
    }

    #[test]
    fn every_command_keeps_the_limits_background(ops in prop::collection::vec(op(), 100..220)) {
        run("background", &ops)?;
    }
}
