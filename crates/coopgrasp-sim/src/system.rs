//! The cooperative system built from a scenario: the arms, the object, the grasp, the
//! task-space controller (seed eqs. 31–35) and the model plant (arms + object as one closed
//! kinematic chain).
//!
//! Conventions: world frame z up; the force distribution is solved in the **object frame**
//! (the seed's (x₀, y₀, z₀): contact geometry is constant there and the paper's method, which
//! needs normals along z₀, applies); forces are rotated to the world for the torques.
use std::time::Instant;

use coopgrasp_core::MAX_DOF;
use coopgrasp_core::{
    self as core_, rpy, spatial::log_rotation, Contact, ContactModel, Data, ForceSolver,
    FrictionModel, Grasp, Method, Model, Pose, RigidObject, RobotTerms,
};
use nalgebra::{
    DMatrix, DVector, Matrix3, Matrix6, Rotation3, SMatrix, SVector, Translation3, Vector3, Vector6,
};

use crate::scenario::{self, ContactKind, OrientationError, RobotModel, Scenario};
use crate::trajectory::ObjectMotion;

/// Why a system cannot be built or run.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    /// A robot model failed to load.
    #[error("robot '{robot}': {message}")]
    Robot {
        /// Robot name.
        robot: String,
        /// What failed.
        message: String,
    },
    /// A robot cannot reach its grasp at time `t`.
    #[error("robot '{robot}' cannot reach its grasp at t = {t:.3} s: {message}")]
    Unreachable {
        /// Robot name.
        robot: String,
        /// Time.
        t: f64,
        /// The IK error with residual.
        message: String,
    },
    /// A non-finite number appeared.
    #[error("non-finite value in {what} at t = {t:.3} s")]
    NonFinite {
        /// Where.
        what: String,
        /// When.
        t: f64,
    },
}

/// One arm and its grasp.
pub struct Arm {
    /// Name.
    pub name: String,
    /// Kinematics and dynamics.
    pub model: Model,
    data: Data,
    /// The tool (contact) frame in the object frame: position relative to the centre of mass,
    /// rotation = contact frame (z = inward normal).
    pub object_from_tool: Pose,
    /// Contact model.
    pub contact_model: ContactModel,
    /// Limit on |Jᵀf| (N·m).
    pub tau_max: f64,
}

impl Arm {
    /// Constraint dimension at the grasp (3 for point/soft contacts in the plant, 6 for rigid).
    pub fn constraint_dim(&self) -> usize {
        if self.contact_model == ContactModel::Rigid {
            6
        } else {
            3
        }
    }
}

/// The state of the whole system.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Time (s).
    pub t: f64,
    /// Joint positions per arm.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities per arm.
    pub v: Vec<Vec<f64>>,
    /// Object centre of mass (m).
    pub position: Vector3<f64>,
    /// `world_from_object`.
    pub rotation: Matrix3<f64>,
    /// Object velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Object angular velocity, world axes (rad/s).
    pub omega: Vector3<f64>,
}

/// What the controller computed in one tick.
#[derive(Debug, Clone)]
pub struct Command {
    /// Joint torques per arm.
    pub torques: Vec<Vec<f64>>,
    /// Planned contact forces `[f; m]` on the object, world frame, per arm.
    pub planned: Vec<Vector6<f64>>,
    /// The object wrench W (world frame, about the centre of mass).
    pub wrench: Vector6<f64>,
    /// The force distribution.
    pub distribution: core_::Distribution,
    /// Solve time of the force distribution (s).
    pub solve_time: f64,
    /// Desired object motion.
    pub desired: ObjectMotion,
    /// Joint torques clipped at their effort limits in this tick.
    pub saturated: usize,
}

/// Arms, object, grasp, controller gains and the force solver.
pub struct System {
    /// The arms.
    pub arms: Vec<Arm>,
    /// The object.
    pub object: RigidObject,
    /// Box size (m).
    pub object_size: Vector3<f64>,
    /// Gravity (world).
    pub gravity: Vector3<f64>,
    /// The scenario it was built from.
    pub scenario: Scenario,
    kp: f64,
    kv: f64,
    method: Method,
    grasp: Grasp,
    solver: Box<ForceSolver>,
    stabilisation: f64,
    /// Buffer for the predicted mid-step state (allocated on the first tick).
    mid: Option<State>,
    /// Joint accelerations commanded in the last tick, per arm.
    last_qdd: Vec<SVector<f64, MAX_DOF>>,
    /// Object acceleration and angular acceleration commanded in the last tick.
    last_object_acc: (Vector3<f64>, Vector3<f64>),
}

