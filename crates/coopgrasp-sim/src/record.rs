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
        let mut sample = Sample {
            t: 0.0,
            position_desired: Vector3::zeros(),
            position: Vector3::zeros(),
            rotation: Matrix3::identity(),
            rpy_desired: Vector3::zeros(),
            rpy: Vector3::zeros(),
            position_error: 0.0,
            orientation_error: 0.0,
            wrench: Vector6::zeros(),
            planned: Vec::new(),
            contacts: Vec::new(),
            q: Vec::new(),
            v: Vec::new(),
            torques: Vec::new(),
            status: Status::Optimal,
            iterations: 0,
            objective: 0.0,
            solve_time: 0.0,
            unproducible: Vector6::zeros(),
            held: false,
            margin_relaxed: false,
            ill_conditioned: false,
            torque_use: 0.0,
            plant_saturated: 0,
        };
        sample.fill(state, desired, command, step);
        sample
    }

    /// Copies `other` into `self`, field by field, reusing the vectors' allocations (the
    /// derived `clone_from` would build every vector anew): the output thread's boxes are
    /// refilled so. Naming every field, it stops compiling when a field is added.
    pub fn copy_from(&mut self, other: &Sample) {
        let Sample {
            t,
            position_desired,
            position,
            rotation,
            rpy_desired,
            rpy,
            position_error,
            orientation_error,
            wrench,
            planned,
            contacts,
            q,
            v,
            torques,
            status,
            iterations,
            objective,
            solve_time,
            unproducible,
            held,
            margin_relaxed,
            ill_conditioned,
            torque_use,
            plant_saturated,
        } = other;
        self.t = *t;
        self.position_desired = *position_desired;
        self.position = *position;
        self.rotation = *rotation;
        self.rpy_desired = *rpy_desired;
        self.rpy = *rpy;
        self.position_error = *position_error;
        self.orientation_error = *orientation_error;
        self.wrench = *wrench;
        self.planned.clone_from(planned);
        self.contacts.clone_from(contacts);
        self.q.clone_from(q);
        self.v.clone_from(v);
        self.torques.clone_from(torques);
        self.status.clone_from(status);
        self.iterations = *iterations;
        self.objective = *objective;
        self.solve_time = *solve_time;
        self.unproducible = *unproducible;
        self.held = *held;
        self.margin_relaxed = *margin_relaxed;
        self.ill_conditioned = *ill_conditioned;
        self.torque_use = *torque_use;
        self.plant_saturated = *plant_saturated;
    }

    /// The sample of the same step as [`Sample::new`], into this one, reusing its allocations (the run loop's recorder
    /// refills one sample per step).
    pub fn fill(
        &mut self,
        state: &State,
        desired: &ObjectMotion,
        command: &Command,
        step: &PlantStep,
    ) {
        self.t = state.t;
        self.position_desired = desired.position;
        self.position = state.position;
        self.rotation = state.rotation;
        self.rpy_desired = desired.rpy;
        self.rpy = rpy::rpy_from_rotation(&state.rotation);
        self.position_error = (desired.position - state.position).norm();
        self.orientation_error =
            log_rotation(&(desired.rotation * state.rotation.transpose())).norm();
        self.wrench = command.wrench;
        self.planned.clone_from(&command.planned);
        self.contacts.clone_from(&step.contacts);
        self.q.clone_from(&state.q);
        self.v.clone_from(&state.v);
        self.torques.clone_from(&command.torques);
        self.status.clone_from(&command.distribution.status);
        self.iterations = command.distribution.iterations;
        self.objective = command.distribution.objective;
        self.solve_time = command.solve_time;
        self.unproducible = command.distribution.unproducible;
        self.held = command.held;
        self.margin_relaxed = command.margin_relaxed;
        self.ill_conditioned = command.ill_conditioned;
        self.torque_use = command.torque_use;
        self.plant_saturated = step.saturated;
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
    /// Simulated / wall time, end to end (the outputs written included).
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
    /// Shares of the run's wall time (last, so that `coopgrasp.RunSummary` reads logs written
    /// before they existed) spent in the controller's ticks, the plant's steps and
    /// handing samples to the output thread (waits for it included); 0 in reproducible runs.
    pub tick_share: f64,
    /// See `tick_share`.
    pub plant_share: f64,
    /// See `tick_share`.
    pub output_share: f64,
    /// The output thread's busy time (encoding and writing the MCAP log and the CSV series,
    /// beside the loop) over the run's wall time; 0 without outputs or in reproducible runs.
    pub writer_busy_share: f64,
    /// The model plant's integrator (`[simulation] integrator`: "rk4" or
    /// "semi_implicit_euler", which differ in accuracy); `None` on the Rapier plant.
    pub integrator: Option<String>,
}

