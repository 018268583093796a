//! Conversions of Python arguments to the fixed-size types of iaac-core, with the checks that turn
//! bad input into a clear exception instead of a panic.

use numpy::{AllowTypeChange, PyArrayLike1, PyArrayLike2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt};

use crate::errors::{type_error, value_error};

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

/// Whether `obj` is a real number (int, float or anything with `__float__`, but not bool).
fn is_number(obj: &Bound<'_, PyAny>) -> bool {
    !obj.is_instance_of::<PyBool>()
        && (obj.is_instance_of::<PyFloat>()
            || obj.is_instance_of::<PyInt>()
            || obj.hasattr("__float__").unwrap_or(false))
}

/// A real number (int or float, not bool), finite.
pub fn scalar(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    let value = real(parameter, obj)?;
    if !value.is_finite() {
        return Err(value_error(
            parameter,
            format!("must be finite, got {value}"),
        ));
    }
    Ok(value)
}

/// A real number (int or float, not bool), infinite and NaN included (the caller's rule
/// judges them).
pub fn real(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(type_error(parameter, "a number", "bool"));
    }
    let value: f64 = if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() {
        obj.extract()?
    } else if let Ok(v) = obj
        .call_method0("__float__")
        .and_then(|f| f.extract::<f64>())
    {
        v
    } else {
        return Err(type_error(parameter, "a number", &type_name(obj)));
    };
    Ok(value)
}

/// A whole number 0 to `max` (an int or anything with `__index__`; not a bool, not a float).
pub fn index(parameter: &str, obj: &Bound<'_, PyAny>, max: u64) -> PyResult<u64> {
    if obj.is_instance_of::<PyBool>() || obj.is_instance_of::<PyFloat>() {
        return Err(type_error(parameter, "an integer", &type_name(obj)));
    }
    let n: i128 = obj
        .extract()
        .map_err(|_| type_error(parameter, "an integer", &type_name(obj)))?;
    u64::try_from(n).ok().filter(|n| *n <= max).ok_or_else(|| {
        value_error(
            parameter,
            format!("= {n} is out of range; allowed: 0 to {max}"),
        )
    })
}

/// A number applied to all six axes, or a sequence of six numbers (x, y, z, rx, ry, rz).
pub fn per_axis(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; 6]> {
    if is_number(obj) {
        return Ok([scalar(parameter, obj)?; 6]);
    }
    if obj.is_instance_of::<PyBool>() || obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(type_error(
            parameter,
            "a number or a sequence of six numbers",
            &type_name(obj),
        ));
    }
    let values = vector(parameter, obj)?;
    if values.len() != 6 {
        return Err(value_error(
            parameter,
            format!(
                "must have 6 values (one per axis x, y, z, rx, ry, rz), got {}",
                values.len()
            ),
        ));
    }
    let mut out = [0.0; 6];
    out.copy_from_slice(&values);
    Ok(out)
}

/// Like [`per_axis`], with `None` allowed (returned as `None`).
pub fn per_axis_opt(parameter: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<[f64; 6]>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => per_axis(parameter, o).map(Some),
    }
}

/// A one-dimensional array-like of numbers, non-finite ones included.
pub fn numbers(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let array: PyArrayLike1<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        type_error(
            parameter,
            "a one-dimensional sequence of numbers",
            &type_name(obj),
        )
    })?;
    Ok(array.as_array().to_vec())
}

/// A one-dimensional array-like of finite numbers.
pub fn vector(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let v = numbers(parameter, obj)?;
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(value_error(
            parameter,
            format!("element {i} must be finite, got {x}"),
        ));
    }
    Ok(v)
}

/// Six numbers out of `v`, or an error naming `parameter` with the length found.
pub fn six(parameter: &str, v: &[f64]) -> PyResult<[f64; 6]> {
    v.try_into().map_err(|_| {
        value_error(
            parameter,
            format!("must have shape (6,), got ({},)", v.len()),
        )
    })
}

