//! What a run records: one [`Sample`] per control step (desired and actual object motion, the
//! planned and the measured contact forces, joints, the solver's outcome) and the [`Summary`]
//! figures computed from them. Pure data and arithmetic: the writers live in [`crate::output`].
use std::collections::BTreeMap;
use std::fmt::Write as _;

use coopgrasp_core::{rpy, spatial::log_rotation, Status};
use nalgebra::{Matrix3, Vector3, Vector6};
use serde::Serialize;

use crate::controller::Command;
use crate::plant::{ContactMeasurement, PlantStep};
use crate::scenario::PlantKind;
use crate::state::State;
use crate::trajectory::ObjectMotion;

/// One recorded step.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Desired and actual object position (m).
    pub position_desired: Vector3<f64>,
    /// Actual position.
    pub position: Vector3<f64>,
    /// Actual orientation, `world_from_object`.
    pub rotation: Matrix3<f64>,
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
    /// What the plant measured per contact during the step (actual forces, normal force,
    /// friction utilisation, slip, contact state).
    pub contacts: Vec<ContactMeasurement>,
    /// Joint positions per robot.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities per robot.
    pub v: Vec<Vec<f64>>,
    /// Joint torques per robot.
    pub torques: Vec<Vec<f64>>,
    /// Force-distribution status.
    pub status: Status,
    /// Iterations of the force distribution.
    pub iterations: usize,
    /// Objective of the force distribution.
    pub objective: f64,
    /// Solve time (s).
    pub solve_time: f64,
    /// `[F; M]` of the wrench the contacts cannot produce, dropped before distributing (within
    /// the controller's task tolerance; zero when all of it was producible).
    pub unproducible: Vector6<f64>,
    /// The distribution was not optimal: the last feasible forces were held.
    pub held: bool,
    /// The friction margin was given up on this tick (it left no feasible distribution).
    pub margin_relaxed: bool,
    /// An arm's Jacobian was too ill-conditioned to invert (damped pseudo-inverse used).
    pub ill_conditioned: bool,
    /// The largest planned |Jᵀf| / τ_max.
    pub torque_use: f64,
    /// Joint torques the plant clipped at its own effort limits in this step.
    pub plant_saturated: usize,
}

