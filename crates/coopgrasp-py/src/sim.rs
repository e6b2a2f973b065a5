//! Scenarios, runs, MCAP read-back, the controller and both plants, steppable from Python.
//!
//! `run` builds its numpy arrays straight from the loop's samples (those at the log rate, the
//! ones the MCAP log writes, with the log's quaternions), so `read_mcap(path) == run(...)` holds
//! array for array; `read_mcap` parses the log's JSON in the facade (`coopgrasp/_series.py`).
//! Structured results are the facade's dataclasses (`coopgrasp/_types.py`), built here by
//! keyword. Long calls run on a worker thread with the GIL released, while the calling thread
//! polls for Ctrl-C and cancels the run.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::arrays::Real2;
use coopgrasp_core::rpy;
use coopgrasp_core::spatial::{self, log_rotation};
use coopgrasp_sim::build::{describe, describe_plant, BuildError, SystemDescription};
use coopgrasp_sim::controller::{Command, Controller, Unreachable};
use coopgrasp_sim::output::LogError;
use coopgrasp_sim::plant::{self, ContactMeasurement, Plant, PlantError, PlantStep};
use coopgrasp_sim::record::Sample;
use coopgrasp_sim::run::{Progress, ProgressCounter, RunError, RunOptions};
use coopgrasp_sim::scenario::{PlantKind, Scenario, ScenarioError};
use coopgrasp_sim::state::State;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{raise, raise_with};

// ---------------------------------------------------------------------------------------------
// Errors: one exception class per kind of failure.

fn scenario_error(py: Python<'_>, e: &ScenarioError) -> PyErr {
    let args = (
        e.to_string(),
        e.file.display().to_string(),
        e.line,
        e.column,
        e.message.clone(),
    );
    raise_with(py, "ScenarioError", args, e.to_string())
}

fn internal(py: Python<'_>, message: String) -> PyErr {
    raise(py, "InternalError", message)
}

/// A robot, grasp or object of the scenario cannot be built: bad input (`ModelError`).
fn build_error(py: Python<'_>, e: &BuildError) -> PyErr {
    raise(py, "ModelError", e.to_string())
}

fn unreachable_error(py: Python<'_>, e: &Unreachable) -> PyErr {
    raise(py, "UnreachableError", e.to_string())
}

fn plant_error(py: Python<'_>, e: &PlantError) -> PyErr {
    match e {
        PlantError::Input(_) => raise(py, "DimensionError", e.to_string()),
        PlantError::Unsupported { .. } => raise(py, "ScenarioError", e.to_string()),
        PlantError::Diverged { .. } => raise(py, "SimulationError", e.to_string()),
        PlantError::Internal { .. } => internal(py, e.to_string()),
    }
}

fn run_error(py: Python<'_>, e: &RunError) -> PyErr {
    match e {
        RunError::Build(b) => build_error(py, b),
        RunError::Unreachable(u) => unreachable_error(py, u),
        RunError::Plant(p) => plant_error(py, p),
        RunError::Options(_) => raise(py, "ScenarioError", e.to_string()),
        // The plants report a diverged state and the controller a failed tick before anything
        // is logged: a non-finite value that still reaches the log is a bug (issue #15).
        RunError::Log(LogError::NonFinite { .. }) => internal(py, e.to_string()),
        RunError::Log(_) => raise(py, "LogError", e.to_string()),
        RunError::Controller { .. } => internal(py, e.to_string()),
        RunError::Interrupted { .. } => {
            pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string())
        }
    }
}

/// Builds `coopgrasp._types.<class>(**kwargs)`.
fn make<'py>(
    py: Python<'py>,
    class: &str,
    kwargs: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyAny>> {
    py.import("coopgrasp._types")?
        .getattr(class)?
        .call((), Some(kwargs))
}