/// Collects a run's figures as it goes, sample by sample, in memory that does not grow with
/// the duration (the summary's accumulators, one reused [`Sample`] and a fixed histogram of
/// solve times); it keeps every `keep_every`-th sample only where the caller asks for them.
pub struct Recorder {
    scenario: String,
    plant: PlantKind,
    /// Which contacts are frictional (not rigid grasps).
    frictional: Vec<bool>,
    /// The last recorded sample, refilled in place each step.
    current: Option<Sample>,
    kept: Vec<Sample>,
    keep_every: usize,
    figures: Figures,
    saturated: usize,
    /// Record solve times as 0 (byte-identical logs of reruns).
    pub zero_wall_clock: bool,
    /// Whether the plant has effort limits of its own.
    pub plant_limits: bool,
}

/// The time after which tracking errors are judged (s): the transient before it is left out
/// when the run lasts longer.
pub const TRANSIENT: f64 = 1.0;

impl Recorder {
    /// A recorder for `scenario` on `plant` that keeps every `keep_every`-th sample (0: none;
    /// the summary is computed from all of them either way) with room for `capacity` kept
    /// samples; `frictional` says which contacts have friction (rigid grasps do not).
    pub fn new(
        scenario: &str,
        plant: PlantKind,
        frictional: Vec<bool>,
        keep_every: usize,
        capacity: usize,
    ) -> Self {
        Recorder {
            scenario: scenario.into(),
            plant,
            frictional,
            current: None,
            kept: Vec::with_capacity(if keep_every == 0 { 0 } else { capacity }),
            keep_every,
            figures: Figures::default(),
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
        let index = self.figures.steps;
        match self.current.as_mut() {
            Some(sample) => sample.fill(state, desired, command, step),
            None => self.current = Some(Sample::new(state, desired, command, step)),
        }
        let sample = self.current.as_mut().expect("filled above");
        if self.zero_wall_clock {
            sample.solve_time = 0.0;
        }
        self.figures.add(sample, &self.frictional);
        if self.keep_every > 0 && index % self.keep_every == 0 {
            self.kept.push(sample.clone());
        }
        sample
    }

    /// The samples kept so far.
    pub fn samples(&self) -> &[Sample] {
        &self.kept
    }

    /// The summary of a run of `duration` (s) that took `wall` seconds and dropped the object
    /// at `dropped_at`; and the kept samples.
    pub fn finish(
        self,
        duration: f64,
        wall: f64,
        dropped_at: Option<f64>,
    ) -> (Summary, Vec<Sample>) {
        let summary = self.summarise(duration, wall, dropped_at);
        (summary, self.kept)
    }

    fn summarise(&self, duration: f64, wall: f64, dropped_at: Option<f64>) -> Summary {
        let f = &self.figures;
        // Errors are judged after the transient, or over the whole run when it is shorter —
        // or ended, by a drop, within the transient (the errors up to the drop, not none).
        let end = dropped_at.unwrap_or(duration).min(duration);
        let settled = if end > TRANSIENT { &f.settled } else { &f.all };
        let rms = |sum_sq: f64| (sum_sq / settled.count.max(1) as f64).sqrt();
        let last = self.current.as_ref();
        let max_slip = last.map_or(0.0, |s| {
            s.contacts
                .iter()
                .map(|c| c.slip_distance)
                .fold(0.0, f64::max)
        });
        let max_slip_settled = match (last, &settled.start_slip) {
            (Some(end), Some(start)) => end
                .contacts
                .iter()
                .zip(start)
                .map(|(e, s)| e.slip_distance - s)
                .fold(0.0, f64::max),
            _ => 0.0,
        };
        let contact_losses = last.map_or(0, |s| s.contacts.iter().map(|c| c.losses).sum());
        let frictional = self.frictional.iter().any(|&x| x);
        // Forces outside a cone (possible only where the plant does not clamp friction) or
        // motion evidence (sliding, lost contacts, a drop: what a frictional engine shows).
        let forces_slip = frictional
            && (f.max_utilisation > 1.0 + 1e-9 || f.min_normal_force.is_some_and(|m| m < -1e-9));
        let motion_slip = max_slip > 1e-3 || contact_losses > 0 || dropped_at.is_some();
        let non_optimal_steps = f.non_optimal_by_status.values().sum();
        Summary {
            scenario: self.scenario.clone(),
            steps: f.steps,
            simulated_time: duration,
            rms_position_error: rms(settled.position_sq),
            max_position_error: settled.position_max,
            rms_orientation_error: rms(settled.orientation_sq),
            max_orientation_error: settled.orientation_max,
            max_friction_utilisation: f.max_utilisation,
            min_normal_force: f.min_normal_force.unwrap_or(0.0),
            max_planned_actual_difference: settled.planned_actual_max,
            max_force_balance_error: f.force_balance_max,
            max_joint_torque: f.joint_torque_max,
            solver_p50_us: f.solve_times.percentile(0.5) * 1e6,
            solver_p99_us: f.solve_times.percentile(0.99) * 1e6,
            real_time_factor: if wall > 0.0 {
                duration / wall
            } else {
                f64::INFINITY
            },
            tick_share: 0.0,
            plant_share: 0.0,
            output_share: 0.0,
            writer_busy_share: 0.0,
            integrator: None,
            non_optimal_steps,
            would_slip: forces_slip || motion_slip,
            saturated_torques: self.saturated,
            plant: self.plant.name().into(),
            max_slip,
            max_slip_settled,
            contact_losses,
            dropped_at,
            held_ticks: f.held,
            margin_relaxed_ticks: f.margin_relaxed,
            ill_conditioned_ticks: f.ill_conditioned,
            max_planned_torque_use: f.torque_use_max,
            plant_saturated_torques: self.plant_limits.then_some(f.plant_saturated),
            estimated_mass: None,
            estimated_com: None,
            pulling_steps: f.pulling,
            non_optimal_by_status: f.non_optimal_by_status.clone(),
            max_unproducible_force: f.unproducible_force_max,
            max_unproducible_moment: f.unproducible_moment_max,
        }
    }
}

/// The summary's accumulators over every recorded sample.
#[derive(Default)]
struct Figures {
    steps: usize,
    /// Every sample, and those at or after [`TRANSIENT`] (the summary picks one at the end,
    /// when it knows whether the run outlasted the transient).
    all: Window,
    settled: Window,
    max_utilisation: f64,
    min_normal_force: Option<f64>,
    force_balance_max: f64,
    joint_torque_max: f64,
    non_optimal_by_status: BTreeMap<String, usize>,
    held: usize,
    margin_relaxed: usize,
    ill_conditioned: usize,
    torque_use_max: f64,
    plant_saturated: usize,
    pulling: usize,
    unproducible_force_max: f64,
    unproducible_moment_max: f64,
    solve_times: TimeHistogram,
}

/// Tracking figures over a window of the run.
#[derive(Default)]
struct Window {
    count: usize,
    position_sq: f64,
    position_max: f64,
    orientation_sq: f64,
    orientation_max: f64,
    planned_actual_max: f64,
    /// Each contact's slip distance at the window's first sample.
    start_slip: Option<Vec<f64>>,
}

impl Window {
    fn add(&mut self, s: &Sample) {
        self.count += 1;
        self.position_sq += s.position_error.powi(2);
        self.position_max = self.position_max.max(s.position_error);
        self.orientation_sq += s.orientation_error.powi(2);
        self.orientation_max = self.orientation_max.max(s.orientation_error);
        for (planned, measured) in s.planned.iter().zip(&s.contacts) {
            let d = (planned - measured.force).fixed_rows::<3>(0).norm();
            self.planned_actual_max = self.planned_actual_max.max(d);
        }
        if self.start_slip.is_none() {
            self.start_slip = Some(s.contacts.iter().map(|c| c.slip_distance).collect());
        }
    }
}

impl Figures {
    fn add(&mut self, s: &Sample, frictional: &[bool]) {
        self.steps += 1;
        self.all.add(s);
        if s.t >= TRANSIENT {
            self.settled.add(s);
        }
        // Friction and normal force only where they mean something (not on rigid grasps).
        let mut pulling = false;
        for (c, _) in s.contacts.iter().zip(frictional).filter(|(_, &f)| f) {
            self.max_utilisation = self.max_utilisation.max(c.friction_utilisation);
            let min = self.min_normal_force.get_or_insert(c.normal_force);
            *min = min.min(c.normal_force);
            pulling |= c.friction_utilisation == crate::plant::PULLING;
        }
        self.pulling += usize::from(pulling);
        if s.status.is_optimal() {
            let planned: Vector3<f64> = s
                .planned
                .iter()
                .map(|f| f.fixed_rows::<3>(0).into_owned())
                .sum();
            let imbalance = (planned - s.wrench.fixed_rows::<3>(0)).norm();
            self.force_balance_max = self.force_balance_max.max(imbalance);
        } else {
            *self
                .non_optimal_by_status
                .entry(s.status.name().to_string())
                .or_insert(0) += 1;
        }
        for x in s.torques.iter().flatten() {
            self.joint_torque_max = self.joint_torque_max.max(x.abs());
        }
        self.held += usize::from(s.held);
        self.margin_relaxed += usize::from(s.margin_relaxed);
        self.ill_conditioned += usize::from(s.ill_conditioned);
        self.torque_use_max = self.torque_use_max.max(s.torque_use);
        self.plant_saturated += s.plant_saturated;
        self.unproducible_force_max = self
            .unproducible_force_max
            .max(s.unproducible.fixed_rows::<3>(0).norm());
        self.unproducible_moment_max = self
            .unproducible_moment_max
            .max(s.unproducible.fixed_rows::<3>(3).norm());
        self.solve_times.add(s.solve_time);
    }
}

/// Solve times in logarithmic bins, 0.2 % wide, from 1 ns to 100 s (a time below 1 ns — the
/// zeros of a reproducible run — counts as 0): percentiles within 0.1 % in 100 kB, whatever the
/// number of samples.
struct TimeHistogram {
    /// `bins[0]`: below [`TimeHistogram::FLOOR`]; `bins[k]`: [FLOOR·RATIO^(k−1), FLOOR·RATIO^k).
    bins: Vec<u64>,
    count: u64,
}

impl TimeHistogram {
    const FLOOR: f64 = 1e-9;
    const RATIO: f64 = 1.002;
    /// ln(100 s / 1 ns) / ln(1.002) ≈ 12,677 bins, and the one below the floor.
    const BINS: usize = 12_679;