/// A vector of six finite numbers.
pub fn vector6(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<iaac_core::Vector6> {
    let v = six(parameter, &vector(parameter, obj)?)?;
    Ok(iaac_core::Vector6::from_column_slice(&v))
}

/// An (N, `cols`) array-like of finite numbers, as a row-major `Vec` and its row count.
pub fn matrix(parameter: &str, obj: &Bound<'_, PyAny>, cols: usize) -> PyResult<(Vec<f64>, usize)> {
    let array: PyArrayLike2<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        type_error(
            parameter,
            &format!("a two-dimensional array of shape (N, {cols})"),
            &type_name(obj),
        )
    })?;
    let shape = array.shape();
    if shape[1] != cols {
        return Err(value_error(
            parameter,
            format!(
                "must have shape (N, {cols}), got ({}, {})",
                shape[0], shape[1]
            ),
        ));
    }
    let view = array.as_array();
    let mut out = Vec::with_capacity(shape[0] * cols);
    for (i, row) in view.rows().into_iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(value_error(
                    parameter,
                    format!("element [{i}, {j}] must be finite, got {v}"),
                ));
            }
            out.push(*v);
        }
    }
    Ok((out, shape[0]))
}

/// An axis index 0..6.
pub fn axis(parameter: &str, axis: i64) -> PyResult<usize> {
    if (0..6).contains(&axis) {
        Ok(axis as usize)
    } else {
        Err(value_error(
            parameter,
            format!("= {axis} is out of range; allowed: 0 to 5 (x, y, z, rx, ry, rz)"),
        ))
    }
}

/// Runs a batch over an (N, 6) array-like of finite numbers: `run(input_rows, output_rows)` gets
/// the input viewed as N six-vectors (without a copy when it is already a C-contiguous float64
/// array) and a fresh (N, 6) output to fill, with the GIL released. Returns the output array.
pub fn batch6<'py, F>(
    py: Python<'py>,
    parameter: &str,
    obj: &Bound<'py, PyAny>,
    run: F,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>>
where
    F: FnOnce(&[iaac_core::Vector6], &mut [iaac_core::Vector6]) + Send,
{
    let array: PyArrayLike2<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        type_error(
            parameter,
            "a two-dimensional array of shape (N, 6)",
            &type_name(obj),
        )
    })?;
    let shape = array.shape();
    let n = shape[0];
    if shape[1] != 6 {
        return Err(value_error(
            parameter,
            format!("must have shape (N, 6), got ({n}, {})", shape[1]),
        ));
    }
    let copied;
    let flat: &[f64] = match array.as_slice() {
        Ok(s) => s,
        Err(_) => {
            copied = array.as_array().iter().copied().collect::<Vec<f64>>();
            &copied
        }
    };
    if let Some(k) = flat.iter().position(|v| !v.is_finite()) {
        return Err(value_error(
            parameter,
            format!(
                "element [{}, {}] must be finite, got {}",
                k / 6,
                k % 6,
                flat[k]
            ),
        ));
    }
    let out = numpy::PyArray2::<f64>::zeros(py, [n, 6], false);
    {
        // SAFETY: `out` was just created here and is not shared with anyone else yet.
        let out_flat = unsafe { out.as_slice_mut() }.expect("a new array is contiguous");
        let input: &[iaac_core::Vector6] = bytemuck::cast_slice(flat);
        let output: &mut [iaac_core::Vector6] = bytemuck::cast_slice_mut(out_flat);
        py.detach(|| run(input, output));
    }
    Ok(out)
}

/// A row-major buffer of `cols` columns as a new (N, cols) float64 array, without copying.
pub fn flat_to_py(py: Python<'_>, flat: Vec<f64>, cols: usize) -> Bound<'_, numpy::PyArray2<f64>> {
    use numpy::IntoPyArray;
    let n = flat.len() / cols;
    numpy::ndarray::Array2::from_shape_vec((n, cols), flat)
        .expect("buffer length is a multiple of the column count")
        .into_pyarray(py)
}

/// A stamped wrench of the emulated world as Python's `(stamp_s, (6,) array)`.
pub fn stamped_wrench_to_py<'py>(
    py: Python<'py>,
    s: &iaac_engine::ring::Stamped<[f64; 6]>,
) -> (f64, Bound<'py, numpy::PyArray1<f64>>) {
    (
        s.time_ns as f64 * 1e-9,
        numpy::PyArray1::from_slice(py, &s.value),
    )
}

/// A six-vector as a new (6,) float64 array.
pub fn vector6_to_py<'py>(
    py: Python<'py>,
    v: &iaac_core::Vector6,
) -> Bound<'py, numpy::PyArray1<f64>> {
    numpy::PyArray1::from_slice(py, v.as_slice())
}
