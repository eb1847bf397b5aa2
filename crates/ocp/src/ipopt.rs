//! A small, allocation-free, panic-safe binding of IPOPT (Debian's 3.11.9 with MUMPS) through
//! `ipopt-sys`'s C shim.
//!
//! Why not the `ipopt` crate on top of `ipopt-sys`? Three things it does not do for a controller:
//! it has no `catch_unwind`, so a panic in a callback aborts the process; its 0.6.0 release prints
//! `dbg!` lines on every solve; and it does not report the iteration count. The shim itself keeps
//! one `IpoptApplication` per problem and calls `ReOptimizeTNLP` for every solve after the first,
//! so a [`Solver`] is created once per controller and re-solved.
//!
//! Discipline:
//! * every callback runs inside `catch_unwind`. A caught panic marks the solve *poisoned*; the
//!   next intermediate callback stops IPOPT (`UserRequestedStop`), and the outcome is reported as
//!   [`SolveStatus::CallbackPanicked`];
//! * the wall-clock deadline is checked in the intermediate callback, once per iteration
//!   (3.11.9's `max_cpu_time` accumulates across re-solves and measures CPU time), so a solve
//!   may end up to one iteration past it. (Stopping before an iteration that would end past the
//!   deadline was tried and measured worse: background solves of the decomposed OCP at 4 ms per
//!   iteration were cut at 7 iterations and converged no more; `docs/ocp.md`.)
//! * solves are serialised process-wide by [`SOLVER_LOCK`]: MUMPS in 3.11.9 is not safe to call
//!   from two threads at once;
//! * no options file is read (`option_file_name` is empty): a stray `ipopt.opt` in the working
//!   directory would otherwise steer every solve;
//! * primal and dual warm-start buffers are sized once; a solve copies into them and allocates
//!   nothing on the Rust side (IPOPT and MUMPS allocate internally; that is outside our reach).

use std::ffi::{CString, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::time::Instant;

use crate::horizon::{HorizonOcp, OcpSolver};
use crate::settings::OcpSettings;
use ipopt_sys as sys;

/// Serialises every IPOPT solve in the process (MUMPS 3.11.9 is not thread-safe).
pub static SOLVER_LOCK: Mutex<()> = Mutex::new(());

/// IPOPT's representation of an infinite bound.
pub const INFINITY: f64 = 2e19;

/// Dimensions of an NLP, fixed at construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizes {
    /// Number of variables.
    pub variables: usize,
    /// Number of constraints.
    pub constraints: usize,
    /// Non-zeros of the constraint Jacobian.
    pub jacobian_nonzeros: usize,
    /// Non-zeros of the lower triangle of the Lagrangian Hessian.
    pub hessian_nonzeros: usize,
}

/// An NLP `min f(x) s.t. g_l <= g(x) <= g_u, x_l <= x <= x_u` with exact first and second
/// derivatives in fixed sparse triplet structures.
///
/// Evaluation methods receive `&mut self` so implementations may cache per-`x` work; they must
/// not allocate if the solve is to stay allocation-free.
pub trait Nlp {
    /// Dimensions; must not change between solves.
    fn sizes(&self) -> Sizes;
    /// Variable and constraint bounds (use ±[`INFINITY`]).
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]);
    /// Objective `f(x)`.
    fn objective(&mut self, x: &[f64]) -> f64;
    /// Gradient `∇f(x)`.
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]);
    /// Constraint values `g(x)`.
    fn constraints(&mut self, x: &[f64], g: &mut [f64]);
    /// Row and column of every Jacobian non-zero (0-based).
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]);
    /// Jacobian values in the order of [`Nlp::jacobian_structure`].
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]);
    /// Row and column of every lower-triangle Hessian non-zero (0-based, row >= col).
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]);
    /// Values of `σ ∇²f(x) + Σ λ_i ∇²g_i(x)` in the order of [`Nlp::hessian_structure`].
    fn hessian_values(&mut self, x: &[f64], sigma: f64, lambda: &[f64], values: &mut [f64]);
}

/// Primal and dual point: the initial guess of the next solve and the result of the last one.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Primal variables.
    pub x: Vec<f64>,
    /// Lower-bound multipliers.
    pub z_l: Vec<f64>,
    /// Upper-bound multipliers.
    pub z_u: Vec<f64>,
    /// Constraint multipliers.
    pub lambda: Vec<f64>,
}

impl Point {
    /// A point with no storage (a placeholder while a point is moved out and back).
    pub fn empty() -> Self {
        Self {
            x: Vec::new(),
            z_l: Vec::new(),
            z_u: Vec::new(),
            lambda: Vec::new(),
        }
    }

