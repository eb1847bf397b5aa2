//! The error paths of `step()` do not allocate (issue 17, item 8): a cell that feeds NaN, NULL or
//! a time that goes back for a while must not hit the allocator on its real-time thread. Every
//! call is counted by a global allocator on the calling thread, in both modes, and the message
//! each leaves in `nmpc_controller_last_error` is checked.
#![allow(clippy::unwrap_used)] // helpers outside #[test] functions

mod common;
#[path = "../../ocp/tests/common/counting.rs"]
mod counting;

use common::*;
use nmpc_decomp::NmpcStatus::*;
use nmpc_decomp::*;
use std::ptr;

fn step_raw(ctl: &Ctl, t: f64, q: *const f64, cmd: *mut f64) -> NmpcStatus {
    let mut info = NmpcStepInfo::default();
    // SAFETY: live handle; `q` and `cmd` are NULL or valid for 6 doubles.
    unsafe { nmpc_controller_step(ctl.0, t, q, cmd, &mut info) }
}

/// Runs `call` under the counter and checks its status, its allocations (none) and its message.
fn expect(ctl: &Ctl, what: &str, want: NmpcStatus, message: &str, call: impl FnOnce() -> NmpcStatus) {
    let (s, allocations) = counting::counting(call);
    assert_eq!(s, want, "{what}: {}", ctl.error());
    assert_eq!(allocations, 0, "{what}: {allocations} allocations");
    assert!(ctl.error().contains(message), "{what}: {:?}", ctl.error());
}

#[test]
fn step_error_paths_do_not_allocate() {
    counting::assert_counter_works();
    for mode in ["synchronous", "background"] {
        let mut ctl = Ctl::new(&config(mode)).unwrap();
        let q0 = start_q();
        let mut cmd = [0.0; 6];
        let c = cmd.as_mut_ptr();
        expect(&ctl, "before reset", NMPC_ERR_NOT_RESET, "reset", || {
            step_raw(&ctl, 0.0, q0.as_ptr(), c)
        });
        assert_reset(ctl.reset(0.0, &q0), &ctl);
        let (s, _, _) = ctl.step(0.0, &q0);
        assert!(s.wrote_command(), "{mode}");
        expect(&ctl, "NULL q_measured", NMPC_ERR_NULL, "q_measured is NULL", || {
            step_raw(&ctl, 0.004, ptr::null(), c)
        });
        expect(&ctl, "NULL q_command", NMPC_ERR_NULL, "q_command is NULL", || {
            step_raw(&ctl, 0.004, q0.as_ptr(), ptr::null_mut())
        });
        expect(&ctl, "NaN t", NMPC_ERR_INVALID_INPUT, "not finite", || {
            step_raw(&ctl, f64::NAN, q0.as_ptr(), c)
        });
        expect(
            &ctl,
            "t going back",
            NMPC_ERR_INVALID_INPUT,
            "before the last step",
            || step_raw(&ctl, -1.0, q0.as_ptr(), c),
        );
        // A burst of NaN measurements: each ignored, the command stream going on.
        let nan = [f64::NAN; 6];
        for i in 1..200 {
            let t = i as f64 * 0.004;
            expect(
                &ctl,
                "NaN q_measured",
                NMPC_ERR_INVALID_INPUT,
                "q_measured is not finite",
                || step_raw(&ctl, t, nan.as_ptr(), c),
            );
        }
    }
}
