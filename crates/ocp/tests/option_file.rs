//! A stray `ipopt.opt` in the working directory does not steer the solver (issue 17, item 3).
//! The ipopt-sys shim calls `IpoptApplication::Initialize()`, which reads the file named by the
//! option `option_file_name` (default `ipopt.opt`) on the first solve; a cell integrator's working
//! directory is not ours to read. Its own binary: it changes the process's working directory.

#![allow(clippy::unwrap_used)]

mod common;

use common::*;

#[test]
fn a_stray_ipopt_opt_in_the_working_directory_is_not_read() {
    let dir = std::env::temp_dir().join(format!("nmpc-ipopt-opt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("ipopt.opt"), "max_iter 1\n").unwrap();
    std::env::set_current_dir(&dir).unwrap();
    let (mut c, q0) = paper_controller(deterministic(), -0.405);
    let cycles = run_ideal(&mut c, &q0, T0 + 0.5, |_, _, _| {});
    let adopted = cycles.iter().filter(|k| k.info.solved).count();
    let most = cycles.iter().map(|k| k.info.iterations).max().unwrap_or(0);
    let horizons = ((T0 + 0.5) / c.settings().control_horizon).round() as usize;
    let _ = std::fs::remove_dir_all(&dir);
    // With the file read, every solve stops after one iteration and none is adopted.
    assert!(
        most > 1,
        "no solve took more than one iteration: {}",
        solve_stats(&cycles)
    );
    assert_eq!(
        adopted,
        horizons,
        "one adopted solve per control horizon: {}",
        solve_stats(&cycles)
    );
}
