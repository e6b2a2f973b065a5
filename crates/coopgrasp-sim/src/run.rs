//! The run loop: controller → model plant at the scenario's time step; the `check` walk;
//! the summary and the CSV series of the seed's Figures 9–14.
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use coopgrasp_core::{rpy, spatial::log_rotation};
use nalgebra::{Vector3, Vector6};
use serde::Serialize;

use crate::rapier::{ContactMeasurement, RapierPlant};
use crate::scenario::{PlantKind, Scenario};
use crate::system::{State, System, SystemError};

/// One logged step.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Desired and actual object position (m).
    pub position_desired: Vector3<f64>,
    /// Actual position.
    pub position: Vector3<f64>,
    /// Desired and actual [yaw, pitch, roll] (rad).
    pub rpy_desired: Vector3<f64>,
    /// Actual RPY.
    pub rpy: Vector3<f64>,
    /// Position error norm (m).
    pub position_error: f64,
    /// Orientation error angle (rad).
    pub orientation_error: f64,
    /// The object wrench W (world).
    pub wrench: Vector6<f64>,
    /// Planned contact forces (world, on the object) per robot.
    pub planned: Vec<Vector6<f64>>,
    /// Actual contact forces from the plant.
    pub actual: Vec<Vector6<f64>>,
    /// Actual normal force per contact (N).
    pub normal_force: Vec<f64>,
    /// Actual |f_t| / (μ f_n) per contact.
    pub friction_utilisation: Vec<f64>,
    /// Joint positions per robot.
    pub q: Vec<Vec<f64>>,
    /// Joint torques per robot.
    pub torques: Vec<Vec<f64>>,
    /// Force-distribution status.
    pub status: String,
    /// Solve time (s).
    pub solve_time: f64,
    /// What the Rapier plant measured per contact (forces, slip, contact state); `None` on the
    /// model plant, whose grasp cannot slip.
    pub measured: Option<Vec<ContactMeasurement>>,
}

/// The figures of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Steps simulated.
    pub steps: usize,
    /// Simulated time (s).
    pub simulated_time: f64,
    /// RMS and max object position error after the first second (m).
    pub rms_position_error: f64,
    /// Max position error after the first second.
    pub max_position_error: f64,
    /// RMS orientation error after the first second (rad).
    pub rms_orientation_error: f64,
    /// Max orientation error after the first second.
    pub max_orientation_error: f64,
    /// Max |f_t| / (μ f_n) of the actual forces.
    pub max_friction_utilisation: f64,
    /// Min actual normal force (N).
    pub min_normal_force: f64,
    /// Max |planned − actual| contact force after the first second (N).
    pub max_planned_actual_difference: f64,
    /// Max |Σf − F| over the planned forces (N).
    pub max_force_balance_error: f64,
    /// Max |joint torque| (N·m or N).
    pub max_joint_torque: f64,
    /// Solver time percentiles (µs).
    pub solver_p50_us: f64,
    /// 99th percentile.
    pub solver_p99_us: f64,
    /// Simulated / wall time.
    pub real_time_factor: f64,
    /// Steps whose force distribution was not optimal.
    pub non_optimal_steps: usize,
    /// Whether the actual forces left a friction cone or pulled (a real grasp would slip).
    pub would_slip: bool,
    /// Joint torques clipped at their effort limits (count over all ticks and joints).
    pub saturated_torques: usize,
    /// "model" or "rapier".
    pub plant: String,
    /// Largest sliding distance accumulated at one contact (m; Rapier plant, 0 on the model).
    pub max_slip: f64,
    /// Contact losses over all contacts (Rapier plant).
    pub contact_losses: usize,
    /// When the object was dropped (its position error passed `rapier.drop_distance`); the
    /// run stops there.
    pub dropped_at: Option<f64>,
}