/// A JSON value (from serde, never from text) as Python objects.
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for x in items {
                list.append(json_to_py(py, x)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, x) in map {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn serialise_error(py: Python<'_>, what: &str, e: serde_json::Error) -> PyErr {
    internal(py, format!("cannot serialise the {what}: {e}"))
}

// ---------------------------------------------------------------------------------------------
// Scenario.

/// A validated scenario (see docs/scenario.md).
#[pyclass(module = "coopgrasp._native", name = "Scenario")]
#[derive(Clone)]
pub struct PyScenario {
    pub(crate) inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// Loads a scenario TOML file; errors carry file, line and column.
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        crate::guarded("Scenario.load", move || {
            Scenario::load(&path)
                .map(|inner| PyScenario { inner })
                .map_err(|e| scenario_error(py, &e))
        })
    }

    /// Parses scenario TOML text.
    #[staticmethod]
    #[pyo3(signature = (text, file="<string>"))]
    fn from_toml(py: Python<'_>, text: &str, file: &str) -> PyResult<Self> {
        crate::guarded("Scenario.from_toml", move || {
            Scenario::from_toml_str(text, std::path::Path::new(file))
                .map(|inner| PyScenario { inner })
                .map_err(|e| scenario_error(py, &e))
        })
    }

    /// The embedded default scenario (the paper's simulation, scenario b).
    #[staticmethod]
    fn default() -> Self {
        PyScenario {
            inner: Scenario::default_paper(),
        }
    }

    /// Builds a scenario from a dict with the TOML file's structure (validated the same way).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<Self> {
        crate::guarded("Scenario.from_dict", move || {
            let text: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
            let mut value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
                raise(
                    py,
                    "ScenarioError",
                    format!("<dict>: not JSON-like data: {e}"),
                )
            })?;
            // None means "absent" (TOML has no null).
            drop_nulls(&mut value);
            let toml_text = toml::to_string(&value).map_err(|e| {
                scenario_error(
                    py,
                    &ScenarioError {
                        file: "<dict>".into(),
                        line: 0,
                        column: 0,
                        message: format!("cannot express as a scenario: {e}"),
                    },
                )
            })?;
            Scenario::from_toml_str(&toml_text, std::path::Path::new("<dict>"))
                .map(|inner| PyScenario { inner })
                .map_err(|mut e| {
                    // A line of TOML text the caller never saw says nothing: name the dict's key.
                    if let Some(path) = dict_path_at(&toml_text, e.line) {
                        e.message = format!("{path}: {}", e.message);
                        (e.line, e.column) = (0, 0);
                    }
                    scenario_error(py, &e)
                })
        })
    }

    /// The scenario as a dict (the TOML file's structure, every default filled in).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Scenario.to_dict", move || {
            let v = serde_json::to_value(&self.inner)
                .map_err(|e| serialise_error(py, "scenario", e))?;
            json_to_py(py, &v)
        })
    }

    /// The scenario as TOML text.
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        crate::guarded("Scenario.to_toml", move || {
            toml::to_string(&self.inner).map_err(|e| raise(py, "ScenarioError", e.to_string()))
        })
    }

    /// Name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Robot names.
    #[getter]
    fn robots(&self) -> Vec<String> {
        self.inner.robots.iter().map(|r| r.name.clone()).collect()
    }

    /// The scenario's plant: "model" or "rapier".
    #[getter]
    fn plant(&self) -> &'static str {
        self.inner.simulation.plant.name()
    }

    /// Time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.simulation.dt.0
    }

    /// Reachability and force feasibility along the trajectory (`coopgrasp check`): a
    /// `coopgrasp.CheckReport`.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Scenario.check", move || {
            let s = self.inner.clone();
            let report = py
                .detach(move || coopgrasp_sim::run::check(&s))
                .map_err(|e| run_error(py, &e))?;
            let types = py.import("coopgrasp._types")?;
            let finding = |x: &Option<(f64, String)>| -> PyResult<Bound<'py, PyAny>> {
                match x {
                    None => Ok(py.None().into_bound(py)),
                    Some((t, reason)) => types.getattr("Finding")?.call1((*t, reason.as_str())),
                }
            };
            let d = PyDict::new(py);
            d.set_item("ok", report.ok())?;
            d.set_item("samples", report.samples)?;
            d.set_item("first_unreachable", finding(&report.first_unreachable)?)?;
            d.set_item("first_infeasible", finding(&report.first_infeasible)?)?;
            match &report.min_singular_value {
                None => d.set_item("min_singular_value", py.None())?,
                Some((sigma, t, robot)) => d.set_item(
                    "min_singular_value",
                    types
                        .getattr("SingularValue")?
                        .call1((*sigma, *t, robot.as_str()))?,
                )?,
            }
            let margin = |x: &Option<(f64, f64)>| -> PyResult<Bound<'py, PyAny>> {
                match x {
                    None => Ok(py.None().into_bound(py)),
                    Some((scale, t)) => types.getattr("Margin")?.call1((*scale, *t)),
                }
            };
            d.set_item("required_mu_scale", margin(&report.required_mu_scale)?)?;
            d.set_item("max_mass_scale", margin(&report.max_mass_scale)?)?;
            make(py, "CheckReport", &d)
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, robots={}, plant={:?})",
            self.inner.name,
            self.inner.robots.len(),
            self.inner.simulation.plant.name()
        )
    }
}

/// The dotted path (`robots.0.contact.mu`) of the key on 1-based `line` of TOML text written by
/// `toml::to_string`, from the table headers above it; None where the line holds no key.
fn dict_path_at(toml_text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = toml_text.lines().collect();
    let key = lines.get(line.checked_sub(1)?)?.split('=').next()?.trim();
    if key.is_empty() || key.starts_with('[') {
        return None;
    }
    let mut table: Vec<String> = Vec::new();
    let mut counts: Vec<(String, usize)> = Vec::new();
    for text in &lines[..line - 1] {
        let text = text.trim();
        if let Some(name) = text.strip_prefix("[[").and_then(|t| t.strip_suffix("]]")) {
            let n = match counts.iter_mut().find(|(k, _)| k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.to_string(), 0));
                    0
                }
            };
            table = vec![format!("{name}.{n}")];
        } else if let Some(name) = text.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
            // A sub-table of the last array item (`[robots.contact]`) keeps its index.
            match counts
                .iter()
                .find(|(k, _)| name.starts_with(&format!("{k}.")))
            {
                Some((k, n)) => table = vec![format!("{k}.{n}{}", &name[k.len()..])],
                None => table = vec![name.to_string()],
            }
        }
    }
    table.push(key.to_string());
    Some(table.join("."))
}

fn drop_nulls(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(map) => {
            map.retain(|_, x| !x.is_null());
            map.values_mut().for_each(drop_nulls);
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(drop_nulls),
        _ => {}
    }
}

