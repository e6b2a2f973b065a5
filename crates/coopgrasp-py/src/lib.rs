//! Python bindings (`coopgrasp._native`), wrapped by the pure-Python facade in
//! `python/coopgrasp/`. Every error crosses the boundary as an exception from the hierarchy in
//! `coopgrasp/_errors.py`; nothing panics into the interpreter.
use coopgrasp_core as core_;
use core_::{Data, MAX_DOF};
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};
use numpy::ndarray::{Array1, Array2};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::PyType;

mod force;
mod sim;

/// Raises `coopgrasp.<class_name>(message)`; falls back to `ValueError` if the facade is absent.
pub(crate) fn raise(py: Python<'_>, class_name: &str, message: String) -> PyErr {
    raise_with(py, class_name, message.clone(), message)
}

/// Raises `coopgrasp.<class_name>(*args)` (for exceptions with structured fields); falls back
/// to `ValueError(message)` if the facade is absent.
pub(crate) fn raise_with<A: pyo3::PyErrArguments + Send + Sync + 'static>(
    py: Python<'_>,
    class_name: &str,
    args: A,
    message: String,
) -> PyErr {
    let class = py
        .import("coopgrasp._errors")
        .and_then(|m| m.getattr(class_name))
        .and_then(|c| c.cast_into::<PyType>().map_err(Into::into));
    match class {
        Ok(class) => PyErr::from_type(class, args),
        Err(_) => pyo3::exceptions::PyValueError::new_err(message),
    }
}

fn model_error(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    raise(py, "ModelError", e.to_string())
}

/// Copies a 1-D array into a fixed buffer after checking its length and finiteness.
fn vector(
    py: Python<'_>,
    what: &'static str,
    x: &PyArrayLike1<'_, f64, AllowTypeChange>,
    n: usize,
) -> PyResult<[f64; MAX_DOF]> {
    let view = x.as_array();
    if view.len() != n {
        return Err(raise(
            py,
            "DimensionError",
            format!("{what}: expected length {n}, got {}", view.len()),
        ));
    }
    let mut out = [0.0; MAX_DOF];
    for (i, v) in view.iter().enumerate() {
        if !v.is_finite() {
            return Err(raise(
                py,
                "DimensionError",
                format!("{what}[{i}] is not finite ({v})"),
            ));
        }
        out[i] = *v;
    }
    Ok(out)
}

fn pose_from_array(
    py: Python<'_>,
    what: &'static str,
    m: &PyArrayLike2<'_, f64, AllowTypeChange>,
) -> PyResult<core_::Pose> {
    let a = m.as_array();
    if a.shape() != [4, 4] {
        return Err(raise(
            py,
            "DimensionError",
            format!(
                "{what}: expected a 4×4 homogeneous matrix, got shape {:?}",
                a.shape()
            ),
        ));
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(raise(
            py,
            "DimensionError",
            format!("{what}: contains non-finite entries"),
        ));
    }
    let r = Matrix3::from_fn(|i, j| a[[i, j]]);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6 || r.determinant() < 0.0 {
        return Err(raise(
            py,
            "ModelError",
            format!("{what}: the upper-left 3×3 block is not a rotation matrix"),
        ));
    }
    Ok(core_::Pose::from_parts(
        Translation3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]),
        Rotation3::from_matrix_unchecked(r),
    ))
}

fn pose_to_array<'py>(py: Python<'py>, p: &core_::Pose) -> Bound<'py, PyArray2<f64>> {
    let h = p.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(i, j)| h[(i, j)]).into_pyarray(py)
}

/// A robot model with its own workspace (kinematics, dynamics, IK).
#[pyclass(module = "coopgrasp._native", name = "Model")]
pub struct Model {
    model: core_::Model,
    data: Data,
}

impl Model {
    fn wrap(model: core_::Model) -> Self {
        let data = Data::new(&model);
        Model { model, data }
    }
}

#[pymethods]
impl Model {
    /// The serial chain from `base` to `tip` of a URDF file.
    #[staticmethod]
    fn from_urdf(
        py: Python<'_>,
        path: std::path::PathBuf,
        base: &str,
        tip: &str,
    ) -> PyResult<Self> {
        core_::urdf::from_urdf(&path, base, tip)
            .map(Model::wrap)
            .map_err(|e| match e {
                core_::urdf::UrdfError::Io { .. } => {
                    raise(py, "UrdfFileNotFoundError", e.to_string())
                }
                _ => raise(py, "UrdfError", e.to_string()),
            })
    }

