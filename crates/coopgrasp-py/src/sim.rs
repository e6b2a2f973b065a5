//! Scenarios, runs, MCAP read-back and a steppable controller for Python.
//!
//! `run` and `read_mcap` both hand Python the logged messages (topic, log time, JSON), which
//! the facade (`coopgrasp/_series.py`) turns into numpy arrays: one builder for both, so a run
//! and its log read back are equal. Long calls run on a worker thread with the GIL released,
//! while the calling thread polls for Ctrl-C and cancels the run.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use coopgrasp_sim::run::{RunError, RunOptions};
use coopgrasp_sim::scenario::{PlantKind, Scenario, ScenarioError};
use coopgrasp_sim::system::{State, System, SystemError};
use nalgebra::{Matrix3, Vector3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{raise, raise_with};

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

fn system_error(py: Python<'_>, e: &SystemError) -> PyErr {
    match e {
        SystemError::Unreachable { .. } => raise(py, "UnreachableError", e.to_string()),
        SystemError::NonFinite { .. } => raise(py, "SimulationError", e.to_string()),
        SystemError::Robot { .. } => raise(py, "ModelError", e.to_string()),
    }
}

fn run_error(py: Python<'_>, e: &RunError) -> PyErr {
    match e {
        RunError::System(s) => system_error(py, s),
        RunError::Interrupted { .. } => {
            pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string())
        }
        RunError::Io(_) => raise(py, "LogError", e.to_string()),
        // A non-finite value reaching the log is a diverged simulation, not an I/O problem.
        RunError::Log(coopgrasp_sim::log::LogError::NonFinite { .. }) => {
            raise(py, "SimulationError", e.to_string())
        }
        RunError::Log(_) => raise(py, "LogError", e.to_string()),
    }
}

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
        Scenario::load(&path)
            .map(|inner| PyScenario { inner })
            .map_err(|e| scenario_error(py, &e))
    }

    /// Parses scenario TOML text.
    #[staticmethod]
    #[pyo3(signature = (text, file="<string>"))]
    fn from_toml(py: Python<'_>, text: &str, file: &str) -> PyResult<Self> {
        Scenario::from_toml_str(text, std::path::Path::new(file))
            .map(|inner| PyScenario { inner })
            .map_err(|e| scenario_error(py, &e))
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
            .map_err(|e| scenario_error(py, &e))
    }

    /// The scenario as a dict (the TOML file's structure, every default filled in).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner).expect("scenarios serialise");
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The scenario as TOML text.
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| raise(py, "ScenarioError", e.to_string()))
    }

    /// Name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Number of robots.
    #[getter]
    fn robots(&self) -> Vec<String> {
        self.inner.robots.iter().map(|r| r.name.clone()).collect()
    }

    /// Reachability and force feasibility along the trajectory (`coopgrasp check`):
    /// a dict with `ok`, `first_unreachable`, `first_infeasible` ((t, reason) or None) and
    /// `min_singular_value` ((σ, t, robot) or None).
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.clone();
        let report = py
            .detach(move || coopgrasp_sim::run::check(&s))
            .map_err(|e| run_error(py, &e))?;
        let d = PyDict::new(py);
        d.set_item("ok", report.ok())?;
        d.set_item("samples", report.samples)?;
        d.set_item("first_unreachable", report.first_unreachable)?;
        d.set_item("first_infeasible", report.first_infeasible)?;
        d.set_item("min_singular_value", report.min_singular_value)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, robots={}, plant={:?})",
            self.inner.name,
            self.inner.robots.len(),
            match self.inner.simulation.plant {
                PlantKind::Model => "model",
                PlantKind::Rapier => "rapier",
            }
        )
    }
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

type Messages = Vec<(String, u64, String)>;

/// Runs `f` on a worker thread with the GIL released; the calling thread polls for signals
/// every 20 ms and sets `cancel` on Ctrl-C.
fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: Arc<AtomicBool>,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|scope| {
        let worker = scope.spawn(f);
        let mut interrupted = None;
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(20)));
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        let out = py.detach(|| worker.join());
        match (interrupted, out) {
            (Some(e), _) => Err(e),
            (None, Ok(x)) => Ok(x),
            (None, Err(_)) => Err(raise(py, "SimulationError", "the run panicked".into())),
        }
    })
}