impl Sample {
    /// Sample of the step from `state` (the plant's state at the step start), under `command`,
    /// with what the plant measured (`step`), against the desired motion `desired` at `state.t`.
    pub fn new(state: &State, desired: &ObjectMotion, command: &Command, step: &PlantStep) -> Self {
        Sample {
            t: state.t,
            position_desired: desired.position,
            position: state.position,
            rotation: state.rotation,
            rpy_desired: desired.rpy,
            rpy: rpy::rpy_from_rotation(&state.rotation),
            position_error: (desired.position - state.position).norm(),
            orientation_error: log_rotation(&(desired.rotation * state.rotation.transpose()))
                .norm(),
            wrench: command.wrench,
            planned: command.planned.clone(),
            contacts: step.contacts.clone(),
            q: state.q.clone(),
            v: state.v.clone(),
            torques: command.torques.clone(),
            status: command.distribution.status.clone(),
            iterations: command.distribution.iterations,
            objective: command.distribution.objective,
            solve_time: command.solve_time,
            unproducible: command.distribution.unproducible,
            held: command.held,
            margin_relaxed: command.margin_relaxed,
            ill_conditioned: command.ill_conditioned,
            torque_use: command.torque_use,
            plant_saturated: step.saturated,
        }
    }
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
    /// Max |Σf − F| over the planned forces (N): a consistency check of the solver's own
    /// equality, not a validation.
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
    /// Whether the grasp slipped or would slip: actual forces outside a friction cone or
    /// pulling, sliding of more than 1 mm at a contact, a lost contact, or a dropped object.
    pub would_slip: bool,
    /// Joint torques clipped at their effort limits (count over all ticks and joints).
    pub saturated_torques: usize,
    /// "model" or "rapier".
    pub plant: String,
    /// Largest sliding distance accumulated at one contact (m; 0 where the plant's grasp
    /// cannot slide, as on the model plant).
    pub max_slip: f64,
    /// Largest sliding distance at one contact accumulated after the transient (the window
    /// the tracking errors are judged in; m).
    pub max_slip_settled: f64,
    /// Contact losses over all contacts.
    pub contact_losses: usize,
    /// When the object was dropped (its position error passed `rapier.drop_distance`); the
    /// run stops there.
    pub dropped_at: Option<f64>,
    /// Ticks whose distribution was not optimal and held the last feasible forces (= the
    /// non-optimal ticks; each keeps its status and reason in the log).
    pub held_ticks: usize,
    /// Ticks on which the friction margin was given up (full cones used).
    pub margin_relaxed_ticks: usize,
    /// Ticks on which a 6-joint arm's Jacobian was too ill-conditioned to invert.
    pub ill_conditioned_ticks: usize,
    /// Largest planned contact-torque use max |Jᵀf| / τ_max (eq. 11; 1 = at the bound). The
    /// joints carry more: `max_joint_torque` is the whole computed torque.
    pub max_planned_torque_use: f64,
    /// Joint torques the plant clipped at its own effort limits (`[plant] effort_limit`);
    /// `None` where the plant has none.
    pub plant_saturated_torques: Option<usize>,
    /// The controller's final estimate of the object's mass (kg), when it estimates it.
    pub estimated_mass: Option<f64>,
    /// The controller's final estimate of the object's centre of mass (object frame, m), when
    /// it estimates it.
    pub estimated_com: Option<[f64; 3]>,
    /// Steps on which a frictional contact pulled (f_n ≤ 0; utilisation reported as
    /// `plant::PULLING`).
    pub pulling_steps: usize,
    /// The non-optimal ticks by status name (`infeasible`, `degenerate`, …); each tick's
    /// reason is in the log's `/solver` topic.
    pub non_optimal_by_status: BTreeMap<String, usize>,
    /// Largest |F| and |M| of the wrench dropped as unproducible on one tick (N, N·m; see
    /// `Sample::unproducible`).
    pub max_unproducible_force: f64,
    /// See `max_unproducible_force`.
    pub max_unproducible_moment: f64,
}

/// Collects the samples of a run and computes its summary.
pub struct Recorder {
    scenario: String,
    plant: PlantKind,
    /// Which contacts are frictional (not rigid grasps).
    frictional: Vec<bool>,
    samples: Vec<Sample>,
    saturated: usize,
    /// Record solve times as 0 (byte-identical logs of reruns).
    pub zero_wall_clock: bool,
    /// Whether the plant has effort limits of its own.
    pub plant_limits: bool,
}

impl Recorder {
    /// A recorder for `scenario` on `plant`, with room for `capacity` samples; `frictional`
    /// says which contacts have friction (rigid grasps do not).
    pub fn new(scenario: &str, plant: PlantKind, frictional: Vec<bool>, capacity: usize) -> Self {
        Recorder {
            scenario: scenario.into(),
            plant,
            frictional,
            samples: Vec::with_capacity(capacity),
            saturated: 0,
            zero_wall_clock: false,
            plant_limits: false,
        }
    }

    /// Records one step; returns the sample.
    pub fn record(
        &mut self,
        state: &State,
        desired: &ObjectMotion,
        command: &Command,
        step: &PlantStep,
    ) -> &Sample {
        self.saturated += command.saturated;
        let mut sample = Sample::new(state, desired, command, step);
        if self.zero_wall_clock {
            sample.solve_time = 0.0;
        }
        self.samples.push(sample);
        self.samples.last().expect("just pushed")
    }

    /// The samples so far.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The summary of a run of `duration` (s) that took `wall` seconds and dropped the object
    /// at `dropped_at`; and the samples.
    pub fn finish(
        self,
        duration: f64,
        wall: f64,
        dropped_at: Option<f64>,
    ) -> (Summary, Vec<Sample>) {
        let summary = summarise(&self, duration, wall, dropped_at);
        (summary, self.samples)
    }
}

