//! `coopgrasp.ForceProblem` and `coopgrasp.distribute`: the force distribution from numpy.
use coopgrasp_core::{
    self as core_, Contact, ContactModel, ForceProblem, FrictionModel, Grasp, Method, RobotTerms,
    MAX_CONTACTS, MAX_DOF,
};
use nalgebra::{Matrix3, Vector3, Vector6};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn};

use crate::arrays::{Int, Real1, Real2, RealDyn};
use pyo3::prelude::*;

use crate::raise;

/// The result of one force distribution.
#[pyclass(module = "coopgrasp._native", name = "Distribution", frozen)]
pub struct PyDistribution {
    /// "optimal", "infeasible", "degenerate", "not_applicable", "max_iterations", "solver_failed".
    #[pyo3(get)]
    status: String,
    /// Human-readable reason ("" when optimal).
    #[pyo3(get)]
    reason: String,
    /// Constraints in the infeasibility certificate, e.g. ["contact 2 friction facet 3"].
    #[pyo3(get)]
    conflict: Vec<String>,
    #[pyo3(get)]
    objective: f64,
    #[pyo3(get)]
    residual: f64,
    #[pyo3(get)]
    internal_force: f64,
    #[pyo3(get)]
    iterations: usize,
    forces: Array2<f64>,
    moments: Array2<f64>,
    contact_forces: Array2<f64>,
    friction_utilisation: Array1<f64>,
    torques: Vec<Array1<f64>>,
    unproducible: Option<Array1<f64>>,
}

#[pymethods]
impl PyDistribution {
    /// Returns itself when optimal; raises `coopgrasp.InfeasibleError(reason, status,
    /// conflict)` otherwise.
    fn raise_for_status(slf: PyRef<'_, Self>) -> PyResult<PyRef<'_, Self>> {
        crate::guarded("Distribution.raise_for_status", move || {
            if slf.status == "optimal" {
                return Ok(slf);
            }
            let reason = if slf.reason.is_empty() {
                slf.status.clone()
            } else {
                slf.reason.clone()
            };
            let args = (reason.clone(), slf.status.clone(), slf.conflict.clone());
            Err(crate::raise_with(slf.py(), "InfeasibleError", args, reason))
        })
    }
    /// Forces on the object, common frame, (n, 3).
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.forces.clone().into_pyarray(py)
    }
    /// Moments on the object about each contact point, common frame, (n, 3).
    #[getter]
    fn moments<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.moments.clone().into_pyarray(py)
    }
    /// Unknowns in each contact frame, (n, 6) zero-padded: (fx, fy, fz[, mz | mx, my, mz]).
    #[getter]
    fn contact_forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.contact_forces.clone().into_pyarray(py)
    }
    /// |f_t| / (μ f_n) per contact.
    #[getter]
    fn friction_utilisation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.friction_utilisation.clone().into_pyarray(py)
    }
    /// Jᵀf per robot (list of (nq_j,) arrays; empty without Jacobians).
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        self.torques
            .iter()
            .map(|t| t.clone().into_pyarray(py))
            .collect()
    }
    /// The part [F; M] of the wrench that cannot be produced: for a degenerate grasp, and for a
    /// distribution that dropped it within the settings' task tolerance; None otherwise.
    #[getter]
    fn unproducible<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.unproducible
            .as_ref()
            .map(|u| u.clone().into_pyarray(py))
    }
    fn __repr__(&self) -> String {
        format!(
            "Distribution(status={:?}, objective={:.6}, reason={:?})",
            self.status, self.objective, self.reason
        )
    }
}

pub(crate) struct Problem {
    grasp: Grasp,
    method: Method,
    nqs: Vec<usize>,
}