fn plant_kind(py: Python<'_>, plant: Option<&str>, s: &Scenario) -> PyResult<PlantKind> {
    plant.map_or(Ok(s.simulation.plant), |p| {
        p.parse()
            .map_err(|e| raise(py, "ScenarioError", format!("plant: {e}")))
    })
}

// ---------------------------------------------------------------------------------------------
// Runs.

/// Runs `f` on a worker thread with the GIL released; the calling thread polls for signals
/// every 20 ms and sets `cancel` on Ctrl-C, and, given a `progress` counter, writes a line to
/// Python's `sys.stderr` at every tenth of the run (so that a notebook shows it too).
fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: Arc<AtomicBool>,
    progress: Option<Arc<ProgressCounter>>,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|scope| {
        let worker = scope.spawn(f);
        let mut interrupted = None;
        let mut next_tenth = 1;
        let wall = std::time::Instant::now();
        let mut show = |py: Python<'_>| -> PyResult<()> {
            let Some(counter) = &progress else {
                return Ok(());
            };
            let (done, total) = (
                counter.done.load(Ordering::Relaxed),
                counter.total.load(Ordering::Relaxed),
            );
            while total > 0 && next_tenth <= 10 && done * 10 >= next_tenth * total {
                let line = format!(
                    "coopgrasp.run: {:>3} % ({done} of {total} steps, {:.1} s wall)\n",
                    next_tenth * 10,
                    wall.elapsed().as_secs_f64()
                );
                let stderr = py.import("sys")?.getattr("stderr")?;
                stderr.call_method1("write", (line,))?;
                stderr.call_method0("flush")?;
                next_tenth += 1;
            }
            Ok(())
        };
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(20)));
            // A closed or missing sys.stderr does not stop the run.
            let _ = show(py);
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        let out = py.detach(|| worker.join());
        if out.is_ok() && interrupted.is_none() {
            let _ = show(py);
        }
        match (interrupted, out) {
            (Some(e), _) => Err(e),
            (None, Ok(x)) => Ok(x),
            (None, Err(_)) => Err(internal(py, "the simulation thread panicked".into())),
        }
    })
}

/// Runs a scenario and returns its `coopgrasp.Run`, built from the loop's samples at the log
/// rate (the samples the MCAP log writes).
#[pyfunction]
#[pyo3(signature = (scenario, plant=None, duration=None, mcap=None, progress=false, reproducible=false))]
pub fn _run<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    plant: Option<&str>,
    duration: Option<f64>,
    mcap: Option<std::path::PathBuf>,
    progress: bool,
    reproducible: bool,
) -> PyResult<Bound<'py, PyAny>> {
    crate::guarded("run", move || {
        let mut s = scenario.inner.clone();
        s.simulation.plant = plant_kind(py, plant, &s)?;
        if let Some(d) = duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!("duration must be a positive number of seconds, got {d}"),
                ));
            }
        }
        // Built here too (cheap) for the arm models the tool frames need; the same description
        // `run_with` builds from the same scenario.
        let description = describe(&s).map_err(|e| build_error(py, &e))?;
        let cancel = Arc::new(AtomicBool::new(false));
        let counter = progress.then(|| Arc::new(ProgressCounter::default()));
        // Only the logged samples are kept (RunOptions::log_rate = None: the scenario's rate).
        let options = RunOptions {
            duration,
            mcap,
            keep_every: coopgrasp_sim::run::log_stride(&s, None),
            reproducible,
            progress: counter.clone().map_or(Progress::Off, Progress::Counter),
            cancel: Some(cancel.clone()),
            ..Default::default()
        };
        let s2 = s.clone();
        let result = interruptible(py, cancel, counter, move || {
            coopgrasp_sim::run::run_with(&s2, &options)
        })?
        .map_err(|e| run_error(py, &e))?;
        let logged: Vec<&Sample> = result.samples.iter().collect();
        let kwargs = run_fields(py, &description, &s, &logged)?;
        let summary_json =
            serde_json::to_value(&result.summary).map_err(|e| serialise_error(py, "summary", e))?;
        let scenario_json =
            serde_json::to_value(&s).map_err(|e| serialise_error(py, "scenario", e))?;
        let summary = py
            .import("coopgrasp._types")?
            .getattr("RunSummary")?
            .call_method1("_from_json", (json_to_py(py, &summary_json)?,))?;
        kwargs.set_item("summary", summary)?;
        kwargs.set_item("scenario", json_to_py(py, &scenario_json)?)?;
        kwargs.set_item("complete", true)?;
        py.import("coopgrasp._series")?
            .getattr("Run")?
            .call((), Some(&kwargs))
    })
}

/// [yaw, pitch, roll] of the unit quaternion (x, y, z, w), through its rotation matrix: what
/// both `run` and `read_mcap` report, so that the two agree exactly.
fn rpy_of_quaternion(x: f64, y: f64, z: f64, w: f64) -> Vector3<f64> {
    let q = UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z));
    rpy::rpy_from_rotation(q.to_rotation_matrix().matrix())
}