    /// Copies `other` into `self` (same sizes; no allocation).
    pub fn copy_from(&mut self, other: &Point) {
        self.x.copy_from_slice(&other.x);
        self.z_l.copy_from_slice(&other.z_l);
        self.z_u.copy_from_slice(&other.z_u);
        self.lambda.copy_from_slice(&other.lambda);
    }

    pub(crate) fn zeros(sizes: Sizes) -> Self {
        Self {
            x: vec![0.0; sizes.variables],
            z_l: vec![0.0; sizes.variables],
            z_u: vec![0.0; sizes.variables],
            lambda: vec![0.0; sizes.constraints],
        }
    }
}

/// How a solve ended. A solver outcome, not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    /// Converged to the requested tolerance.
    Converged,
    /// Converged to IPOPT's "acceptable" tolerance.
    Acceptable,
    /// IPOPT found the problem locally infeasible.
    Infeasible,
    /// The wall-clock deadline passed; the iterate is not optimal.
    DeadlineHit,
    /// `max_iter` was reached.
    IterationLimit,
    /// A callback panicked; the solve was stopped. The message is kept in the solver.
    CallbackPanicked,
    /// Any other IPOPT failure (restoration failed, invalid number, ...): the raw code is in
    /// [`SolveReport::ipopt_status`].
    Failed,
}

impl SolveStatus {
    /// Whether the primal point is an optimum the controller may apply.
    pub fn is_optimal(self) -> bool {
        matches!(self, Self::Converged | Self::Acceptable)
    }
}

/// Facts about one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveReport {
    /// Outcome.
    pub status: SolveStatus,
    /// IPOPT's own return code (`ApplicationReturnStatus`).
    pub ipopt_status: i32,
    /// Iterations, as seen by the intermediate callback.
    pub iterations: u32,
    /// Objective at the returned point.
    pub objective: f64,
    /// Wall time of the solve, seconds.
    pub seconds: f64,
}

/// State shared with the C callbacks through the user-data pointer.
struct Shared<P> {
    nlp: P,
    sizes: Sizes,
    /// Initial guess handed to IPOPT (and overwritten with the result after a solve).
    point: Point,
    deadline: Option<Instant>,
    deadline_hit: bool,
    iterations: u32,
    panicked: Option<&'static str>,
}

/// One IPOPT problem, re-solved many times.
pub struct Solver<P: Nlp> {
    raw: sys::CNLP_ProblemPtr,
    shared: Box<Shared<P>>,
    /// Option strings for [`Solver::set_warm_start`], built once.
    warm_keys: [CString; 4],
}

// The raw problem is only touched through `&mut self`, and every solve holds `SOLVER_LOCK`.
unsafe impl<P: Nlp + Send> Send for Solver<P> {}

/// Errors while creating a solver or setting an option.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolverError {
    /// `cnlp_create_problem` failed.
    #[error("IPOPT problem creation failed with code {0}")]
    Create(u32),
    /// An option was rejected (unknown name or wrong type).
    #[error("IPOPT rejected option {name} = {value}")]
    Option {
        /// Option name.
        name: String,
        /// Value as text.
        value: String,
    },
}

/// An option value.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    /// A numeric option.
    Num(f64),
    /// An integer option.
    Int(i32),
    /// A string option.
    Str(String),
}