/// Runs a scenario; returns (messages, summary JSON, scenario JSON) for the facade's `Run`.
#[pyfunction]
#[pyo3(signature = (scenario, plant=None, duration=None, mcap=None, progress=false))]
pub fn _run(
    py: Python<'_>,
    scenario: &PyScenario,
    plant: Option<&str>,
    duration: Option<f64>,
    mcap: Option<std::path::PathBuf>,
    progress: bool,
) -> PyResult<(Messages, String, String)> {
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
    let cancel = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        duration,
        mcap,
        log_rate: Some(s.logging.rate.0),
        reproducible: false,
        progress,
        collect: true,
        cancel: Some(cancel.clone()),
    };
    let s2 = s.clone();
    let result = interruptible(py, cancel, move || {
        coopgrasp_sim::run::run_with(&s2, &options)
    })?
    .map_err(|e| run_error(py, &e))?;
    let messages = result
        .messages
        .into_iter()
        .map(|m| (m.topic, m.log_time, m.data))
        .collect();
    Ok((
        messages,
        serde_json::to_string(&result.summary).expect("serialisable"),
        serde_json::to_string(&s).expect("serialisable"),
    ))
}

/// Reads an MCAP log: (messages, summary JSON or None, scenario JSON or None, complete).
#[pyfunction]
pub fn _read_mcap(
    py: Python<'_>,
    path: std::path::PathBuf,
) -> PyResult<(Messages, Option<String>, Option<String>, bool)> {
    if !path.exists() {
        return Err(raise(
            py,
            "LogFileNotFoundError",
            format!("{}: no such file", path.display()),
        ));
    }
    let contents = py
        .detach(|| coopgrasp_sim::log::read_log(&path))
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
}

/// The controller of a scenario, steppable from Python.
#[pyclass(module = "coopgrasp._native", name = "Controller", unsendable)]
pub struct PyController {
    system: System,
    cmd: coopgrasp_sim::system::Command,
    state: State,
}

fn vec3(py: Python<'_>, d: &Bound<'_, PyDict>, key: &str) -> PyResult<Vector3<f64>> {
    let v: Vec<f64> = item(py, d, key)?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(raise(
            py,
            "DimensionError",
            format!("state[{key:?}]: expected 3 finite numbers, got {v:?}"),
        ));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn item<'py, T>(py: Python<'py>, d: &Bound<'py, PyDict>, key: &str) -> PyResult<T>
where
    T: for<'a> pyo3::FromPyObject<'a, 'py>,
    for<'a> <T as pyo3::FromPyObject<'a, 'py>>::Error: Into<PyErr>,
{
    let value = d
        .get_item(key)?
        .ok_or_else(|| raise(py, "DimensionError", format!("state: missing key {key:?}")))?;
    // Accept numpy arrays by going through lists.
    let value = if value.hasattr("tolist")? {
        value.call_method0("tolist")?
    } else {
        value
    };
    value.extract::<T>().map_err(|e| {
        let e: PyErr = e.into();
        raise(py, "DimensionError", format!("state[{key:?}]: {e}"))
    })
}

#[pymethods]
impl PyController {
    /// Builds the arms, grasp, solver and gains of `scenario`.
    #[new]
    fn new(py: Python<'_>, scenario: &PyScenario) -> PyResult<Self> {
        let mut system = System::new(&scenario.inner).map_err(|e| system_error(py, &e))?;
        let state = system.initial_state().map_err(|e| system_error(py, &e))?;
        let cmd = system.new_command();
        Ok(PyController { system, cmd, state })
    }

    /// The state on the desired trajectory at t = 0 (IK for every arm).
    fn initial_state<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self
            .system
            .initial_state()
            .map_err(|e| system_error(py, &e))?;
        state_to_dict(py, &s)
    }

    /// One tick: the joint torques (list of arrays, one per robot) for `state`, a dict with
    /// t, q, v (lists of arrays), position, rotation (3×3), velocity, omega (world).
    fn tick<'py>(
        &mut self,
        py: Python<'py>,
        state: &Bound<'py, PyDict>,
    ) -> PyResult<Vec<Bound<'py, PyArray1<f64>>>> {
        self.read_state(py, state)?;
        self.system.control_into(&self.state, &mut self.cmd);
        Ok(self
            .cmd
            .torques
            .iter()
            .map(|t| t.clone().into_pyarray(py))
            .collect())
    }

    /// What the last tick planned: status, reason, planned forces (R, 6) world frame
    /// [f; m] on the object, the object wrench W (6,), solve time (s).
    fn last_command<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let c = &self.cmd;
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
        d.set_item("solve_time", c.solve_time)?;
        d.set_item("saturated", c.saturated)?;
        Ok(d)
    }

    /// Advances the model plant by one time step under `torques` from `state`; returns the
    /// next state.
    fn model_step<'py>(
        &mut self,
        py: Python<'py>,
        state: &Bound<'py, PyDict>,
        torques: Vec<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.read_state(py, state)?;
        if torques.len() != self.system.arms.len()
            || torques
                .iter()
                .zip(&self.system.arms)
                .any(|(t, a)| t.len() != a.model.nq() || t.iter().any(|x| !x.is_finite()))
        {
            return Err(raise(
                py,
                "DimensionError",
                "torques: expected one finite array of nq entries per robot".into(),
            ));
        }
        let dt = self.system.scenario.simulation.dt.0;
        let (next, _) = self.system.step_model_plant(&self.state, &torques, dt);
        state_to_dict(py, &next)
    }

    /// Time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.system.scenario.simulation.dt.0
    }
}