/// Columns of the run's arrays, filled sample by sample.
#[derive(Default)]
struct Columns {
    time: Vec<f64>,
    position_desired: Vec<f64>,
    position: Vec<f64>,
    orientation_desired: Vec<f64>,
    orientation: Vec<f64>,
    rpy_desired: Vec<f64>,
    rpy: Vec<f64>,
    position_error: Vec<f64>,
    orientation_error: Vec<f64>,
    object_force: Vec<f64>,
    planned_forces: Vec<f64>,
    planned_moments: Vec<f64>,
    actual_forces: Vec<f64>,
    normal_force: Vec<f64>,
    friction_utilisation: Vec<f64>,
    measured_moments: Vec<f64>,
    measured_tangential_force: Vec<f64>,
    slip_speed: Vec<f64>,
    slip_distance: Vec<f64>,
    in_contact: Vec<bool>,
    status: Vec<String>,
    reason: Vec<String>,
    iterations: Vec<i64>,
    objective: Vec<f64>,
    solve_time_us: Vec<f64>,
    unproducible: Vec<f64>,
}

fn push3(out: &mut Vec<f64>, v: &Vector3<f64>) {
    out.extend_from_slice(v.as_slice());
}

fn push_quaternion(out: &mut Vec<f64>, r: &Matrix3<f64>) -> Vector3<f64> {
    // As the MCAP writer computes them.
    let q = coopgrasp_sim::output::mcap::log_quaternion(r);
    out.extend_from_slice(&[q.i, q.j, q.k, q.w]);
    rpy_of_quaternion(q.i, q.j, q.k, q.w)
}

/// The first non-finite entry of `data` (rows of `per_sample` entries), as an error naming
/// `field` and the time: what the MCAP writer refuses to log.
fn check_finite(
    py: Python<'_>,
    field: &str,
    data: &[f64],
    per_sample: usize,
    time: &[f64],
) -> PyResult<()> {
    match data.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => {
            let t = time.get(i / per_sample.max(1)).copied().unwrap_or(f64::NAN);
            Err(raise(
                py,
                "SimulationError",
                format!("non-finite value in {field} at t = {t:.3} s"),
            ))
        }
    }
}