    fn add(&mut self, seconds: f64) {
        let k = if seconds < Self::FLOOR || seconds.is_nan() {
            0
        } else {
            let k = ((seconds / Self::FLOOR).ln() / Self::RATIO.ln()).floor() as usize + 1;
            k.min(Self::BINS - 1)
        };
        self.bins[k] += 1;
        self.count += 1;
    }

    /// The `p`-quantile as the sorted samples' element at index round((count − 1)·p), as
    /// the geometric centre of its bin (0 for the bin below the floor).
    fn percentile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((self.count - 1) as f64 * p).round() as u64;
        let mut seen = 0;
        for (k, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen > rank {
                if k == 0 {
                    return 0.0;
                }
                return Self::FLOOR * Self::RATIO.powf(k as f64 - 0.5);
            }
        }
        unreachable!("the rank is below the count")
    }
}

impl Default for TimeHistogram {
    fn default() -> Self {
        TimeHistogram {
            bins: vec![0; Self::BINS],
            count: 0,
        }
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
        row!("plant", "{}{}", s.plant, s.integrator.as_ref().map(|i| format!(" ({i})")).unwrap_or_default()),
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
        row!("real-time factor (end to end)", "{:.1}×", s.real_time_factor),
        row!("wall time: tick / plant / output (writer busy)", "{:.0} % / {:.0} % / {:.0} % ({:.0} %)", 100.0 * s.tick_share, 100.0 * s.plant_share, 100.0 * s.output_share, 100.0 * s.writer_busy_share),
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

#[cfg(test)]
mod tests {
    use super::TimeHistogram;
    use rand::{RngExt, SeedableRng};

    /// The histogram's percentiles against the sorted samples' (the definition it replaces):
    /// within its 0.1 % half-bin, for log-spread times, a few ties and the zeros of a
    /// reproducible run.
    #[test]
    fn time_percentiles_match_the_sorted_samples_within_a_half_bin() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for count in [1usize, 2, 3, 10, 999, 20_000] {
            let mut times: Vec<f64> = (0..count)
                .map(|k| match k % 17 {
                    0 => 0.0,
                    1 => 2.5e-6,
                    _ => 10f64.powf(rng.random_range(-8.0..-2.0)),
                })
                .collect();
            let mut histogram = TimeHistogram::default();
            times.iter().for_each(|&t| histogram.add(t));
            times.sort_by(f64::total_cmp);
            for p in [0.0, 0.01, 0.5, 0.9, 0.99, 1.0] {
                let exact = times[((count - 1) as f64 * p).round() as usize];
                let binned = histogram.percentile(p);
                assert!(
                    (binned - exact).abs() <= 1.001e-3 * exact,
                    "{count} samples, p = {p}: {binned} against {exact}"
                );
            }
        }
    }
}
