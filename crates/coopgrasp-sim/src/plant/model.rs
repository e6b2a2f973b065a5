//! The model plant: the arms and the object as one closed kinematic chain on the core's
//! dynamics. Each grasp is a bilateral constraint (3-D for a point contact, 4-D for a soft
//! finger — the force and the moment about the contact normal —, 6-D for a rigid grasp) solved
//! for its multipliers at every RK4 stage, with Baumgarte stabilisation; the multipliers are the
//! actual contact forces. The grasp cannot slip here: a contact that would need to pull or
//! leave its friction cone (or, for a soft finger, its torsional limit γ·f_n) is reported
//! through its utilisation.
//!
//! The state is the object *frame*'s pose and twist (what a controller measures); the object's
//! true centre of mass may sit off that frame's origin (`[plant] object_com_offset`), so the
//! dynamics run at the centre of mass and convert. Applied torques go through the plant's
//! [`Actuation`] (noise, effort limits) and joint friction.
use coopgrasp_core::{self as core_, spatial::log_rotation, Data, Model, Pose, RigidObject};
use nalgebra::{DMatrix, DVector, Rotation3, Vector3, Vector6};

use super::actuation::Actuation;
use super::{ContactMeasurement, Plant, PlantError, PlantStep, Scene, PULLING};
use crate::build::SystemDescription;
use crate::scenario::PlantKind;
use crate::state::State;

struct PlantArm {
    model: Model,
    data: Data,
    object_from_tool: Pose,
    constraint_dim: usize,
    frictional: bool,
    mu: f64,
    /// Torsional friction γ of a soft finger (m); 0 otherwise.
    torsion: f64,
    /// A coupled soft finger (one limit surface for both frictions).
    coupled: bool,
}

/// The closed-chain model plant; see the module documentation.
pub struct ModelPlant {
    arms: Vec<PlantArm>,
    object: RigidObject,
    /// Centre of mass in the object frame.
    com: Vector3<f64>,
    gravity: Vector3<f64>,
    stabilisation: f64,
    actuation: Actuation,
    /// Without the object, the arms move freely (no grasp constraints) and the object stays put.
    with_object: bool,
    last: PlantStep,
}