/// The keyword arguments of `Run` (every series) from the logged samples.
fn run_fields<'py>(
    py: Python<'py>,
    description: &SystemDescription,
    scenario: &Scenario,
    samples: &[&Sample],
) -> PyResult<Bound<'py, PyDict>> {
    let n = samples.len();
    let r = description.arms.len();
    let mut c = Columns::default();
    let nq: Vec<usize> = description.arms.iter().map(|a| a.model.nq()).collect();
    let mut joints: Vec<[Vec<f64>; 3]> = nq.iter().map(|_| Default::default()).collect();
    let mut joint_positions: Vec<Vec<f64>> = vec![Vec::new(); r];
    let mut tool_positions: Vec<Vec<f64>> = vec![Vec::new(); r];
    let mut data: Vec<coopgrasp_core::Data> = description
        .arms
        .iter()
        .map(|a| coopgrasp_core::Data::new(&a.model))
        .collect();
    for s in samples {
        if s.q.len() != r || s.contacts.len() != r || s.planned.len() != r || s.torques.len() != r {
            return Err(internal(
                py,
                format!("sample at t = {:.3} s: expected {r} robots", s.t),
            ));
        }
        let ns = (s.t * 1e9).round().max(0.0) as u64;
        c.time.push(ns as f64 * 1e-9);
        let desired_r = rpy::rotation_from_rpy(s.rpy_desired);
        push3(&mut c.position_desired, &s.position_desired);
        push3(&mut c.position, &s.position);
        let e = push_quaternion(&mut c.orientation_desired, &desired_r);
        push3(&mut c.rpy_desired, &e);
        let e = push_quaternion(&mut c.orientation, &s.rotation);
        push3(&mut c.rpy, &e);
        push3(&mut c.position_error, &(s.position_desired - s.position));
        push3(
            &mut c.orientation_error,
            &log_rotation(&(desired_r * s.rotation.transpose())),
        );
        push3(
            &mut c.object_force,
            &s.wrench.fixed_rows::<3>(0).into_owned(),
        );
        for (planned, m) in s.planned.iter().zip(&s.contacts) {
            let m: &ContactMeasurement = m;
            push3(
                &mut c.planned_forces,
                &planned.fixed_rows::<3>(0).into_owned(),
            );
            push3(
                &mut c.planned_moments,
                &planned.fixed_rows::<3>(3).into_owned(),
            );
            push3(
                &mut c.actual_forces,
                &m.force.fixed_rows::<3>(0).into_owned(),
            );
            push3(
                &mut c.measured_moments,
                &m.force.fixed_rows::<3>(3).into_owned(),
            );
            c.normal_force.push(m.normal_force);
            c.friction_utilisation.push(m.friction_utilisation);
            c.measured_tangential_force.push(m.tangential_force);
            c.slip_speed.push(m.slip_speed);
            c.slip_distance.push(m.slip_distance);
            c.in_contact.push(m.in_contact);
        }
        c.status.push(s.status.name().to_string());
        c.reason.push(if s.status.is_optimal() {
            String::new()
        } else {
            s.status.to_string()
        });
        c.iterations.push(s.iterations as i64);
        c.objective.push(s.objective);
        c.solve_time_us.push(s.solve_time * 1e6);
        c.unproducible.extend_from_slice(s.unproducible.as_slice());
        for (j, arm) in description.arms.iter().enumerate() {
            let (q, v, tau) = (&s.q[j], &s.v[j], &s.torques[j]);
            if q.len() != nq[j] || v.len() != nq[j] || tau.len() != nq[j] {
                return Err(internal(
                    py,
                    format!(
                        "sample at t = {:.3} s: robot {j} has not {} joints",
                        s.t, nq[j]
                    ),
                ));
            }
            joints[j][0].extend_from_slice(q);
            joints[j][1].extend_from_slice(v);
            joints[j][2].extend_from_slice(tau);
            // The frames of `/tf`, as the MCAP writer computes them.
            coopgrasp_core::forward_kinematics(&arm.model, &mut data[j], q).map_err(|e| {
                internal(
                    py,
                    format!(
                        "forward kinematics of {} at t = {:.3} s: {e}",
                        arm.name, s.t
                    ),
                )
            })?;
            for i in 0..nq[j] {
                push3(
                    &mut joint_positions[j],
                    &data[j].world_from_joint[i].translation.vector,
                );
            }
            push3(
                &mut tool_positions[j],
                &data[j].world_from_tool.translation.vector,
            );
        }
    }
    let time = &c.time;
    for (field, values, width) in [
        ("position_desired", &c.position_desired, 3),
        ("position", &c.position, 3),
        ("orientation_error", &c.orientation_error, 3),
        ("object_force", &c.object_force, 3),
        ("planned_forces", &c.planned_forces, 3 * r),
        ("planned_moments", &c.planned_moments, 3 * r),
        ("actual_forces", &c.actual_forces, 3 * r),
        ("measured_moments", &c.measured_moments, 3 * r),
        ("normal_force", &c.normal_force, r),
        ("friction_utilisation", &c.friction_utilisation, r),
        ("measured_tangential_force", &c.measured_tangential_force, r),
        ("slip_speed", &c.slip_speed, r),
        ("slip_distance", &c.slip_distance, r),
        ("objective", &c.objective, 1),
        ("solve_time_us", &c.solve_time_us, 1),
        ("unproducible", &c.unproducible, 6),
    ] {
        check_finite(py, field, values, width, time)?;
    }
    for (j, arm) in description.arms.iter().enumerate() {
        for (k, what) in ["q", "v", "torques"].iter().enumerate() {
            check_finite(
                py,
                &format!("{what} of {}", arm.name),
                &joints[j][k],
                nq[j],
                time,
            )?;
        }
    }
    let shape = |e: numpy::ndarray::ShapeError| internal(py, format!("run arrays: {e}"));
    let a1 = |v: Vec<f64>| Array1::from_vec(v).into_pyarray(py);
    let a2 = |v: Vec<f64>, w: usize| -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(Array2::from_shape_vec((n, w), v)
            .map_err(shape)?
            .into_pyarray(py))
    };
    let a3 = |v: Vec<f64>, a: usize, b: usize| -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        Ok(Array3::from_shape_vec((n, a, b), v)
            .map_err(shape)?
            .into_pyarray(py))
    };
    let np = py.import("numpy")?;
    let strings = |v: Vec<String>| -> PyResult<Bound<'py, PyAny>> {
        let kw = PyDict::new(py);
        kw.set_item("dtype", "str")?;
        np.call_method("array", (PyList::new(py, v)?,), Some(&kw))
    };
    let d = PyDict::new(py);
    d.set_item("time", a1(c.time.clone()))?;
    d.set_item("position_desired", a2(c.position_desired, 3)?)?;
    d.set_item("position", a2(c.position, 3)?)?;
    d.set_item("orientation_desired", a2(c.orientation_desired, 4)?)?;
    d.set_item("orientation", a2(c.orientation, 4)?)?;
    d.set_item("rpy_desired", a2(c.rpy_desired, 3)?)?;
    d.set_item("rpy", a2(c.rpy, 3)?)?;
    d.set_item("position_error", a2(c.position_error, 3)?)?;
    d.set_item("orientation_error", a2(c.orientation_error, 3)?)?;
    d.set_item("object_force", a2(c.object_force, 3)?)?;
    // The measured force and its normal part and utilisation appear twice in the log
    // (`/contacts` and `/contacts/actual`); they are the same numbers.
    d.set_item("planned_forces", a3(c.planned_forces, r, 3)?)?;
    d.set_item("planned_moments", a3(c.planned_moments, r, 3)?)?;
    d.set_item("actual_forces", a3(c.actual_forces.clone(), r, 3)?)?;
    d.set_item("normal_force", a2(c.normal_force.clone(), r)?)?;
    d.set_item(
        "friction_utilisation",
        a2(c.friction_utilisation.clone(), r)?,
    )?;
    d.set_item("measured_forces", a3(c.actual_forces, r, 3)?)?;
    d.set_item("measured_moments", a3(c.measured_moments, r, 3)?)?;
    d.set_item("measured_normal_force", a2(c.normal_force, r)?)?;
    d.set_item(
        "measured_tangential_force",
        a2(c.measured_tangential_force, r)?,
    )?;
    d.set_item(
        "measured_friction_utilisation",
        a2(c.friction_utilisation, r)?,
    )?;
    d.set_item("slip_speed", a2(c.slip_speed, r)?)?;
    d.set_item("slip_distance", a2(c.slip_distance, r)?)?;
    d.set_item(
        "in_contact",
        Array2::from_shape_vec((n, r), c.in_contact)
            .map_err(shape)?
            .into_pyarray(py),
    )?;
    d.set_item("status", strings(c.status)?)?;
    d.set_item("reason", strings(c.reason)?)?;
    d.set_item(
        "iterations",
        Array1::from_vec(c.iterations).into_pyarray(py),
    )?;
    d.set_item("objective", a1(c.objective))?;
    d.set_item("solve_time_us", a1(c.solve_time_us))?;
    d.set_item("unproducible", a2(c.unproducible, 6)?)?;
    let (q, v, tau) = (PyList::empty(py), PyList::empty(py), PyList::empty(py));
    let (jp, tp) = (PyList::empty(py), PyList::empty(py));
    for (j, [qj, vj, tj]) in joints.into_iter().enumerate() {
        q.append(a2(qj, nq[j])?)?;
        v.append(a2(vj, nq[j])?)?;
        tau.append(a2(tj, nq[j])?)?;
        jp.append(a3(std::mem::take(&mut joint_positions[j]), nq[j], 3)?)?;
        tp.append(a2(std::mem::take(&mut tool_positions[j]), 3)?)?;
    }
    d.set_item("q", q)?;
    d.set_item("v", v)?;
    d.set_item("torques", tau)?;
    d.set_item("joint_positions", jp)?;
    d.set_item("tool_positions", tp)?;
    let names: Vec<String> = description.arms.iter().map(|a| a.name.clone()).collect();
    d.set_item("robots", names)?;
    let joint_names: Vec<Vec<String>> = description
        .arms
        .iter()
        .map(|a| {
            a.model
                .joints()
                .iter()
                .map(|jt| jt.name.as_str().to_string())
                .collect()
        })
        .collect();
    d.set_item("joint_names", joint_names)?;
    let bases = PyList::empty(py);
    for robot in &scenario.robots {
        bases.append(a1(robot.base_xyz.iter().map(|x| x.0).collect()))?;
    }
    d.set_item("bases", bases)?;
    Ok(d)
}

