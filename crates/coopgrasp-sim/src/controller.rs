//! The task-space controller (seed eqs. 31–35): from the measured state, the object wrench at
//! the commanded acceleration, its distribution into contact forces, and per arm the
//! computed torque. It also plans: the joint configurations that put the tools on the grasp
//! along the desired trajectory (IK).
//!
//! The controller owns its workspace — its own arm models and `Data`, the grasp, the force
//! solver and the command buffer — and shares nothing with a plant.
//!
//! Conventions: world frame z up; the force distribution is solved in the **object frame**
//! (the seed's (x₀, y₀, z₀): contact geometry is constant there and the paper's method, which
//! needs normals along z₀, applies); forces are rotated to the world for the torques.
use std::time::Instant;

use coopgrasp_core::MAX_DOF;
use coopgrasp_core::{
    self as core_, rpy, spatial::log_rotation, Contact, Data, ForceProblem, ForceSolver,
    FrictionModel, Grasp, Method, Model, Pose, RigidObject, RobotTerms,
};
use nalgebra::{Matrix6, Rotation3, SMatrix, SVector, Translation3, Vector3, Vector6};

use crate::build::{BuildError, SystemDescription};
use crate::scenario::{self, OrientationError, Scenario, Trajectory};
use crate::sensing::Measurement;
use crate::state::State;
use crate::trajectory::ObjectMotion;

/// A robot cannot reach its grasp (a physical failure of the plan, not bad input).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("robot '{robot}' cannot reach its grasp at t = {t:.3} s: {message}")]
pub struct Unreachable {
    /// Robot name.
    pub robot: String,
    /// Time (s).
    pub t: f64,
    /// The IK error with its residual.
    pub message: String,
}

/// The fraction of the object's weight (N), and of its weight times the grasp's size (N·m),
/// below which a wrench component the contacts cannot produce is dropped rather than making
/// the grasp degenerate (1e-4: far above the noise of a commanded wrench, ~1e-8 of it, and far
/// below what a task needs — the paper's literal rotation about the line through two contacts
/// needs 8e-3 of the weight times the grasp's size).
pub const UNPRODUCIBLE_FRACTION: f64 = 1e-4;

/// One arm as the controller knows it.
struct ControllerArm {
    name: String,
    /// Bound on |Jᵀf| per joint (N·m; eq. 11).
    tau_max: f64,
    model: Model,
    data: Data,
    object_from_tool: Pose,
    /// Where the IK at t = 0 starts, and its sequence of restarts (the scenario's `q0`,
    /// `ik_seed`).
    ik_seed: Vec<f64>,
    ik_sequence: u64,
    /// The configuration a redundant arm (more than 6 joints) is held near in the null space
    /// of its task: the configuration of its first tick.
    posture: Option<SVector<f64, MAX_DOF>>,
}

/// What the controller computed in one tick.
#[derive(Debug, Clone)]
pub struct Command {
    /// Joint torques per arm.
    pub torques: Vec<Vec<f64>>,
    /// Planned contact forces `[f; m]` on the object, world frame, per arm.
    pub planned: Vec<Vector6<f64>>,
    /// The object wrench W (world frame, about the object frame's origin: the centre of mass
    /// the controller believes, unless it estimates an offset).
    pub wrench: Vector6<f64>,
    /// The force distribution.
    pub distribution: core_::Distribution,
    /// Solve time of the force distribution (s).
    pub solve_time: f64,
    /// Desired object motion.
    pub desired: ObjectMotion,
    /// Joint torques clipped at their effort limits in this tick.
    pub saturated: usize,
    /// Why the force solver rejected this tick's problem (its status is then `solver_failed`).
    pub solve_error: Option<core_::Error>,
    /// The distribution was not optimal and the last feasible forces were held instead.
    pub held: bool,
    /// The friction margin made the problem infeasible and the full cones were used instead.
    pub margin_relaxed: bool,
    /// A 6-joint arm's Jacobian could not be inverted accurately (near a singularity): its
    /// computed torque used the damped pseudo-inverse.
    pub ill_conditioned: bool,
    /// The largest planned contact-torque use |Jᵀf| / τ_max over the arms' joints.
    pub torque_use: f64,
    /// The tick could not be computed (kinematics or dynamics of a state that overflows, e.g.
    /// velocities of 1e300): the first such error. The torques are then zero and the command
    /// must not be applied; the run loop stops with it, Python raises it.
    pub error: Option<core_::Error>,
}

/// The task-space controller; see the module documentation.
pub struct Controller {
    arms: Vec<ControllerArm>,
    object: RigidObject,
    gravity: Vector3<f64>,
    trajectory: Trajectory,
    orientation_error: OrientationError,
    dt: f64,
    kp: f64,
    kv: f64,
    method: Method,
    grasp: Grasp,
    solver: Box<ForceSolver>,
    command: Command,
    /// Buffer for the predicted mid-step state (allocated on the first tick).
    mid: Option<State>,
    /// Joint accelerations commanded in the last tick, per arm.
    last_qdd: Vec<SVector<f64, MAX_DOF>>,
    /// The last feasible forces and accelerations before this tick (restored if it fails).
    backup: (Vec<Vector6<f64>>, Vec<SVector<f64, MAX_DOF>>),
    /// Object acceleration and angular acceleration commanded in the last tick.
    last_object_acc: (Vector3<f64>, Vector3<f64>),
    /// The object wrench of the last tick, object frame.
    last_object_wrench: Vector6<f64>,
    /// The last optimal contact forces, object frame (held on a tick without one).
    last_feasible: Vec<Vector6<f64>>,
    /// The grasp with the full friction cones, when the friction margin is below 1: used on a
    /// tick where the margin leaves no feasible distribution (its contacts; the robot states
    /// are `grasp`'s).
    full_cones: Option<Grasp>,
    /// The force problems prepared for `grasp` and `full_cones` (validated and reduced once;
    /// per tick only the arms' Jacobians and the wrench are set).
    problem: Box<ForceProblem>,
    full_problem: Option<Box<ForceProblem>>,
    /// The distribution with the full cones (swapped into the command when it is used).
    relaxed: core_::Distribution,
    /// Ticks from measurements so far.
    ticks: usize,
    /// The contact-force loop's gain and integrals (world frame, per arm).
    force_gain: Option<f64>,
    force_integral: Vec<Vector3<f64>>,
    /// The planned contact forces of the last `delay / dt + 1` ticks (oldest first): a
    /// measured wrench `delay` old answers the plan of that many ticks before.
    planned_history: std::collections::VecDeque<Vec<Vector6<f64>>>,
    /// The state estimated from the last measurement (allocated on the first one).
    estimate: Option<State>,
    /// How far ahead of the state it is given the controller must act (s): the measurement's
    /// latency.
    lead: f64,
    /// Integral gain and the integrals of the object's position and orientation errors.
    ki: Option<f64>,
    integral: (Vector3<f64>, Vector3<f64>),
    /// The online estimate of the object's mass (when on).
    mass_estimator: Option<MassEstimator>,
    /// The pose filter's time constant (s) and the time of the last object-pose sample.
    pose_filter: Option<f64>,
    last_pose_sample: Option<f64>,
    /// The online estimate of the object's centre of mass (when on).
    com_estimator: Option<ComEstimator>,
    /// The joint observer's time constant (s), when on, and its estimates of the gap between
    /// the realised and the commanded joint accelerations.
    joint_filter: Option<f64>,
    joint_disturbance: Vec<SVector<f64, MAX_DOF>>,
}