fn input_error(py: Python<'_>, message: String) -> PyErr {
    raise(py, "DimensionError", message)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn build_problem(
    py: Python<'_>,
    positions: &Real2<'_>,
    rotations: Option<&RealDyn<'_>>,
    mu: &RealDyn<'_>,
    jacobians: Option<Vec<Real2<'_>>>,
    tau_max: Option<Vec<Real1<'_>>>,
    tau_hat: Option<Vec<Real1<'_>>>,
    weights: Option<Vec<Real1<'_>>>,
    model: &str,
    torsion: f64,
    method: &str,
    friction: Option<&str>,
    facets: Int,
    f_min: f64,
    limit_total_torque: bool,
) -> PyResult<Problem> {
    let p = positions.as_array();
    if p.ncols() != 3 || p.nrows() == 0 {
        return Err(input_error(
            py,
            format!(
                "positions: expected shape (n, 3) with n ≥ 1, got {:?}",
                p.shape()
            ),
        ));
    }
    let n = p.nrows();
    if n > MAX_CONTACTS {
        return Err(input_error(
            py,
            format!("positions: at most {MAX_CONTACTS} contacts, got {n}"),
        ));
    }
    // The names are the core's (`ContactKind`, `Method`, `FrictionKind`); an unknown one lists
    // the valid ones.
    let unknown = |what: &str, got: &str, e: core_::UnknownName| {
        raise(py, "ModelError", format!("{what}: {e}, got {got:?}"))
    };
    let contact_kind: core_::ContactKind = model.parse().map_err(|e| unknown("model", model, e))?;
    let contact_model = ContactModel::from_kind(contact_kind, torsion);
    let method_enum: Method = method.parse().map_err(|e| unknown("method", method, e))?;
    let friction_kind = match friction {
        Some(name) => name
            .parse::<core_::FrictionKind>()
            .map_err(|e| unknown("friction", name, e))?,
        None => method_enum.default_friction(),
    };
    // Taken as a signed integer so that a negative count is this error, not an OverflowError;
    // the grasp's own check then says the supported range.
    let facets = facets.0;
    let facets = usize::try_from(facets).map_err(|_| {
        raise(
            py,
            "ModelError",
            format!("facets: a friction pyramid needs 3 to 64 facets, got {facets}"),
        )
    })?;
    let friction_model = FrictionModel::from_kind(friction_kind, facets);
    let mus = mu.as_array();
    let mu_of = |j: usize| -> PyResult<f64> {
        match mus.ndim() {
            0 => Ok(*mus.iter().next().unwrap_or(&f64::NAN)),
            1 if mus.len() == n => Ok(mus
                .as_slice()
                .map(|s| s[j])
                .unwrap_or_else(|| mus.iter().nth(j).copied().unwrap_or(f64::NAN))),
            _ => Err(input_error(
                py,
                format!(
                    "mu: expected a scalar or shape ({n},), got {:?}",
                    mus.shape()
                ),
            )),
        }
    };
    let rots = rotations.map(|r| r.as_array());
    if let Some(r) = &rots {
        if r.shape() != [n, 3, 3] {
            return Err(input_error(
                py,
                format!("rotations: expected shape ({n}, 3, 3), got {:?}", r.shape()),
            ));
        }
    }
    let mut contacts = Vec::with_capacity(n);
    for j in 0..n {
        let rotation = match &rots {
            Some(r) => Matrix3::from_fn(|a, b| r[[j, a, b]]),
            None => Matrix3::identity(),
        };
        contacts.push(Contact {
            position: Vector3::new(p[[j, 0]], p[[j, 1]], p[[j, 2]]),
            rotation,
            model: contact_model,
            mu: mu_of(j)?,
        });
    }
    let mut grasp = Grasp::new(&contacts).map_err(|e| raise(py, "ModelError", e.to_string()))?;
    grasp.friction = friction_model;
    grasp.f_min = f_min;
    let mut nqs = Vec::new();
    if let Some(jacs) = jacobians {
        if jacs.len() != n {
            return Err(input_error(
                py,
                format!(
                    "jacobians: expected {n} arrays (one per contact), got {}",
                    jacs.len()
                ),
            ));
        }
        let per = |what: &str,
                   list: &Option<Vec<Real1<'_>>>,
                   j: usize,
                   nq: usize,
                   default: f64|
         -> PyResult<[f64; MAX_DOF]> {
            let mut out = [default; MAX_DOF];
            if let Some(list) = list {
                if list.len() != n {
                    return Err(input_error(
                        py,
                        format!(
                            "{what}: expected {n} arrays (one per contact), got {}",
                            list.len()
                        ),
                    ));
                }
                let a = list[j].as_array();
                if a.len() != nq {
                    return Err(input_error(py, format!("{what}[{j}]: expected length {nq} (the columns of jacobians[{j}]), got {}", a.len())));
                }
                for (k, v) in a.iter().enumerate() {
                    out[k] = *v;
                }
            }
            Ok(out)
        };
        for (j, jac) in jacs.iter().enumerate() {
            let a = jac.as_array();
            let rows_needed = if contact_model == ContactModel::Point {
                3
            } else {
                6
            };
            if (a.nrows() != 3 && a.nrows() != 6)
                || a.nrows() < rows_needed
                || a.ncols() == 0
                || a.ncols() > MAX_DOF
            {
                return Err(input_error(py, format!("jacobians[{j}]: expected shape ({rows_needed}, nq) with 1 ≤ nq ≤ {MAX_DOF}, got {:?}", a.shape())));
            }
            let nq = a.ncols();
            let mut r = RobotTerms::new(nq).map_err(|e| raise(py, "ModelError", e.to_string()))?;
            for row in 0..a.nrows() {
                for c in 0..nq {
                    r.jacobian[(row, c)] = a[[row, c]];
                }
            }
            r.tau_max = per("tau_max", &tau_max, j, nq, f64::INFINITY)?;
            r.tau_hat = per("tau_hat", &tau_hat, j, nq, 0.0)?;
            r.weights = per("weights", &weights, j, nq, 1.0)?;
            r.limit_total_torque = limit_total_torque;
            grasp.robots[j] = Some(r);
            nqs.push(nq);
        }
        grasp
            .validate()
            .map_err(|e| raise(py, "ModelError", e.to_string()))?;
    } else if tau_max.is_some() || tau_hat.is_some() || weights.is_some() {
        return Err(raise(
            py,
            "ModelError",
            "tau_max, tau_hat and weights need jacobians".to_string(),
        ));
    }
    Ok(Problem {
        grasp,
        method: method_enum,
        nqs,
    })
}

pub(crate) fn wrench6(py: Python<'_>, w: &[f64]) -> PyResult<Vector6<f64>> {
    if w.len() != 6 {
        return Err(input_error(
            py,
            format!(
                "wrench: expected shape (6,) = [F; M], got length {}",
                w.len()
            ),
        ));
    }
    if let Some(i) = w.iter().position(|x| !x.is_finite()) {
        return Err(input_error(
            py,
            format!("wrench[{i}] is not finite ({})", w[i]),
        ));
    }
    Ok(Vector6::from_column_slice(w))
}

pub(crate) fn convert(d: &core_::Distribution, problem: &Problem) -> PyDistribution {
    let n = d.n_contacts;
    let conflict = match &d.status {
        core_::Status::Infeasible { conflict } => conflict.iter().map(|c| c.to_string()).collect(),
        _ => Vec::new(),
    };
    let unproducible = match &d.status {
        core_::Status::DegenerateGrasp { unproducible } => {
            Some(Array1::from_vec(unproducible.as_slice().to_vec()))
        }
        _ if d.unproducible != nalgebra::Vector6::zeros() => {
            Some(Array1::from_vec(d.unproducible.as_slice().to_vec()))
        }
        _ => None,
    };
    PyDistribution {
        status: d.status.name().to_string(),
        reason: if d.status.is_optimal() {
            String::new()
        } else {
            d.status.to_string()
        },
        conflict,
        objective: d.objective,
        residual: d.residual,
        internal_force: d.internal_force,
        iterations: d.iterations,
        forces: Array2::from_shape_fn((n, 3), |(j, k)| d.forces[j][k]),
        moments: Array2::from_shape_fn((n, 3), |(j, k)| d.forces[j][3 + k]),
        contact_forces: Array2::from_shape_fn((n, 6), |(j, k)| d.contact_forces[j][k]),
        friction_utilisation: Array1::from_shape_fn(n, |j| d.friction_utilisation[j]),
        torques: problem
            .nqs
            .iter()
            .enumerate()
            .map(|(j, &nq)| Array1::from_shape_fn(nq, |k| d.torques[j][k]))
            .collect(),
        unproducible,
    }
}

/// A force problem prepared once (validated and reduced) and solved for many wrenches; see
/// `coopgrasp.ForceProblem`.
#[pyclass(module = "coopgrasp._native", name = "ForceProblem")]
pub struct PyForceProblem {
    problem: Box<ForceProblem>,
    meta: Problem,
}

#[pymethods]
impl PyForceProblem {
    #[new]
    #[pyo3(signature = (positions, *, rotations=None, mu, jacobians=None, tau_max=None, model="point", method="active_set", facets=Int(4), f_min=0.0, weights=None, tau_hat=None, torsion=0.0, friction=None, limit_total_torque=false), text_signature = "(positions, *, rotations=None, mu, jacobians=None, tau_max=None, model='point', method='active_set', facets=4, f_min=0.0, weights=None, tau_hat=None, torsion=0.0, friction=None, limit_total_torque=False)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        positions: Real2<'_>,
        rotations: Option<RealDyn<'_>>,
        mu: RealDyn<'_>,
        jacobians: Option<Vec<Real2<'_>>>,
        tau_max: Option<Vec<Real1<'_>>>,
        model: &str,
        method: &str,
        facets: Int,
        f_min: f64,
        weights: Option<Vec<Real1<'_>>>,
        tau_hat: Option<Vec<Real1<'_>>>,
        torsion: f64,
        friction: Option<&str>,
        limit_total_torque: bool,
    ) -> PyResult<Self> {
        crate::guarded("ForceProblem.new", move || {
            let meta = build_problem(
                py,
                &positions,
                rotations.as_ref(),
                &mu,
                jacobians,
                tau_max,
                tau_hat,
                weights,
                model,
                torsion,
                method,
                friction,
                facets,
                f_min,
                limit_total_torque,
            )?;
            let cold = core_::Settings::builder()
                .warm_start(false)
                .build()
                .map_err(|e| raise(py, "ModelError", e.to_string()))?;
            let problem = ForceProblem::prepare_boxed(&meta.grasp, meta.method, cold)
                .map_err(|e| raise(py, "ModelError", e.to_string()))?;
            Ok(PyForceProblem { problem, meta })
        })
    }

    /// One wrench [F; M] (6,) → Distribution (cold: no warm start between calls).
    fn solve(&mut self, py: Python<'_>, wrench: Real1<'_>) -> PyResult<PyDistribution> {
        crate::guarded("ForceProblem.solve", move || {
            let w = wrench6(py, &wrench.as_array().to_vec())?;
            self.problem.set_warm_start(false);
            let d = self
                .problem
                .solve(&w)
                .map_err(|e| raise(py, "ModelError", e.to_string()))?;
            Ok(convert(d, &self.meta))
        })
    }

    /// Wrenches (N, 6) → (statuses, forces (N, n, 3), objectives (N,)), warm-started along the
    /// batch, without the GIL; every wrench is checked before any is solved.
    #[allow(clippy::type_complexity)]
    fn solve_batch<'py>(
        &mut self,
        py: Python<'py>,
        wrenches: Real2<'py>,
    ) -> PyResult<(
        Vec<String>,
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        crate::guarded("ForceProblem.solve_batch", move || {
            let ws = wrenches.as_array();
            if ws.ncols() != 6 {
                return Err(input_error(
                    py,
                    format!("wrenches: expected shape (N, 6), got {:?}", ws.shape()),
                ));
            }
            let mut list = Vec::with_capacity(ws.nrows());
            for (k, row) in ws.rows().into_iter().enumerate() {
                let w = wrench6(py, &row.to_vec())
                    .map_err(|e| input_error(py, format!("wrenches[{k}]: {}", e.value(py))))?;
                list.push(w);
            }
            let n = self.meta.grasp.contacts.len();
            let problem = &mut self.problem;
            let result = py.detach(|| {
                problem.set_warm_start(true);
                problem.reset();
                let mut statuses = Vec::with_capacity(list.len());
                let mut forces = Array3::<f64>::zeros((list.len(), n, 3));
                let mut objectives = Array1::<f64>::zeros(list.len());
                for (k, w) in list.iter().enumerate() {
                    // The wrenches are checked above and the grasp at construction: an error here
                    // is a capacity exceeded, reported for the batch.
                    let d = problem.solve(w)?;
                    statuses.push(d.status.name().to_string());
                    for j in 0..n {
                        for c in 0..3 {
                            forces[[k, j, c]] = d.forces[j][c];
                        }
                    }
                    objectives[k] = d.objective;
                }
                Ok::<_, core_::Error>((statuses, forces, objectives))
            });
            let (statuses, forces, objectives) =
                result.map_err(|e| raise(py, "ModelError", e.to_string()))?;
            Ok((
                statuses,
                forces.into_dyn().into_pyarray(py),
                objectives.into_pyarray(py),
            ))
        })
    }

    /// Number of contacts.
    #[getter]
    fn n_contacts(&self) -> usize {
        self.meta.grasp.contacts.len()
    }

    /// The method's name.
    #[getter]
    fn method(&self) -> String {
        self.meta.method.to_string()
    }

    fn __repr__(&self) -> String {
        format!(
            "ForceProblem(n_contacts={}, method={:?})",
            self.meta.grasp.contacts.len(),
            self.meta.method.to_string()
        )
    }
}