/// [yaw, pitch, roll] (N, 3) of unit quaternions (N, 4) ordered (x, y, z, w), as `run` computes
/// them (for `read_mcap`).
#[pyfunction]
pub fn _rpy_from_quaternions<'py>(
    py: Python<'py>,
    q: Real2<'py>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    crate::guarded("rpy_from_quaternions", move || {
        let a = q.as_array();
        if a.ncols() != 4 {
            return Err(raise(
                py,
                "DimensionError",
                format!("quaternions: expected shape (N, 4), got {:?}", a.shape()),
            ));
        }
        let out = Array2::from_shape_fn((a.nrows(), 3), |(i, k)| {
            rpy_of_quaternion(a[[i, 0]], a[[i, 1]], a[[i, 2]], a[[i, 3]])[k]
        });
        Ok(out.into_pyarray(py))
    })
}

type Messages = Vec<(String, u64, String)>;

/// Reads an MCAP log: (messages, summary JSON or None, scenario JSON or None, complete).
#[pyfunction]
pub fn _read_mcap(
    py: Python<'_>,
    path: std::path::PathBuf,
) -> PyResult<(Messages, Option<String>, Option<String>, bool)> {
    crate::guarded("read_mcap", move || {
        if !path.exists() {
            return Err(raise(
                py,
                "LogFileNotFoundError",
                format!("{}: no such file", path.display()),
            ));
        }
        let contents = py
            .detach(|| coopgrasp_sim::output::read_log(&path))
            .map_err(|e| raise(py, "LogError", format!("{}: {e}", path.display())))?;
        Ok((
            contents
                .messages
                .into_iter()
                .map(|m| (m.topic, m.log_time, m.data))
                .collect(),
            contents.summary,
            contents.scenario,
            contents.complete,
        ))
    })
}

// ---------------------------------------------------------------------------------------------
// States.

fn field<'py, T>(py: Python<'py>, obj: &Bound<'py, PyAny>, key: &str) -> PyResult<T>
where
    T: for<'a> pyo3::FromPyObject<'a, 'py>,
    for<'a> <T as pyo3::FromPyObject<'a, 'py>>::Error: Into<PyErr>,
{
    let value = obj.getattr(key).map_err(|_| {
        raise(
            py,
            "DimensionError",
            format!("state: missing field {key:?}"),
        )
    })?;
    // Accept numpy arrays by going through lists.
    let value = if value.hasattr("tolist")? {
        value.call_method0("tolist")?
    } else {
        value
    };
    value.extract::<T>().map_err(|e| {
        let e: PyErr = e.into();
        raise(py, "DimensionError", format!("state.{key}: {e}"))
    })
}