/// `[f; m]` of a `[linear; angular]` pair.
fn six(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Time derivative of the state in the step's chart: (q̇, q̈, ẋ, φ̇, ẍ, ω̇).
type Deriv = (
    Vec<Vec<f64>>,
    Vec<Vec<f64>>,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
);

/// Accelerations of the closed chain and the grasp forces (world, on the object).
struct ChainAcceleration {
    qdd: Vec<DVector<f64>>,
    object_acc: Vector3<f64>,
    object_omega_dot: Vector3<f64>,
    forces: Vec<Vector6<f64>>,
}

impl ModelPlant {
    /// The plant for `description` in state `initial`; `stabilisation` is the Baumgarte
    /// natural frequency of the grasp constraints (rad/s). With [`Scene::ArmsOnly`] there are
    /// no grasp constraints and the object stays where it is.
    pub fn new(
        description: &SystemDescription,
        stabilisation: f64,
        actuation: Actuation,
        initial: &State,
        scene: Scene,
    ) -> Result<Self, PlantError> {
        let with_object = scene == Scene::WithObject;
        let arms: Vec<PlantArm> = description
            .arms
            .iter()
            .map(|a| PlantArm {
                data: Data::new(&a.model),
                model: a.model.clone(),
                object_from_tool: a.object_from_tool,
                constraint_dim: if with_object { a.constraint_dim() } else { 0 },
                frictional: a.contact_model.is_frictional(),
                mu: a.mu,
                torsion: a.torsion(),
                coupled: a.coupled(),
            })
            .collect();
        let contacts = arms
            .iter()
            .map(|_| ContactMeasurement {
                in_contact: true,
                ..Default::default()
            })
            .collect();
        let mut plant = ModelPlant {
            arms,
            object: description.object,
            com: description.object_com,
            gravity: description.gravity,
            stabilisation,
            actuation,
            with_object,
            last: PlantStep {
                state: initial.clone(),
                contacts,
                saturated: 0,
            },
        };
        plant.reset(initial)?;
        Ok(plant)
    }

    /// Accelerations and actual contact forces of the closed chain for given torques.
    fn closed_chain(
        &mut self,
        s: &State,
        torques: &[Vec<f64>],
    ) -> Result<ChainAcceleration, PlantError> {
        let n_arms = self.arms.len();
        let r = s.rotation;
        let inertia = r * self.object.inertia * r.transpose();
        let m_obj = self.object.mass;
        let w_free = six(self.gravity * m_obj, -s.omega.cross(&(inertia * s.omega)));
        let inv_inertia = inertia.try_inverse().ok_or_else(|| PlantError::Diverged {
            t: s.t,
            what: "the object's inertia tensor is singular".into(),
        })?;
        // The centre of mass, relative to the object frame's origin (world axes).
        let rc = r * self.com;
        let apply_minv = |w: &Vector6<f64>| {
            six(
                w.fixed_rows::<3>(0) / m_obj,
                inv_inertia * w.fixed_rows::<3>(3),
            )
        };
        // Per arm: J_c, M⁻¹Jᵀ, M⁻¹(τ − h), J̇q̇, and the constraint error.
        let dims: Vec<usize> = self.arms.iter().map(|a| a.constraint_dim).collect();
        let total: usize = dims.iter().sum();
        let mut k_mat = DMatrix::zeros(total, total);
        let mut rhs = DVector::zeros(total);
        let mut g_blocks: Vec<DMatrix<f64>> = Vec::new();
        let mut minv_jt: Vec<DMatrix<f64>> = Vec::new();
        let mut free_acc: Vec<DVector<f64>> = Vec::new();
        let mut off = 0;
        let ws = self.stabilisation;
        let friction = self.actuation.friction;
        let diverged = |what: String| PlantError::Diverged { t: s.t, what };
        for j in 0..n_arms {
            let arm = &mut self.arms[j];
            let n = arm.model.nq();
            let d = dims[j];
            let (q, v) = (&s.q[j], &s.v[j]);
            let core_error = |e: core_::Error| diverged(format!("arm {}: {e}", j + 1));
            let tool =
                core_::forward_kinematics(&arm.model, &mut arm.data, q).map_err(core_error)?;
            core_::jacobian(&arm.model, &mut arm.data, q).map_err(core_error)?;
            // A soft finger's fourth row: the tool's angular velocity about the contact normal
            // (world axes, fixed in the object).
            let normal = r * arm.object_from_tool.rotation.matrix() * Vector3::z();
            let jc = DMatrix::from_fn(d, n, |a, b| {
                if d == 4 && a == 3 {
                    (0..3)
                        .map(|k| normal[k] * arm.data.jacobian[(3 + k, b)])
                        .sum()
                } else {
                    arm.data.jacobian[(a, b)]
                }
            });
            let drift =
                core_::jacobian_drift(&arm.model, &mut arm.data, q, v).map_err(core_error)?;
            core_::crba(&arm.model, &mut arm.data, q).map_err(core_error)?;
            let mm = DMatrix::from_fn(n, n, |a, b| arm.data.mass_matrix[(a, b)]);
            let h = DVector::from_column_slice(
                core_::nonlinear_effects(&arm.model, &mut arm.data, q, v).map_err(core_error)?,
            );
            let chol = mm.cholesky().ok_or_else(|| {
                diverged(format!(
                    "arm {}: the joint-space mass matrix is not positive definite",
                    j + 1
                ))
            })?;
            let mjt = chol.solve(&jc.transpose());
            // Applied torque, the plant's joint friction and the model's own joint damping.
            let tau = DVector::from_fn(n, |k, _| {
                torques[j][k] + friction.smooth(v[k]) - arm.model.joints()[k].damping * v[k]
            });
            let fa = chol.solve(&(tau - h));
            if !self.with_object {
                free_acc.push(fa);
                continue;
            }
            // Object side: point on the object where the tool is attached (`rp` from the
            // frame origin, `rw` from the centre of mass).
            let rp = r * arm.object_from_tool.translation.vector;
            let rw = rp - rc;
            let point = s.position + rp;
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
            } else if d == 4 {
                for k in 0..3 {
                    g[(3 + k, 3)] = normal[k];
                }
            }
            // Constraint error and its rate (tool − object point), linear (and angular).
            let tool_twist = &jc * DVector::from_column_slice(v);
            let point_vel = s.velocity + s.omega.cross(&rp);
            let bias = s.omega.cross(&s.omega.cross(&rw));
            let e = tool.translation.vector - point;
            for k in 0..3 {
                rhs[off + k] = (&jc.row(k) * &fa)[0] + drift[k] - bias[k]
                    + 2.0 * ws * (tool_twist[k] - point_vel[k])
                    + ws * ws * e[k];
            }
            if d == 4 {
                // nᵀ(ω_tool − ω_object) = 0 with n turning with the object: its rate adds
                // (ω_object × n)·(ω_tool − ω_object); the error is the twist about n.
                let target = r * arm.object_from_tool.rotation.matrix();
                let er = log_rotation(&(tool.rotation.matrix() * target.transpose()));
                let jw = DMatrix::from_fn(3, n, |a, b| arm.data.jacobian[(3 + a, b)]);
                let omega_tool = &jw * DVector::from_column_slice(v);
                let relative = Vector3::new(omega_tool[0], omega_tool[1], omega_tool[2]) - s.omega;
                let tool_acc = &jw * &fa;
                rhs[off + 3] = (0..3)
                    .map(|k| normal[k] * (tool_acc[k] + drift[3 + k]))
                    .sum::<f64>()
                    + s.omega.cross(&normal).dot(&relative)
                    + 2.0 * ws * normal.dot(&relative)
                    + ws * ws * normal.dot(&er);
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
        if !self.with_object {
            return Ok(ChainAcceleration {
                qdd: free_acc,
                object_acc: Vector3::zeros(),
                object_omega_dot: Vector3::zeros(),
                forces: vec![Vector6::zeros(); n_arms],
            });
        }
        // K = J M⁻¹ Jᵀ + G M_o⁻¹ Gᵀ is positive semi-definite; LU covers a semi-definite but
        // regular K; a singular K (redundant grasp constraints) is an error, never a free fall.
        let lambda = match k_mat.clone().cholesky() {
            Some(c) => c.solve(&rhs),
            None => k_mat.lu().solve(&rhs).ok_or_else(|| {
                diverged("the grasp constraint system is singular (redundant constraints)".into())
            })?,
        };
        let mut qdd = Vec::with_capacity(n_arms);
        let mut wrench = w_free;
        let mut forces = Vec::with_capacity(n_arms);
        let mut off = 0;
        for j in 0..n_arms {
            let d = dims[j];
            let lj = lambda.rows(off, d).into_owned();
            qdd.push(&free_acc[j] - &minv_jt[j] * &lj);
            let w = &g_blocks[j] * &lj;
            wrench += Vector6::from_iterator(w.iter().copied());
            forces.push(match d {
                6 => Vector6::from_iterator(lj.iter().copied()),
                4 => {
                    let normal = r * self.arms[j].object_from_tool.rotation.matrix() * Vector3::z();
                    six(Vector3::new(lj[0], lj[1], lj[2]), normal * lj[3])
                }
                _ => Vector6::new(lj[0], lj[1], lj[2], 0.0, 0.0, 0.0),
            });
            off += d;
        }
        let nu = apply_minv(&wrench);
        let omega_dot: Vector3<f64> = nu.fixed_rows::<3>(3).into_owned();
        // The frame origin's acceleration from the centre of mass's.
        let frame_acc =
            nu.fixed_rows::<3>(0) - omega_dot.cross(&rc) - s.omega.cross(&s.omega.cross(&rc));
        Ok(ChainAcceleration {
            qdd,
            object_acc: frame_acc,
            object_omega_dot: omega_dot,
            forces,
        })
    }

    /// Normal force and friction utilisation of grasp forces in each contact frame.
    fn measure(&mut self, state: &State, forces: &[Vector6<f64>]) {
        for ((arm, f), m) in self.arms.iter().zip(forces).zip(&mut self.last.contacts) {
            let r = state.rotation * arm.object_from_tool.rotation.matrix();
            let local: Vector3<f64> = r.transpose() * f.fixed_rows::<3>(0);
            let ft = (local.x * local.x + local.y * local.y).sqrt();
            m.force = *f;
            m.normal_force = local.z;
            m.tangential_force = ft;
            // A soft finger's moment about its normal against γ·f_n: the larger of the two uses
            // (decoupled limits), or their root sum of squares (the coupled limit surface).
            let torsion = (r.transpose() * f.fixed_rows::<3>(3)).z.abs();
            m.friction_utilisation = if !arm.frictional {
                0.0
            } else if local.z > 0.0 {
                let tangential = ft / (arm.mu * local.z);
                let torsional = if arm.torsion > 0.0 {
                    torsion / (arm.torsion * local.z)
                } else {
                    0.0
                };
                if arm.coupled {
                    tangential.hypot(torsional)
                } else {
                    tangential.max(torsional)
                }
            } else {
                PULLING
            };
        }
    }
}

impl Plant for ModelPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Model
    }

    fn state(&self) -> &State {
        &self.last.state
    }

    fn last(&self) -> &PlantStep {
        &self.last
    }

    fn set_state(&mut self, state: &State) -> Result<(), PlantError> {
        self.last.state.clone_from(state);
        Ok(())
    }

    /// Advances by `dt` under constant torques (RK4; orientation on SO(3) through a
    /// rotation-vector chart at the step start). The contact forces reported are those at the
    /// middle of the step, where the controller aimed them.
    fn advance(&mut self, torques: &[Vec<f64>], dt: f64) -> Result<(), PlantError> {
        let s = self.last.state.clone();
        let torques = self.actuation.apply(torques).to_vec();
        let torques = &torques[..];
        // The orientation is integrated in the chart R = exp(φ)·R₀ of the step start, where
        // φ̇ = dexp⁻¹_φ(ω) = ω − ½ φ×ω + 1/12 φ×(φ×ω) + O(|φ|³) (world-frame ω, left chart).
        let mut eval =
            |st: &State, phi: &Vector3<f64>| -> Result<(Deriv, Vec<Vector6<f64>>), PlantError> {
                let c = self.closed_chain(st, torques)?;
                let w = st.omega;
                let phi_dot = w - phi.cross(&w) * 0.5 + phi.cross(&phi.cross(&w)) / 12.0;
                Ok((
                    (
                        st.v.clone(),
                        c.qdd.iter().map(|x| x.as_slice().to_vec()).collect(),
                        st.velocity,
                        phi_dot,
                        c.object_acc,
                        c.object_omega_dot,
                    ),
                    c.forces,
                ))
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
        let (k1, _) = eval(&s, &Vector3::zeros())?;
        let (k2, forces) = eval(&advance(&s, &k1, dt / 2.0), &(k1.3 * (dt / 2.0)))?;
        let (k3, _) = eval(&advance(&s, &k2, dt / 2.0), &(k2.3 * (dt / 2.0)))?;
        let (k4, _) = eval(&advance(&s, &k3, dt), &(k3.3 * dt))?;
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
        let mut next = advance(&s, &k, dt);
        // Re-orthonormalise the rotation.
        next.rotation = Rotation3::from_matrix(&next.rotation).into_inner();
        next.t = s.t + dt;
        // The forces are measured in the contact frames at the step start, as the controller
        // and the recorder see them.
        self.measure(&s, &forces);
        self.last.saturated = self.actuation.saturated();
        if !next.is_finite() {
            return Err(PlantError::Diverged {
                t: s.t,
                what: "non-finite state (object pose or joint coordinates)".into(),
            });
        }
        self.last.state = next;
        Ok(())
    }
}