impl<P: Nlp> Solver<P> {
    /// Creates the IPOPT problem for `nlp`. Options are applied in order; `sb = yes` and
    /// `print_level = 0` are always set first.
    ///
    /// # Errors
    /// [`SolverError`] when IPOPT refuses the problem or an option.
    pub fn new(nlp: P, options: &[(&str, OptionValue)]) -> Result<Self, SolverError> {
        let sizes = nlp.sizes();
        let shared = Box::new(Shared {
            nlp,
            sizes,
            point: Point::zeros(sizes),
            deadline: None,
            deadline_hit: false,
            iterations: 0,
            panicked: None,
        });
        let mut raw: sys::CNLP_ProblemPtr = std::ptr::null_mut();
        // SAFETY: the callbacks are `extern "C"` functions of the right signatures; `raw` is an
        // out-pointer.
        let status = unsafe {
            sys::cnlp_create_problem(
                &mut raw,
                0,
                Some(sizes_cb::<P>),
                Some(init_cb::<P>),
                Some(bounds_cb::<P>),
                Some(eval_f_cb::<P>),
                Some(eval_g_cb::<P>),
                Some(eval_grad_f_cb::<P>),
                Some(eval_jac_g_cb::<P>),
                Some(eval_h_cb::<P>),
                None,
            )
        };
        if status != sys::CNLP_CreateProblemStatus_CNLP_SUCCESS || raw.is_null() {
            return Err(SolverError::Create(status));
        }
        // SAFETY: `raw` is a live problem.
        unsafe { sys::cnlp_set_intermediate_callback(raw, Some(intermediate_cb::<P>)) };
        let key = |s: &str| CString::new(s).unwrap_or_default();
        let warm_keys = [key("warm_start_init_point"), key("yes"), key("no"), key("mu_init")];
        let mut solver = Self { raw, shared, warm_keys };
        solver.set_option("sb", &OptionValue::Str("yes".into()))?;
        solver.set_option("print_level", &OptionValue::Int(0))?;
        // The shim's first solve calls `IpoptApplication::Initialize()`, which reads the file
        // named here (default: `ipopt.opt` in the working directory). An integrator's working
        // directory is not ours to read: no options file (tests/option_file.rs).
        solver.set_option("option_file_name", &OptionValue::Str(String::new()))?;
        for (name, value) in options {
            solver.set_option(name, value)?;
        }
        // Size the shim's solution arrays once (cnlp_get_solver_data needs them).
        let user = solver.user_data();
        // SAFETY: `raw` is live and `user` points at our boxed state.
        unsafe { sys::cnlp_init_solution(solver.raw, user) };
        Ok(solver)
    }

    /// Sets an IPOPT option.
    ///
    /// # Errors
    /// [`SolverError::Option`] when IPOPT rejects it.
    pub fn set_option(&mut self, name: &str, value: &OptionValue) -> Result<(), SolverError> {
        let reject = || SolverError::Option {
            name: name.into(),
            value: format!("{value:?}"),
        };
        let key = CString::new(name).map_err(|_| reject())?;
        // SAFETY: `raw` is live; the strings outlive the calls.
        let ok = unsafe {
            match value {
                OptionValue::Num(v) => sys::cnlp_add_num_option(self.raw, key.as_ptr(), *v),
                OptionValue::Int(v) => sys::cnlp_add_int_option(self.raw, key.as_ptr(), *v),
                OptionValue::Str(v) => {
                    let val = CString::new(v.as_str()).map_err(|_| reject())?;
                    sys::cnlp_add_str_option(self.raw, key.as_ptr(), val.as_ptr())
                }
            }
        };
        if ok == 0 { Err(reject()) } else { Ok(()) }
    }

    /// Whether the next solve uses the duals of [`Solver::point`] (`warm_start_init_point`, with
    /// `mu_init` 1e-6; otherwise IPOPT's defaults). Allocation-free.
    pub fn set_warm_start(&mut self, warm: bool) {
        let [key, yes, no, mu] = &self.warm_keys;
        // SAFETY: `raw` is live; the strings live in `self`. Both options exist in 3.11.9 with
        // these types, so the calls cannot be rejected.
        unsafe {
            sys::cnlp_add_str_option(self.raw, key.as_ptr(), if warm { yes.as_ptr() } else { no.as_ptr() });
            sys::cnlp_add_num_option(self.raw, mu.as_ptr(), if warm { 1e-6 } else { 0.1 });
        }
    }

    /// Writes IPOPT's journal to `path` at `print_level` (0..=12), e.g. for the derivative checker.
    ///
    /// # Errors
    /// [`SolverError::Option`] when the file cannot be opened.
    pub fn open_output_file(&mut self, path: &std::path::Path, print_level: i32) -> Result<(), SolverError> {
        let reject = || SolverError::Option {
            name: "output_file".into(),
            value: path.display().to_string(),
        };
        let name = CString::new(path.to_string_lossy().as_bytes()).map_err(|_| reject())?;
        // SAFETY: `raw` is live; the string outlives the call.
        let ok = unsafe { sys::cnlp_open_output_file(self.raw, name.as_ptr(), print_level) };
        if ok == 0 { Err(reject()) } else { Ok(()) }
    }

    fn user_data(&mut self) -> sys::CNLP_UserDataPtr {
        (&mut *self.shared as *mut Shared<P>).cast::<c_void>()
    }

    /// The problem, to update its data between solves.
    pub fn nlp(&self) -> &P {
        &self.shared.nlp
    }

    /// The problem, mutably.
    pub fn nlp_mut(&mut self) -> &mut P {
        &mut self.shared.nlp
    }

    /// The problem and the point at once (disjoint borrows): the problem writes the next
    /// guess without the point being moved out of the solver, which a panic in between would
    /// have left empty.
    pub fn nlp_and_point_mut(&mut self) -> (&P, &mut Point) {
        let shared = &mut *self.shared;
        (&shared.nlp, &mut shared.point)
    }

