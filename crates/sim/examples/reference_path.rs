//! Prints the planned reference of a scenario file (tool and wrist point, every 50 ms), and each
//! obstacle's smallest distance to it: the data the shipped scenarios' spheres were placed by.
//!
//! `cargo run --release -p nmpc-sim --example reference_path -- scenarios/4.3a-fixed-obstacles-lower-bound.toml`

use nmpc_ocp::Controller;
use nmpc_sim::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: reference_path SCENARIO.toml")?;
    let s = Scenario::from_file(&path)?;
    let robot = s.config.robot.clone();
    let mut c = Controller::new(robot.clone(), s.config.controller.clone(), &s.start)?;
    c.set_goal(&s.goal.pose, s.goal.t_start, s.goal.duration)?;
    let reach = robot.wrist_reach();
    println!(
        "wrist reach (widening) {reach:.3} m; motion ends at {:.3} s",
        c.reference().end_time()
    );
    println!("    t   tool x   tool y   tool z  wrist x  wrist y  wrist z");
    let steps = (s.end_time / 0.05).round() as usize;
    for i in 0..=steps {
        let t = i as f64 * 0.05;
        let tool = c.reference().tool_pose(&robot, t).translation.vector;
        let wrist = c.reference().wrist_point(&robot, t);
        println!(
            "{t:5.2} {:8.4} {:8.4} {:8.4} {:8.4} {:8.4} {:8.4}",
            tool.x, tool.y, tool.z, wrist.x, wrist.y, wrist.z
        );
    }
    for o in &s.obstacles {
        let (mut wrist_min, mut tool_min, mut t_min) = (f64::INFINITY, f64::INFINITY, 0.0);
        for i in 0..=((s.end_time / 0.001) as usize) {
            let t = i as f64 * 0.001;
            let c_t = o.center_at(t);
            let w = (c.reference().wrist_point(&robot, t) - c_t).norm() - (o.radius + reach);
            let p = (c.reference().tool_pose(&robot, t).translation.vector - c_t).norm() - o.radius;
            if w < wrist_min {
                (wrist_min, t_min) = (w, t);
            }
            tool_min = tool_min.min(p);
        }
        println!(
            "obstacle {}: reference wrist clearance {:+.1} mm (at {t_min:.3} s), tool clearance {:+.1} mm",
            o.name,
            wrist_min * 1e3,
            tool_min * 1e3
        );
    }
    // Width of the gap between two widened spheres in the horizontal plane at wrist height z:
    // centre distance minus the radii of both cross-sections, at t = 0.
    let cross = |o: &nmpc_sim::Obstacle, t: f64, z: f64| {
        let dz = z - o.center_at(t).z;
        ((o.radius + reach).powi(2) - dz * dz).max(0.0).sqrt()
    };
    for t in [0.0, 1.5, 2.0, 2.6] {
        for z in [-0.228, -0.195, -0.170, -0.145] {
            let mut gaps = Vec::new();
            for (i, a) in s.obstacles.iter().enumerate() {
                for b in &s.obstacles[i + 1..] {
                    let d = (a.center_at(t) - b.center_at(t)).xy().norm();
                    gaps.push(format!(
                        "{}-{} {:+.0}",
                        a.name,
                        b.name,
                        (d - cross(a, t, z) - cross(b, t, z)) * 1e3
                    ));
                }
            }
            if !gaps.is_empty() {
                println!("t = {t:.1} s, wrist z = {z:.3} m: gaps (mm) {}", gaps.join(", "));
            }
        }
    }
    Ok(())
}
