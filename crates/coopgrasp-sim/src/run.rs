//! The run loop — controller → plant → recorder at the scenario's time step, the MCAP log and
//! CSV series written beside it by the output thread ([`crate::output::writer`]) — and the
//! `check` walk along the trajectory without simulating.
use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;

use crate::build::{describe, describe_plant, BuildError};
use crate::controller::{Controller, Unreachable};
use crate::output::csv::CsvSeries;
use crate::output::writer::{csv_error, OutputThread};
use crate::output::{LogError, LoggedMessage, McapLog};
use crate::plant::{self, PlantError};
use crate::progress::Shown;
pub use crate::progress::{Progress, ProgressCounter};
use crate::record::{Recorder, Sample, Summary};
use crate::scenario::{PlantKind, Scenario};
use crate::sensing::Sensor;
use crate::state::State;

/// A run that ended.
pub struct RunResult {
    /// The samples.
    pub samples: Vec<Sample>,
    /// The summary.
    pub summary: Summary,
    /// The logged messages, when [`RunOptions::collect`] asked for them.
    pub messages: Vec<LoggedMessage>,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario's robots, grasp or object cannot be built (bad input).
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A robot cannot reach its grasp (a physical failure of the plan).
    #[error(transparent)]
    Unreachable(#[from] Unreachable),
    /// The plant failed (its error says whether it is bad input, a diverged simulation or an
    /// internal failure).
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The log could not be written (including a non-finite value, with where it came from).
    #[error(transparent)]
    Log(#[from] LogError),
    /// The run's options do not fit the scenario (e.g. too many steps).
    #[error("run options: {0}")]
    Options(String),
    /// The controller could not compute a tick (the kinematics or dynamics of the state it was
    /// given overflowed): a numerical failure, never applied to the plant.
    #[error("the controller failed at t = {t:.3} s: {error}")]
    Controller {
        /// Simulated time.
        t: f64,
        /// The core's error.
        error: coopgrasp_core::Error,
    },
    /// [`RunOptions::cancel`] was set.
    #[error("run interrupted at t = {t:.3} s")]
    Interrupted {
        /// Simulated time reached.
        t: f64,
    },
}

/// What kind of failure a [`RunError`] is: the CLI's exit code and the Python exception follow it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// The input (scenario, arguments) is wrong.
    BadInput,
    /// The simulated system failed physically (unreachable grasp, diverged simulation).
    Physical,
    /// Something failed inside coopgrasp or an engine (a bug or an I/O failure).
    Internal,
    /// The run was interrupted.
    Interrupted,
}

impl RunError {
    /// What kind of failure this is.
    pub fn kind(&self) -> FailureKind {
        match self {
            RunError::Build(_) | RunError::Options(_) => FailureKind::BadInput,
            RunError::Unreachable(_) => FailureKind::Physical,
            RunError::Plant(PlantError::Input(_) | PlantError::Unsupported { .. }) => {
                FailureKind::BadInput
            }
            RunError::Plant(PlantError::Diverged { .. }) => FailureKind::Physical,
            RunError::Plant(PlantError::Internal { .. }) => FailureKind::Internal,
            // The plants report a diverged state (Physical) and the controller a failed tick
            // before anything is logged: a non-finite value that still reaches the log is a
            // bug, not a physical failure (it used to exit 1).
            RunError::Log(LogError::NonFinite { .. }) => FailureKind::Internal,
            RunError::Log(_) => FailureKind::Internal,
            RunError::Controller { .. } => FailureKind::Internal,
            RunError::Interrupted { .. } => FailureKind::Interrupted,
        }
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Simulated duration (default: the scenario's).
    pub duration: Option<f64>,
    /// Write an MCAP log here.
    pub mcap: Option<std::path::PathBuf>,
    /// Stream the CSV series of every step (`object.csv`, `forces.csv`, `joints.csv`) into
    /// this directory as the run goes.
    pub csv: Option<std::path::PathBuf>,
    /// Keep every `keep_every`-th step's sample in [`RunResult::samples`] (default 1: all;
    /// 0: none). The summary is computed from every step either way, and a run that keeps
    /// none takes memory that does not grow with its duration.
    pub keep_every: usize,
    /// Log rate (Hz; default: the scenario's `logging.rate`).
    pub log_rate: Option<f64>,
    /// Write 0 for wall-clock quantities (solve times, the real-time factor) so that logs are
    /// byte-identical.
    pub reproducible: bool,
    /// How the run shows its progress.
    pub progress: Progress,
    /// Keep the logged messages in memory ([`RunResult::messages`]), at the log rate.
    pub collect: bool,
    /// Set to stop the run early ([`RunError::Interrupted`]); checked every 100 steps.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            duration: None,
            mcap: None,
            csv: None,
            keep_every: 1,
            log_rate: None,
            reproducible: false,
            progress: Progress::Off,
            collect: false,
            cancel: None,
        }
    }
}

/// Every how many steps a run logs (and `cg.run` keeps) a sample: the step closest to
/// 1 / `log_rate` (default: the scenario's `logging.rate`), at least 1.
pub fn log_stride(scenario: &Scenario, log_rate: Option<f64>) -> usize {
    let rate = log_rate.unwrap_or(scenario.logging.rate.0);
    ((1.0 / rate) / scenario.simulation.dt.0).round().max(1.0) as usize
}

/// Runs the scenario on its plant for `duration` (default: the scenario's).
pub fn run(scenario: &Scenario, duration: Option<f64>) -> Result<RunResult, RunError> {
    run_with(
        scenario,
        &RunOptions {
            duration,
            ..Default::default()
        },
    )
}

/// Runs the scenario with `options` (MCAP log, progress bar): controller → plant → recorder,
/// the same loop whatever the plant.
pub fn run_with(scenario: &Scenario, options: &RunOptions) -> Result<RunResult, RunError> {
    let description = describe(scenario)?;
    let mut controller = Controller::new(&description, scenario)?;
    let initial = controller.initial_state()?;
    // The plant is the world as it is ([plant] truth), the controller the world as it believes.
    let truth = describe_plant(scenario)?;
    let mut plant = plant::build(
        scenario.simulation.plant,
        &truth,
        scenario,
        &initial,
        plant::Scene::WithObject,
    )?;
    let drop_distance = scenario.rapier.drop_distance.0;
    let mut dropped_at = None;
    let dt = scenario.simulation.dt.0;
    let duration = options.duration.unwrap_or(scenario.simulation.duration.0);
    crate::scenario::check_steps(dt, duration).map_err(RunError::Options)?;
    let steps = (duration / dt).round() as usize;
    let frictional = description
        .arms
        .iter()
        .map(|a| a.contact_model.is_frictional())
        .collect();
    let mut recorder = Recorder::new(
        &scenario.name,
        plant.kind(),
        frictional,
        options.keep_every,
        steps / options.keep_every.max(1) + 1,
    );
    // Wall-clock quantities are recorded as 0 so that logs are byte-identical.
    recorder.zero_wall_clock = options.reproducible;
    recorder.plant_limits = scenario.plant.effort_limit.is_some();
    let log = match &options.mcap {
        Some(path) => Some(McapLog::create(path, scenario, &description)?),
        None => None,
    };
    let mut memory = if options.collect {
        Some(McapLog::memory(&description)?)
    } else {
        None
    };
    let log_every = log_stride(scenario, options.log_rate);
    let csv = match &options.csv {
        Some(dir) => Some((
            CsvSeries::create(dir).map_err(|e| csv_error(dir, e))?,
            dir.clone(),
        )),
        None => None,
    };
    // The files are written on a thread of their own (`output::writer`).
    let (to_mcap, to_csv) = (log.is_some(), csv.is_some());
    let mut output = match to_mcap || to_csv {
        true => Some(OutputThread::spawn(log, csv)?),
        false => None,
    };
    let mut shown = Shown::new(&options.progress, steps, dt);
    // The state at the start of the step (the plant's, read before it steps), and what the
    // controller measures of it.
    let mut state: State = plant.state().clone();
    let mut sensor = Sensor::new(&scenario.sensing, dt, &state);
    sensor.measure(&state, &plant.last().contacts);
    let wall = Instant::now();
    let mut done = 0;
    // Where the wall time goes (the summary's shares).
    let mut shares = WallShares::default();
    for step in 0..steps {
        if step % 100 == 0 {
            shown.update(step);
            if options.cancel.as_ref().is_some_and(|c| c.load(Relaxed)) {
                return Err(RunError::Interrupted { t: state.t });
            }
        }
        let tick_start = Instant::now();
        let command = controller.tick_measured(sensor.last());
        let step_start = Instant::now();
        shares.tick += step_start - tick_start;
        if let Some(error) = command.error.clone() {
            return Err(RunError::Controller { t: state.t, error });
        }
        let step_result = plant.step(&command.torques, dt)?;
        shares.plant += step_start.elapsed();
        // The controller aims at mid-step; the sample compares at the state's own time.
        let desired_now = controller.trajectory().at(state.t);
        let command = controller.command();
        let sample = recorder.record(&state, &desired_now, command, step_result);
        if step % log_every == 0 {
            if let Some(memory) = memory.as_mut() {
                memory.log(sample)?;
            }
        }
        if let Some(output) = output.as_mut() {
            let mcap_now = to_mcap && step % log_every == 0;
            if mcap_now || to_csv {
                let send_start = Instant::now();
                output.send(sample, mcap_now, to_csv)?;
                shares.output += send_start.elapsed();
            }
        }
        let dropped = sample.position_error > drop_distance;
        done = step + 1;
        state.copy_from(plant.state());
        sensor.measure(&state, &plant.last().contacts);
        if dropped {
            dropped_at = Some(state.t);
            break;
        }
    }
    shown.update(done);
    shown.finish();
    // The wall time (and the real-time factor) includes writing the outputs.
    let mut writer_busy = 0.0;
    if let Some(output) = output.as_mut() {
        let drain_start = Instant::now();
        writer_busy = output.drain()?;
        shares.output += drain_start.elapsed();
    }
    let wall = wall.elapsed().as_secs_f64();
    let (mut summary, samples) = recorder.finish(duration, wall, dropped_at);
    if scenario.controller.estimates_mass() {
        summary.estimated_mass = Some(controller.object_mass());
    }
    summary.estimated_com = controller.estimated_com().map(|c| [c.x, c.y, c.z]);
    summary.integrator = (plant.kind() == PlantKind::Model)
        .then(|| scenario.simulation.integrator.name().to_string());
    if options.reproducible {
        // The summary is stored in the MCAP file: keep it byte-identical too.
        summary.real_time_factor = 0.0;
    } else if wall > 0.0 {
        summary.tick_share = shares.tick.as_secs_f64() / wall;
        summary.plant_share = shares.plant.as_secs_f64() / wall;
        summary.output_share = shares.output.as_secs_f64() / wall;
        summary.writer_busy_share = writer_busy / wall;
    }
    if let Some(output) = output {
        output.finish(&summary)?;
    }
    let messages = memory.map(|m| m.into_messages()).unwrap_or_default();
    Ok(RunResult {
        samples,
        summary,
        messages,
    })
}

/// Wall time spent in the controller's ticks, the plant's steps and handing samples to the
/// output thread (waiting for it included).
#[derive(Default)]
struct WallShares {
    tick: std::time::Duration,
    plant: std::time::Duration,
    output: std::time::Duration,
}

/// What `check` found along the trajectory.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CheckReport {
    /// Samples checked.
    pub samples: usize,
    /// First time a robot cannot reach its grasp, with the reason.
    pub first_unreachable: Option<(f64, String)>,
    /// First time no force distribution exists, with the solver's reason.
    pub first_infeasible: Option<(f64, String)>,
    /// Smallest singular value of any arm's 6 × n Jacobian along the trajectory, with the
    /// time and robot (a warning: near a singularity J⁻¹ in the computed torque is
    /// ill-conditioned).
    pub min_singular_value: Option<(f64, f64, String)>,
    /// The smallest factor on every contact's μ for which every checked instant has a force
    /// distribution, with the instant that needs it (`None` without frictional contacts;
    /// infinite when no μ suffices).
    pub required_mu_scale: Option<(f64, f64)>,
    /// The largest factor on the object's mass (and inertia) for which every checked instant
    /// has a force distribution, with the instant that limits it.
    pub max_mass_scale: Option<(f64, f64)>,
}