/// See `coopgrasp.distribute` (python/coopgrasp/__init__.py) for the documentation: the grasp
/// built and solved once, by this thread's solver (preparing a `ForceProblem` — its reduction
/// and a solver of its own — would cost more than the one solve).
#[pyfunction]
#[pyo3(signature = (positions, wrench, *, rotations=None, mu, jacobians=None, tau_max=None, model="point", method="active_set", facets=Int(4), f_min=0.0, weights=None, tau_hat=None, torsion=0.0, friction=None, limit_total_torque=false), text_signature = "(positions, wrench, *, rotations=None, mu, jacobians=None, tau_max=None, model='point', method='active_set', facets=4, f_min=0.0, weights=None, tau_hat=None, torsion=0.0, friction=None, limit_total_torque=False)")]
#[allow(clippy::too_many_arguments)]
pub fn distribute(
    py: Python<'_>,
    positions: Real2<'_>,
    wrench: Real1<'_>,
    rotations: Option<RealDyn<'_>>,
    mu: RealDyn<'_>,
    jacobians: Option<Vec<Real2<'_>>>,
    tau_max: Option<Vec<Real1<'_>>>,
    model: &str,
    method: &str,
    facets: Int,
    f_min: f64,
    weights: Option<Vec<Real1<'_>>>,
    tau_hat: Option<Vec<Real1<'_>>>,
    torsion: f64,
    friction: Option<&str>,
    limit_total_torque: bool,
) -> PyResult<PyDistribution> {
    crate::guarded("distribute", move || {
        let problem = build_problem(
            py,
            &positions,
            rotations.as_ref(),
            &mu,
            jacobians,
            tau_max,
            tau_hat,
            weights,
            model,
            torsion,
            method,
            friction,
            facets,
            f_min,
            limit_total_torque,
        )?;
        let w = wrench6(py, &wrench.as_array().to_vec())?;
        SOLVER.with(|s| {
            let mut s = s.borrow_mut();
            s.set_warm_start(false);
            let d = s
                .solve(&problem.grasp, &w, problem.method)
                .map_err(|e| raise(py, "ModelError", e.to_string()))?;
            Ok(convert(&d, &problem))
        })
    })
}