impl PyController {
    fn read_state(&mut self, py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<()> {
        let t: f64 = item(py, d, "t")?;
        let q: Vec<Vec<f64>> = item(py, d, "q")?;
        let v: Vec<Vec<f64>> = item(py, d, "v")?;
        for (what, x) in [("q", &q), ("v", &v)] {
            if x.len() != self.system.arms.len() {
                return Err(raise(
                    py,
                    "DimensionError",
                    format!(
                        "state[{what:?}]: expected {} robots, got {}",
                        self.system.arms.len(),
                        x.len()
                    ),
                ));
            }
            for (j, (row, arm)) in x.iter().zip(&self.system.arms).enumerate() {
                if row.len() != arm.model.nq() {
                    return Err(raise(
                        py,
                        "DimensionError",
                        format!(
                            "state[{what:?}][{j}]: expected {} joints, got {}",
                            arm.model.nq(),
                            row.len()
                        ),
                    ));
                }
                if let Some(k) = row.iter().position(|x| !x.is_finite()) {
                    return Err(raise(
                        py,
                        "DimensionError",
                        format!("state[{what:?}][{j}][{k}] is not finite"),
                    ));
                }
            }
        }
        let r: Vec<Vec<f64>> = item(py, d, "rotation")?;
        if r.len() != 3
            || r.iter()
                .any(|row| row.len() != 3 || row.iter().any(|x| !x.is_finite()))
        {
            return Err(raise(
                py,
                "DimensionError",
                "state[\"rotation\"]: expected a finite 3×3 matrix".into(),
            ));
        }
        let rotation = Matrix3::from_fn(|i, k| r[i][k]);
        if (rotation.transpose() * rotation - Matrix3::identity())
            .abs()
            .max()
            > 1e-6
        {
            return Err(raise(
                py,
                "ModelError",
                "state[\"rotation\"] is not a rotation matrix".into(),
            ));
        }
        if !t.is_finite() {
            return Err(raise(
                py,
                "DimensionError",
                "state[\"t\"] is not finite".into(),
            ));
        }
        self.state = State {
            t,
            q,
            v,
            position: vec3(py, d, "position")?,
            rotation,
            velocity: vec3(py, d, "velocity")?,
            omega: vec3(py, d, "omega")?,
        };
        Ok(())
    }
}

fn state_to_dict<'py>(py: Python<'py>, s: &State) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", s.t)?;
    let q = PyList::empty(py);
    for x in &s.q {
        q.append(x.clone().into_pyarray(py))?;
    }
    let v = PyList::empty(py);
    for x in &s.v {
        v.append(x.clone().into_pyarray(py))?;
    }
    d.set_item("q", q)?;
    d.set_item("v", v)?;
    d.set_item("position", s.position.as_slice().to_vec().into_pyarray(py))?;
    let r = Array2::from_shape_fn((3, 3), |(i, k)| s.rotation[(i, k)]);
    d.set_item("rotation", r.into_pyarray(py))?;
    d.set_item("velocity", s.velocity.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("omega", s.omega.as_slice().to_vec().into_pyarray(py))?;
    Ok(d)
}