    /// The initial guess of the next solve; after a solve, its result.
    pub fn point(&self) -> &Point {
        &self.shared.point
    }

    /// The initial guess of the next solve, to write a warm start into.
    pub fn point_mut(&mut self) -> &mut Point {
        &mut self.shared.point
    }

    /// Dimensions of the problem.
    pub fn sizes(&self) -> Sizes {
        self.shared.sizes
    }

    /// Solves from [`Solver::point`], stopping at `deadline` (checked once per iteration). The
    /// result replaces [`Solver::point`], also when the solve failed (the last iterate).
    pub fn solve(&mut self, deadline: Option<Instant>) -> SolveReport {
        let _guard = SOLVER_LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let start = Instant::now();
        {
            let s = &mut self.shared;
            s.deadline = deadline;
            s.deadline_hit = false;
            s.iterations = 0;
            s.panicked = None;
        }
        let user = self.user_data();
        // SAFETY: `raw` is live; `user` points at `self.shared`, which outlives the call and is
        // not otherwise accessed during it.
        let result = unsafe { sys::cnlp_solve(self.raw, user) };
        let seconds = start.elapsed().as_secs_f64();
        let s = &mut self.shared;
        let (n, m) = (s.sizes.variables, s.sizes.constraints);
        // SAFETY: the shim's solution arrays were sized by `cnlp_init_solution` to n and m.
        unsafe {
            copy_raw(result.data.x, &mut s.point.x[..n]);
            copy_raw(result.data.mult_x_L, &mut s.point.z_l[..n]);
            copy_raw(result.data.mult_x_U, &mut s.point.z_u[..n]);
            copy_raw(result.data.mult_g, &mut s.point.lambda[..m]);
        }
        let code = result.status;
        let status = if s.panicked.is_some() {
            SolveStatus::CallbackPanicked
        } else {
            match code {
                sys::CNLP_ApplicationReturnStatus_CNLP_SOLVE_SUCCEEDED => SolveStatus::Converged,
                sys::CNLP_ApplicationReturnStatus_CNLP_SOLVED_TO_ACCEPTABLE_LEVEL => SolveStatus::Acceptable,
                sys::CNLP_ApplicationReturnStatus_CNLP_INFEASIBLE_PROBLEM_DETECTED => SolveStatus::Infeasible,
                sys::CNLP_ApplicationReturnStatus_CNLP_USER_REQUESTED_STOP if s.deadline_hit => {
                    SolveStatus::DeadlineHit
                }
                sys::CNLP_ApplicationReturnStatus_CNLP_MAXIMUM_ITERATIONS_EXCEEDED => SolveStatus::IterationLimit,
                _ => SolveStatus::Failed,
            }
        };
        SolveReport {
            status,
            ipopt_status: code,
            iterations: s.iterations,
            objective: result.obj_val,
            seconds,
        }
    }

    /// The message of the panic that stopped the last solve, if any.
    pub fn panic_message(&self) -> Option<&'static str> {
        self.shared.panicked
    }
}

impl<P: Nlp> Drop for Solver<P> {
    fn drop(&mut self) {
        // Freeing the problem tears down its MUMPS instance, which is no more thread-safe than a
        // solve: under the same lock (another thread may be solving).
        let _guard = SOLVER_LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        // SAFETY: `raw` was created by `cnlp_create_problem` and is freed once.
        unsafe { sys::cnlp_free_problem(self.raw) };
    }
}

/// Copies `dst.len()` values from a C array; a null pointer leaves `dst` untouched.
///
/// # Safety
/// `src` must be null or point at `dst.len()` readable values.
unsafe fn copy_raw(src: *const f64, dst: &mut [f64]) {
    if !src.is_null() && !dst.is_empty() {
        // SAFETY: guaranteed by the caller.
        dst.copy_from_slice(unsafe { std::slice::from_raw_parts(src, dst.len()) });
    }
}

/// Runs `f` on the shared state behind `user`, catching panics: a panic marks the solve poisoned
/// and returns `fallback`.
///
/// # Safety
/// `user` must be the pointer that [`Solver::solve`] passed to IPOPT.
unsafe fn guarded<P: Nlp, R>(user: sys::CNLP_UserDataPtr, fallback: R, f: impl FnOnce(&mut Shared<P>) -> R) -> R {
    // SAFETY: guaranteed by the caller; IPOPT calls back on the solving thread only.
    let shared = unsafe { &mut *user.cast::<Shared<P>>() };
    if shared.panicked.is_some() {
        return fallback;
    }
    match catch_unwind(AssertUnwindSafe(|| f(&mut *shared))) {
        Ok(r) => r,
        Err(payload) => {
            shared.panicked = Some(match payload.downcast_ref::<&'static str>() {
                Some(s) => s,
                None => "panic in an IPOPT callback",
            });
            fallback
        }
    }
}