fn summarise(rec: &Recorder, duration: f64, wall: f64, dropped_at: Option<f64>) -> Summary {
    let samples = &rec.samples;
    // Errors are judged after the transient (1 s), or over the whole run when it is shorter —
    // or ended, by a drop, within the first second (the errors up to the drop, not none).
    let end = dropped_at.unwrap_or(duration).min(duration);
    let transient = if end > 1.0 { 1.0 } else { 0.0 };
    let settled: Vec<&Sample> = samples.iter().filter(|s| s.t >= transient).collect();
    let rms = |f: &dyn Fn(&Sample) -> f64| {
        (settled.iter().map(|s| f(s).powi(2)).sum::<f64>() / settled.len().max(1) as f64).sqrt()
    };
    let max = |f: &dyn Fn(&Sample) -> f64| settled.iter().map(|s| f(s)).fold(0.0, f64::max);
    let mut times: Vec<f64> = samples.iter().map(|s| s.solve_time * 1e6).collect();
    times.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        times
            .get(((times.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    // Friction and normal force only where they mean something (not on rigid grasps).
    let frictional_index: Vec<usize> = (0..rec.frictional.len())
        .filter(|&j| rec.frictional[j])
        .collect();
    let max_util = samples
        .iter()
        .flat_map(|s| {
            frictional_index
                .iter()
                .map(|&j| s.contacts[j].friction_utilisation)
        })
        .fold(0.0, f64::max);
    let min_fn = samples
        .iter()
        .flat_map(|s| frictional_index.iter().map(|&j| s.contacts[j].normal_force))
        .fold(f64::INFINITY, f64::min);
    let diff = settled
        .iter()
        .flat_map(|s| {
            s.planned
                .iter()
                .zip(&s.contacts)
                .map(|(a, b)| (a - b.force).fixed_rows::<3>(0).norm())
        })
        .fold(0.0, f64::max);
    let balance = samples
        .iter()
        .filter(|s| s.status.is_optimal())
        .map(|s| {
            (s.planned
                .iter()
                .map(|f| f.fixed_rows::<3>(0).into_owned())
                .sum::<Vector3<f64>>()
                - s.wrench.fixed_rows::<3>(0))
            .norm()
        })
        .fold(0.0, f64::max);
    let last = samples.last();
    let max_slip = last.map_or(0.0, |s| {
        s.contacts
            .iter()
            .map(|c| c.slip_distance)
            .fold(0.0, f64::max)
    });
    let max_slip_settled = match (last, settled.first()) {
        (Some(end), Some(start)) => end
            .contacts
            .iter()
            .zip(&start.contacts)
            .map(|(e, s)| e.slip_distance - s.slip_distance)
            .fold(0.0, f64::max),
        _ => 0.0,
    };
    let contact_losses = last.map_or(0, |s| s.contacts.iter().map(|c| c.losses).sum());
    let frictional = !frictional_index.is_empty();
    // Forces outside a cone (possible only where the plant does not clamp friction) or motion
    // evidence (sliding, lost contacts, a drop: what a frictional engine shows).
    let forces_slip = frictional && (max_util > 1.0 + 1e-9 || min_fn < -1e-9);
    let motion_slip = max_slip > 1e-3 || contact_losses > 0 || dropped_at.is_some();
    Summary {
        scenario: rec.scenario.clone(),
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
        non_optimal_steps: samples.iter().filter(|s| !s.status.is_optimal()).count(),
        would_slip: forces_slip || motion_slip,
        saturated_torques: rec.saturated,
        plant: rec.plant.name().into(),
        max_slip,
        max_slip_settled,
        contact_losses,
        dropped_at,
        held_ticks: samples.iter().filter(|s| s.held).count(),
        margin_relaxed_ticks: samples.iter().filter(|s| s.margin_relaxed).count(),
        ill_conditioned_ticks: samples.iter().filter(|s| s.ill_conditioned).count(),
        max_planned_torque_use: samples.iter().map(|s| s.torque_use).fold(0.0, f64::max),
        plant_saturated_torques: rec
            .plant_limits
            .then(|| samples.iter().map(|s| s.plant_saturated).sum()),
        estimated_mass: None,
        estimated_com: None,
        pulling_steps: samples
            .iter()
            .filter(|s| {
                frictional_index
                    .iter()
                    .any(|&j| s.contacts[j].friction_utilisation == crate::plant::PULLING)
            })
            .count(),
        non_optimal_by_status: samples.iter().filter(|s| !s.status.is_optimal()).fold(
            BTreeMap::new(),
            |mut by, s| {
                *by.entry(s.status.name().to_string()).or_insert(0) += 1;
                by
            },
        ),
        max_unproducible_force: samples
            .iter()
            .map(|s| s.unproducible.fixed_rows::<3>(0).norm())
            .fold(0.0, f64::max),
        max_unproducible_moment: samples
            .iter()
            .map(|s| s.unproducible.fixed_rows::<3>(3).norm())
            .fold(0.0, f64::max),
    }
}

/// The summary as a table.
pub fn summary_table(s: &Summary) -> String {
    // One row per figure: a label and its formatted value.
    macro_rules! row {
        ($label:expr, $($format:tt)+) => {
            ($label, format!($($format)+))
        };
    }
    let none_or = |x: Option<String>, none: &str| x.unwrap_or_else(|| none.to_string());
    #[rustfmt::skip]
    let rows = [
        row!("plant", "{}", s.plant),
        row!("scenario", "{}", s.scenario),
        row!("steps / simulated time", "{} / {:.3} s", s.steps, s.simulated_time),
        row!("object position error RMS / max (after 1 s)", "{:.3e} / {:.3e} m", s.rms_position_error, s.max_position_error),
        row!("object orientation error RMS / max (after 1 s)", "{:.3e} / {:.3e} rad", s.rms_orientation_error, s.max_orientation_error),
        row!("max friction utilisation (actual)", "{:.4}", s.max_friction_utilisation),
        row!("min normal force (actual)", "{:.4} N", s.min_normal_force),
        row!("max |planned − actual| force (after 1 s)", "{:.3e} N", s.max_planned_actual_difference),
        row!("max |Σf − F| (planned, consistency)", "{:.3e} N", s.max_force_balance_error),
        row!("max joint torque", "{:.3} N·m", s.max_joint_torque),
        row!("saturated joint torques", "{}", s.saturated_torques),
        row!("joint torques clipped by the plant", "{}", none_or(s.plant_saturated_torques.map(|n| n.to_string()), "none (no plant limits)")),
        row!("max planned |Jᵀf| / τ_max", "{:.3}", s.max_planned_torque_use),
        row!("held / margin-relaxed / ill-conditioned ticks", "{} / {} / {}", s.held_ticks, s.margin_relaxed_ticks, s.ill_conditioned_ticks),
        row!("estimated object mass", "{}", none_or(s.estimated_mass.map(|m| format!("{m:.4} kg")), "not estimated")),
        row!("estimated centre of mass (object frame)", "{}", none_or(s.estimated_com.map(|c| format!("[{:.4}, {:.4}, {:.4}] m", c[0], c[1], c[2])), "not estimated")),
        row!("solver time p50 / p99", "{:.1} / {:.1} µs", s.solver_p50_us, s.solver_p99_us),
        row!("real-time factor", "{:.1}×", s.real_time_factor),
        row!("non-optimal distributions", "{}{}", s.non_optimal_steps, if s.non_optimal_by_status.is_empty() { String::new() } else { format!(" ({})", s.non_optimal_by_status.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")) }),
        row!("max unproducible wrench dropped", "{:.3e} N / {:.3e} N·m", s.max_unproducible_force, s.max_unproducible_moment),
        row!("grasp would slip / slipped", "{}", s.would_slip),
        row!("steps with a pulling contact", "{}", s.pulling_steps),
        row!("max slip distance per contact (all / after 1 s)", "{:.3e} / {:.3e} m", s.max_slip, s.max_slip_settled),
        row!("contact losses / dropped", "{} / {}", s.contact_losses, none_or(s.dropped_at.map(|t| format!("at t = {t:.3} s")), "no")),
    ];
    let mut out = String::new();
    for (k, v) in &rows {
        let _ = writeln!(out, "{k:<48} {v}");
    }
    out
}