fn vec3(py: Python<'_>, obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Vector3<f64>> {
    let v: Vec<f64> = field(py, obj, key)?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(raise(
            py,
            "DimensionError",
            format!("state.{key}: expected 3 finite numbers, got {v:?}"),
        ));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// Reads a `coopgrasp.State` (any object with its fields) for arms of `nq` joints, checking
/// shapes, finiteness and the rotation.
fn read_state(py: Python<'_>, obj: &Bound<'_, PyAny>, nq: &[usize]) -> PyResult<State> {
    let t: f64 = field(py, obj, "t")?;
    if !t.is_finite() {
        return Err(raise(py, "DimensionError", "state.t is not finite".into()));
    }
    let q: Vec<Vec<f64>> = field(py, obj, "q")?;
    let v: Vec<Vec<f64>> = field(py, obj, "v")?;
    for (what, x) in [("q", &q), ("v", &v)] {
        if x.len() != nq.len() {
            return Err(raise(
                py,
                "DimensionError",
                format!(
                    "state.{what}: expected {} robots, got {}",
                    nq.len(),
                    x.len()
                ),
            ));
        }
        for (j, (row, n)) in x.iter().zip(nq).enumerate() {
            if row.len() != *n {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!("state.{what}[{j}]: expected {n} joints, got {}", row.len()),
                ));
            }
            if let Some(k) = row.iter().position(|x| !x.is_finite()) {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!("state.{what}[{j}][{k}] is not finite"),
                ));
            }
        }
    }
    let r: Vec<Vec<f64>> = field(py, obj, "rotation")?;
    if r.len() != 3
        || r.iter()
            .any(|row| row.len() != 3 || row.iter().any(|x| !x.is_finite()))
    {
        return Err(raise(
            py,
            "DimensionError",
            "state.rotation: expected a finite 3×3 matrix".into(),
        ));
    }
    let rotation = Matrix3::from_fn(|i, k| r[i][k]);
    spatial::check_rotation(&rotation, "state.rotation")
        .map_err(|e| raise(py, "ModelError", e.to_string()))?;
    Ok(State {
        t,
        q,
        v,
        position: vec3(py, obj, "position")?,
        rotation,
        velocity: vec3(py, obj, "velocity")?,
        omega: vec3(py, obj, "omega")?,
    })
}

fn arrays<'py>(py: Python<'py>, x: &[Vec<f64>]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for row in x {
        out.append(row.clone().into_pyarray(py))?;
    }
    Ok(out)
}

fn state_to_py<'py>(py: Python<'py>, s: &State) -> PyResult<Bound<'py, PyAny>> {
    let d = PyDict::new(py);
    d.set_item("t", s.t)?;
    d.set_item("q", arrays(py, &s.q)?)?;
    d.set_item("v", arrays(py, &s.v)?)?;
    d.set_item("position", s.position.as_slice().to_vec().into_pyarray(py))?;
    let r = Array2::from_shape_fn((3, 3), |(i, k)| s.rotation[(i, k)]);
    d.set_item("rotation", r.into_pyarray(py))?;
    d.set_item("velocity", s.velocity.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("omega", s.omega.as_slice().to_vec().into_pyarray(py))?;
    make(py, "State", &d)
}

fn step_to_py<'py>(py: Python<'py>, step: &PlantStep) -> PyResult<Bound<'py, PyAny>> {
    let m = &step.contacts;
    let r = m.len();
    let col =
        |f: fn(&ContactMeasurement) -> f64| m.iter().map(f).collect::<Vec<f64>>().into_pyarray(py);
    let c = PyDict::new(py);
    c.set_item(
        "force",
        Array2::from_shape_fn((r, 6), |(j, k)| m[j].force[k]).into_pyarray(py),
    )?;
    c.set_item("normal_force", col(|x| x.normal_force))?;
    c.set_item("tangential_force", col(|x| x.tangential_force))?;
    c.set_item("friction_utilisation", col(|x| x.friction_utilisation))?;
    c.set_item(
        "in_contact",
        m.iter()
            .map(|x| x.in_contact)
            .collect::<Vec<bool>>()
            .into_pyarray(py),
    )?;
    c.set_item("slip_speed", col(|x| x.slip_speed))?;
    c.set_item("slip_distance", col(|x| x.slip_distance))?;
    c.set_item(
        "losses",
        m.iter()
            .map(|x| x.losses as i64)
            .collect::<Vec<i64>>()
            .into_pyarray(py),
    )?;
    let d = PyDict::new(py);
    d.set_item("state", state_to_py(py, &step.state)?)?;
    d.set_item("contacts", make(py, "Contacts", &c)?)?;
    d.set_item("saturated", step.saturated)?;
    make(py, "PlantStep", &d)
}

fn command_to_py<'py>(py: Python<'py>, c: &Command) -> PyResult<Bound<'py, PyAny>> {
    let d = PyDict::new(py);
    d.set_item("status", c.distribution.status.name())?;
    d.set_item(
        "reason",
        if c.distribution.status.is_optimal() {
            String::new()
        } else {
            c.distribution.status.to_string()
        },
    )?;
    let planned = Array2::from_shape_fn((c.planned.len(), 6), |(i, k)| c.planned[i][k]);
    d.set_item("planned", planned.into_pyarray(py))?;
    d.set_item("wrench", c.wrench.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("torques", arrays(py, &c.torques)?)?;
    d.set_item("solve_time", c.solve_time)?;
    d.set_item("saturated", c.saturated)?;
    d.set_item("held", c.held)?;
    d.set_item("margin_relaxed", c.margin_relaxed)?;
    d.set_item("ill_conditioned", c.ill_conditioned)?;
    d.set_item("torque_use", c.torque_use)?;
    let m = &c.desired;
    let desired = PyDict::new(py);
    desired.set_item("position", m.position.as_slice().to_vec().into_pyarray(py))?;
    let rotation = Array2::from_shape_fn((3, 3), |(i, k)| m.rotation[(i, k)]);
    desired.set_item("rotation", rotation.into_pyarray(py))?;
    desired.set_item("velocity", m.velocity.as_slice().to_vec().into_pyarray(py))?;
    desired.set_item("omega", m.omega.as_slice().to_vec().into_pyarray(py))?;
    desired.set_item(
        "acceleration",
        m.acceleration.as_slice().to_vec().into_pyarray(py),
    )?;
    desired.set_item(
        "omega_dot",
        m.omega_dot.as_slice().to_vec().into_pyarray(py),
    )?;
    d.set_item("desired", make(py, "ObjectMotion", &desired)?)?;
    make(py, "Command", &d)
}