impl CheckReport {
    /// Whether the whole trajectory is reachable and feasible.
    pub fn ok(&self) -> bool {
        self.first_unreachable.is_none() && self.first_infeasible.is_none()
    }
}

/// Walks the whole trajectory (100 Hz): IK for every robot, then the force distribution at the
/// desired motion, without simulating; and at every instant the margins of the force problem
/// ([`Controller::margins`]: the μ it needs, the mass it tolerates).
pub fn check(scenario: &Scenario) -> Result<CheckReport, RunError> {
    let description = describe(scenario)?;
    let mut controller = Controller::new(&description, scenario)?;
    let mut report = CheckReport::default();
    let duration = scenario.simulation.duration.0;
    let step = 0.01f64.min(duration);
    let count = (duration / step).round() as usize;
    let mut seeds: Option<Vec<Vec<f64>>> = None;
    for k in 0..=count {
        let t = k as f64 * step;
        let m = scenario.trajectory.at(t);
        report.samples += 1;
        // t = 0 from each robot's q0 with restarts, then each instant from the last one.
        let (q, v) = match controller.inverse_kinematics(&m, t, seeds.as_deref()) {
            Ok(x) => x,
            Err(e) => {
                report.first_unreachable.get_or_insert((t, e.to_string()));
                break;
            }
        };
        let sigmas = controller.jacobian_singular_values(&q);
        for (sigma, name) in sigmas.into_iter().zip(controller.arm_names()) {
            let Some(sigma) = sigma else { continue };
            if report
                .min_singular_value
                .as_ref()
                .is_none_or(|(s, _, _)| sigma < *s)
            {
                report.min_singular_value = Some((sigma, t, name.to_string()));
            }
        }
        seeds = Some(q.clone());
        let state = State {
            t,
            q,
            v,
            position: m.position,
            rotation: m.rotation,
            velocity: m.velocity,
            omega: m.omega,
        };
        let cmd = controller.tick(&state);
        if let Some(error) = cmd.error.clone() {
            return Err(RunError::Controller { t, error });
        }
        if !cmd.distribution.status.is_optimal() && report.first_infeasible.is_none() {
            report.first_infeasible = Some((t, cmd.distribution.status.to_string()));
        }
        let margins = controller.margins();
        if let Some(mu) = margins.mu_scale {
            if report.required_mu_scale.is_none_or(|(m, _)| mu > m) {
                report.required_mu_scale = Some((mu, t));
            }
        }
        if report
            .max_mass_scale
            .is_none_or(|(m, _)| margins.mass_scale < m)
        {
            report.max_mass_scale = Some((margins.mass_scale, t));
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::{FailureKind, RunError};
    use crate::output::LogError;

    /// The CLI's exit code follows the kind: a NaN that gets past the plant's and the
    /// controller's checks into the log is an internal error (exit 3), not a physical one.
    #[test]
    fn a_non_finite_logged_value_is_internal() {
        let e = RunError::Log(LogError::NonFinite {
            topic: "/object".into(),
            field: "pose.position.x".into(),
            t: 1.0,
        });
        assert_eq!(e.kind(), FailureKind::Internal);
    }
}
