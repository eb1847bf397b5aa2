//! The Python package `nmpc_decomp` (its extension module `nmpc_decomp._native`): the C ABI's
//! controller handle, the kinematics and the closed-loop simulator, with NumPy arrays in and out.
//!
//! Like `nmpc-ffi`, this crate only translates: Python objects to the Rust API's types and back.
//! It holds no control logic.
//!
//! * `controller`: `Controller`, over `nmpc_decomp::NmpcController` (both execution modes, both
//!   OCPs, the panic boundary and the poison flag of the C ABI), and `StepInfo`;
//! * `robot`: `Robot` and `IkSolution`, over `nmpc_kinematics::Robot`;
//! * `simulate`: `simulate()` and its `Result`, over `nmpc_sim::Evaluation`;
//! * `convert`: arrays, configuration sources (TOML text, a path, a dict) and errors.
//!
//! Errors: `ValueError` for bad input (the C ABI's `NMPC_ERR_INVALID_INPUT`, `_CONFIG`,
//! `_UNREACHABLE`, `_PLANNER`), `RuntimeError` for the rest (`NMPC_ERR_SOLVER`, `_INTERNAL`,
//! `_POISONED`, `_NOT_RESET`), each with the library's message. Every solve runs with the GIL
//! released. See `docs/python.md`.

mod controller;
mod convert;
mod robot;
mod simulate;

use pyo3::prelude::*;

/// The extension module: the classes, `simulate` and the flag constants.
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<controller::StepInfo>()?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<robot::IkSolution>()?;
    m.add_class::<simulate::SimulationResult>()?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    for (name, value) in controller::FLAGS {
        m.add(format!("FLAG_{}", name.to_uppercase()), value)?;
    }
    m.add("IK_MAX_SOLUTIONS", nmpc_decomp::NMPC_IK_MAX_SOLUTIONS)?;
    Ok(())
}
