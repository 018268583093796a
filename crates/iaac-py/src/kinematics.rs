//! `iaac._core.SrsArm`: kinematics of the 7-DOF SRS arm. Poses cross the boundary as 4×4
//! homogeneous matrices (base → TCP), joints as (7,) arrays in radians.

use iaac_core::kinematics::{JointLimits, Joints, SrsArm, SrsGeometry};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{self, flat_to_py, vector};
use crate::errors::{IntoPyResult, value_error};

fn joints(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<Joints> {
    let v = vector(parameter, obj)?;
    if v.len() != 7 {
        return Err(value_error(
            parameter,
            format!(
                "must have shape (7,) (joint angles in rad), got ({},)",
                v.len()
            ),
        ));
    }
    Ok(Joints::from_column_slice(&v))
}

/// A 4×4 homogeneous transform with a proper rotation (orthonormal to 1e-9, det +1).
pub fn pose(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<Isometry3<f64>> {
    let (flat, rows) = convert::matrix(parameter, obj, 4)?;
    if rows != 4 {
        return Err(value_error(
            parameter,
            format!("must be a 4×4 homogeneous transform, got ({rows}, 4)"),
        ));
    }
    let at = |i: usize, j: usize| flat[i * 4 + j];
    if (at(3, 0), at(3, 1), at(3, 2), at(3, 3)) != (0.0, 0.0, 0.0, 1.0) {
        return Err(value_error(parameter, "last row must be [0, 0, 0, 1]"));
    }
    let r = Matrix3::from_fn(at);
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if err > 1e-9 || r.determinant() < 0.0 {
        return Err(value_error(
            parameter,
            format!(
                "rotation part must be orthonormal with determinant +1 (to 1e-9), off by {err:.3e}"
            ),
        ));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(at(0, 3), at(1, 3), at(2, 3)),
        rotation,
    ))
}

/// A pose as a new 4×4 homogeneous matrix.
pub fn pose_to_py<'py>(py: Python<'py>, pose: &Isometry3<f64>) -> Bound<'py, PyArray2<f64>> {
    let h = pose.to_homogeneous();
    let flat: Vec<f64> = (0..16).map(|k| h[(k / 4, k % 4)]).collect();
    flat_to_py(py, flat, 4)
}

fn point_to_py<'py>(py: Python<'py>, p: &nalgebra::Point3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, p.coords.as_slice())
}

/// Kinematics of the 7-DOF SRS arm (spherical shoulder, revolute elbow, spherical wrist).
#[pyclass(name = "SrsArm", module = "iaac._core")]
pub struct PySrsArm {
    inner: SrsArm,
}

#[pymethods]
impl PySrsArm {
    #[new]
    #[pyo3(signature = (
        base_to_shoulder = SrsGeometry::PAPER_BASE_TO_SHOULDER,
        shoulder_to_elbow = SrsGeometry::PAPER_SHOULDER_TO_ELBOW,
        elbow_to_wrist = SrsGeometry::PAPER_ELBOW_TO_WRIST,
        wrist_to_flange = SrsGeometry::PAPER_WRIST_TO_FLANGE,
        lower = None,
        upper = None,
        tool = None,
    ))]
    fn new(
        base_to_shoulder: f64,
        shoulder_to_elbow: f64,
        elbow_to_wrist: f64,
        wrist_to_flange: f64,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        tool: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut geometry = SrsGeometry::new(
            base_to_shoulder,
            shoulder_to_elbow,
            elbow_to_wrist,
            wrist_to_flange,
        )
        .py()?;
        if let Some(t) = tool {
            geometry = geometry.with_tool(pose("tool", t)?).py()?;
        }
        let default = JointLimits::default();
        let lower = lower
            .map(|l| joints("lower", l))
            .transpose()?
            .unwrap_or(*default.lower());
        let upper = upper
            .map(|u| joints("upper", u))
            .transpose()?
            .unwrap_or(*default.upper());
        let limits = JointLimits::new(lower, upper).py()?;
        Ok(Self {
            inner: SrsArm::new(geometry, limits),
        })
    }

    /// Base → TCP pose (4×4) of the joint angles `q` (7,), rad.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(pose_to_py(py, &self.inner.forward(&joints("q", q)?)))
    }

    /// Joint angles (7,) reaching `target` (4×4), starting from `current` (7,): keeps the current
    /// arm angle and branch when the joint limits allow. Raises ValueError when unreachable.
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        target: &Bound<'py, PyAny>,
        current: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self
            .inner
            .inverse(&pose("target", target)?, &joints("current", current)?)
            .py()?;
        Ok(PyArray1::from_slice(py, q.as_slice()))
    }

    /// Inverse kinematics at a given arm angle `psi` (rad).
    fn inverse_with_arm_angle<'py>(
        &self,
        py: Python<'py>,
        target: &Bound<'py, PyAny>,
        psi: f64,
        current: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self
            .inner
            .inverse_with_arm_angle(&pose("target", target)?, psi, &joints("current", current)?)
            .py()?;
        Ok(PyArray1::from_slice(py, q.as_slice()))
    }

    /// The arm angle ψ (rad) of the joint angles `q`.
    fn arm_angle(&self, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self.inner.arm_angle(&joints("q", q)?))
    }

    /// The geometric Jacobian (6, 7): rows vx, vy, vz, wx, wy, wz in the base frame.
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let j = self.inner.jacobian(&joints("q", q)?);
        let flat: Vec<f64> = (0..42).map(|k| j[(k / 7, k % 7)]).collect();
        Ok(flat_to_py(py, flat, 7))
    }

    /// Position (3,) of the elbow centre.
    fn elbow<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(point_to_py(py, &self.inner.elbow(&joints("q", q)?)))
    }

    /// Position (3,) of the wrist centre.
    fn wrist_centre<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(point_to_py(py, &self.inner.wrist_centre(&joints("q", q)?)))
    }

    /// (lower, upper) joint limits, rad.
    #[getter]
    fn limits<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let l = self.inner.limits();
        (
            PyArray1::from_slice(py, l.lower().as_slice()),
            PyArray1::from_slice(py, l.upper().as_slice()),
        )
    }

    /// Shoulder-centre to flange length when stretched (the reach), m.
    #[getter]
    fn reach(&self) -> f64 {
        self.inner.geometry().reach()
    }

    /// The paper's experiment pose q = [0, 60, 0, 60, 0, 60, 0]° in radians.
    #[staticmethod]
    fn paper_pose<'py>(py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, iaac_core::kinematics::paper_pose().as_slice())
    }
}