/// Recursive least squares with forgetting for the object's mass from Newton's law,
/// `Σ f_measured = m (a − g)`, with the commanded acceleration as the regressor (the measured
/// acceleration would be the derivative of a noisy pose).
#[derive(Debug, Clone)]
pub struct MassEstimator {
    /// The estimate (kg).
    pub mass: f64,
    /// Its variance-like gain (kg² per (m/s²)²).
    covariance: f64,
    /// Forgetting factor per measurement (0.999: a memory of about one second at 1 kHz).
    forgetting: f64,
    /// Commanded accelerations of the last ticks (oldest first), to pair each measured wrench
    /// with the acceleration it answered.
    regressors: std::collections::VecDeque<Vector3<f64>>,
    /// Bounds the estimate is kept in (a fifth and five times the nominal mass).
    bounds: (f64, f64),
}

impl MassEstimator {
    fn new(nominal: f64, lag: usize) -> Self {
        MassEstimator {
            mass: nominal,
            covariance: 1.0,
            forgetting: 0.999,
            regressors: {
                let mut ring = std::collections::VecDeque::with_capacity(lag + 1);
                ring.extend(std::iter::repeat_n(Vector3::zeros(), lag));
                ring
            },
            bounds: (0.2 * nominal, 5.0 * nominal),
        }
    }

    /// One update with the measured total contact force and the acceleration commanded now.
    fn update(&mut self, force: &Vector3<f64>, gravity: &Vector3<f64>, a_cmd: &Vector3<f64>) {
        // The wrench measured now answered the acceleration commanded `lag` ticks before the
        // last one.
        self.regressors.push_back(*a_cmd);
        let a = self.regressors.pop_front().unwrap_or(*a_cmd);
        let phi = a - gravity;
        let p = self.covariance;
        let denominator = self.forgetting + p * phi.norm_squared();
        let gain = phi * (p / denominator);
        self.mass += gain.dot(&(force - phi * self.mass));
        self.mass = self.mass.clamp(self.bounds.0, self.bounds.1);
        self.covariance = (p - p * p * phi.norm_squared() / denominator) / self.forgetting;
    }
}

/// Recursive least squares with forgetting for the object's first moment of mass p = m c (c
/// the centre of mass in the object frame, m the mass) from the moment balance about the
/// object frame's origin, `Σⱼ (rⱼ × fⱼ + mⱼ) − (Î ω̇ + ω × Î ω) = (R p) × (a − g)`, with the
/// measured contact wrenches and the commanded accelerations as regressors (terms of second
/// order in c, such as the parallel-axis change of Î, are left out).
#[derive(Debug, Clone)]
pub struct ComEstimator {
    /// The estimate of p = m c (kg·m, object frame).
    first_moment: Vector3<f64>,
    /// Its covariance-like gain, kept at most its initial size in every direction (the
    /// component along gravity is unobservable while the object keeps its attitude; without
    /// the bound the forgetting would wind it up).
    covariance: nalgebra::Matrix3<f64>,
    forgetting: f64,
    /// Commanded (linear, angular) accelerations of the last ticks, oldest first.
    regressors: std::collections::VecDeque<(Vector3<f64>, Vector3<f64>)>,
    /// Bound on every component of c (m): half the object's extent along that axis.
    bound: Vector3<f64>,
}

impl ComEstimator {
    /// Initial covariance (per axis, (kg·m)² per (N·m)²·(m/s²)²: a gain that settles in ≈ 0.1 s).
    const INITIAL_COVARIANCE: f64 = 1e-2;

    fn new(lag: usize, half_extent: Vector3<f64>) -> Self {
        ComEstimator {
            first_moment: Vector3::zeros(),
            covariance: nalgebra::Matrix3::identity() * Self::INITIAL_COVARIANCE,
            forgetting: 0.999,
            regressors: {
                let mut ring = std::collections::VecDeque::with_capacity(lag + 1);
                ring.extend(std::iter::repeat_n(
                    (Vector3::zeros(), Vector3::zeros()),
                    lag,
                ));
                ring
            },
            bound: half_extent,
        }
    }

    /// One update: `moment` is the measured Σ (rⱼ × fⱼ + mⱼ) about the object frame's origin
    /// (world), `object` the controller's object (mass and inertia), `rotation` the object's
    /// attitude, `omega` its angular velocity, `acc` the accelerations commanded now.
    fn update(
        &mut self,
        moment: &Vector3<f64>,
        object: &RigidObject,
        rotation: &nalgebra::Matrix3<f64>,
        omega: &Vector3<f64>,
        gravity: &Vector3<f64>,
        acc: (Vector3<f64>, Vector3<f64>),
    ) {
        self.regressors.push_back(acc);
        let (a, omega_dot) = self.regressors.pop_front().unwrap_or(acc);
        let inertia = rotation * object.inertia * rotation.transpose();
        let y = moment - inertia * omega_dot - omega.cross(&(inertia * omega));
        // (R p) × φ = −[φ]× R p.
        let phi = -core_::spatial::skew(&(a - gravity)) * rotation;
        let p = self.covariance;
        let innovation =
            nalgebra::Matrix3::identity() * self.forgetting + phi * p * phi.transpose();
        // λI + ΦPΦᵀ ⪰ λI is invertible for any finite input; a non-finite one skips the update
        // (the tick reports it through the force solver).
        let Some(inverse) = innovation.try_inverse() else {
            return;
        };
        let gain = p * phi.transpose() * inverse;
        self.first_moment += gain * (y - phi * self.first_moment);
        let mass = object.mass;
        for k in 0..3 {
            let limit = self.bound[k] * mass;
            self.first_moment[k] = self.first_moment[k].clamp(-limit, limit);
        }
        let next = (p - gain * phi * p) / self.forgetting;
        let mut eigen = ((next + next.transpose()) * 0.5).symmetric_eigen();
        eigen.eigenvalues = eigen.eigenvalues.map(|l| l.min(Self::INITIAL_COVARIANCE));
        self.covariance = eigen.recompose();
    }