    /// The seed paper's 6-DOF arm (see docs/paper-arm.md); `base` is `world_from_base` (4×4).
    #[staticmethod]
    #[pyo3(signature = (base=None))]
    fn paper_arm(
        py: Python<'_>,
        base: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ) -> PyResult<Self> {
        let base = match base {
            Some(b) => pose_from_array(py, "base", &b)?,
            None => core_::Pose::identity(),
        };
        Ok(Model::wrap(core_::paper_arm_at(base)))
    }

    /// Number of joints.
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq()
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.model.name.to_string()
    }

    /// Joint names, base to tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model
            .joints()
            .iter()
            .map(|j| j.name.to_string())
            .collect()
    }

    /// Lower and upper position limits, each (nq,).
    #[getter]
    fn position_limits<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let lo: Vec<f64> = self.model.joints().iter().map(|j| j.limits.lower).collect();
        let hi: Vec<f64> = self.model.joints().iter().map(|j| j.limits.upper).collect();
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// Gravity in the base frame (m/s²).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.model.gravity.as_slice())
    }

    /// `base_from_tool` (4×4) at `q`.
    fn fk<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let p = core_::forward_kinematics(&self.model, &mut self.data, &q[..n])
            .map_err(|e| model_error(py, e))?;
        Ok(pose_to_array(py, &p))
    }

    /// `base_from_joint` (4×4) of every joint frame at `q`, shape (nq, 4, 4).
    fn joint_placements<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        core_::forward_kinematics(&self.model, &mut self.data, &q[..n])
            .map_err(|e| model_error(py, e))?;
        let out = numpy::ndarray::Array3::from_shape_fn((n, 4, 4), |(k, i, j)| {
            self.data.world_from_joint[k].to_homogeneous()[(i, j)]
        });
        Ok(out.into_pyarray(py))
    }

    /// Geometric Jacobian (6, nq) at the tool origin, world axes, rows [linear; angular].
    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        core_::jacobian(&self.model, &mut self.data, &q[..n]).map_err(|e| model_error(py, e))?;
        let j = &self.data.jacobian;
        Ok(Array2::from_shape_fn((6, n), |(r, c)| j[(r, c)]).into_pyarray(py))
    }

    /// J̇·q̇ (6,) at the tool origin, world axes.
    fn jacobian_drift<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
        v: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let v = vector(py, "v", &v, n)?;
        let d = core_::jacobian_drift(&self.model, &mut self.data, &q[..n], &v[..n])
            .map_err(|e| model_error(py, e))?;
        Ok(PyArray1::from_slice(py, d.as_slice()))
    }

    /// Inverse dynamics τ = M(q)a + C(q,v)v + g(q); `tool_wrench` (6,) is the wrench the tool
    /// applies to its environment (world axes, moment about the tool origin).
    #[pyo3(signature = (q, v, a, tool_wrench=None))]
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
        v: PyArrayLike1<'py, f64, AllowTypeChange>,
        a: PyArrayLike1<'py, f64, AllowTypeChange>,
        tool_wrench: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let v = vector(py, "v", &v, n)?;
        let a = vector(py, "a", &a, n)?;
        let tau = match tool_wrench {
            None => core_::rnea(&self.model, &mut self.data, &q[..n], &v[..n], &a[..n]),
            Some(w) => {
                let w = vector(py, "tool_wrench", &w, 6)?;
                let w = nalgebra::Vector6::from_column_slice(&w[..6]);
                core_::rnea_with_tool_wrench(
                    &self.model,
                    &mut self.data,
                    &q[..n],
                    &v[..n],
                    &a[..n],
                    &w,
                )
            }
        }
        .map_err(|e| model_error(py, e))?;
        Ok(PyArray1::from_slice(py, tau))
    }

    /// Batch inverse dynamics: q, v, a of shape (N, nq) → τ (N, nq), without the GIL.
    fn rnea_batch<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike2<'py, f64, AllowTypeChange>,
        v: PyArrayLike2<'py, f64, AllowTypeChange>,
        a: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nq();
        let (q, v, a) = (q.as_array(), v.as_array(), a.as_array());
        for (what, x) in [("q", &q), ("v", &v), ("a", &a)] {
            if x.ncols() != n || x.nrows() != q.nrows() {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!(
                        "{what}: expected shape ({}, {n}), got {:?}",
                        q.nrows(),
                        x.shape()
                    ),
                ));
            }
            if x.iter().any(|x| !x.is_finite()) {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!("{what}: contains non-finite entries"),
                ));
            }
        }
        let rows = q.nrows();
        let (q, v, a) = (q.to_owned(), v.to_owned(), a.to_owned());
        let model = &self.model;
        let data = &mut self.data;
        let out = py.detach(move || {
            let mut out = Array2::<f64>::zeros((rows, n));
            let mut buf = [[0.0; MAX_DOF]; 3];
            for k in 0..rows {
                for i in 0..n {
                    buf[0][i] = q[[k, i]];
                    buf[1][i] = v[[k, i]];
                    buf[2][i] = a[[k, i]];
                }
                let tau = core_::rnea(model, data, &buf[0][..n], &buf[1][..n], &buf[2][..n])
                    .expect("checked above");
                for i in 0..n {
                    out[[k, i]] = tau[i];
                }
            }
            out
        });
        Ok(out.into_pyarray(py))
    }

    /// Mass matrix M(q), (nq, nq).
    fn crba<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        core_::crba(&self.model, &mut self.data, &q[..n]).map_err(|e| model_error(py, e))?;
        let m = &self.data.mass_matrix;
        Ok(Array2::from_shape_fn((n, n), |(r, c)| m[(r, c)]).into_pyarray(py))
    }

    /// Nonlinear effects H(q, v) = C(q, v)v + g(q).
    fn nonlinear_effects<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
        v: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let v = vector(py, "v", &v, n)?;
        let h = core_::nonlinear_effects(&self.model, &mut self.data, &q[..n], &v[..n])
            .map_err(|e| model_error(py, e))?;
        Ok(PyArray1::from_slice(py, h))
    }

    /// Gravity torques g(q).
    fn gravity_torques<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let g = core_::gravity_torques(&self.model, &mut self.data, &q[..n])
            .map_err(|e| model_error(py, e))?;
        Ok(PyArray1::from_slice(py, g))
    }

    /// Forward dynamics: joint accelerations for torques `tau`.
    fn forward_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: PyArrayLike1<'py, f64, AllowTypeChange>,
        v: PyArrayLike1<'py, f64, AllowTypeChange>,
        tau: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let v = vector(py, "v", &v, n)?;
        let t = vector(py, "tau", &tau, n)?;
        let a = core_::forward_dynamics(&self.model, &mut self.data, &q[..n], &v[..n], &t[..n])
            .map_err(|e| model_error(py, e))?;
        Ok(PyArray1::from_slice(py, a))
    }

    /// Kinetic and potential energy (J).
    fn energy(
        &mut self,
        py: Python<'_>,
        q: PyArrayLike1<'_, f64, AllowTypeChange>,
        v: PyArrayLike1<'_, f64, AllowTypeChange>,
    ) -> PyResult<(f64, f64)> {
        let n = self.model.nq();
        let q = vector(py, "q", &q, n)?;
        let v = vector(py, "v", &v, n)?;
        let k = core_::kinetic_energy(&self.model, &mut self.data, &q[..n], &v[..n])
            .map_err(|e| model_error(py, e))?;
        let u = core_::potential_energy(&self.model, &mut self.data, &q[..n])
            .map_err(|e| model_error(py, e))?;
        Ok((k, u))
    }

    /// Inverse kinematics of the tool frame for `target` (4×4 `base_from_tool`), nearest to
    /// `seed`. Raises `UnreachableError` (with the residuals) when no configuration within the
    /// limits reaches it.
    fn ik<'py>(
        &mut self,
        py: Python<'py>,
        target: PyArrayLike2<'py, f64, AllowTypeChange>,
        seed: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let target = pose_from_array(py, "target", &target)?;
        let seed = vector(py, "seed", &seed, n)?;
        match core_::ik(
            &self.model,
            &mut self.data,
            &target,
            &seed[..n],
            &core_::IkSettings::default(),
        ) {
            Ok(sol) => Ok(PyArray1::from_slice(py, &sol.q)),
            Err(e @ core_::IkError::Unreachable { .. }) => {
                Err(raise(py, "UnreachableError", e.to_string()))
            }
            Err(e) => Err(model_error(py, e)),
        }
    }

    /// Roll–pitch–yaw `[φ, θ, ψ]` of a rotation, R = Rz(φ)Ry(θ)Rx(ψ) (seed eq. 5).
    #[staticmethod]
    fn rpy_from_rotation<'py>(
        py: Python<'py>,
        r: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let a = r.as_array();
        if a.shape() != [3, 3] {
            return Err(raise(
                py,
                "DimensionError",
                format!("rotation: expected 3×3, got {:?}", a.shape()),
            ));
        }
        let m = Matrix3::from_fn(|i, j| a[[i, j]]);
        let v: Vector3<f64> = core_::rpy::rpy_from_rotation(&m);
        Ok(Array1::from_vec(v.as_slice().to_vec()).into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(name={:?}, nq={})",
            self.model.name.as_str(),
            self.model.nq()
        )
    }
}

/// The native module behind `coopgrasp`.
#[pymodule]
mod _native {
    #[pymodule_export]
    use super::force::{distribute, distribute_batch, PyDistribution};
    #[pymodule_export]
    use super::sim::{_read_mcap, _run, PyController, PyScenario};
    #[pymodule_export]
    use super::Model;
}