thread_local! {
    /// One solver per thread for `distribute`, allocated once (it is large), reused across calls.
    static SOLVER: std::cell::RefCell<Box<core_::ForceSolver>> =
        std::cell::RefCell::new(core_::ForceSolver::boxed());
}

/// Batch form: a `ForceProblem` solved for `wrenches` (N, 6) → (statuses, forces (N, n, 3),
/// objectives (N,)), warm-started along the batch, without the GIL.
#[pyfunction]
#[pyo3(signature = (positions, wrenches, *, rotations=None, mu, jacobians=None, tau_max=None, model="point", method="active_set", facets=Int(4), f_min=0.0, weights=None, tau_hat=None, torsion=0.0, friction=None, limit_total_torque=false), text_signature = "(positions, wrenches, *, rotations=None, mu, jacobians=None, tau_max=None, model='point', method='active_set', facets=4, f_min=0.0, weights=None, tau_hat=None, torsion=0.0, friction=None, limit_total_torque=False)")]
#[allow(clippy::too_many_arguments)]
#[allow(clippy::type_complexity)]
pub fn distribute_batch<'py>(
    py: Python<'py>,
    positions: Real2<'py>,
    wrenches: Real2<'py>,
    rotations: Option<RealDyn<'py>>,
    mu: RealDyn<'py>,
    jacobians: Option<Vec<Real2<'py>>>,
    tau_max: Option<Vec<Real1<'py>>>,
    model: &str,
    method: &str,
    facets: Int,
    f_min: f64,
    weights: Option<Vec<Real1<'py>>>,
    tau_hat: Option<Vec<Real1<'py>>>,
    torsion: f64,
    friction: Option<&str>,
    limit_total_torque: bool,
) -> PyResult<(
    Vec<String>,
    Bound<'py, PyArrayDyn<f64>>,
    Bound<'py, PyArray1<f64>>,
)> {
    crate::guarded("distribute_batch", move || {
        let mut problem = PyForceProblem::new(
            py,
            positions,
            rotations,
            mu,
            jacobians,
            tau_max,
            model,
            method,
            facets,
            f_min,
            weights,
            tau_hat,
            torsion,
            friction,
            limit_total_torque,
        )?;
        problem.solve_batch(py, wrenches)
    })
}