    /// The estimated centre of mass (object frame, m) for an object of mass `mass`.
    pub fn com(&self, mass: f64) -> Vector3<f64> {
        self.first_moment / mass
    }
}

/// `[f; m]` of a `[linear; angular]` pair.
fn six(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

impl Controller {
    /// Builds the controller for the arms and object of `description`, with the gains,
    /// trajectory and force distribution of `scenario`.
    pub fn new(description: &SystemDescription, scenario: &Scenario) -> Result<Self, BuildError> {
        let grasp_error = |e: core_::Error| BuildError {
            robot: "grasp".into(),
            message: e.to_string(),
        };
        let contacts: Vec<Contact> = description
            .arms
            .iter()
            .map(|a| Contact {
                position: a.object_from_tool.translation.vector,
                rotation: *a.object_from_tool.rotation.matrix(),
                model: a.contact_model,
                // The friction margin: plan inside a smaller cone than the one believed.
                mu: a.mu * scenario.controller.friction_margin(),
            })
            .collect();
        let fd = &scenario.force_distribution;
        let method = fd.method;
        let mut grasp = Grasp::new(&contacts).map_err(grasp_error)?;
        grasp.friction = FrictionModel::from_kind(method.default_friction(), fd.facets);
        grasp.f_min = fd.f_min.0;
        grasp.identity_objective = fd.objective == scenario::Objective::Identity;
        for (j, (arm, spec)) in description.arms.iter().zip(&scenario.robots).enumerate() {
            let mut terms = RobotTerms::new(arm.model.nq()).map_err(|e| BuildError {
                robot: arm.name.clone(),
                message: e.to_string(),
            })?;
            for k in 0..arm.model.nq() {
                terms.tau_max[k] = spec.tau_max.0;
            }
            if let Some(w) = &spec.weights {
                for (k, x) in w.iter().enumerate() {
                    terms.weights[k] = x.0;
                }
            }
            grasp.robots[j] = Some(terms);
        }
        let full_cones = (scenario.controller.friction_margin() < 1.0).then(|| {
            let mut full = grasp.clone();
            for (c, a) in full.contacts.iter_mut().zip(&description.arms) {
                c.mu = a.mu;
            }
            full
        });
        // What the grasp cannot produce is dropped while it is negligible at the task's scale:
        // a fraction of the object's weight, and of the weight times the grasp's size.
        let weight = description.object.mass * description.gravity.norm();
        let size = description
            .arms
            .iter()
            .map(|a| a.object_from_tool.translation.vector.norm())
            .fold(0.0, f64::max);
        let settings = core_::Settings::builder()
            .unproducible_tolerance(
                UNPRODUCIBLE_FRACTION * weight,
                UNPRODUCIBLE_FRACTION * weight * size,
            )
            .build()
            .map_err(grasp_error)?;
        let prepare =
            |g: &Grasp| ForceProblem::prepare_boxed(g, method, settings).map_err(grasp_error);
        let problem = prepare(&grasp)?;
        let full_problem = full_cones.as_ref().map(prepare).transpose()?;
        let (kp, kv) = scenario.controller.gains();
        // The measurement latency in ticks: what a measured wrench answers.
        let lag = (scenario.sensing.delay.0 / scenario.simulation.dt.0).round() as usize;
        let arms: Vec<ControllerArm> = description
            .arms
            .iter()
            .zip(&scenario.robots)
            .map(|(a, spec)| ControllerArm {
                name: a.name.clone(),
                tau_max: spec.tau_max.0,
                data: Data::new(&a.model),
                model: a.model.clone(),
                object_from_tool: a.object_from_tool,
                ik_seed: a.ik_seed.clone(),
                ik_sequence: a.ik_sequence,
                posture: None,
            })
            .collect();
        let n = arms.len();
        let command = Command {
            torques: arms.iter().map(|a| vec![0.0; a.model.nq()]).collect(),
            planned: vec![Vector6::zeros(); n],
            wrench: Vector6::zeros(),
            distribution: core_::Distribution::unsolved(n, core_::Status::MaxIterations),
            solve_time: 0.0,
            desired: scenario.trajectory.at(0.0),
            saturated: 0,
            solve_error: None,
            held: false,
            margin_relaxed: false,
            ill_conditioned: false,
            torque_use: 0.0,
            error: None,
        };
        Ok(Controller {
            arms,
            object: description.object,
            gravity: description.gravity,
            trajectory: scenario.trajectory.clone(),
            orientation_error: scenario.controller.orientation_error,
            dt: scenario.simulation.dt.0,
            kp,
            kv,
            method,
            grasp,
            solver: ForceSolver::boxed(),
            command,
            mid: None,
            last_qdd: vec![SVector::zeros(); n],
            backup: (vec![Vector6::zeros(); n], vec![SVector::zeros(); n]),
            last_object_acc: (Vector3::zeros(), Vector3::zeros()),
            last_feasible: vec![Vector6::zeros(); n],
            last_object_wrench: Vector6::zeros(),
            full_cones,
            problem,
            full_problem,
            relaxed: core_::Distribution::unsolved(n, core_::Status::MaxIterations),
            estimate: None,
            ticks: 0,
            force_gain: scenario.controller.force_feedback_gain(),
            force_integral: vec![Vector3::zeros(); n],
            planned_history: std::iter::repeat_n(vec![Vector6::zeros(); n], lag + 1).collect(),
            lead: 0.0,
            ki: scenario.controller.integral_gain(),
            integral: (Vector3::zeros(), Vector3::zeros()),
            mass_estimator: scenario
                .controller
                .estimates_mass()
                .then(|| MassEstimator::new(description.object.mass, lag)),
            pose_filter: scenario.controller.pose_filter_time(),
            last_pose_sample: None,
            com_estimator: scenario
                .controller
                .estimates_com()
                .then(|| ComEstimator::new(lag, description.object_size * 0.5)),
            joint_filter: scenario.controller.joint_filter_time(),
            joint_disturbance: vec![SVector::zeros(); n],
        })
    }

    /// The desired object trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The command of the last tick.
    pub fn command(&self) -> &Command {
        &self.command
    }

    /// The object mass the controller uses now (its online estimate, when on; kg).
    pub fn object_mass(&self) -> f64 {
        self.object.mass
    }

    /// The centre of mass the controller estimates (object frame, m), when it estimates one.
    pub fn estimated_com(&self) -> Option<Vector3<f64>> {
        self.com_estimator.as_ref().map(|e| e.com(self.object.mass))
    }

    /// Desired tool pose, twist and acceleration of arm `j` when the object follows `m`.
    fn tool_target(&self, j: usize, m: &ObjectMotion) -> (Pose, Vector6<f64>, Vector6<f64>) {
        let object = Pose::from_parts(
            Translation3::from(m.position),
            Rotation3::from_matrix_unchecked(m.rotation),
        );
        let pose = object * self.arms[j].object_from_tool;
        let r = m.rotation * self.arms[j].object_from_tool.translation.vector;
        let v = m.velocity + m.omega.cross(&r);
        let a = m.acceleration + m.omega_dot.cross(&r) + m.omega.cross(&m.omega.cross(&r));
        (pose, six(v, m.omega), six(a, m.omega_dot))
    }

    /// Joint configurations that put every tool on its grasp for the object motion `m`, and
    /// joint velocities matching the tool twists. With `seeds` (the last solution, along a
    /// trajectory) each arm's IK continues from its seed alone: a configuration reached only by
    /// restarting elsewhere would be a jump no continuous motion makes. Without, each arm
    /// starts from its `q0` (or the middle of its limits) and restarts from the deterministic
    /// sequence `ik_seed` until the grasp is reached.
    pub fn inverse_kinematics(
        &mut self,
        m: &ObjectMotion,
        t: f64,
        seeds: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<Vec<f64>>, Vec<Vec<f64>>), Unreachable> {
        let mut qs = Vec::new();
        let mut vs = Vec::new();
        for j in 0..self.arms.len() {
            let (pose, twist, _) = self.tool_target(j, m);
            let arm = &mut self.arms[j];
            let n = arm.model.nq();
            let defaults = core_::IkSettings::default();
            let (seed, settings) = match seeds {
                Some(s) => (
                    s[j].as_slice(),
                    core_::IkSettings {
                        starts: 1,
                        ..defaults
                    },
                ),
                None => (
                    arm.ik_seed.as_slice(),
                    core_::IkSettings {
                        start_sequence: arm.ik_sequence,
                        ..defaults
                    },
                ),
            };
            let unreachable = |message: String| Unreachable {
                robot: arm.name.clone(),
                t,
                message,
            };
            let sol = core_::ik(&arm.model, &mut arm.data, &pose, seed, &settings)
                .map_err(|e| unreachable(e.to_string()))?;
            let q: Vec<f64> = sol.q.to_vec();
            core_::jacobian(&arm.model, &mut arm.data, &q)
                .map_err(|e| unreachable(e.to_string()))?;
            let v = task_to_joint(&arm.data.jacobian, n, &twist);
            qs.push(q);
            vs.push(v.as_slice()[..n].to_vec());
        }
        Ok((qs, vs))
    }

    /// The initial state on the desired trajectory at t = 0.
    pub fn initial_state(&mut self) -> Result<State, Unreachable> {
        let m = self.trajectory.at(0.0);
        let (q, v) = self.inverse_kinematics(&m, 0.0, None)?;
        Ok(State {
            t: 0.0,
            q,
            v,
            position: m.position,
            rotation: m.rotation,
            velocity: m.velocity,
            omega: m.omega,
        })
    }

    /// Smallest singular value of each arm's 6 × n Jacobian at `q` (`None` for an arm whose
    /// Jacobian cannot be computed at `q`).
    pub fn jacobian_singular_values(&mut self, q: &[Vec<f64>]) -> Vec<Option<f64>> {
        self.arms
            .iter_mut()
            .zip(q)
            .map(|(arm, q)| {
                core_::jacobian(&arm.model, &mut arm.data, q).ok()?;
                let n = arm.model.nq();
                let jac = nalgebra::DMatrix::from_fn(6, n, |r, c| arm.data.jacobian[(r, c)]);
                Some(jac.singular_values().min())
            })
            .collect()
    }

    /// Names of the arms.
    pub fn arm_names(&self) -> impl Iterator<Item = &str> {
        self.arms.iter().map(|a| a.name.as_str())
    }

    /// The force distribution for the commanded object acceleration with the arms at `state`
    /// (object frame problem, world-frame result), into the command. The feedback part of the
    /// wrench (commanded less `feedforward`, the desired accelerations) is first projected onto
    /// what the grasp can produce: a correction no contact force can make is dropped, while what
    /// the trajectory itself needs and the grasp cannot give still makes the grasp degenerate.
    fn distribute(
        &mut self,
        state: &State,
        a_cmd: &Vector3<f64>,
        omega_dot_cmd: &Vector3<f64>,
        feedforward: (&Vector3<f64>, &Vector3<f64>),
    ) {
        let r = state.rotation;
        let wrench_of = |a: &Vector3<f64>, omega_dot: &Vector3<f64>| {
            core_::object_wrench(&self.object, &r, a, &state.omega, omega_dot, &self.gravity)
        };
        let mut w = wrench_of(a_cmd, omega_dot_cmd);
        let w_ff = wrench_of(feedforward.0, feedforward.1);
        if let Some(est) = &self.com_estimator {
            // The centre of mass off the frame's origin (to first order in it): the origin's
            // acceleration a moves the centre of mass by ω̇ × R c + ω × (ω × R c), and the
            // weight and inertial force act at R c.
            let p = r * est.first_moment;
            let omega = state.omega;
            let extra_force = omega_dot_cmd.cross(&p) + omega.cross(&omega.cross(&p));
            let extra_moment = p.cross(&(a_cmd - self.gravity));
            for k in 0..3 {
                w[k] += extra_force[k];
                w[3 + k] += extra_moment[k];
            }
        }
        let to_object = |w: &Vector6<f64>| {
            six(
                r.transpose() * w.fixed_rows::<3>(0),
                r.transpose() * w.fixed_rows::<3>(3),
            )
        };
        let mut w_obj = to_object(&w);
        let w_ff = to_object(&w_ff);
        // `None` only when the reduction's factorisation failed: the solve below reports it.
        if let Some(producible) = self.problem.producible(&(w_obj - w_ff)) {
            w_obj = w_ff + producible;
        }
        self.last_object_wrench = w_obj;
        // The torque rows of the force problem: each arm's Jacobian in object axes.
        let mut rejected = None;
        for (j, arm) in self.arms.iter_mut().enumerate() {
            let n = arm.model.nq();
            if let Err(e) = core_::jacobian(&arm.model, &mut arm.data, &state.q[j]) {
                self.command.error.get_or_insert(e);
                continue;
            }
            let terms = self.grasp.robots[j]
                .as_mut()
                .expect("every contact has a robot");
            for c in 0..n {
                let lin = r.transpose()
                    * Vector3::new(
                        arm.data.jacobian[(0, c)],
                        arm.data.jacobian[(1, c)],
                        arm.data.jacobian[(2, c)],
                    );
                let ang = r.transpose()
                    * Vector3::new(
                        arm.data.jacobian[(3, c)],
                        arm.data.jacobian[(4, c)],
                        arm.data.jacobian[(5, c)],
                    );
                for k in 0..3 {
                    terms.jacobian[(k, c)] = lin[k];
                    terms.jacobian[(3 + k, c)] = ang[k];
                }
            }
            if let Err(e) = self
                .problem
                .set_robot_state(j, &terms.jacobian, &terms.tau_hat[..n])
            {
                rejected.get_or_insert(e);
            }
        }
        let start = Instant::now();
        self.command.solve_error = match rejected {
            // A non-finite Jacobian (a non-finite state) is the tick's real reason.
            Some(e) => {
                self.command.distribution.reset(
                    self.arms.len(),
                    core_::Status::SolverFailed {
                        reason: core_::force::SolverFailure::RejectedInput,
                    },
                );
                Some(e)
            }
            None => solve_into(&mut self.problem, &w_obj, &mut self.command.distribution),
        };
        self.command.margin_relaxed = false;
        if let Some(full) = self
            .full_problem
            .as_mut()
            .filter(|_| !self.command.distribution.status.is_optimal())
        {
            // The margin is given up on this tick (counted), not the plan.
            // The same robot states the margin's problem accepted.
            let mut error = None;
            for (j, robot) in self.grasp.robots.iter().enumerate() {
                if let Some(robot) = robot {
                    if let Err(e) =
                        full.set_robot_state(j, &robot.jacobian, &robot.tau_hat[..robot.nq])
                    {
                        error.get_or_insert(e);
                    }
                }
            }
            let error = error.or_else(|| solve_into(full, &w_obj, &mut self.relaxed));
            if error.is_none() && self.relaxed.status.is_optimal() {
                std::mem::swap(&mut self.command.distribution, &mut self.relaxed);
                self.command.solve_error = None;
                self.command.margin_relaxed = true;
            }
        }
        self.command.wrench = w;
        self.command.solve_time = start.elapsed().as_secs_f64();
    }

    /// How much the last tick's force problem tolerates, found by bisection on the force problem
    /// with the arms where they are: the smallest factor on every contact's μ (the μ the
    /// controller believes, without its margin) that still leaves a feasible distribution, and
    /// the largest factor on the object's mass and inertia (the wrench scales with them) that
    /// does. `None` for μ when no contact has friction; a factor is capped at 1000.
    pub fn margins(&mut self) -> Margins {
        const CAP: f64 = 1000.0;
        // The grasp as it is now (the arms' Jacobians of the last tick) with the full cones.
        let mut base = self.grasp.clone();
        if let Some(full) = &self.full_cones {
            base.contacts = full.contacts.clone();
        }
        let w = self.last_object_wrench;
        let method = self.method;
        let solver = &mut self.solver;
        let mut feasible = |grasp: &Grasp, wrench: &Vector6<f64>| {
            solver
                .solve(grasp, wrench, method)
                .is_ok_and(|d| d.status.is_optimal())
        };
        let frictional = base.contacts.iter().any(|c| c.model.is_frictional());
        let mu_scale = frictional.then(|| {
            let mut grasp = base.clone();
            let mut with_mu = |scale: f64| {
                for (c, b) in grasp.contacts.iter_mut().zip(&base.contacts) {
                    c.mu = b.mu * scale;
                }
                feasible(&grasp, &w)
            };
            bisect(&mut with_mu, 1e-6, CAP, true)
        });
        let mass_scale = bisect(
            &mut |scale: f64| feasible(&base, &(w * scale)),
            1e-6,
            CAP,
            false,
        );
        Margins {
            mu_scale,
            mass_scale,
        }
    }

    /// One controller tick (allocation-free after the first): object wrench from the object
    /// dynamics at the commanded acceleration (eq. 31 with a PD on the object pose error), the
    /// force distribution, and per arm the task-space computed torque
    /// `Γ = M J⁻¹(ẍ_cmd − J̇q̇) + H + Jᵀf` (eqs. 33–35), saturated at the effort limits.
    pub fn tick(&mut self, state: &State) -> &Command {
        self.lead = 0.0;
        self.tick_ahead(state)
    }

    /// One tick from a measurement: the state is estimated from it (see `estimate_into`) and
    /// the torques are computed for the time the measurement is
    /// received (the state predicted over the latency).
    pub fn tick_measured(&mut self, m: &Measurement) -> &Command {
        // The first measurement sizes the estimate (an allocation, once).
        let mut estimate = self.estimate.take().unwrap_or_else(|| State {
            // The time the measurement describes: the first estimate is the measurement (h = 0).
            t: m.t - m.delay,
            q: m.q.clone(),
            v: m.v.clone(),
            position: m.object_position,
            rotation: m.object_rotation,
            velocity: Vector3::zeros(),
            omega: Vector3::zeros(),
        });
        self.estimate_into(m, &mut estimate);
        // The wrench measured now answers the last tick's command; a tick that held its forces
        // (or the start, before any command) did not command what the regressor says.
        let answered = self.ticks > 0 && !self.command.held;
        self.ticks += 1;
        if let Some(est) = self.mass_estimator.as_mut().filter(|_| answered) {
            let total: Vector3<f64> = m
                .wrenches
                .iter()
                .map(|w| w.fixed_rows::<3>(0).into_owned())
                .sum();
            est.update(&total, &self.gravity, &self.last_object_acc.0);
            self.object.mass = est.mass;
        }
        if let Some(est) = self.com_estimator.as_mut().filter(|_| answered) {
            let mut moment = Vector3::zeros();
            for (arm, w) in self.arms.iter().zip(&m.wrenches) {
                let r = estimate.rotation * arm.object_from_tool.translation.vector;
                moment += r.cross(&w.fixed_rows::<3>(0)) + w.fixed_rows::<3>(3);
            }
            est.update(
                &moment,
                &self.object,
                &estimate.rotation,
                &estimate.omega,
                &self.gravity,
                self.last_object_acc,
            );
        }
        if let Some(kf) = self.force_gain.filter(|_| answered) {
            // ∫(planned − measured), the measurement paired with the plan it answers (the
            // latency before it), bounded so the correction stays within 20 N per axis.
            let limit = 20.0 / kf;
            let answered_plan = self
                .planned_history
                .front()
                .unwrap_or(&self.command.planned);
            for ((integral, planned), measured) in self
                .force_integral
                .iter_mut()
                .zip(answered_plan)
                .zip(&m.wrenches)
            {
                let e = planned.fixed_rows::<3>(0) - measured.fixed_rows::<3>(0);
                *integral = (*integral + e * self.dt).map(|x| x.clamp(-limit, limit));
            }
        }
        self.lead = m.delay;
        self.tick_ahead(&estimate);
        self.estimate = Some(estimate);
        if let Some(mut oldest) = self.planned_history.pop_front() {
            oldest.copy_from_slice(&self.command.planned);
            self.planned_history.push_back(oldest);
        }
        &self.command
    }

    /// The state estimated from measurement `m` (at the time it describes, `m.t − m.delay`):
    /// joints as measured; the object pose from a fresh sample, otherwise the last estimate
    /// moved by the estimated twist over one step; the twist as measured, otherwise from the
    /// arms' tool twists (least squares over the contacts: v_tool = v + ω × r for every
    /// contact, ω_tool = ω for rigid grasps).
    fn estimate_into(&mut self, m: &Measurement, s: &mut State) {
        let t = m.t - m.delay;
        let h = t - s.t;
        s.t = t;
        match self.joint_filter {
            Some(tau) => {
                // A joint observer (per joint): the velocity by an α–β filter that also
                // estimates the gap d between the realised and the commanded acceleration u
                // (without it the estimate lags by (ẍ − u)·τ wherever the plant is not the
                // model), the position moved by that velocity and pulled towards its
                // measurement; critically damped, time constant τ. At the first measurement
                // h = 0 and the estimate is the measurement.
                let r = (-h / tau).exp();
                let (alpha, beta) = (1.0 - r * r, (1.0 - r) * (1.0 - r));
                for j in 0..s.q.len() {
                    let u = &self.last_qdd[j];
                    let d = &mut self.joint_disturbance[j];
                    for k in 0..s.q[j].len() {
                        let a = u[k] + d[k];
                        let v = s.v[j][k] + a * h;
                        let q = s.q[j][k] + (s.v[j][k] + 0.5 * a * h) * h;
                        let innovation = m.v[j][k] - v;
                        s.v[j][k] = v + alpha * innovation;
                        if h > 0.0 {
                            d[k] += beta * innovation / h;
                        }
                        s.q[j][k] = q + (m.q[j][k] - q) * (1.0 - r);
                    }
                }
            }
            None => {
                for (a, b) in s.q.iter_mut().zip(&m.q) {
                    a.copy_from_slice(b);
                }
                for (a, b) in s.v.iter_mut().zip(&m.v) {
                    a.copy_from_slice(b);
                }
            }
        }
        let twist = match m.object_twist {
            Some(twist) => twist,
            None => self.twist_from_tools(&s.q, &s.v, &s.rotation),
        };
        let previous_sample = self.last_pose_sample;
        if m.object_pose_fresh {
            self.last_pose_sample = Some(t);
        }
        // The filter is for a pose sampled at a rate, with the twist estimated from the arms;
        // a pose and twist measured every step are taken as they are.
        let filter = self.pose_filter.filter(|_| m.object_twist.is_none());
        match (m.object_pose_fresh, filter, previous_sample) {
            // Without the filter (or at the first sample) a sample replaces the estimate.
            (true, None, _) | (true, _, None) => {
                s.position = m.object_position;
                s.rotation = m.object_rotation;
            }
            (fresh, filter, previous) => {
                s.position += twist.0 * h;
                s.rotation = Rotation3::from_scaled_axis(twist.1 * h).matrix() * s.rotation;
                if let (true, Some(tau), Some(t0)) = (fresh, filter, previous) {
                    // Complementary filter: the arms' motion carries the estimate at every
                    // step (it moves with the tools, so the arm loops do not chase the
                    // motion capture's noise), the samples take out its drift and any slip.
                    let gain = 1.0 - (-(t - t0) / tau).exp();
                    s.position += (m.object_position - s.position) * gain;
                    let turn = log_rotation(&(m.object_rotation * s.rotation.transpose()));
                    s.rotation = Rotation3::from_scaled_axis(turn * gain).matrix() * s.rotation;
                }
            }
        }
        s.velocity = twist.0;
        s.omega = twist.1;
    }

    /// The object's twist from the arms' tool twists (allocation-free least squares, 6 × 6
    /// normal equations; a 1e-12 relative regularisation leaves unobservable directions, such
    /// as the spin about the line of two point contacts, at zero).
    fn twist_from_tools(
        &mut self,
        q: &[Vec<f64>],
        v: &[Vec<f64>],
        rotation: &nalgebra::Matrix3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut normal = Matrix6::zeros();
        let mut rhs = Vector6::zeros();
        for (j, arm) in self.arms.iter_mut().enumerate() {
            if core_::jacobian(&arm.model, &mut arm.data, &q[j]).is_err() {
                continue;
            }
            let n = arm.model.nq();
            let mut vq = SVector::<f64, MAX_DOF>::zeros();
            vq.as_mut_slice()[..n].copy_from_slice(&v[j]);
            let tool: Vector6<f64> = arm.data.jacobian * vq;
            let r = rotation * arm.object_from_tool.translation.vector;
            // Linear rows: [I, −[r]×] [v; ω] = v_tool.
            let skew = core_::spatial::skew(&r);
            let mut a = SMatrix::<f64, 6, 6>::zeros();
            for k in 0..3 {
                a[(k, k)] = 1.0;
                for c in 0..3 {
                    a[(k, 3 + c)] = -skew[(k, c)];
                }
            }
            let rows = if self.grasp.contacts[j].model == core_::ContactModel::Rigid {
                for k in 0..3 {
                    a[(3 + k, 3 + k)] = 1.0;
                }
                6
            } else {
                3
            };
            for row in 0..rows {
                let ar = a.row(row);
                normal += ar.transpose() * ar;
                rhs += ar.transpose() * tool[row];
            }
        }
        let reg = 1e-12 * (1.0 + normal.trace());
        normal += Matrix6::identity() * reg;
        let x = normal
            .cholesky()
            .map(|c| c.solve(&rhs))
            .unwrap_or_else(Vector6::zeros);
        (
            x.fixed_rows::<3>(0).into_owned(),
            x.fixed_rows::<3>(3).into_owned(),
        )
    }

    fn tick_ahead(&mut self, state: &State) -> &Command {
        let dt = self.dt;
        self.command.error = None;
        // The torques are held for the whole step (zero-order hold). Computing them for the
        // middle of the step — desired motion at t + dt/2 and the state predicted there from the
        // last tick's accelerations — makes the hold error second order in dt.
        let mut mid = self.mid.take().unwrap_or_else(|| state.clone());
        predict_mid_step(
            state,
            &mut mid,
            self.lead + 0.5 * dt,
            &self.last_qdd,
            &self.last_object_acc,
        );
        let state = &mid;
        let desired = self.trajectory.at(state.t);
        let (kp, kv) = (self.kp, self.kv);
        let e_p = desired.position - state.position;
        let e_r = match self.orientation_error {
            OrientationError::So3 => log_rotation(&(desired.rotation * state.rotation.transpose())),
            OrientationError::Rpy => {
                rpy::angular_velocity_from_rpy_rates(desired.rpy)
                    * (desired.rpy - rpy::rpy_from_rotation(&state.rotation))
            }
        };
        let mut a_cmd = desired.acceleration + (desired.velocity - state.velocity) * kv + e_p * kp;
        let mut omega_dot_cmd = desired.omega_dot + (desired.omega - state.omega) * kv + e_r * kp;
        if let Some(ki) = self.ki {
            // Integral action, with the integral bounded so that k_i·∫e stays within g
            // (10 m/s², and 10 rad/s²): it can carry up to twice the believed mass, and does not
            // wind up without bound while the force distribution is infeasible.
            let limit = 10.0 / ki;
            let clamp = |v: Vector3<f64>| v.map(|x| x.clamp(-limit, limit));
            self.integral.0 = clamp(self.integral.0 + e_p * dt);
            self.integral.1 = clamp(self.integral.1 + e_r * dt);
            a_cmd += self.integral.0 * ki;
            omega_dot_cmd += self.integral.1 * ki;
        }
        self.last_object_acc = (a_cmd, omega_dot_cmd);
        self.distribute(
            state,
            &a_cmd,
            &omega_dot_cmd,
            (&desired.acceleration, &desired.omega_dot),
        );
        let ok = self.command.distribution.status.is_optimal();
        // A tick without an optimal distribution keeps the last feasible forces (object frame)
        // rather than dropping the arms' share of the load; the tick keeps its status and reason.
        self.command.held = !ok;
        self.command.saturated = 0;
        self.command.ill_conditioned = false;
        self.command.torque_use = 0.0;
        // What this tick changes of the controller's memory, to take back if it fails.
        for j in 0..self.arms.len() {
            self.backup.0[j] = self.last_feasible[j];
            self.backup.1[j] = self.last_qdd[j];
        }
        for j in 0..self.arms.len() {
            if ok && self.command.error.is_none() {
                self.last_feasible[j] = self.command.distribution.forces[j];
            }
            let f_obj = self.last_feasible[j];
            let f = six(
                state.rotation * f_obj.fixed_rows::<3>(0),
                state.rotation * f_obj.fixed_rows::<3>(3),
            );
            self.command.planned[j] = f;
            let (pose_d, twist_d, acc_ff) = self.tool_target(j, &desired);
            let arm = &mut self.arms[j];
            let n = arm.model.nq();
            let (q, v) = (&state.q[j], &state.v[j]);
            // `distribute` has just computed this arm's FK and Jacobian at `q` in the
            // controller's own `Data`.
            let tool = arm.data.world_from_tool;
            let jac = arm.data.jacobian; // 6 × MAX_DOF, zero beyond nq
            let mut vq = SVector::<f64, MAX_DOF>::zeros();
            vq.as_mut_slice()[..n].copy_from_slice(v);
            let twist = jac * vq;
            let drift = match core_::jacobian_drift_from_placements(&arm.model, &mut arm.data, v) {
                Ok(d) => d,
                Err(e) => {
                    self.command.error.get_or_insert(e);
                    self.command.torques[j].fill(0.0);
                    continue;
                }
            };
            let ep = pose_d.translation.vector - tool.translation.vector;
            let er = log_rotation(&(pose_d.rotation.matrix() * tool.rotation.matrix().transpose()));
            let mut xdd = Vector6::zeros();
            for k in 0..3 {
                xdd[k] = acc_ff[k] + kv * (twist_d[k] - twist[k]) + kp * ep[k] - drift[k];
                xdd[3 + k] = acc_ff[3 + k] + kv * (twist_d[3 + k] - twist[3 + k]) + kp * er[k]
                    - drift[3 + k];
            }
            if let Some(ki) = self.ki {
                // The arms' task loops carry the object's integral too, moved to the contact as
                // a rigid-body correction: the load an arm's PD does not carry, or the sinking of
                // a compliant contact, is what holds the object off its target; correcting only
                // W would wind up against the arms' own loops (docs/control.md §3).
                let r = state.rotation * arm.object_from_tool.translation.vector;
                let (ip, ir) = self.integral;
                let lin = ip + ir.cross(&r);
                for k in 0..3 {
                    xdd[k] += ki * lin[k];
                    xdd[3 + k] += ki * ir[k];
                }
            }
            // A redundant arm's self-motion is not seen by the task: left alone it drifts (a
            // Panda carrying the tray ran its joints past their limits within 2 s). A PD on the
            // first tick's configuration with the task's gains, projected onto the null space:
            // q̈ = J⁺(ẍ − J q̈₀) + q̈₀ = J⁺ẍ + (I − J⁺J) q̈₀.
            let mut posture_acc = SVector::<f64, MAX_DOF>::zeros();
            if n > 6 {
                let posture = arm.posture.get_or_insert_with(|| {
                    let mut p = SVector::<f64, MAX_DOF>::zeros();
                    p.as_mut_slice()[..n].copy_from_slice(q);
                    p
                });
                for k in 0..n {
                    posture_acc[k] = -kv * v[k] - kp * (q[k] - posture[k]);
                }
                xdd -= jac * posture_acc;
            }
            let (mut qdd, ill_conditioned) = task_to_joint_checked(&jac, n, &xdd);
            qdd += posture_acc;
            self.command.ill_conditioned |= ill_conditioned;
            self.last_qdd[j] = qdd;
            // The planned contact-torque use |Jᵀf| / τ_max (eq. 11's bound).
            let jtf = jac.transpose() * f;
            for k in 0..n {
                self.command.torque_use = self.command.torque_use.max(jtf[k].abs() / arm.tau_max);
            }
            // The contact-force loop's correction rides on the planned force.
            let mut applied = f;
            if let Some(kf) = self.force_gain {
                let c = self.force_integral[j] * kf;
                for k in 0..3 {
                    applied[k] += c[k];
                }
            }
            // The placements are still those of `distribute`'s Jacobian at `q` (the drift reads
            // them and writes only velocities and accelerations).
            let tau = match core_::rnea_with_tool_wrench_from_placements(
                &arm.model,
                &mut arm.data,
                v,
                &qdd.as_slice()[..n],
                &applied,
            ) {
                Ok(tau) => tau,
                Err(e) => {
                    self.command.error.get_or_insert(e);
                    self.command.torques[j].fill(0.0);
                    continue;
                }
            };
            for (k, (out, &t)) in self.command.torques[j].iter_mut().zip(tau).enumerate() {
                // The model's joint damping is known: compensated at the measured velocity.
                let t = t + arm.model.joints()[k].damping * v[k];
                let limit = arm.model.joints()[k].limits.effort;
                *out = t.clamp(-limit, limit);
                if t.abs() > limit {
                    self.command.saturated += 1;
                }
            }
        }
        if self.command.error.is_some() {
            // A failed tick leaves no trace in what the next one starts from (its forces and
            // accelerations came from an unusable state); its torques are not to be applied.
            for j in 0..self.arms.len() {
                self.last_feasible[j] = self.backup.0[j];
                self.last_qdd[j] = self.backup.1[j];
                self.command.torques[j].fill(0.0);
            }
        }
        self.command.desired = desired;
        self.mid = Some(mid);
        &self.command
    }
}

/// One force solve into `out`; a rejected input is kept with its real reason (returned) and the
/// status says the solver did not solve.
fn solve_into(
    problem: &mut ForceProblem,
    w_obj: &Vector6<f64>,
    out: &mut core_::Distribution,
) -> Option<core_::Error> {
    match problem.solve_into(w_obj, out) {
        Ok(()) => None,
        Err(e) => {
            out.reset(
                problem.grasp().contacts.len(),
                core_::Status::SolverFailed {
                    reason: core_::force::SolverFailure::RejectedInput,
                },
            );
            Some(e)
        }
    }
}

/// What a force problem tolerates (see [`Controller::margins`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// The smallest factor on μ that keeps the problem feasible: `Some(f64::INFINITY)` when
    /// even 1000× does not; `None` without frictional contacts.
    pub mu_scale: Option<f64>,
    /// The largest factor on the object's mass (and inertia) that keeps it feasible: 0 when
    /// even the smallest load is infeasible, 1000 at the cap.
    pub mass_scale: f64,
}