/// # Safety
/// `p` must be null or point at `len` elements.
unsafe fn slice<'a, T>(p: *const T, len: usize) -> &'a [T] {
    if p.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(p, len) }
    }
}

/// # Safety
/// `p` must be null or point at `len` writable elements.
unsafe fn slice_mut<'a, T>(p: *mut T, len: usize) -> &'a mut [T] {
    if p.is_null() || len == 0 {
        &mut []
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }
}

fn to_index(n: usize) -> i32 {
    i32::try_from(n).unwrap_or(i32::MAX)
}

unsafe extern "C" fn sizes_cb<P: Nlp>(
    n: *mut sys::CNLP_Index,
    m: *mut sys::CNLP_Index,
    nnz_jac: *mut sys::CNLP_Index,
    nnz_h: *mut sys::CNLP_Index,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: IPOPT passes valid out-pointers and our user data.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            *n = to_index(s.sizes.variables);
            *m = to_index(s.sizes.constraints);
            *nnz_jac = to_index(s.sizes.jacobian_nonzeros);
            *nnz_h = to_index(s.sizes.hessian_nonzeros);
            1
        })
    }
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn init_cb<P: Nlp>(
    n: sys::CNLP_Index,
    init_x: sys::CNLP_Bool,
    x: *mut sys::CNLP_Number,
    init_z: sys::CNLP_Bool,
    z_l: *mut sys::CNLP_Number,
    z_u: *mut sys::CNLP_Number,
    m: sys::CNLP_Index,
    init_lambda: sys::CNLP_Bool,
    lambda: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    let (n, m) = (n as usize, m as usize);
    // SAFETY: IPOPT passes arrays of n and m elements and our user data.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            if init_x != 0 {
                slice_mut(x, n).copy_from_slice(&s.point.x);
            }
            if init_z != 0 {
                slice_mut(z_l, n).copy_from_slice(&s.point.z_l);
                slice_mut(z_u, n).copy_from_slice(&s.point.z_u);
            }
            if init_lambda != 0 {
                slice_mut(lambda, m).copy_from_slice(&s.point.lambda);
            }
            1
        })
    }
}

unsafe extern "C" fn bounds_cb<P: Nlp>(
    n: sys::CNLP_Index,
    x_l: *mut sys::CNLP_Number,
    x_u: *mut sys::CNLP_Number,
    m: sys::CNLP_Index,
    g_l: *mut sys::CNLP_Number,
    g_u: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    let (n, m) = (n as usize, m as usize);
    // SAFETY: as above.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            s.nlp.bounds(
                slice_mut(x_l, n),
                slice_mut(x_u, n),
                slice_mut(g_l, m),
                slice_mut(g_u, m),
            );
            1
        })
    }
}

unsafe extern "C" fn eval_f_cb<P: Nlp>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    obj: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: as above.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            *obj = s.nlp.objective(slice(x, n as usize));
            1
        })
    }
}

unsafe extern "C" fn eval_grad_f_cb<P: Nlp>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    grad: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    let n = n as usize;
    // SAFETY: as above.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            s.nlp.gradient(slice(x, n), slice_mut(grad, n));
            1
        })
    }
}

unsafe extern "C" fn eval_g_cb<P: Nlp>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    m: sys::CNLP_Index,
    g: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: as above.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            s.nlp.constraints(slice(x, n as usize), slice_mut(g, m as usize));
            1
        })
    }
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn eval_jac_g_cb<P: Nlp>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    _m: sys::CNLP_Index,
    nele: sys::CNLP_Index,
    rows: *mut sys::CNLP_Index,
    cols: *mut sys::CNLP_Index,
    values: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    let nele = nele as usize;
    // SAFETY: as above; IPOPT asks for the structure with `values` null, else for the values.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            if values.is_null() {
                s.nlp.jacobian_structure(slice_mut(rows, nele), slice_mut(cols, nele));
            } else {
                s.nlp.jacobian_values(slice(x, n as usize), slice_mut(values, nele));
            }
            1
        })
    }
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn eval_h_cb<P: Nlp>(
    n: sys::CNLP_Index,
    x: *const sys::CNLP_Number,
    _new_x: sys::CNLP_Bool,
    sigma: sys::CNLP_Number,
    m: sys::CNLP_Index,
    lambda: *const sys::CNLP_Number,
    _new_lambda: sys::CNLP_Bool,
    nele: sys::CNLP_Index,
    rows: *mut sys::CNLP_Index,
    cols: *mut sys::CNLP_Index,
    values: *mut sys::CNLP_Number,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    let nele = nele as usize;
    // SAFETY: as above.
    unsafe {
        guarded::<P, _>(user, 0, |s| {
            if values.is_null() {
                s.nlp.hessian_structure(slice_mut(rows, nele), slice_mut(cols, nele));
            } else {
                s.nlp.hessian_values(
                    slice(x, n as usize),
                    sigma,
                    slice(lambda, m as usize),
                    slice_mut(values, nele),
                );
            }
            1
        })
    }
}

