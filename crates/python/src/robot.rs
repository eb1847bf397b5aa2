//! `Robot`: the kinematics of `nmpc_kinematics::Robot` (paper Section 2) with NumPy arrays:
//! forward kinematics, the wrist point `p_w^ζ(q_m)` (eq. (2)), the geometric Jacobian `J_w^e`
//! (eq. (4)), `J_trans` and `J_rot` (Section 2.2), and the closed-form inverse kinematics with
//! its up to 8 labelled branches.

use crate::convert::{Source, array1, array2, pose, status_error, vector};
use nalgebra::{Vector3, Vector6};
use nmpc_decomp::status::kinematics_status;
use nmpc_kinematics::{Elbow, Shoulder, Wrist};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One inverse-kinematics solution.
#[pyclass(module = "nmpc_decomp", frozen, get_all)]
#[derive(Debug)]
pub struct IkSolution {
    /// Joint angles, rad, each in (-pi, pi] (a NumPy array of 6).
    q: PyObject,
    /// `"shoulder/elbow/wrist"`, e.g. `"front/up/no-flip"`.
    branch: String,
    /// `"front"` or `"back"`.
    shoulder: &'static str,
    /// `"up"` or `"down"`.
    elbow: &'static str,
    /// `"no-flip"` or `"flip"`.
    wrist: &'static str,
    /// The wrist is singular (`|sin q5|` tiny): `q4` was set to its offset and `q6` absorbs the
    /// rest.
    wrist_singular: bool,
    /// The solution is inside the joint position bounds.
    within_limits: bool,
}

#[pymethods]
impl IkSolution {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "IkSolution(branch={:?}, q={}, wrist_singular={}, within_limits={})",
            self.branch,
            self.q.bind(py).repr()?,
            if self.wrist_singular { "True" } else { "False" },
            if self.within_limits { "True" } else { "False" },
        ))
    }
}

/// A 6R arm with a spherical wrist (DH rows or OPW parameters, base and tool transforms, joint
/// limits).
#[pyclass(module = "nmpc_decomp", frozen)]
pub struct Robot {
    inner: nmpc_kinematics::Robot,
}

impl From<nmpc_kinematics::Robot> for Robot {
    fn from(inner: nmpc_kinematics::Robot) -> Self {
        Self { inner }
    }
}

fn arm(q: &Bound<'_, PyAny>, what: &str) -> PyResult<Vector3<f64>> {
    vector::<3>(q, what)
}

fn finite<const N: usize>(v: &nalgebra::SVector<f64, N>, what: &str) -> PyResult<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!("{what} is not finite (NaN or inf)")))
    }
}

impl Robot {
    /// The tool pose at `q`, as `nmpc_fk` gives it.
    pub fn fk_of<'py>(
        robot: &nmpc_kinematics::Robot,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q: Vector6<f64> = vector::<6>(q, "q")?;
        finite(&q, "q")?;
        array2(py, &robot.forward(&q).to_homogeneous())
    }

    /// Every real IK solution of `pose`, as `nmpc_ik` gives them, with their branches.
    pub fn ik_of(robot: &nmpc_kinematics::Robot, pose_value: &Bound<'_, PyAny>) -> PyResult<Vec<IkSolution>> {
        let py = pose_value.py();
        let goal = pose(pose_value, "pose")?;
        let all = robot
            .inverse(&goal)
            .map_err(|e| status_error(kinematics_status(&e), e.to_string()))?;
        all.iter()
            .map(|s| {
                Ok(IkSolution {
                    q: array1(py, s.q.iter().copied())?.unbind(),
                    branch: s.branch.to_string(),
                    shoulder: match s.branch.shoulder {
                        Shoulder::Front => "front",
                        Shoulder::Back => "back",
                    },
                    elbow: match s.branch.elbow {
                        Elbow::Up => "up",
                        Elbow::Down => "down",
                    },
                    wrist: match s.branch.wrist {
                        Wrist::NoFlip => "no-flip",
                        Wrist::Flip => "flip",
                    },
                    wrist_singular: s.wrist_singular,
                    within_limits: robot.limits().contains(&s.q, 0.0),
                })
            })
            .collect()
    }
}

