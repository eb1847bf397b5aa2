//! Conversions at the Python boundary: NumPy arrays (or any sequence of numbers) to nalgebra
//! types and back, Python values to TOML (a configuration or a scenario given as a dict), and
//! the library's statuses to Python exceptions.

use nalgebra::{Isometry3, Matrix4, SMatrix, SVector};
use nmpc_decomp::NmpcStatus;
use nmpc_decomp::status::kinematics_status;
use nmpc_kinematics::pose_from_matrix;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;

/// The exception of a failed call with `status`: `ValueError` for bad input, `RuntimeError`
/// otherwise; `message` is the library's.
pub fn status_error(status: NmpcStatus, message: impl Into<String>) -> PyErr {
    use NmpcStatus::*;
    let message = message.into();
    let message = if message.is_empty() {
        status.text().to_string_lossy().into_owned()
    } else {
        message
    };
    match status {
        NMPC_ERR_NULL | NMPC_ERR_INVALID_INPUT | NMPC_ERR_CONFIG | NMPC_ERR_UNREACHABLE | NMPC_ERR_PLANNER => {
            PyValueError::new_err(message)
        }
        _ => PyRuntimeError::new_err(message),
    }
}

/// `value` as float64 numbers (NumPy's own conversion, `numpy.asarray(value, "float64")`): its
/// shape and its elements in row-major order; or `ValueError` naming `what`.
fn floats(value: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let numpy = value.py().import("numpy")?;
    let not_numbers = |e: PyErr| PyValueError::new_err(format!("{what}: not an array of numbers ({e})"));
    let array = numpy.call_method1("asarray", (value, "float64")).map_err(not_numbers)?;
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    let values: Vec<f64> = array
        .call_method0("ravel")?
        .call_method0("tolist")?
        .extract()
        .map_err(not_numbers)?;
    Ok((shape, values))
}

/// `value` as a vector of `N` numbers (any sequence or array of that many).
///
/// # Errors
/// `ValueError` naming `what` for another length or a value that is not a number. NaN and inf
/// pass: the library's checks refuse them with its own message.
pub fn vector<const N: usize>(value: &Bound<'_, PyAny>, what: &str) -> PyResult<SVector<f64, N>> {
    let (shape, values) = floats(value, what)?;
    if shape != [N] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected {N} numbers, got an array of shape {shape:?}"
        )));
    }
    Ok(SVector::from_column_slice(&values))
}

/// `value` as an `R x C` matrix (nested sequences or a 2-D array, row-major as NumPy's).
///
/// # Errors
/// `ValueError` naming `what` for another shape.
pub fn matrix<const R: usize, const C: usize>(value: &Bound<'_, PyAny>, what: &str) -> PyResult<SMatrix<f64, R, C>> {
    let (shape, values) = floats(value, what)?;
    if shape != [R, C] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a {R}x{C} array, got shape {shape:?}"
        )));
    }
    Ok(SMatrix::from_row_slice(&values))
}

/// A tool pose from a 4x4 homogeneous matrix (world frame {w}, metres), checked as the C ABI
/// checks it (`pose_from_matrix`: finite, a rigid transform).
///
/// # Errors
/// `ValueError` with the library's message.
pub fn pose(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Isometry3<f64>> {
    let h: Matrix4<f64> = matrix::<4, 4>(value, what)?;
    pose_from_matrix(&h).map_err(|e| status_error(kinematics_status(&e), format!("{what}: {e}")))
}

/// A NumPy array of `dtype` and `shape` from its elements in row-major order.
fn ndarray<'py, T: for<'a> IntoPyObject<'a>>(
    py: Python<'py>,
    values: Vec<T>,
    dtype: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let numpy = py.import("numpy")?;
    numpy
        .call_method1("array", (PyList::new(py, values)?, dtype))?
        .call_method1("reshape", (shape.to_vec(),))
}

/// A float64 NumPy vector.
///
/// # Errors
/// When NumPy cannot be imported.
pub fn array1<'py>(py: Python<'py>, values: impl IntoIterator<Item = f64>) -> PyResult<Bound<'py, PyAny>> {
    let values: Vec<f64> = values.into_iter().collect();
    let n = values.len();
    ndarray(py, values, "float64", &[n])
}