#[allow(clippy::too_many_arguments)]
unsafe extern "C" fn intermediate_cb<P: Nlp>(
    _mode: sys::CNLP_AlgorithmMode,
    iter: sys::CNLP_Index,
    _obj: sys::CNLP_Number,
    _inf_pr: sys::CNLP_Number,
    _inf_du: sys::CNLP_Number,
    _mu: sys::CNLP_Number,
    _d_norm: sys::CNLP_Number,
    _reg: sys::CNLP_Number,
    _alpha_du: sys::CNLP_Number,
    _alpha_pr: sys::CNLP_Number,
    _ls: sys::CNLP_Index,
    user: sys::CNLP_UserDataPtr,
) -> sys::CNLP_Bool {
    // SAFETY: IPOPT passes our user data.
    let shared = unsafe { &mut *user.cast::<Shared<P>>() };
    if shared.panicked.is_some() {
        return 0;
    }
    shared.iterations = u32::try_from(iter).unwrap_or(0);
    if shared.deadline.is_some_and(|d| Instant::now() >= d) {
        shared.deadline_hit = true;
        return 0;
    }
    1
}

/// IPOPT as the controller's solver ([`crate::horizon`]), with [`solver_options`].
impl<O: HorizonOcp + Nlp> OcpSolver<O> for Solver<O> {
    fn build(ocp: O, settings: &OcpSettings) -> crate::Result<Self> {
        Ok(Solver::new(ocp, &solver_options(settings))?)
    }

    fn ocp(&self) -> &O {
        self.nlp()
    }

    fn ocp_mut(&mut self) -> &mut O {
        self.nlp_mut()
    }

    fn point(&self) -> &Point {
        Solver::point(self)
    }

    fn ocp_and_point_mut(&mut self) -> (&O, &mut Point) {
        self.nlp_and_point_mut()
    }

    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        // Pre-built option strings: no allocation per solve.
        self.set_warm_start(warm);
        Solver::solve(self, deadline)
    }
}

