//! What may cross or be shared between threads, checked at compile time (issue 17, item 11), so
//! that thread safety no longer holds by accident (it came from a raw pointer inside the IPOPT
//! solver). A handle may move to another thread (`Send`) but never be used from two at once
//! (not `Sync`): every entry point, the read-only ones included (`nmpc_controller_cycle`,
//! `nmpc_controller_mode`, `nmpc_controller_last_error`), takes a handle that no other thread is
//! using at the same time (`docs/c-api.md`, threads).

use static_assertions::{assert_impl_all, assert_not_impl_any};

assert_impl_all!(nmpc_decomp::NmpcController: Send);
assert_not_impl_any!(nmpc_decomp::NmpcController: Sync);
assert_impl_all!(nmpc_ocp::ipopt::Solver<nmpc_ocp::Problem>: Send);
assert_not_impl_any!(nmpc_ocp::ipopt::Solver<nmpc_ocp::Problem>: Sync);
assert_impl_all!(nmpc_ocp::Controller: Send);
assert_not_impl_any!(nmpc_ocp::Controller: Sync);
assert_impl_all!(nmpc_ocp::FullController: Send);
assert_not_impl_any!(nmpc_ocp::FullController: Sync);
