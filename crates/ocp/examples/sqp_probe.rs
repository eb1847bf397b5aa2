//! Diagnostics: the closed loop of the paper's motion with the SQP backend, tracing every SQP
//! iteration of the solves in a time window.
//!
//! `cargo run --release -p nmpc-ocp --example sqp_probe -- [cost] [rti] [sphere | above] [band] [T_FROM] [T_TO]`
//!
//! `sphere`: a sphere on the reference wrist path at 1.25 s, 5 cm out; `above`: the sphere of
//! Table 3's obstacle cases (`benches/lib.rs`), 15 cm above that point; `band`: with Table 3's
//! height band as well.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::{Matrix3, Vector3};
use nmpc_kinematics::{Robot, pose_from_parts};
use nmpc_ocp::{ControllerSettings, Nmpc, Problem, SolverKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sphere = args.iter().any(|a| a == "sphere");
    let above = args.iter().any(|a| a == "above");
    let band = args.iter().any(|a| a == "band");
    let nums: Vec<f64> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let (from, to) = (
        nums.first().copied().unwrap_or(0.0),
        nums.get(1).copied().unwrap_or(3.0),
    );
    let mut s = ControllerSettings {
        solve_deadline: f64::INFINITY,
        ..ControllerSettings::default()
    };
    s.ocp.solver = SolverKind::Sqp;
    s.ocp.height_band = band;
    if args.iter().any(|a| a == "rti") {
        s.ocp.sqp.mode = nmpc_ocp::SqpMode::Rti;
    }
    if args.iter().any(|a| a == "cost") {
        s.ocp.sqp.hessian = nmpc_ocp::SqpHessian::Cost;
    }
    let robot = Robot::staubli_tx2_90();
    let down = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0));
    // Table 3's obstacle cases run the tool 4 cm lower.
    let z = if above || band { -0.445 } else { -0.405 };
    let start = pose_from_parts(&down, &Vector3::new(0.110, -0.350, z)).unwrap();
    let goal = pose_from_parts(&down, &Vector3::new(0.780, 0.390, z)).unwrap();
    let q0 = robot.inverse(&start).unwrap().as_slice()[0].q;
    let mut c = Nmpc::<Problem>::new(robot, s, &q0).unwrap();
    c.set_goal(&goal, 0.5, Some(1.5)).unwrap();
    let p = c.reference().wrist_point(c.robot(), 1.25);
    if sphere {
        let radial = Vector3::new(p.x, p.y, 0.0).normalize();
        c.set_obstacles(0.0, &[(p + radial * 0.05, Vector3::zeros(), 0.05)])
            .unwrap();
    } else if above {
        c.set_obstacles(0.0, &[(p + Vector3::new(0.0, 0.0, 0.15), Vector3::zeros(), 0.05)])
            .unwrap();
    }
    if band {
        c.set_height_band(-0.228, -0.145).unwrap();
    }
    let h = c.settings().cycle;
    let mut q = q0;
    for i in 0..(to / h).round() as usize {
        let t = i as f64 * h;
        nmpc_ocp::sqp::set_trace(t >= from);
        let (cmd, info) = c.step(t, &q).unwrap();
        if info.status.is_some() {
            println!(
                "t {t:.3} status {:?} iterations {} {:.3} ms flags {:#x} wrist z {:.4}",
                info.status,
                info.iterations,
                info.solve_seconds * 1e3,
                info.flags,
                c.robot().wrist_point(&Vector3::new(cmd[0], cmd[1], cmd[2])).z
            );
        }
        q = cmd;
    }
}