fn pose_from(xyz: &[scenario::Finite; 3], ypr: &[scenario::Finite; 3]) -> Pose {
    Pose::from_parts(
        Translation3::new(xyz[0].0, xyz[1].0, xyz[2].0),
        Rotation3::from_matrix_unchecked(rpy::rotation_from_rpy(Vector3::new(
            ypr[0].0, ypr[1].0, ypr[2].0,
        ))),
    )
}

/// `[f; m]` of a `[linear; angular]` pair.
fn six(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

impl System {
    /// Builds the system (loads robots, sets up the grasp and the solver).
    pub fn new(scenario: &Scenario) -> Result<Self, SystemError> {
        let mut arms = Vec::new();
        let mut contacts = Vec::new();
        for r in &scenario.robots {
            let base = pose_from(&r.base_xyz, &r.base_rpy);
            let model = match &r.model {
                RobotModel::PaperArm => core_::paper_arm_at(base),
                RobotModel::Mdh { joints, tool } => mdh_model(&r.name, joints, tool, base)?,
                RobotModel::Urdf {
                    path,
                    base_link,
                    tip_link,
                } => core_::urdf::from_urdf(path, base_link, tip_link)
                    .map_err(|e| SystemError::Robot {
                        robot: r.name.clone(),
                        message: e.to_string(),
                    })?
                    .with_base(base),
            };
            let model = model.with_gravity(Vector3::new(
                scenario.simulation.gravity[0].0,
                scenario.simulation.gravity[1].0,
                scenario.simulation.gravity[2].0,
            ));
            let object_from_tool = pose_from(&r.contact.position, &r.contact.rpy);
            let contact_model = match r.contact.model {
                ContactKind::Point => ContactModel::Point,
                ContactKind::Soft => ContactModel::SoftFinger {
                    torsion: r.contact.torsion.0,
                },
                ContactKind::Rigid => ContactModel::Rigid,
            };
            contacts.push(Contact {
                position: object_from_tool.translation.vector,
                rotation: *object_from_tool.rotation.matrix(),
                model: contact_model,
                mu: r.contact.mu.0,
            });
            let data = Data::new(&model);
            arms.push(Arm {
                name: r.name.clone(),
                model,
                data,
                object_from_tool,
                contact_model,
                tau_max: r.tau_max.0,
            });
        }
        let fd = &scenario.force_distribution;
        let method = match fd.method.as_str() {
            "active_set" => Method::ActiveSet,
            "exact_cone" => Method::ExactCone,
            "paper" => Method::Paper,
            "min_norm" => Method::MinNorm,
            _ => Method::Clarabel,
        };
        let mut grasp = Grasp::new(&contacts).map_err(|e| SystemError::Robot {
            robot: "grasp".into(),
            message: e.to_string(),
        })?;
        grasp.friction = match method {
            Method::ActiveSet | Method::MinNorm => FrictionModel::Pyramid { facets: fd.facets },
            _ => FrictionModel::Cone,
        };
        grasp.f_min = fd.f_min.0;
        grasp.identity_objective = fd.objective == scenario::Objective::Identity;
        for (j, arm) in arms.iter().enumerate() {
            let mut terms = RobotTerms::new(arm.model.nq()).map_err(|e| SystemError::Robot {
                robot: arm.name.clone(),
                message: e.to_string(),
            })?;
            for k in 0..arm.model.nq() {
                terms.tau_max[k] = arm.tau_max;
            }
            if let Some(w) = &scenario.robots[j].weights {
                if w.len() != arm.model.nq() {
                    return Err(SystemError::Robot {
                        robot: arm.name.clone(),
                        message: format!(
                            "weights: expected {} entries (one per joint), got {}",
                            arm.model.nq(),
                            w.len()
                        ),
                    });
                }
                for (k, x) in w.iter().enumerate() {
                    terms.weights[k] = x.0;
                }
            }
            grasp.robots[j] = Some(terms);
        }
        let (kp, kv) = scenario.controller.gains();
        let i = scenario.object.inertia;
        Ok(System {
            arms,
            object: RigidObject {
                mass: scenario.object.mass.0,
                inertia: Matrix3::from_diagonal(&Vector3::new(i[0].0, i[1].0, i[2].0)),
            },
            object_size: Vector3::new(
                scenario.object.size[0].0,
                scenario.object.size[1].0,
                scenario.object.size[2].0,
            ),
            gravity: Vector3::new(
                scenario.simulation.gravity[0].0,
                scenario.simulation.gravity[1].0,
                scenario.simulation.gravity[2].0,
            ),
            scenario: scenario.clone(),
            kp,
            kv,
            method,
            grasp,
            solver: Box::new(ForceSolver::new()),
            stabilisation: scenario.simulation.constraint_stabilisation.0,
            mid: None,
            last_qdd: vec![SVector::zeros(); scenario.robots.len()],
            last_object_acc: (Vector3::zeros(), Vector3::zeros()),
        })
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

    /// Joint configurations that put every tool on its grasp for the object motion `m`, seeded
    /// by `seeds` (or zeros); and joint velocities matching the tool twists.
    pub fn inverse_kinematics(
        &mut self,
        m: &ObjectMotion,
        t: f64,
        seeds: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<Vec<f64>>, Vec<Vec<f64>>), SystemError> {
        let mut qs = Vec::new();
        let mut vs = Vec::new();
        for j in 0..self.arms.len() {
            let (pose, twist, _) = self.tool_target(j, m);
            let arm = &mut self.arms[j];
            let n = arm.model.nq();
            let seed = seeds.map(|s| s[j].clone()).unwrap_or_else(|| vec![0.0; n]);
            let sol = core_::ik(
                &arm.model,
                &mut arm.data,
                &pose,
                &seed,
                &core_::IkSettings::default(),
            )
            .map_err(|e| SystemError::Unreachable {
                robot: arm.name.clone(),
                t,
                message: e.to_string(),
            })?;
            let q: Vec<f64> = sol.q.to_vec();
            core_::jacobian(&arm.model, &mut arm.data, &q).map_err(|e| SystemError::Robot {
                robot: arm.name.clone(),
                message: e.to_string(),
            })?;
            let v = task_to_joint(&arm.data.jacobian, n, &twist);
            qs.push(q);
            vs.push(v.as_slice()[..n].to_vec());
        }
        Ok((qs, vs))
    }

    /// The initial state on the desired trajectory at t = 0.
    pub fn initial_state(&mut self) -> Result<State, SystemError> {
        let m = self.scenario.trajectory.at(0.0);
        let seeds: Vec<Vec<f64>> = self.arms.iter().map(|a| initial_seed(&a.model)).collect();
        let (q, v) = self.inverse_kinematics(&m, 0.0, Some(&seeds))?;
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

    /// The force distribution for object motion `m` with the arms at `state` (object frame
    /// problem, world-frame result).
    fn distribute(
        &mut self,
        state: &State,
        a_cmd: &Vector3<f64>,
        omega_dot_cmd: &Vector3<f64>,
    ) -> (Vector6<f64>, core_::Distribution, f64) {
        let r = state.rotation;
        let w = core_::object_wrench(
            &self.object,
            &r,
            a_cmd,
            &state.omega,
            omega_dot_cmd,
            &self.gravity,
        );
        let w_obj = six(
            r.transpose() * w.fixed_rows::<3>(0),
            r.transpose() * w.fixed_rows::<3>(3),
        );
        for (j, arm) in self.arms.iter_mut().enumerate() {
            let n = arm.model.nq();
            core_::jacobian(&arm.model, &mut arm.data, &state.q[j]).expect("dimensions checked");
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
        }
        let start = Instant::now();
        // The grasp was validated at construction; an error here means the state has diverged
        // (non-finite Jacobians or wrench), which the run loop reports on the next step.
        let n = self.arms.len();
        let d = self
            .solver
            .solve(&self.grasp, &w_obj, self.method)
            .unwrap_or_else(|_| {
                core_::Distribution::unsolved(
                    n,
                    core_::Status::NotApplicable(core_::NotApplicable::SingularReduction),
                )
            });
        (w, d, start.elapsed().as_secs_f64())
    }

    /// A command buffer sized for this system (allocate once, reuse every tick).
    pub fn new_command(&self) -> Command {
        Command {
            torques: self.arms.iter().map(|a| vec![0.0; a.model.nq()]).collect(),
            planned: vec![Vector6::zeros(); self.arms.len()],
            wrench: Vector6::zeros(),
            distribution: core_::Distribution::unsolved(self.arms.len(), core_::Status::MaxIterations),
            solve_time: 0.0,
            desired: self.scenario.trajectory.at(0.0),
            saturated: 0,
        }
    }

    /// One controller tick (seed eqs. 31–35), into a fresh command.
    pub fn control(&mut self, state: &State) -> Command {
        let mut cmd = self.new_command();
        self.control_into(state, &mut cmd);
        cmd
    }

    /// One controller tick into `cmd` (allocation-free): object wrench from the object
    /// dynamics at the commanded acceleration (eq. 31 with a PD on the object pose error), the
    /// force distribution, and per arm the task-space computed torque
    /// `Γ = M J⁻¹(ẍ_cmd − J̇q̇) + H + Jᵀf` (eqs. 33–35), saturated at the effort limits.
    pub fn control_into(&mut self, state: &State, cmd: &mut Command) {
        let dt = self.scenario.simulation.dt.0;
        // The torques are held for the whole step (zero-order hold). Computing them for the
        // middle of the step — desired motion at t + dt/2 and the state predicted there from the
        // last tick's accelerations — makes the hold error second order in dt.
        let mut mid = self.mid.take().unwrap_or_else(|| state.clone());
        predict_mid_step(
            state,
            &mut mid,
            0.5 * dt,
            &self.last_qdd,
            &self.last_object_acc,
        );
        let state = &mid;
        let desired = self.scenario.trajectory.at(state.t);
        let ff = desired;
        let (kp, kv) = (self.kp, self.kv);
        let e_p = desired.position - state.position;
        let e_r = match self.scenario.controller.orientation_error {
            OrientationError::So3 => log_rotation(&(desired.rotation * state.rotation.transpose())),
            OrientationError::Rpy => {
                rpy::angular_velocity_from_rpy_rates(desired.rpy)
                    * (desired.rpy - rpy::rpy_from_rotation(&state.rotation))
            }
        };
        let a_cmd = ff.acceleration + (desired.velocity - state.velocity) * kv + e_p * kp;
        let omega_dot_cmd = ff.omega_dot + (desired.omega - state.omega) * kv + e_r * kp;
        self.last_object_acc = (a_cmd, omega_dot_cmd);
        let (wrench, distribution, solve_time) = self.distribute(state, &a_cmd, &omega_dot_cmd);
        let ok = distribution.status.is_optimal();
        cmd.saturated = 0;
        for j in 0..self.arms.len() {
            let f_obj = distribution.forces[j];
            let f = if ok {
                six(
                    state.rotation * f_obj.fixed_rows::<3>(0),
                    state.rotation * f_obj.fixed_rows::<3>(3),
                )
            } else {
                Vector6::zeros()
            };
            cmd.planned[j] = f;
            let (pose_d, twist_d, _) = self.tool_target(j, &desired);
            let (_, _, acc_ff) = self.tool_target(j, &ff);
            let arm = &mut self.arms[j];
            let n = arm.model.nq();
            let (q, v) = (&state.q[j], &state.v[j]);
            // `distribute` has just computed this arm's FK and Jacobian at `q`.
            let tool = arm.data.world_from_tool;
            let jac = arm.data.jacobian; // 6 × MAX_DOF, zero beyond nq
            let mut vq = SVector::<f64, MAX_DOF>::zeros();
            vq.as_mut_slice()[..n].copy_from_slice(v);
            let twist = jac * vq;
            let drift =
                core_::jacobian_drift(&arm.model, &mut arm.data, q, v).expect("dimensions checked");
            let ep = pose_d.translation.vector - tool.translation.vector;
            let er = log_rotation(&(pose_d.rotation.matrix() * tool.rotation.matrix().transpose()));
            let mut xdd = Vector6::zeros();
            for k in 0..3 {
                xdd[k] = acc_ff[k] + kv * (twist_d[k] - twist[k]) + kp * ep[k] - drift[k];
                xdd[3 + k] = acc_ff[3 + k] + kv * (twist_d[3 + k] - twist[3 + k]) + kp * er[k]
                    - drift[3 + k];
            }
            let qdd = task_to_joint(&jac, n, &xdd);
            self.last_qdd[j] = qdd;
            let tau = core_::rnea_with_tool_wrench(
                &arm.model,
                &mut arm.data,
                q,
                v,
                &qdd.as_slice()[..n],
                &f,
            )
            .expect("dimensions checked");
            for (k, (out, &t)) in cmd.torques[j].iter_mut().zip(tau).enumerate() {
                let limit = arm.model.joints()[k].limits.effort;
                *out = t.clamp(-limit, limit);
                if t.abs() > limit {
                    cmd.saturated += 1;
                }
            }
        }
        cmd.wrench = wrench;
        cmd.distribution = distribution;
        cmd.solve_time = solve_time;
        cmd.desired = desired;
        self.mid = Some(mid);
    }

    /// Accelerations and actual contact forces of the closed chain for given torques.
    #[allow(clippy::type_complexity)]
    fn closed_chain(
        &mut self,
        s: &State,
        torques: &[Vec<f64>],
    ) -> (
        Vec<DVector<f64>>,
        Vector3<f64>,
        Vector3<f64>,
        Vec<Vector6<f64>>,
    ) {
        let n_arms = self.arms.len();
        let r = s.rotation;
        let inertia = r * self.object.inertia * r.transpose();
        let m_obj = self.object.mass;
        let w_free = six(self.gravity * m_obj, -s.omega.cross(&(inertia * s.omega)));
        let inv_inertia = inertia.try_inverse().unwrap_or_else(Matrix3::zeros);
        let apply_minv = |w: &Vector6<f64>| {
            six(
                w.fixed_rows::<3>(0) / m_obj,
                inv_inertia * w.fixed_rows::<3>(3),
            )
        };
        // Per arm: J_c, M⁻¹Jᵀ, M⁻¹(τ − h), J̇q̇, and the constraint error.
        let dims: Vec<usize> = self.arms.iter().map(Arm::constraint_dim).collect();
        let total: usize = dims.iter().sum();
        let mut k_mat = DMatrix::zeros(total, total);
        let mut rhs = DVector::zeros(total);
        let mut g_blocks: Vec<DMatrix<f64>> = Vec::new();
        let mut minv_jt: Vec<DMatrix<f64>> = Vec::new();
        let mut free_acc: Vec<DVector<f64>> = Vec::new();
        let mut off = 0;
        let ws = self.stabilisation;
        for j in 0..n_arms {
            let arm = &mut self.arms[j];
            let n = arm.model.nq();
            let d = dims[j];
            let (q, v) = (&s.q[j], &s.v[j]);
            let tool = core_::forward_kinematics(&arm.model, &mut arm.data, q).expect("checked");
            core_::jacobian(&arm.model, &mut arm.data, q).expect("checked");
            let jc = DMatrix::from_fn(d, n, |a, b| arm.data.jacobian[(a, b)]);
            let drift = core_::jacobian_drift(&arm.model, &mut arm.data, q, v).expect("checked");
            core_::crba(&arm.model, &mut arm.data, q).expect("checked");
            let mm = DMatrix::from_fn(n, n, |a, b| arm.data.mass_matrix[(a, b)]);
            let h = DVector::from_column_slice(
                core_::nonlinear_effects(&arm.model, &mut arm.data, q, v).expect("checked"),
            );
            // A diverged state (non-finite) has no factorisation: propagate NaN, which the run loop
            // reports as a non-finite plant state instead of panicking here.
            let Some(chol) = mm.cholesky() else {
                let nan = DVector::from_element(n, f64::NAN);
                return (
                    vec![nan; n_arms],
                    Vector3::repeat(f64::NAN),
                    Vector3::repeat(f64::NAN),
                    vec![Vector6::repeat(f64::NAN); n_arms],
                );
            };
            let mjt = chol.solve(&jc.transpose());
            let fa = chol.solve(&(DVector::from_column_slice(&torques[j]) - h));
            // Object side: point on the object where the tool is attached.
            let rw = r * arm.object_from_tool.translation.vector;
            let point = s.position + rw;
            let mut g = DMatrix::zeros(6, d);
            for k in 0..3 {
                g[(k, k)] = 1.0;
            }
            let skew = core_::spatial::skew(&rw);
            for a in 0..3 {
                for b in 0..3 {
                    g[(3 + a, b)] = skew[(a, b)];
                }
            }
            if d == 6 {
                for k in 0..3 {
                    g[(3 + k, 3 + k)] = 1.0;
                }
            }
            // Constraint error and its rate (tool − object point), linear (and angular).
            let tool_twist = &jc * DVector::from_column_slice(v);
            let point_vel = s.velocity + s.omega.cross(&rw);
            let bias = s.omega.cross(&s.omega.cross(&rw));
            let e = tool.translation.vector - point;
            for k in 0..3 {
                rhs[off + k] = (&jc.row(k) * &fa)[0] + drift[k] - bias[k]
                    + 2.0 * ws * (tool_twist[k] - point_vel[k])
                    + ws * ws * e[k];
            }
            if d == 6 {
                let target = r * arm.object_from_tool.rotation.matrix();
                let er = log_rotation(&(tool.rotation.matrix() * target.transpose()));
                for k in 0..3 {
                    rhs[off + 3 + k] = (&jc.row(3 + k) * &fa)[0]
                        + drift[3 + k]
                        + 2.0 * ws * (tool_twist[3 + k] - s.omega[k])
                        + ws * ws * er[k];
                }
            }
            let free = apply_minv(&w_free);
            let gt_free = g.transpose() * DVector::from_column_slice(free.as_slice());
            for k in 0..d {
                rhs[off + k] -= gt_free[k];
            }
            let jmj = &jc * &mjt;
            k_mat.view_mut((off, off), (d, d)).copy_from(&jmj);
            g_blocks.push(g);
            minv_jt.push(mjt);
            free_acc.push(fa);
            off += d;
        }
        // Object coupling Gⱼᵀ M_o⁻¹ G_k.
        let mut oi = 0;
        for j in 0..n_arms {
            let mut ok = 0;
            for k in 0..n_arms {
                for c in 0..dims[k] {
                    let col = Vector6::from_iterator(g_blocks[k].column(c).iter().copied());
                    let acc = apply_minv(&col);
                    let gt = g_blocks[j].transpose() * DVector::from_column_slice(acc.as_slice());
                    for a in 0..dims[j] {
                        k_mat[(oi + a, ok + c)] += gt[a];
                    }
                }
                ok += dims[k];
            }
            oi += dims[j];
        }
        let lambda = k_mat
            .clone()
            .cholesky()
            .map(|c| c.solve(&rhs))
            .unwrap_or_else(|| {
                k_mat
                    .lu()
                    .solve(&rhs)
                    .unwrap_or_else(|| DVector::zeros(total))
            });
        let mut qdd = Vec::new();
        let mut wrench = w_free;
        let mut actual = Vec::new();
        let mut off = 0;
        for j in 0..n_arms {
            let d = dims[j];
            let lj = lambda.rows(off, d).into_owned();
            qdd.push(&free_acc[j] - &minv_jt[j] * &lj);
            let w = &g_blocks[j] * &lj;
            wrench += Vector6::from_iterator(w.iter().copied());
            actual.push(if d == 6 {
                Vector6::from_iterator(lj.iter().copied())
            } else {
                Vector6::new(lj[0], lj[1], lj[2], 0.0, 0.0, 0.0)
            });
            off += d;
        }
        let nu = apply_minv(&wrench);
        (
            qdd,
            nu.fixed_rows::<3>(0).into_owned(),
            nu.fixed_rows::<3>(3).into_owned(),
            actual,
        )
    }

    /// Advances the model plant by `dt` under constant torques (RK4; orientation on SO(3)
    /// through a rotation-vector chart at the step start). Returns the actual contact forces
    /// (world frame, on the object) at the middle of the step, where the controller aimed them.
    pub fn step_model_plant(
        &mut self,
        s: &State,
        torques: &[Vec<f64>],
        dt: f64,
    ) -> (State, Vec<Vector6<f64>>) {
        type Deriv = (
            Vec<Vec<f64>>,
            Vec<Vec<f64>>,
            Vector3<f64>,
            Vector3<f64>,
            Vector3<f64>,
            Vector3<f64>,
        );
        // The orientation is integrated in the chart R = exp(φ)·R₀ of the step start, where
        // φ̇ = dexp⁻¹_φ(ω) = ω − ½ φ×ω + 1/12 φ×(φ×ω) + O(|φ|³) (world-frame ω, left chart).
        let mut eval = |st: &State, phi: &Vector3<f64>| -> (Deriv, Vec<Vector6<f64>>) {
            let (qdd, a, wd, forces) = self.closed_chain(st, torques);
            let w = st.omega;
            let phi_dot = w - phi.cross(&w) * 0.5 + phi.cross(&phi.cross(&w)) / 12.0;
            (
                (
                    st.v.clone(),
                    qdd.iter().map(|x| x.as_slice().to_vec()).collect(),
                    st.velocity,
                    phi_dot,
                    a,
                    wd,
                ),
                forces,
            )
        };
        let advance = |base: &State, k: &Deriv, h: f64| -> State {
            let mut out = base.clone();
            for j in 0..base.q.len() {
                for i in 0..base.q[j].len() {
                    out.q[j][i] += h * k.0[j][i];
                    out.v[j][i] += h * k.1[j][i];
                }
            }
            out.position += k.2 * h;
            out.rotation = Rotation3::from_scaled_axis(k.3 * h).matrix() * base.rotation;
            out.velocity += k.4 * h;
            out.omega += k.5 * h;
            out.t += h;
            out
        };
        let (k1, _) = eval(s, &Vector3::zeros());
        let (k2, forces) = eval(&advance(s, &k1, dt / 2.0), &(k1.3 * (dt / 2.0)));
        let (k3, _) = eval(&advance(s, &k2, dt / 2.0), &(k2.3 * (dt / 2.0)));
        let (k4, _) = eval(&advance(s, &k3, dt), &(k3.3 * dt));
        let combine =
            |a: &[Vec<f64>], b: &[Vec<f64>], c: &[Vec<f64>], d: &[Vec<f64>]| -> Vec<Vec<f64>> {
                a.iter()
                    .zip(b)
                    .zip(c)
                    .zip(d)
                    .map(|(((a, b), c), d)| {
                        a.iter()
                            .zip(b)
                            .zip(c)
                            .zip(d)
                            .map(|(((a, b), c), d)| (a + 2.0 * b + 2.0 * c + d) / 6.0)
                            .collect()
                    })
                    .collect()
            };
        let k: Deriv = (
            combine(&k1.0, &k2.0, &k3.0, &k4.0),
            combine(&k1.1, &k2.1, &k3.1, &k4.1),
            (k1.2 + k2.2 * 2.0 + k3.2 * 2.0 + k4.2) / 6.0,
            (k1.3 + k2.3 * 2.0 + k3.3 * 2.0 + k4.3) / 6.0,
            (k1.4 + k2.4 * 2.0 + k3.4 * 2.0 + k4.4) / 6.0,
            (k1.5 + k2.5 * 2.0 + k3.5 * 2.0 + k4.5) / 6.0,
        );
        let mut next = advance(s, &k, dt);
        // Re-orthonormalise the rotation.
        next.rotation = Rotation3::from_matrix(&next.rotation).into_inner();
        next.t = s.t + dt;
        (next, forces)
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
    if n == 6 {
        let square: Matrix6<f64> = j.fixed_columns::<6>(0).into_owned();
        if let Some(y) = square.lu().solve(x) {
            if y.iter().all(|v| v.is_finite()) && (square * y - x).norm() <= 1e-9 * (1.0 + x.norm())
            {
                let mut out = SVector::<f64, MAX_DOF>::zeros();
                out.fixed_rows_mut::<6>(0).copy_from(&y);
                return out;
            }
        }
    }
    let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * 1e-8;
    let y = jjt
        .cholesky()
        .map(|c| c.solve(x))
        .unwrap_or_else(Vector6::zeros);
    j.transpose() * y
}

/// A model from a scenario's MDH rows.
fn mdh_model(
    name: &str,
    joints: &[[scenario::Finite; 14]],
    tool: &[scenario::Finite; 3],
    base: Pose,
) -> Result<Model, SystemError> {
    let mut b = core_::mdh::MdhBuilder::new(name).base(base);
    for row in joints {
        b = b.row(&row.map(|x| x.0));
    }
    b.tool(Pose::from_parts(
        Translation3::new(tool[0].0, tool[1].0, tool[2].0),
        Rotation3::identity(),
    ))
    .build()
    .map_err(|e| SystemError::Robot {
        robot: name.into(),
        message: e.to_string(),
    })
}

/// The natural frequency for PD gains that stays below half a structural resonance ω_r
/// (seed §6.1: ω_n < ω_r / 2), with a 10 % margin.
pub fn omega_n_below_resonance(omega_r: f64) -> f64 {
    0.45 * omega_r
}

/// A configuration in the middle of the limits (IK seed).
fn initial_seed(model: &Model) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| 0.5 * (j.limits.lower.max(-1.0) + j.limits.upper.min(1.0)))
        .collect()
}