/// The boundary of a monotone feasibility predicate on [lo, hi] to 0.1 % (relative):
/// `increasing` — feasible above the boundary (returns the smallest feasible value, ∞ when
/// none); otherwise feasible below it (returns the largest feasible value, 0 when none).
fn bisect(feasible: &mut impl FnMut(f64) -> bool, lo: f64, hi: f64, increasing: bool) -> f64 {
    let (mut a, mut b) = (lo, hi);
    if increasing {
        if !feasible(b) {
            return f64::INFINITY;
        }
        if feasible(a) {
            return a;
        }
    } else {
        if feasible(b) {
            return b;
        }
        if !feasible(a) {
            return 0.0;
        }
    }
    // Geometric bisection: the boundary may be anywhere over six decades.
    while b / a > 1.001 {
        let m = (a * b).sqrt();
        if feasible(m) == increasing {
            b = m;
        } else {
            a = m;
        }
    }
    if increasing {
        b
    } else {
        a
    }
}

/// The state `h` later under constant accelerations (joints `qdd`, object `object_acc`), written
/// into `mid` without allocating.
fn predict_mid_step(
    s: &State,
    mid: &mut State,
    h: f64,
    qdd: &[SVector<f64, MAX_DOF>],
    object_acc: &(Vector3<f64>, Vector3<f64>),
) {
    mid.t = s.t + h;
    for j in 0..s.q.len() {
        for i in 0..s.q[j].len() {
            mid.q[j][i] = s.q[j][i] + h * s.v[j][i] + 0.5 * h * h * qdd[j][i];
            mid.v[j][i] = s.v[j][i] + h * qdd[j][i];
        }
    }
    mid.position = s.position + s.velocity * h + object_acc.0 * (0.5 * h * h);
    mid.velocity = s.velocity + object_acc.0 * h;
    mid.rotation = Rotation3::from_scaled_axis(s.omega * h + object_acc.1 * (0.5 * h * h)).matrix()
        * s.rotation;
    mid.omega = s.omega + object_acc.1 * h;
}

