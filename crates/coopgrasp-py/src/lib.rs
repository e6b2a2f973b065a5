//! Python bindings (`coopgrasp._native`), wrapped by the pure-Python facade in
//! `python/coopgrasp/`. Every error crosses the boundary as an exception from the hierarchy in
//! `coopgrasp/_errors.py`; nothing panics into the interpreter.
use arrays::{Int, Real1, Real2};
use coopgrasp_core as core_;
use core_::{Data, MAX_DOF};
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyType;

mod arrays;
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

/// Runs the body of a Python-facing call: a panic inside (a bug) becomes `InternalError`
/// naming the call, instead of pyo3's `PanicException`, a `BaseException` that
/// `except Exception` (and `except CoopgraspError`) does not catch. No cost when nothing panics.
pub(crate) fn guarded<T>(what: &'static str, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)) {
        Ok(result) => result,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".into());
            Err(Python::attach(|py| {
                raise(
                    py,
                    "InternalError",
                    format!(
                        "{what}: internal error (a bug in coopgrasp, please report it): {message}"
                    ),
                )
            }))
        }
    }
}

fn model_error(py: Python<'_>, e: impl std::fmt::Display) -> PyErr {
    raise(py, "ModelError", e.to_string())
}

/// `values` of `what` when all finite; otherwise a `ModelError`: finite input whose kinematics
/// or dynamics overflow (e.g. a prismatic joint at 1e300 m) gives no silent NaN.
fn finite_result<'a>(py: Python<'_>, what: &str, values: &'a [f64]) -> PyResult<&'a [f64]> {
    match values.iter().position(|x| !x.is_finite()) {
        None => Ok(values),
        Some(k) => Err(raise(
            py,
            "ModelError",
            format!(
                "{what}: the result overflows (entry {k} is {}): the state's magnitudes are beyond what the model can evaluate",
                values[k]
            ),
        )),
    }
}

/// Copies a 1-D array into a fixed buffer after checking its length and finiteness.
fn vector(py: Python<'_>, what: &'static str, x: &Real1<'_>, n: usize) -> PyResult<[f64; MAX_DOF]> {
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

fn pose_from_array(py: Python<'_>, what: &'static str, m: &Real2<'_>) -> PyResult<core_::Pose> {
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
    // The bottom row [0 0 0 1] and the rotation block: the core's one check of input poses.
    let h = nalgebra::Matrix4::from_fn(|i, j| a[[i, j]]);
    core_::spatial::check_homogeneous(&h, what).map_err(|e| model_error(py, e))?;
    let r = Matrix3::from_fn(|i, j| a[[i, j]]);
    Ok(core_::Pose::from_parts(
        Translation3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]),
        Rotation3::from_matrix_unchecked(r),
    ))
}

fn pose_to_array<'py>(py: Python<'py>, p: &core_::Pose) -> Bound<'py, PyArray2<f64>> {
    let h = p.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(i, j)| h[(i, j)]).into_pyarray(py)
}

/// Rows per worker thread below which a batch stays on one thread.
const ROWS_PER_THREAD: usize = 512;