/// The IPOPT options of every controller's OCP (module docs of [`crate::ipopt`], `docs/ocp.md`);
/// public so that benchmarks and peers solve exactly the controller's problem.
pub fn solver_options(s: &OcpSettings) -> Vec<(&'static str, OptionValue)> {
    vec![
        ("tol", OptionValue::Num(s.tol)),
        (
            "max_iter",
            OptionValue::Int(i32::try_from(s.max_iter).unwrap_or(i32::MAX)),
        ),
        // IPOPT stops at "acceptable" points after 15 iterations within its acceptable
        // tolerances (defaults 1e-6 overall, constraint violation 1e-2, complementarity 1e-2,
        // dual infeasibility 1e10), and also returns one when restoration fails there. The
        // controller adopts such a solve, so an acceptable point must meet the same tolerances
        // as a converged one (`tol` and IPOPT's defaults `constr_viol_tol` 1e-4, `dual_inf_tol`
        // 1, `compl_inf_tol` 1e-4): a sphere row violated by 1e-2 m² is not acceptable.
        ("acceptable_tol", OptionValue::Num(s.tol)),
        ("acceptable_constr_viol_tol", OptionValue::Num(1e-4)),
        ("acceptable_dual_inf_tol", OptionValue::Num(1.0)),
        ("acceptable_compl_inf_tol", OptionValue::Num(1e-4)),
        ("hessian_approximation", OptionValue::Str("exact".into())),
        ("nlp_scaling_method", OptionValue::Str("none".into())),
        // Warm starts: tight pushes keep the shifted point where it is; measured in the
        // IPOPT spike (docs/ocp.md) to cut iterations by half on this problem class.
        ("warm_start_bound_push", OptionValue::Num(1e-9)),
        ("warm_start_bound_frac", OptionValue::Num(1e-9)),
        ("warm_start_slack_bound_push", OptionValue::Num(1e-9)),
        ("warm_start_slack_bound_frac", OptionValue::Num(1e-9)),
        ("warm_start_mult_bound_push", OptionValue::Num(1e-9)),
        // MUMPS dominates each iteration (docs/ocp.md): skip iterative refinement and its
        // scaling pass (-30% per iteration on this problem, measured).
        ("min_refinement_steps", OptionValue::Int(0)),
        ("mumps_scaling", OptionValue::Int(0)),
        // The adaptive barrier update (quality-function oracle) cuts the worst solves of an
        // obstacle detour from 82 to 32 iterations, and the median without obstacles from 7 to 4
        // (benches/benches/ocp_closed_loop.rs, measured; docs/ocp.md).
        ("mu_strategy", OptionValue::Str("adaptive".into())),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// HS071, the classic IPOPT example: min x1 x4 (x1 + x2 + x3) + x3 s.t.
    /// x1 x2 x3 x4 >= 25, x1² + x2² + x3² + x4² = 40, 1 <= x <= 5.
    struct Hs071 {
        panic_in_objective: bool,
    }

    impl Nlp for Hs071 {
        fn sizes(&self) -> Sizes {
            Sizes {
                variables: 4,
                constraints: 2,
                jacobian_nonzeros: 8,
                hessian_nonzeros: 10,
            }
        }
        fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
            x_l.fill(1.0);
            x_u.fill(5.0);
            g_l.copy_from_slice(&[25.0, 40.0]);
            g_u.copy_from_slice(&[INFINITY, 40.0]);
        }
        fn objective(&mut self, x: &[f64]) -> f64 {
            assert!(!self.panic_in_objective, "boom");
            x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
            g[1] = x[0] * x[3];
            g[2] = x[0] * x[3] + 1.0;
            g[3] = x[0] * (x[0] + x[1] + x[2]);
        }
        fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = x[0] * x[1] * x[2] * x[3];
            g[1] = x.iter().map(|v| v * v).sum();
        }
        fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
            for k in 0..8 {
                rows[k] = (k / 4) as i32;
                cols[k] = (k % 4) as i32;
            }
        }
        fn jacobian_values(&mut self, x: &[f64], v: &mut [f64]) {
            v[..4].copy_from_slice(&[
                x[1] * x[2] * x[3],
                x[0] * x[2] * x[3],
                x[0] * x[1] * x[3],
                x[0] * x[1] * x[2],
            ]);
            for i in 0..4 {
                v[4 + i] = 2.0 * x[i];
            }
        }
        fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
            let mut k = 0;
            for r in 0..4 {
                for c in 0..=r {
                    rows[k] = r;
                    cols[k] = c;
                    k += 1;
                }
            }
        }
        fn hessian_values(&mut self, x: &[f64], s: f64, l: &[f64], v: &mut [f64]) {
            // Lower triangle row by row: (0,0) (1,0) (1,1) (2,0) (2,1) (2,2) (3,0) (3,1) (3,2) (3,3).
            v[0] = s * 2.0 * x[3] + l[1] * 2.0;
            v[1] = s * x[3] + l[0] * x[2] * x[3];
            v[2] = l[1] * 2.0;
            v[3] = s * x[3] + l[0] * x[1] * x[3];
            v[4] = l[0] * x[0] * x[3];
            v[5] = l[1] * 2.0;
            v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l[0] * x[1] * x[2];
            v[7] = s * x[0] + l[0] * x[0] * x[2];
            v[8] = s * x[0] + l[0] * x[0] * x[1];
            v[9] = l[1] * 2.0;
        }
    }

    /// min x⁴: Newton converges only linearly (x ← 2x/3), so tight tolerances take long.
    struct Quartic;

    impl Nlp for Quartic {
        fn sizes(&self) -> Sizes {
            Sizes {
                variables: 1,
                constraints: 0,
                jacobian_nonzeros: 0,
                hessian_nonzeros: 1,
            }
        }
        fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], _: &mut [f64], _: &mut [f64]) {
            x_l[0] = -INFINITY;
            x_u[0] = INFINITY;
        }
        fn objective(&mut self, x: &[f64]) -> f64 {
            x[0].powi(4)
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) {
            g[0] = 4.0 * x[0].powi(3);
        }
        fn constraints(&mut self, _: &[f64], _: &mut [f64]) {}
        fn jacobian_structure(&self, _: &mut [i32], _: &mut [i32]) {}
        fn jacobian_values(&mut self, _: &[f64], _: &mut [f64]) {}
        fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
            rows[0] = 0;
            cols[0] = 0;
        }
        fn hessian_values(&mut self, x: &[f64], s: f64, _: &[f64], v: &mut [f64]) {
            v[0] = s * 12.0 * x[0] * x[0];
        }
    }

    fn solver(panic_in_objective: bool) -> Solver<Hs071> {
        let mut s = Solver::new(Hs071 { panic_in_objective }, &[("tol", OptionValue::Num(1e-8))]).unwrap();
        s.point_mut().x.copy_from_slice(&[1.0, 5.0, 5.0, 1.0]);
        s
    }

    #[test]
    fn hs071_reaches_the_textbook_optimum_and_re_solves() {
        let mut s = solver(false);
        let r = s.solve(None);
        assert_eq!(r.status, SolveStatus::Converged, "{r:?}");
        assert!((r.objective - 17.014_017_140_2).abs() < 1e-8, "{r:?}");
        let x = s.point().x.clone();
        for (a, b) in x.iter().zip([1.0, 4.742_999_64, 3.821_149_98, 1.379_408_29]) {
            assert!((a - b).abs() < 1e-6, "{x:?}");
        }
        assert!(r.iterations > 0);
        // Warm re-solve from the optimum with its duals converges in fewer iterations.
        s.set_option("warm_start_init_point", &OptionValue::Str("yes".into()))
            .unwrap();
        let again = s.solve(None);
        assert_eq!(again.status, SolveStatus::Converged);
        assert!(again.iterations < r.iterations, "{again:?} vs {r:?}");
    }

    #[test]
    fn a_panicking_callback_stops_the_solve_and_the_solver_stays_usable() {
        let mut s = solver(true);
        let r = s.solve(None);
        assert_eq!(r.status, SolveStatus::CallbackPanicked);
        assert_eq!(s.panic_message(), Some("boom"));
        s.nlp_mut().panic_in_objective = false;
        s.point_mut().x.copy_from_slice(&[1.0, 5.0, 5.0, 1.0]);
        assert_eq!(s.solve(None).status, SolveStatus::Converged);
    }

    #[test]
    fn a_past_deadline_stops_at_the_first_iteration() {
        let mut s = solver(false);
        let r = s.solve(Some(Instant::now()));
        assert_eq!(r.status, SolveStatus::DeadlineHit);
        assert_eq!(r.iterations, 0);
    }

    #[test]
    fn dropping_a_solver_waits_for_the_solver_lock() {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, Ordering};
        let mut s = solver(false);
        assert_eq!(s.solve(None).status, SolveStatus::Converged);
        let dropped = Arc::new(AtomicBool::new(false));
        let guard = SOLVER_LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let flag = Arc::clone(&dropped);
        let h = std::thread::spawn(move || {
            drop(s);
            flag.store(true, Ordering::SeqCst);
        });
        std::thread::sleep(std::time::Duration::from_millis(200));
        assert!(
            !dropped.load(Ordering::SeqCst),
            "freed while another thread held the lock"
        );
        drop(guard);
        h.join().unwrap();
        assert!(dropped.load(Ordering::SeqCst));
    }

    #[test]
    fn the_controller_options_accept_no_point_the_real_tolerances_reject() {
        // A tolerance no iterate reaches on a problem Newton solves only linearly: with IPOPT's
        // default acceptable tolerances it ends "acceptable" after 15 iterations at 1e-6; with
        // the controller's options it runs into the iteration cap instead (issue 17, item 5).
        let s = crate::OcpSettings {
            tol: 1e-30,
            max_iter: 60,
            ..crate::OcpSettings::default()
        };
        let options = crate::solver_options(&s);
        let mut plain = Solver::new(
            Quartic,
            &[("tol", OptionValue::Num(1e-30)), ("max_iter", OptionValue::Int(60))],
        )
        .unwrap();
        plain.point_mut().x[0] = 1.0;
        let r = plain.solve(None);
        assert_eq!(r.status, SolveStatus::Acceptable, "IPOPT's defaults: {r:?}");
        let mut ours = Solver::new(Quartic, &options).unwrap();
        ours.point_mut().x[0] = 1.0;
        let r = ours.solve(None);
        assert_ne!(r.status, SolveStatus::Acceptable, "{r:?}");
    }

    #[test]
    fn a_wrong_option_is_an_error() {
        let mut s = solver(false);
        assert!(s.set_option("tol", &OptionValue::Int(1)).is_err());
        assert!(s.set_option("no_such_option", &OptionValue::Num(1.0)).is_err());
    }
}