/// Joint accelerations for task accelerations `x`: `J⁻¹x` for a square, regular J, otherwise
/// the damped pseudo-inverse `Jᵀ(JJᵀ + λ²I)⁻¹x` (λ² = 1e-8); fixed sizes, no allocation.
pub fn task_to_joint(
    j: &SMatrix<f64, 6, MAX_DOF>,
    n: usize,
    x: &Vector6<f64>,
) -> SVector<f64, MAX_DOF> {
    task_to_joint_checked(j, n, x).0
}

/// [`task_to_joint`], and whether a square J was too ill-conditioned to invert (the damped
/// pseudo-inverse was used instead: near a singularity).
pub fn task_to_joint_checked(
    j: &SMatrix<f64, 6, MAX_DOF>,
    n: usize,
    x: &Vector6<f64>,
) -> (SVector<f64, MAX_DOF>, bool) {
    if n == 6 {
        let square: [[f64; 6]; 6] = core::array::from_fn(|r| core::array::from_fn(|c| j[(r, c)]));
        let rhs: [f64; 6] = core::array::from_fn(|r| x[r]);
        if let Some(y) = core_::linalg::solve_square(square, rhs) {
            // The residual of the solve, from J itself: a near-singular J passes the pivots but
            // not this.
            let mut residual = 0.0;
            for r in 0..6 {
                let mut s = -x[r];
                for (c, yc) in y.iter().enumerate() {
                    s += j[(r, c)] * yc;
                }
                residual += s * s;
            }
            if y.iter().all(|v| v.is_finite()) && residual.sqrt() <= 1e-9 * (1.0 + x.norm()) {
                let mut out = SVector::<f64, MAX_DOF>::zeros();
                out.as_mut_slice()[..6].copy_from_slice(&y);
                return (out, false);
            }
        }
    }
    // JJᵀ + λ²I is positive definite for any finite J; a failure means non-finite input,
    // which gives non-finite torques the plant rejects.
    let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * 1e-8;
    let y = jjt
        .cholesky()
        .map(|c| c.solve(x))
        .unwrap_or_else(|| Vector6::repeat(f64::NAN));
    (j.transpose() * y, n == 6)
}