/// Runs `f(model, data, [row of each input], out_row)` for every row of `K` state arrays of
/// shape (N, nq), without the GIL, split over the machine's cores (each worker with its own
/// `Data`); returns (N, out_len).
fn batch<const K: usize>(
    py: Python<'_>,
    model: &core_::Model,
    inputs: [(&'static str, &Real2<'_>); K],
    out_len: usize,
    f: impl Fn(&core_::Model, &mut Data, [&[f64]; K], &mut [f64]) -> Result<(), core_::Error> + Sync,
) -> PyResult<Array2<f64>> {
    let n = model.nq();
    let rows = inputs.first().map_or(0, |(_, x)| x.as_array().nrows());
    let mut views = Vec::with_capacity(K);
    for (what, x) in inputs {
        let view = x.as_array();
        if view.ncols() != n || view.nrows() != rows {
            return Err(raise(
                py,
                "DimensionError",
                format!(
                    "{what}: expected shape ({rows}, {n}), got {:?}",
                    view.shape()
                ),
            ));
        }
        if let Some(((i, j), v)) = view.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(raise(
                py,
                "DimensionError",
                format!("{what}[{i}, {j}] is not finite ({v})"),
            ));
        }
        // Contiguous row-major copies: each row is then one slice.
        views.push(view.as_standard_layout().into_owned());
    }
    let mut out = Array2::<f64>::zeros((rows, out_len));
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(rows.div_ceil(ROWS_PER_THREAD))
        .max(1);
    let chunk = rows.div_ceil(threads).max(1);
    let result = py.detach(|| {
        let out_rows = out
            .as_slice_mut()
            .expect("fresh arrays are contiguous")
            .chunks_mut((chunk * out_len).max(1));
        std::thread::scope(|scope| {
            let workers: Vec<_> = out_rows
                .enumerate()
                .map(|(c, block)| {
                    let (views, f) = (&views, &f);
                    scope.spawn(move || -> Result<(), core_::Error> {
                        let mut data = Data::new(model);
                        for (r, out_row) in block.chunks_mut(out_len.max(1)).enumerate() {
                            let k = c * chunk + r;
                            let x: [&[f64]; K] = std::array::from_fn(|i| {
                                views[i].row(k).to_slice().expect("standard layout")
                            });
                            f(model, &mut data, x, out_row)?;
                        }
                        Ok(())
                    })
                })
                .collect();
            workers
                .into_iter()
                .map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect::<Result<Vec<()>, _>>()
        })
    });
    result.map_err(|e| model_error(py, e))?;
    // Finite rows whose kinematics or dynamics overflow give no silent NaN (as the single
    // calls: `finite_result`).
    if let Some(((row, k), v)) = out.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(raise(
            py,
            "ModelError",
            format!("row {row}: the result overflows (entry {k} is {v}): the state's magnitudes are beyond what the model can evaluate"),
        ));
    }
    Ok(out)
}

