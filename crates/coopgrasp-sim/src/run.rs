//! The run loop — controller → plant → recorder at the scenario's time step, with the MCAP
//! log written as it goes — and the `check` walk along the trajectory without simulating.
use std::time::Instant;

use crate::build::{describe, describe_plant, BuildError};
use crate::controller::{Controller, Unreachable};
use crate::output::{LogError, LoggedMessage, McapLog};
use crate::plant::{self, PlantError};
use crate::record::{Recorder, Sample, Summary};
use crate::scenario::Scenario;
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
            // A non-finite value reaching the log is a diverged simulation, not an I/O problem.
            RunError::Log(LogError::NonFinite { .. }) => FailureKind::Physical,
            RunError::Log(_) => FailureKind::Internal,
            RunError::Controller { .. } => FailureKind::Internal,
            RunError::Interrupted { .. } => FailureKind::Interrupted,
        }
    }
}

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Simulated duration (default: the scenario's).
    pub duration: Option<f64>,
    /// Write an MCAP log here.
    pub mcap: Option<std::path::PathBuf>,
    /// Log rate (Hz; default: the scenario's `logging.rate`).
    pub log_rate: Option<f64>,
    /// Write 0 for wall-clock quantities (solve times, the real-time factor) so that logs are
    /// byte-identical.
    pub reproducible: bool,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Keep the logged messages in memory ([`RunResult::messages`]), at the log rate.
    pub collect: bool,
    /// Set to stop the run early ([`RunError::Interrupted`]); checked every 100 steps.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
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
    let mut recorder = Recorder::new(&scenario.name, plant.kind(), frictional, steps + 1);
    // Wall-clock quantities are recorded as 0 so that logs are byte-identical.
    recorder.zero_wall_clock = options.reproducible;
    recorder.plant_limits = scenario.plant.effort_limit.is_some();
    let mut log = match &options.mcap {
        Some(path) => Some(McapLog::create(path, scenario, &description)?),
        None => None,
    };
    let mut memory = if options.collect {
        Some(McapLog::memory(&description)?)
    } else {
        None
    };
    let log_rate = options.log_rate.unwrap_or(scenario.logging.rate.0);
    let log_every = ((1.0 / log_rate) / dt).round().max(1.0) as usize;
    let bar = if options.progress {
        let b = indicatif::ProgressBar::new(steps as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps ({eta} left)")
                .expect("valid template"),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    // The state at the start of the step (the plant's, read before it steps), and what the
    // controller measures of it.
    let mut state: State = plant.state().clone();
    let mut sensor = Sensor::new(&scenario.sensing, dt, &state);
    sensor.measure(&state, &plant.last().contacts);
    let wall = Instant::now();
    for step in 0..steps {
        if step % 1000 == 0 {
            bar.set_position(step as u64);
        }
        if step % 100 == 0
            && options
                .cancel
                .as_ref()
                .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
        {
            return Err(RunError::Interrupted { t: state.t });
        }
        let command = controller.tick_measured(sensor.last());
        if let Some(error) = command.error.clone() {
            return Err(RunError::Controller { t: state.t, error });
        }
        let step_result = plant.step(&command.torques, dt)?;
        // The controller aims at mid-step; the sample compares at the state's own time.
        let desired_now = controller.trajectory().at(state.t);
        let command = controller.command();
        let sample = recorder.record(&state, &desired_now, command, step_result);
        if step % log_every == 0 {
            for log in [log.as_mut(), memory.as_mut()].into_iter().flatten() {
                log.log(sample)?;
            }
        }
        let dropped = sample.position_error > drop_distance;
        state.copy_from(plant.state());
        sensor.measure(&state, &plant.last().contacts);
        if dropped {
            dropped_at = Some(state.t);
            break;
        }
    }
    bar.finish_and_clear();
    let wall = wall.elapsed().as_secs_f64();
    let (mut summary, samples) = recorder.finish(duration, wall, dropped_at);
    if scenario.controller.estimates_mass() {
        summary.estimated_mass = Some(controller.object_mass());
    }
    summary.estimated_com = controller.estimated_com().map(|c| [c.x, c.y, c.z]);
    if options.reproducible {
        // The summary is stored in the MCAP file: keep it byte-identical too.
        summary.real_time_factor = 0.0;
    }
    if let Some(log) = log {
        log.finish(&summary)?;
    }
    let messages = memory.map(|m| m.into_messages()).unwrap_or_default();
    Ok(RunResult {
        samples,
        summary,
        messages,
    })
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