/// A run that ended.
pub struct RunResult {
    /// The samples.
    pub samples: Vec<Sample>,
    /// The summary.
    pub summary: Summary,
    /// The logged messages, when [`RunOptions::collect`] asked for them.
    pub messages: Vec<crate::log::LoggedMessage>,
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Building or initialising the system failed.
    #[error(transparent)]
    System(#[from] SystemError),
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The log could not be written (including a non-finite value, with where it came from).
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// [`RunOptions::cancel`] was set.
    #[error("run interrupted at t = {t:.3} s")]
    Interrupted {
        /// Simulated time reached.
        t: f64,
    },
}

fn contact_frame_force(system: &System, state: &State, j: usize, f: &Vector6<f64>) -> Vector3<f64> {
    let r = state.rotation * system.arms[j].object_from_tool.rotation.matrix();
    r.transpose() * f.fixed_rows::<3>(0)
}

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Simulated duration (default: the scenario's).
    pub duration: Option<f64>,
    /// Write an MCAP log here.
    pub mcap: Option<std::path::PathBuf>,
    /// Log rate (Hz; default 100).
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

/// Runs the scenario with `options` (MCAP log, progress bar).
pub fn run_with(scenario: &Scenario, options: &RunOptions) -> Result<RunResult, RunError> {
    let mut system = System::new(scenario)?;
    let mut state = system.initial_state()?;
    let mut rapier = match scenario.simulation.plant {
        PlantKind::Model => None,
        PlantKind::Rapier => Some(Box::new(RapierPlant::new(&system, &state)?)),
    };
    let drop_distance = scenario.rapier.drop_distance.0;
    let mut dropped_at = None;
    let dt = scenario.simulation.dt.0;
    let duration = options.duration.unwrap_or(scenario.simulation.duration.0);
    let steps = (duration / dt).round() as usize;
    let mut samples = Vec::with_capacity(steps + 1);
    let mut log = match &options.mcap {
        Some(path) => Some(crate::log::McapLog::create(path, &system)?),
        None => None,
    };
    let mut memory = if options.collect {
        Some(crate::log::McapLog::memory(&system)?)
    } else {
        None
    };
    let log_every = ((1.0 / options.log_rate.unwrap_or(100.0)) / dt)
        .round()
        .max(1.0) as usize;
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
    let mut cmd = system.new_command();
    let mut saturated = 0;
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
        system.control_into(&state, &mut cmd);
        saturated += cmd.saturated;
        if options.reproducible {
            cmd.solve_time = 0.0;
        }
        let (next, actual, measured) = match rapier.as_mut() {
            None => {
                let (next, actual) = system.step_model_plant(&state, &cmd.torques, dt);
                (next, actual, None)
            }
            Some(plant) => {
                let measured = plant.step(&cmd.torques)?.to_vec();
                let mut next = state.clone();
                plant.read_state(&mut next);
                let actual = measured.iter().map(|m| m.force).collect();
                (next, actual, Some(measured))
            }
        };
        let mut normal = Vec::new();
        let mut util = Vec::new();
        for (j, f) in actual.iter().enumerate() {
            if let Some(m) = &measured {
                normal.push(m[j].normal_force);
                util.push(m[j].friction_utilisation);
                continue;
            }
            let local = contact_frame_force(&system, &state, j, f);
            normal.push(local.z);
            let mu = scenario.robots[j].contact.mu.0;
            let ft = (local.x * local.x + local.y * local.y).sqrt();
            util.push(if system.arms[j].constraint_dim() == 6 {
                0.0
            } else if local.z > 0.0 {
                ft / (mu * local.z)
            } else {
                f64::INFINITY
            });
        }
        // The controller aims at mid-step; the sample compares at the state's own time.
        let desired_now = scenario.trajectory.at(state.t);
        let d = &desired_now;
        let err_r = log_rotation(&(d.rotation * state.rotation.transpose())).norm();
        samples.push(Sample {
            t: state.t,
            position_desired: d.position,
            position: state.position,
            rpy_desired: d.rpy,
            rpy: rpy::rpy_from_rotation(&state.rotation),
            position_error: (d.position - state.position).norm(),
            orientation_error: err_r,
            wrench: cmd.wrench,
            planned: cmd.planned.clone(),
            actual,
            normal_force: normal,
            friction_utilisation: util,
            q: state.q.clone(),
            torques: cmd.torques.clone(),
            status: cmd.distribution.status.name().to_string(),
            solve_time: cmd.solve_time,
            measured,
        });
        if step % log_every == 0 {
            let reason = if cmd.distribution.status.is_optimal() {
                String::new()
            } else {
                cmd.distribution.status.to_string()
            };
            let sample = samples.last().expect("just pushed");
            for log in [log.as_mut(), memory.as_mut()].into_iter().flatten() {
                log.log(
                    &system,
                    &state,
                    sample,
                    &reason,
                    cmd.distribution.iterations,
                    cmd.distribution.objective,
                )?;
            }
        }
        if !next.position.iter().all(|x| x.is_finite())
            || next.q.iter().flatten().any(|x| !x.is_finite())
        {
            return Err(SystemError::NonFinite {
                what: "plant state (object pose or joint positions)".into(),
                t: state.t,
            }
            .into());
        }
        state = next;
        if rapier.is_some()
            && samples
                .last()
                .is_some_and(|s| s.position_error > drop_distance)
        {
            dropped_at = Some(state.t);
            break;
        }
    }
    bar.finish_and_clear();
    let wall = wall.elapsed().as_secs_f64();
    let mut summary = summarise(scenario, &samples, duration, wall);
    summary.saturated_torques = saturated;
    summary.dropped_at = dropped_at;
    if rapier.is_some() {
        summary.plant = "rapier".into();
        // Rapier caps friction at the cone (utilisation 1 = sliding), so slip is judged by
        // what happened: sliding distance, lost contacts, a dropped object.
        summary.would_slip =
            summary.max_slip > 1e-3 || summary.contact_losses > 0 || dropped_at.is_some();
    }
    if options.reproducible {
        // Wall-clock quantities are written as 0 so that logs (the summary is stored in the
        // MCAP file) are byte-identical between runs.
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

fn summarise(scenario: &Scenario, samples: &[Sample], duration: f64, wall: f64) -> Summary {
    // Errors are judged after the transient (1 s), or over the whole run when it is shorter.
    let transient = if duration > 1.0 { 1.0 } else { 0.0 };
    let settled: Vec<&Sample> = samples.iter().filter(|s| s.t >= transient).collect();
    let rms = |f: &dyn Fn(&Sample) -> f64| {
        (settled.iter().map(|s| f(s).powi(2)).sum::<f64>() / settled.len().max(1) as f64).sqrt()
    };
    let max = |f: &dyn Fn(&Sample) -> f64| settled.iter().map(|s| f(s)).fold(0.0, f64::max);
    let mut times: Vec<f64> = samples.iter().map(|s| s.solve_time * 1e6).collect();
    times.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let pct = |p: f64| {
        times
            .get(((times.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    // Friction and normal force only where they mean something (not on rigid grasps).
    let frictional_index: Vec<usize> = (0..scenario.robots.len())
        .filter(|&j| scenario.robots[j].contact.model != crate::scenario::ContactKind::Rigid)
        .collect();
    let max_util = samples
        .iter()
        .flat_map(|s| frictional_index.iter().map(|&j| s.friction_utilisation[j]))
        .fold(0.0, f64::max);
    let min_fn = samples
        .iter()
        .flat_map(|s| frictional_index.iter().map(|&j| s.normal_force[j]))
        .fold(f64::INFINITY, f64::min);
    let diff = settled
        .iter()
        .flat_map(|s| {
            s.planned
                .iter()
                .zip(&s.actual)
                .map(|(a, b)| (a - b).fixed_rows::<3>(0).norm())
        })
        .fold(0.0, f64::max);
    let balance = samples
        .iter()
        .filter(|s| s.status == "optimal")
        .map(|s| {
            (s.planned
                .iter()
                .map(|f| f.fixed_rows::<3>(0).into_owned())
                .sum::<Vector3<f64>>()
                - s.wrench.fixed_rows::<3>(0))
            .norm()
        })
        .fold(0.0, f64::max);
    let frictional = scenario
        .robots
        .iter()
        .any(|r| r.contact.model != crate::scenario::ContactKind::Rigid);
    Summary {
        scenario: scenario.name.clone(),
        steps: samples.len(),
        simulated_time: duration,
        rms_position_error: rms(&|s| s.position_error),
        max_position_error: max(&|s| s.position_error),
        rms_orientation_error: rms(&|s| s.orientation_error),
        max_orientation_error: max(&|s| s.orientation_error),
        max_friction_utilisation: max_util,
        min_normal_force: if min_fn.is_finite() { min_fn } else { 0.0 },
        max_planned_actual_difference: diff,
        max_force_balance_error: balance,
        max_joint_torque: samples
            .iter()
            .flat_map(|s| s.torques.iter().flatten().map(|x| x.abs()))
            .fold(0.0, f64::max),
        solver_p50_us: pct(0.5),
        solver_p99_us: pct(0.99),
        real_time_factor: if wall > 0.0 {
            duration / wall
        } else {
            f64::INFINITY
        },
        non_optimal_steps: samples.iter().filter(|s| s.status != "optimal").count(),
        would_slip: frictional && (max_util > 1.0 + 1e-9 || min_fn < -1e-9),
        saturated_torques: 0,
        plant: "model".into(),
        max_slip: samples
            .last()
            .and_then(|s| s.measured.as_ref())
            .map_or(0.0, |m| {
                m.iter().map(|c| c.slip_distance).fold(0.0, f64::max)
            }),
        contact_losses: samples
            .last()
            .and_then(|s| s.measured.as_ref())
            .map_or(0, |m| m.iter().map(|c| c.losses).sum()),
        dropped_at: None,
    }
}

/// The summary as a table.
pub fn summary_table(s: &Summary) -> String {
    let mut out = String::new();
    let rows: [(&str, String); 18] = [
        ("plant", s.plant.clone()),
        ("scenario", s.scenario.clone()),
        (
            "steps / simulated time",
            format!("{} / {:.3} s", s.steps, s.simulated_time),
        ),
        (
            "object position error RMS / max (after 1 s)",
            format!(
                "{:.3e} / {:.3e} m",
                s.rms_position_error, s.max_position_error
            ),
        ),
        (
            "object orientation error RMS / max (after 1 s)",
            format!(
                "{:.3e} / {:.3e} rad",
                s.rms_orientation_error, s.max_orientation_error
            ),
        ),
        (
            "max friction utilisation (actual)",
            format!("{:.4}", s.max_friction_utilisation),
        ),
        (
            "min normal force (actual)",
            format!("{:.4} N", s.min_normal_force),
        ),
        (
            "max |planned − actual| force (after 1 s)",
            format!("{:.3e} N", s.max_planned_actual_difference),
        ),
        (
            "max |Σf − F|",
            format!("{:.3e} N", s.max_force_balance_error),
        ),
        ("max joint torque", format!("{:.3} N·m", s.max_joint_torque)),
        (
            "saturated joint torques",
            format!("{}", s.saturated_torques),
        ),
        (
            "solver time p50 / p99",
            format!("{:.1} / {:.1} µs", s.solver_p50_us, s.solver_p99_us),
        ),
        ("real-time factor", format!("{:.1}×", s.real_time_factor)),
        (
            "non-optimal distributions",
            format!("{}", s.non_optimal_steps),
        ),
        ("grasp would slip / slipped", format!("{}", s.would_slip)),
        (
            "max slip distance per contact",
            format!("{:.3e} m", s.max_slip),
        ),
        (
            "contact losses / dropped",
            format!(
                "{} / {}",
                s.contact_losses,
                s.dropped_at
                    .map_or("no".to_string(), |t| format!("at t = {t:.3} s"))
            ),
        ),
        ("", String::new()),
    ];
    for (k, v) in rows.iter().filter(|(k, _)| !k.is_empty()) {
        let _ = writeln!(out, "{k:<48} {v}");
    }
    out
}

/// Writes `summary.json` and the CSV series of the seed's Figures 9–14 into `dir`.
pub fn write_outputs(result: &RunResult, dir: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&result.summary).expect("serialisable"),
    )?;
    let n = result.samples.first().map_or(0, |s| s.planned.len());
    // Figure 9/11: object position and orientation, desired and actual.
    let mut object = String::from("t,x_d,y_d,z_d,x,y,z,yaw_d,pitch_d,roll_d,yaw,pitch,roll,position_error,orientation_error\n");
    // Figure 14: forces per robot, with Σf = F and f_x²+f_y² against μ²f_z².
    let mut forces = String::from("t,F_x,F_y,F_z");
    for j in 0..n {
        let _ = write!(forces, ",f{j}_x,f{j}_y,f{j}_z,f{j}_x_actual,f{j}_y_actual,f{j}_z_actual,f{j}_normal,f{j}_utilisation");
    }
    forces.push_str(",sum_fx,sum_fy,sum_fz\n");
    // Figures 12–13: joint coordinates.
    let mut joints = String::from("t");
    if let Some(s) = result.samples.first() {
        for (j, q) in s.q.iter().enumerate() {
            for k in 0..q.len() {
                let _ = write!(joints, ",r{j}_q{k}");
            }
        }
    }
    joints.push('\n');
    for s in &result.samples {
        let _ = writeln!(
            object,
            "{:.6},{},{},{},{},{},{},{},{},{},{},{},{},{:e},{:e}",
            s.t,
            s.position_desired.x,
            s.position_desired.y,
            s.position_desired.z,
            s.position.x,
            s.position.y,
            s.position.z,
            s.rpy_desired[0],
            s.rpy_desired[1],
            s.rpy_desired[2],
            s.rpy[0],
            s.rpy[1],
            s.rpy[2],
            s.position_error,
            s.orientation_error
        );
        let _ = write!(
            forces,
            "{:.6},{},{},{}",
            s.t, s.wrench[0], s.wrench[1], s.wrench[2]
        );
        let mut sum = Vector3::zeros();
        for j in 0..n {
            let (p, a) = (&s.planned[j], &s.actual[j]);
            sum += p.fixed_rows::<3>(0);
            let _ = write!(
                forces,
                ",{},{},{},{},{},{},{},{}",
                p[0], p[1], p[2], a[0], a[1], a[2], s.normal_force[j], s.friction_utilisation[j]
            );
        }
        let _ = writeln!(forces, ",{},{},{}", sum.x, sum.y, sum.z);
        let _ = write!(joints, "{:.6}", s.t);
        for q in s.q.iter().flatten() {
            let _ = write!(joints, ",{q}");
        }
        joints.push('\n');
    }
    std::fs::write(dir.join("object.csv"), object)?;
    std::fs::write(dir.join("forces.csv"), forces)?;
    std::fs::write(dir.join("joints.csv"), joints)?;
    Ok(())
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
}

impl CheckReport {
    /// Whether the whole trajectory is reachable and feasible.
    pub fn ok(&self) -> bool {
        self.first_unreachable.is_none() && self.first_infeasible.is_none()
    }
}

/// Walks the whole trajectory (100 Hz): IK for every robot, then the force distribution at the
/// desired motion, without simulating.
pub fn check(scenario: &Scenario) -> Result<CheckReport, RunError> {
    let mut system = System::new(scenario)?;
    let mut report = CheckReport::default();
    let duration = scenario.simulation.duration.0;
    let step = 0.01f64.min(duration);
    let count = (duration / step).round() as usize;
    let mut seeds: Option<Vec<Vec<f64>>> = None;
    for k in 0..=count {
        let t = k as f64 * step;
        let m = scenario.trajectory.at(t);
        report.samples += 1;
        let (q, v) = match (t, system.inverse_kinematics(&m, t, seeds.as_deref())) {
            (0.0, Err(_)) => match system.initial_state() {
                Ok(s) => (s.q, s.v),
                Err(e) => {
                    report.first_unreachable.get_or_insert((t, e.to_string()));
                    break;
                }
            },
            (_, Ok(x)) => x,
            (_, Err(e)) => {
                report.first_unreachable.get_or_insert((t, e.to_string()));
                break;
            }
        };
        for (j, arm) in system.arms.iter().enumerate() {
            let mut data = coopgrasp_core::Data::new(&arm.model);
            if coopgrasp_core::jacobian(&arm.model, &mut data, &q[j]).is_ok() {
                let n = arm.model.nq();
                let jac = nalgebra::DMatrix::from_fn(6, n, |r, c| data.jacobian[(r, c)]);
                let sigma = jac.singular_values().min();
                if report
                    .min_singular_value
                    .as_ref()
                    .is_none_or(|(s, _, _)| sigma < *s)
                {
                    report.min_singular_value = Some((sigma, t, arm.name.clone()));
                }
            }
        }
        seeds = Some(q.clone());
        if report.first_infeasible.is_none() {
            let state = State {
                t,
                q,
                v,
                position: m.position,
                rotation: m.rotation,
                velocity: m.velocity,
                omega: m.omega,
            };
            let cmd = system.control(&state);
            if !cmd.distribution.status.is_optimal() {
                report.first_infeasible = Some((t, cmd.distribution.status.to_string()));
            }
        }
    }
    Ok(report)
}