fn reshape3<'py>(
    py: Python<'py>,
    out: Array2<f64>,
    a: usize,
    b: usize,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let rows = out.nrows();
    let out = out
        .into_shape_with_order((rows, a, b))
        .map_err(|e| raise(py, "DimensionError", e.to_string()))?;
    Ok(out.into_pyarray(py))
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
    /// The serial chain from link `base` to link `tip` of a URDF file; `base_pose` is
    /// `world_from_base` (4×4), as `base` is for the other builders (default: identity).
    #[staticmethod]
    #[pyo3(signature = (path, base, tip, base_pose=None))]
    fn from_urdf(
        py: Python<'_>,
        path: std::path::PathBuf,
        base: &str,
        tip: &str,
        base_pose: Option<Real2<'_>>,
    ) -> PyResult<Self> {
        crate::guarded("Model.from_urdf", move || {
            let placement = match base_pose {
                Some(b) => pose_from_array(py, "base_pose", &b)?,
                None => core_::Pose::identity(),
            };
            core_::urdf::from_urdf(&path, base, tip)
                .map(|m| Model::wrap(m.with_base(placement)))
                .map_err(|e| match e {
                    core_::urdf::UrdfError::Io { .. } => {
                        raise(py, "UrdfFileNotFoundError", e.to_string())
                    }
                    _ => raise(py, "UrdfError", e.to_string()),
                })
        })
    }

    /// The seed paper's 6-DOF arm (see docs/paper-arm.md); `base` is `world_from_base` (4×4).
    #[staticmethod]
    #[pyo3(signature = (base=None))]
    fn paper_arm(py: Python<'_>, base: Option<Real2<'_>>) -> PyResult<Self> {
        crate::guarded("Model.paper_arm", move || {
            let base = match base {
                Some(b) => pose_from_array(py, "base", &b)?,
                None => core_::Pose::identity(),
            };
            Ok(Model::wrap(core_::paper_arm_at(base)))
        })
    }

    /// A model from a modified-DH table (Khalil–Kleinfinger, seed eq. 1): `rows` (n, 14) of
    /// `[σ, γ, b, α, d, θ, r, mass, c_x, c_y, c_z, I_xx, I_yy, I_zz]` (σ 0 revolute, 1
    /// prismatic, 2 fixed; centre of mass and principal inertia about it in the row's frame);
    /// `tool` is `last_frame_from_tool` and `base` `world_from_base` (4×4 each).
    #[staticmethod]
    #[pyo3(signature = (rows, tool=None, base=None, name="mdh"))]
    fn from_mdh(
        py: Python<'_>,
        rows: Real2<'_>,
        tool: Option<Real2<'_>>,
        base: Option<Real2<'_>>,
        name: &str,
    ) -> PyResult<Self> {
        crate::guarded("Model.from_mdh", move || {
            let table = rows.as_array();
            if table.ncols() != 14 || table.nrows() == 0 {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!(
                        "rows: expected shape (n, 14) with n ≥ 1, got {:?}",
                        table.shape()
                    ),
                ));
            }
            if let Some(((i, j), x)) = table.indexed_iter().find(|(_, x)| !x.is_finite()) {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!("rows[{i}, {j}] is not finite ({x})"),
                ));
            }
            let mut b = core_::mdh::MdhBuilder::new(name);
            if let Some(base) = base {
                b = b.base(pose_from_array(py, "base", &base)?);
            }
            if let Some(tool) = tool {
                b = b.tool(pose_from_array(py, "tool", &tool)?);
            }
            for row in table.rows() {
                let mut r = [0.0; 14];
                r.iter_mut().zip(row.iter()).for_each(|(a, b)| *a = *b);
                b = b.row(&r);
            }
            b.build().map(Model::wrap).map_err(|e| model_error(py, e))
        })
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

    /// The root link of the URDF that `to_urdf` writes (the model's world frame).
    #[classattr]
    #[allow(non_snake_case)]
    fn URDF_ROOT_LINK() -> &'static str {
        core_::urdf::ROOT_LINK
    }

    /// The model as URDF text (Pinocchio, MuJoCo and RViz load it): the root link
    /// `Model.URDF_ROOT_LINK` (the world frame, the base placement in the root joints),
    /// `<joint>_link` per joint with its mass, centre of mass and inertia, limits (an unbounded
    /// revolute joint is `continuous`, an unbounded prismatic one ±1e9 m, an unbounded effort or
    /// velocity 0) and damping, and the tool frame as the link `urdf_tool_link`. Gravity is not
    /// part of URDF. `Model.from_urdf(path, Model.URDF_ROOT_LINK, model.urdf_tool_link)` loads
    /// it back.
    fn to_urdf(&self) -> String {
        core_::urdf::to_string(&self.model)
    }

    /// The tool frame's link in `to_urdf`'s text (the tool's name, unless a joint link has it).
    #[getter]
    fn urdf_tool_link(&self) -> String {
        core_::urdf::tool_link_name(&self.model)
    }

    /// Viscous joint damping (nq,) (N·m·s/rad or N·s/m; a URDF's `<dynamics damping>`, else
    /// 0): the plants apply −d·q̇ and the controller compensates it; RNEA, CRBA and the forward
    /// dynamics leave it out, as Pinocchio's do.
    #[getter]
    fn joint_damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.model.joints().iter().map(|j| j.damping).collect())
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

    /// Gravity in the world frame (m/s²).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.model.gravity.as_slice())
    }

    /// `world_from_tool` (4×4) at `q`: the model's base placement included (the base frame
    /// itself for a model built without one).
    fn fk<'py>(&mut self, py: Python<'py>, q: Real1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::guarded("Model.fk", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            let p = core_::forward_kinematics(&self.model, &mut self.data, &q[..n])
                .map_err(|e| model_error(py, e))?;
            finite_result(py, "fk", p.to_homogeneous().as_slice())?;
            Ok(pose_to_array(py, &p))
        })
    }

    /// `world_from_joint` (4×4) of every joint frame at `q`, shape (nq, 4, 4) (the base
    /// placement included).
    fn joint_placements<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        crate::guarded("Model.joint_placements", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            core_::forward_kinematics(&self.model, &mut self.data, &q[..n])
                .map_err(|e| model_error(py, e))?;
            let out = numpy::ndarray::Array3::from_shape_fn((n, 4, 4), |(k, i, j)| {
                self.data.world_from_joint[k].to_homogeneous()[(i, j)]
            });
            Ok(out.into_pyarray(py))
        })
    }

    /// Geometric Jacobian (6, nq) at the tool origin, world axes, rows [linear; angular].
    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::guarded("Model.jacobian", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            core_::jacobian(&self.model, &mut self.data, &q[..n])
                .map_err(|e| model_error(py, e))?;
            let j = &self.data.jacobian;
            finite_result(py, "jacobian", &j.as_slice()[..6 * n])?;
            Ok(Array2::from_shape_fn((6, n), |(r, c)| j[(r, c)]).into_pyarray(py))
        })
    }

    /// J̇·q̇ (6,) at the tool origin, world axes.
    fn jacobian_drift<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
        v: Real1<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.jacobian_drift", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            let v = vector(py, "v", &v, n)?;
            let d = core_::jacobian_drift(&self.model, &mut self.data, &q[..n], &v[..n])
                .map_err(|e| model_error(py, e))?;
            Ok(PyArray1::from_slice(
                py,
                finite_result(py, "jacobian_drift", d.as_slice())?,
            ))
        })
    }

    /// Inverse dynamics τ = M(q)a + C(q,v)v + g(q); `tool_wrench` (6,) is the wrench the tool
    /// applies to its environment (world axes, moment about the tool origin).
    #[pyo3(signature = (q, v, a, tool_wrench=None))]
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
        v: Real1<'py>,
        a: Real1<'py>,
        tool_wrench: Option<Real1<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.rnea", move || {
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
            Ok(PyArray1::from_slice(py, finite_result(py, "rnea", tau)?))
        })
    }

    /// Batch inverse dynamics: q, v, a of shape (N, nq) → τ (N, nq).
    fn rnea_batch<'py>(
        &self,
        py: Python<'py>,
        q: Real2<'py>,
        v: Real2<'py>,
        a: Real2<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::guarded("Model.rnea_batch", move || {
            let n = self.model.nq();
            let out = batch(
                py,
                &self.model,
                [("q", &q), ("v", &v), ("a", &a)],
                n,
                |m, d, x, out| {
                    out.copy_from_slice(core_::rnea(m, d, x[0], x[1], x[2])?);
                    Ok(())
                },
            )?;
            Ok(out.into_pyarray(py))
        })
    }

    /// Batch forward kinematics: q (N, nq) → `world_from_tool` (N, 4, 4).
    fn fk_batch<'py>(
        &self,
        py: Python<'py>,
        q: Real2<'py>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        crate::guarded("Model.fk_batch", move || {
            let out = batch(py, &self.model, [("q", &q)], 16, |m, d, x, out| {
                let h = core_::forward_kinematics(m, d, x[0])?.to_homogeneous();
                for (k, o) in out.iter_mut().enumerate() {
                    *o = h[(k / 4, k % 4)];
                }
                Ok(())
            })?;
            reshape3(py, out, 4, 4)
        })
    }

    /// Batch Jacobians: q (N, nq) → (N, 6, nq).
    fn jacobian_batch<'py>(
        &self,
        py: Python<'py>,
        q: Real2<'py>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        crate::guarded("Model.jacobian_batch", move || {
            let n = self.model.nq();
            let out = batch(py, &self.model, [("q", &q)], 6 * n, |m, d, x, out| {
                core_::jacobian(m, d, x[0])?;
                for (k, o) in out.iter_mut().enumerate() {
                    *o = d.jacobian[(k / n, k % n)];
                }
                Ok(())
            })?;
            reshape3(py, out, 6, n)
        })
    }

    /// Batch mass matrices: q (N, nq) → (N, nq, nq).
    fn crba_batch<'py>(
        &self,
        py: Python<'py>,
        q: Real2<'py>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        crate::guarded("Model.crba_batch", move || {
            let n = self.model.nq();
            let out = batch(py, &self.model, [("q", &q)], n * n, |m, d, x, out| {
                core_::crba(m, d, x[0])?;
                for (k, o) in out.iter_mut().enumerate() {
                    *o = d.mass_matrix[(k / n, k % n)];
                }
                Ok(())
            })?;
            reshape3(py, out, n, n)
        })
    }

    /// Batch gravity torques: q (N, nq) → (N, nq).
    fn gravity_torques_batch<'py>(
        &self,
        py: Python<'py>,
        q: Real2<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::guarded("Model.gravity_torques_batch", move || {
            let n = self.model.nq();
            let out = batch(py, &self.model, [("q", &q)], n, |m, d, x, out| {
                out.copy_from_slice(core_::gravity_torques(m, d, x[0])?);
                Ok(())
            })?;
            Ok(out.into_pyarray(py))
        })
    }

    /// Batch forward dynamics: q, v, τ (N, nq) → q̈ (N, nq).
    fn forward_dynamics_batch<'py>(
        &self,
        py: Python<'py>,
        q: Real2<'py>,
        v: Real2<'py>,
        tau: Real2<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::guarded("Model.forward_dynamics_batch", move || {
            let n = self.model.nq();
            let out = batch(
                py,
                &self.model,
                [("q", &q), ("v", &v), ("tau", &tau)],
                n,
                |m, d, x, out| {
                    out.copy_from_slice(core_::forward_dynamics(m, d, x[0], x[1], x[2])?);
                    Ok(())
                },
            )?;
            Ok(out.into_pyarray(py))
        })
    }

    /// Mass matrix M(q), (nq, nq).
    fn crba<'py>(&mut self, py: Python<'py>, q: Real1<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::guarded("Model.crba", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            core_::crba(&self.model, &mut self.data, &q[..n]).map_err(|e| model_error(py, e))?;
            let m = &self.data.mass_matrix;
            // (entries beyond nq are zero)
            finite_result(py, "crba", m.as_slice())?;
            Ok(Array2::from_shape_fn((n, n), |(r, c)| m[(r, c)]).into_pyarray(py))
        })
    }

    /// Nonlinear effects H(q, v) = C(q, v)v + g(q).
    fn nonlinear_effects<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
        v: Real1<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.nonlinear_effects", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            let v = vector(py, "v", &v, n)?;
            let h = core_::nonlinear_effects(&self.model, &mut self.data, &q[..n], &v[..n])
                .map_err(|e| model_error(py, e))?;
            Ok(PyArray1::from_slice(
                py,
                finite_result(py, "nonlinear_effects", h)?,
            ))
        })
    }

    /// Gravity torques g(q).
    fn gravity_torques<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.gravity_torques", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            let g = core_::gravity_torques(&self.model, &mut self.data, &q[..n])
                .map_err(|e| model_error(py, e))?;
            Ok(PyArray1::from_slice(
                py,
                finite_result(py, "gravity_torques", g)?,
            ))
        })
    }

    /// Forward dynamics: joint accelerations for torques `tau`.
    fn forward_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: Real1<'py>,
        v: Real1<'py>,
        tau: Real1<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.forward_dynamics", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            let v = vector(py, "v", &v, n)?;
            let t = vector(py, "tau", &tau, n)?;
            let a = core_::forward_dynamics(&self.model, &mut self.data, &q[..n], &v[..n], &t[..n])
                .map_err(|e| model_error(py, e))?;
            Ok(PyArray1::from_slice(
                py,
                finite_result(py, "forward_dynamics", a)?,
            ))
        })
    }

    /// Kinetic and potential energy (J).
    fn energy(&mut self, py: Python<'_>, q: Real1<'_>, v: Real1<'_>) -> PyResult<(f64, f64)> {
        crate::guarded("Model.energy", move || {
            let n = self.model.nq();
            let q = vector(py, "q", &q, n)?;
            let v = vector(py, "v", &v, n)?;
            let k = core_::kinetic_energy(&self.model, &mut self.data, &q[..n], &v[..n])
                .map_err(|e| model_error(py, e))?;
            let u = core_::potential_energy(&self.model, &mut self.data, &q[..n])
                .map_err(|e| model_error(py, e))?;
            Ok((k, u))
        })
    }

    /// Inverse kinematics of the tool frame for `target` (4×4 `world_from_tool`): from `seed`,
    /// then from up to `starts − 1` deterministic restarts spread over the limits
    /// (`start_sequence` picks the sequence); the first that reaches wins, on the seed's turn
    /// of every joint wider than 2π. Raises `UnreachableError` (with the best residuals of all
    /// starts) when none reaches it.
    #[pyo3(signature = (target, seed, *, starts=Int(32), start_sequence=Int(0)), text_signature = "($self, target, seed, *, starts=32, start_sequence=0)")]
    fn ik<'py>(
        &mut self,
        py: Python<'py>,
        target: Real2<'py>,
        seed: Real1<'py>,
        starts: Int,
        start_sequence: Int,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.ik", move || {
            let (starts, start_sequence) = (starts.0, start_sequence.0);
            let Ok(start_sequence) = u64::try_from(start_sequence) else {
                return Err(raise(
                    py,
                    "ModelError",
                    format!(
                        "ik: start_sequence must be a non-negative integer, got {start_sequence}"
                    ),
                ));
            };
            let n = self.model.nq();
            let target = pose_from_array(py, "target", &target)?;
            let seed = vector(py, "seed", &seed, n)?;
            if !(1..=10_000).contains(&starts) {
                return Err(raise(
                    py,
                    "ModelError",
                    format!("ik: starts must be 1 to 10000, got {starts}"),
                ));
            }
            let settings = core_::IkSettings {
                starts: starts as usize,
                start_sequence,
                ..core_::IkSettings::default()
            };
            match core_::ik(&self.model, &mut self.data, &target, &seed[..n], &settings) {
                Ok(sol) => Ok(PyArray1::from_slice(py, &sol.q)),
                Err(e @ core_::IkError::Unreachable { .. }) => {
                    Err(raise(py, "UnreachableError", e.to_string()))
                }
                Err(e) => Err(model_error(py, e)),
            }
        })
    }

    /// Roll–pitch–yaw `[φ, θ, ψ]` of a rotation, R = Rz(φ)Ry(θ)Rx(ψ) (seed eq. 5).
    #[staticmethod]
    fn rpy_from_rotation<'py>(
        py: Python<'py>,
        r: Real2<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::guarded("Model.rpy_from_rotation", move || {
            let a = r.as_array();
            if a.shape() != [3, 3] {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!("rotation: expected 3×3, got {:?}", a.shape()),
                ));
            }
            let m = Matrix3::from_fn(|i, j| a[[i, j]]);
            // NaN or a zero matrix has no angles: a rotation or an error, never made-up numbers.
            core_::spatial::check_rotation(&m, "rotation").map_err(|e| model_error(py, e))?;
            let v: Vector3<f64> = core_::rpy::rpy_from_rotation(&m);
            Ok(Array1::from_vec(v.as_slice().to_vec()).into_pyarray(py))
        })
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
/// Panics inside the guard (a test hook: what a bug would do), so that the tests can check
/// that a panic reaches Python as `InternalError`.
#[pyfunction]
fn _panic_for_test(message: &str) -> PyResult<()> {
    crate::guarded("_panic_for_test", move || panic!("{message}"))
}

#[pymodule]
mod _native {
    #[pymodule_export]
    use super::_panic_for_test;
    #[pymodule_export]
    use super::force::{distribute, distribute_batch, PyDistribution, PyForceProblem};
    #[pymodule_export]
    use super::sim::{_read_mcap, _rpy_from_quaternions, _run, PyController, PyPlant, PyScenario};
    #[pymodule_export]
    use super::Model;
}