#[pymethods]
impl Robot {
    /// A robot: `None` (the Staubli TX2-90 of the paper's Table 2), a robot file (`str` ending
    /// in `.toml`, or an `os.PathLike`), its TOML text, or a dict of the same keys
    /// (`crates/kinematics/robots/`).
    #[new]
    #[pyo3(signature = (robot = None))]
    fn new(robot: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let error = |e: nmpc_kinematics::Error| status_error(kinematics_status(&e), e.to_string());
        let inner = match Source::extract(robot)? {
            Source::Default => nmpc_kinematics::Robot::staubli_tx2_90(),
            Source::Text(text) => nmpc_kinematics::Robot::from_toml(&text).map_err(error)?,
            Source::File(path) => nmpc_kinematics::Robot::from_toml_file(path).map_err(error)?,
            Source::Table(table) => {
                let text = toml::to_string(&table).map_err(|e| PyValueError::new_err(e.to_string()))?;
                nmpc_kinematics::Robot::from_toml(&text).map_err(error)?
            }
        };
        Ok(Self { inner })
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// The joint limits: a dict of NumPy arrays `position_min`, `position_max` (rad),
    /// `velocity` (rad/s), `acceleration` (rad/s^2), `jerk` (rad/s^3).
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.inner.limits();
        let d = PyDict::new(py);
        d.set_item("position_min", array1(py, l.position_min.iter().copied())?)?;
        d.set_item("position_max", array1(py, l.position_max.iter().copied())?)?;
        d.set_item("velocity", array1(py, l.velocity.iter().copied())?)?;
        d.set_item("acceleration", array1(py, l.acceleration.iter().copied())?)?;
        d.set_item("jerk", array1(py, l.jerk.iter().copied())?)?;
        Ok(d)
    }

    /// `d_f + sqrt(a_e^2 + d_e^2)`, m: the radius around the wrist point that holds flange and
    /// tool tip whatever the wrist does, the widening of the spheres in eq. (10f).
    #[getter]
    fn wrist_reach(&self) -> f64 {
        self.inner.wrist_reach()
    }

    /// Forward kinematics: the tool pose at `q` (6 joints, rad) as a 4x4 homogeneous matrix in
    /// the world frame {w}, m.
    fn fk<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Self::fk_of(&self.inner, py, q)
    }

    /// Inverse kinematics: every real solution for the 4x4 tool pose, up to 8, in the library's
    /// branch order (shoulder, elbow, wrist), including those outside the joint bounds
    /// (`within_limits` tells). Raises `ValueError` when the pose is unreachable or not a rigid
    /// transform.
    fn ik(&self, pose: &Bound<'_, PyAny>) -> PyResult<Vec<IkSolution>> {
        Self::ik_of(&self.inner, pose)
    }

    /// The branch label of `q`, `"shoulder/elbow/wrist"`.
    fn branch(&self, q: &Bound<'_, PyAny>) -> PyResult<String> {
        let q: Vector6<f64> = vector::<6>(q, "q")?;
        finite(&q, "q")?;
        Ok(self.inner.branch(&q).to_string())
    }

    /// The wrist point `p_w^zeta(q_m)` of eq. (2), m, from the arm joints `q_m` (3, rad).
    fn wrist_point<'py>(&self, py: Python<'py>, q_m: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q_m = arm(q_m, "q_m")?;
        finite(&q_m, "q_m")?;
        array1(py, self.inner.wrist_point(&q_m).iter().copied())
    }

    /// The geometric Jacobian `J_w^e(q)` (eq. (4)), 6x6: rows 0..3 map joint rates to the tool
    /// point's velocity, rows 3..6 to the tool's angular velocity, in {w}.
    fn jacobian<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q: Vector6<f64> = vector::<6>(q, "q")?;
        finite(&q, "q")?;
        array2(py, &self.inner.jacobian(&q))
    }

    /// `J_trans(q_m) = d p_w^zeta / d q_m` (Section 2.2), 3x3: the wrist point's velocity in {w}
    /// per arm joint rate.
    fn arm_jacobian<'py>(&self, py: Python<'py>, q_m: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q_m = arm(q_m, "q_m")?;
        finite(&q_m, "q_m")?;
        array2(py, &self.inner.arm_jacobian(&q_m))
    }

    /// `J_rot(q_o)` (Section 2.2), 3x3: the flange's angular velocity relative to {m}, in {m},
    /// per wrist joint rate (`q_o`: joints 4..6, rad).
    fn wrist_jacobian<'py>(&self, py: Python<'py>, q_o: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q_o = vector::<3>(q_o, "q_o")?;
        finite(&q_o, "q_o")?;
        array2(py, &self.inner.wrist_jacobian(&q_o))
    }

    fn __repr__(&self) -> String {
        format!("Robot({:?})", self.inner.name())
    }
}