fn joint_counts(d: &SystemDescription) -> Vec<usize> {
    d.arms.iter().map(|a| a.model.nq()).collect()
}

/// The description, controller and initial state of a scenario.
fn build_controller(
    py: Python<'_>,
    s: &Scenario,
) -> PyResult<(SystemDescription, Controller, State)> {
    let description = describe(s).map_err(|e| build_error(py, &e))?;
    let mut controller = Controller::new(&description, s).map_err(|e| build_error(py, &e))?;
    let initial = controller
        .initial_state()
        .map_err(|e| unreachable_error(py, &e))?;
    Ok((description, controller, initial))
}

// ---------------------------------------------------------------------------------------------
// Controller and plants.

/// The controller of a scenario, steppable from Python.
#[pyclass(module = "coopgrasp._native", name = "Controller", unsendable)]
pub struct PyController {
    controller: Controller,
    initial: State,
    nq: Vec<usize>,
    dt: f64,
}

#[pymethods]
impl PyController {
    /// Builds the arms, grasp, solver and gains of `scenario`; raises `UnreachableError` when a
    /// robot cannot reach its grasp at t = 0.
    #[new]
    fn new(py: Python<'_>, scenario: &PyScenario) -> PyResult<Self> {
        crate::guarded("Controller.new", move || {
            let (description, controller, initial) = build_controller(py, &scenario.inner)?;
            Ok(PyController {
                controller,
                initial,
                nq: joint_counts(&description),
                dt: scenario.inner.simulation.dt.0,
            })
        })
    }

    /// The state on the desired trajectory at t = 0 (IK for every arm): a `coopgrasp.State`.
    fn initial_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Controller.initial_state", move || {
            state_to_py(py, &self.initial)
        })
    }

    /// One tick: the joint torques (one array per robot) for `state` (a `coopgrasp.State`).
    fn tick<'py>(
        &mut self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyList>> {
        crate::guarded("Controller.tick", move || {
            let state = read_state(py, state, &self.nq)?;
            let cmd = self.controller.tick(&state);
            if let Some(e) = &cmd.error {
                // Finite input whose kinematics or dynamics overflow: the state is unusable.
                return Err(raise(py, "ModelError", format!("Controller.tick: {e}")));
            }
            arrays(py, &cmd.torques)
        })
    }

    /// What the last tick computed: a `coopgrasp.Command`.
    fn last_command<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Controller.last_command", move || {
            command_to_py(py, self.controller.command())
        })
    }

    /// Time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }
}

/// A plant ("model" or "rapier") of a scenario — the world as it is, with the scenario's
/// `[plant]` truth — stepped by joint torques from Python. It starts in the controller's
/// initial state (the desired trajectory at t = 0).
#[pyclass(module = "coopgrasp._native", name = "Plant", unsendable)]
pub struct PyPlant {
    plant: Box<dyn Plant>,
    nq: Vec<usize>,
    dt: f64,
}

#[pymethods]
impl PyPlant {
    /// The plant `kind` ("model" or "rapier"; default: the scenario's) of `scenario`, in the
    /// state on the desired trajectory at t = 0.
    #[new]
    #[pyo3(signature = (scenario, kind=None))]
    fn new(py: Python<'_>, scenario: &PyScenario, kind: Option<&str>) -> PyResult<Self> {
        crate::guarded("Plant.new", move || {
            let s = &scenario.inner;
            let kind = plant_kind(py, kind, s)?;
            let (_, _, initial) = build_controller(py, s)?;
            // The world as it is (the scenario's `[plant]` truth), as `coopgrasp.run` simulates it.
            let truth = describe_plant(s).map_err(|e| build_error(py, &e))?;
            let plant = plant::build(kind, &truth, s, &initial, plant::Scene::WithObject)
                .map_err(|e| plant_error(py, &e))?;
            let description = truth;
            Ok(PyPlant {
                plant,
                nq: joint_counts(&description),
                dt: s.simulation.dt.0,
            })
        })
    }

    /// "model" or "rapier".
    #[getter]
    fn kind(&self) -> &'static str {
        self.plant.kind().name()
    }

    /// Time step (s) of `step`.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The current state (a `coopgrasp.State`).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Plant.state", move || state_to_py(py, self.plant.state()))
    }

    /// The last step's result (the initial state and zero contact forces before the first).
    #[getter]
    fn last<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Plant.last", move || step_to_py(py, self.plant.last()))
    }

    /// Advances one time step `dt` under constant `torques` (one array of nq entries per
    /// robot); returns the `coopgrasp.PlantStep` (the state at the end, the contacts measured).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        torques: Vec<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        crate::guarded("Plant.step", move || {
            let step = self
                .plant
                .step(&torques, self.dt)
                .map_err(|e| plant_error(py, &e))?;
            step_to_py(py, step)
        })
    }

    /// Puts the plant in `state` (a `coopgrasp.State` with this plant's shape).
    fn reset(&mut self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::guarded("Plant.reset", move || {
            let state = read_state(py, state, &self.nq)?;
            self.plant.reset(&state).map_err(|e| plant_error(py, &e))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Plant(kind={:?}, robots={}, t={})",
            self.plant.kind().name(),
            self.nq.len(),
            self.plant.state().t
        )
    }
}