/// A NumPy vector of `dtype` (`"bool"`, `"uint32"`, ...).
///
/// # Errors
/// When NumPy cannot be imported.
pub fn typed1<'py, T: for<'a> IntoPyObject<'a>>(
    py: Python<'py>,
    values: Vec<T>,
    dtype: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let n = values.len();
    ndarray(py, values, dtype, &[n])
}

/// A float64 NumPy matrix from a nalgebra matrix.
///
/// # Errors
/// When NumPy cannot be imported.
pub fn array2<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> PyResult<Bound<'py, PyAny>> {
    let values: Vec<f64> = (0..R).flat_map(|i| (0..C).map(move |j| m[(i, j)])).collect();
    ndarray(py, values, "float64", &[R, C])
}

/// A float64 NumPy `(rows, N)` array from one `N`-vector per row.
///
/// # Errors
/// When NumPy cannot be imported.
pub fn rows<'py, const N: usize>(
    py: Python<'py>,
    rows: impl ExactSizeIterator<Item = SVector<f64, N>>,
) -> PyResult<Bound<'py, PyAny>> {
    let n = rows.len();
    let values: Vec<f64> = rows.flat_map(|r| r.iter().copied().collect::<Vec<_>>()).collect();
    ndarray(py, values, "float64", &[n, N])
}

/// Where a configuration, a robot or a scenario comes from.
pub enum Source {
    /// The defaults (`None`).
    Default,
    /// TOML text.
    Text(String),
    /// A file.
    File(PathBuf),
    /// A parsed table (a dict).
    Table(toml::Table),
}

impl Source {
    /// Reads `value`: `None`; a dict (the TOML keys); an `os.PathLike`; a `str`, which is a path
    /// when it has no newline and ends in `.toml`, and TOML text otherwise.
    ///
    /// # Errors
    /// `TypeError` for another type; `ValueError` for a dict value that TOML cannot hold.
    pub fn extract(value: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let Some(value) = value.filter(|v| !v.is_none()) else {
            return Ok(Self::Default);
        };
        if let Ok(dict) = value.downcast::<PyDict>() {
            return Ok(Self::Table(table(dict, "")?));
        }
        if let Ok(text) = value.downcast::<PyString>() {
            let text = text.to_str()?;
            let path_like = !text.contains('\n') && text.trim_end().ends_with(".toml");
            return Ok(if path_like {
                Self::File(PathBuf::from(text.trim()))
            } else {
                Self::Text(text.to_owned())
            });
        }
        let os = value.py().import("os")?;
        if value.is_instance(&os.getattr("PathLike")?)? {
            let path: PathBuf = os.call_method1("fspath", (value,))?.extract()?;
            return Ok(Self::File(path));
        }
        Err(PyTypeError::new_err(format!(
            "expected None, a dict, TOML text or a path, got {}",
            value.get_type().name()?
        )))
    }
}

/// A dict as a TOML table; `at` is the key path, for messages.
fn table(dict: &Bound<'_, PyDict>, at: &str) -> PyResult<toml::Table> {
    let mut out = toml::Table::new();
    for (k, v) in dict.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyValueError::new_err(format!("{at}: a key that is not a str: {k}")))?;
        let path = if at.is_empty() {
            key.clone()
        } else {
            format!("{at}.{key}")
        };
        out.insert(key, toml_value(&v, &path)?);
    }
    Ok(out)
}

/// A Python value as TOML: bool, int, float, str, list/tuple, dict, and NumPy arrays and
/// scalars (through `tolist()`).
fn toml_value(v: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v
            .extract()
            .map_err(|_| PyValueError::new_err(format!("{at}: {v} does not fit in 64 bits")))?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.downcast::<PyString>() {
        return Ok(toml::Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = v.downcast::<PyDict>() {
        return Ok(toml::Value::Table(table(d, at)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .enumerate()
            .map(|(i, item)| toml_value(&item?, &format!("{at}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    if v.hasattr("tolist")? {
        let plain = v.call_method0("tolist")?;
        if !plain.is(v) {
            return toml_value(&plain, at);
        }
    }
    Err(PyValueError::new_err(format!(
        "{at}: a {} has no TOML value",
        v.get_type().name()?
    )))
}
