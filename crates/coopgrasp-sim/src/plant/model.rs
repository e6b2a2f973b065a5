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
use nalgebra::{Cholesky, DMatrix, DVector, Rotation3, Vector3, Vector6};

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
    /// The step's buffers (taken out during a step; `None` only inside one).
    scratch: Option<Box<StepScratch>>,
}

/// `[f; m]` of a `[linear; angular]` pair.
fn six(a: Vector3<f64>, b: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Time derivative of the state in the step's chart: (q̇, q̈, ẋ, φ̇, ẍ, ω̇), in buffers sized at
/// construction.
#[derive(Clone)]
struct Deriv {
    qd: Vec<Vec<f64>>,
    qdd: Vec<Vec<f64>>,
    velocity: Vector3<f64>,
    phi_dot: Vector3<f64>,
    acceleration: Vector3<f64>,
    omega_dot: Vector3<f64>,
}

impl Deriv {
    fn zeros(joints: &[usize]) -> Self {
        Deriv {
            qd: joints.iter().map(|&n| vec![0.0; n]).collect(),
            qdd: joints.iter().map(|&n| vec![0.0; n]).collect(),
            velocity: Vector3::zeros(),
            phi_dot: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            omega_dot: Vector3::zeros(),
        }
    }
}

/// One arm's share of a closed-chain evaluation, sized at construction (n joints, d
/// constraint rows): the heap algebra of a step reuses these instead of allocating.
struct ArmScratch {
    /// Constraint Jacobian J_c (d × n) and its transpose.
    jc: DMatrix<f64>,
    /// The joint-space mass matrix (n × n), factorised in place (its Cholesky factor after).
    mass: DMatrix<f64>,
    /// M⁻¹J_cᵀ (n × d).
    minv_jt: DMatrix<f64>,
    /// M⁻¹(τ − h) (n): the arm's acceleration without the grasp.
    free_acc: DVector<f64>,
    /// q̇ (n).
    v: DVector<f64>,
    /// J_c q̇ (d).
    tool_twist: DVector<f64>,
    /// The angular rows of the Jacobian (3 × n) and two products with them (3).
    angular: DMatrix<f64>,
    omega_tool: DVector<f64>,
    tool_acc: DVector<f64>,
    /// The grasp map G (6 × d) of the contact on the object, and Gᵀ (d × 6).
    g: DMatrix<f64>,
    gt: DMatrix<f64>,
    /// Gᵀ·x (d) and J_c M⁻¹ J_cᵀ (d × d).
    gt_x: DVector<f64>,
    jmj: DMatrix<f64>,
    /// This arm's multipliers (d), M⁻¹J_cᵀλ (n) and Gλ (6).
    lambda: DVector<f64>,
    minv_jt_lambda: DVector<f64>,
    g_lambda: DVector<f64>,
}

impl ArmScratch {
    fn new(n: usize, d: usize) -> Self {
        ArmScratch {
            jc: DMatrix::zeros(d, n),
            mass: DMatrix::zeros(n, n),
            minv_jt: DMatrix::zeros(n, d),
            free_acc: DVector::zeros(n),
            v: DVector::zeros(n),
            tool_twist: DVector::zeros(d),
            angular: DMatrix::zeros(3, n),
            omega_tool: DVector::zeros(3),
            tool_acc: DVector::zeros(3),
            g: DMatrix::zeros(6, d),
            gt: DMatrix::zeros(d, 6),
            gt_x: DVector::zeros(d),
            jmj: DMatrix::zeros(d, d),
            lambda: DVector::zeros(d),
            minv_jt_lambda: DVector::zeros(n),
            g_lambda: DVector::zeros(6),
        }
    }
}

/// A closed-chain evaluation's buffers and its result: the arms' accelerations `qdd`, the
/// object frame's acceleration, and the grasp forces (world, on the object).
struct ChainScratch {
    arms: Vec<ArmScratch>,
    /// K = J M⁻¹ Jᵀ + G M_o⁻¹ Gᵀ (total × total), a copy factorised in place, the right-hand
    /// side and the multipliers.
    k: DMatrix<f64>,
    k_factor: DMatrix<f64>,
    rhs: DVector<f64>,
    lambda: DVector<f64>,
    /// A 6-vector operand of the products with Gᵀ.
    six: DVector<f64>,
    qdd: Vec<Vec<f64>>,
    object_acc: Vector3<f64>,
    object_omega_dot: Vector3<f64>,
    forces: Vec<Vector6<f64>>,
}

/// Everything a step writes, sized at construction: the step-start state, the RK4 stage
/// states and derivatives, the applied torques and the chain's buffers.
struct StepScratch {
    start: State,
    stage: State,
    k: [Deriv; 5],
    torques: Vec<Vec<f64>>,
    mid_forces: Vec<Vector6<f64>>,
    chain: ChainScratch,
}

impl StepScratch {
    fn new(arms: &[PlantArm], state: &State) -> Self {
        let joints: Vec<usize> = arms.iter().map(|a| a.model.nq()).collect();
        let total: usize = arms.iter().map(|a| a.constraint_dim).sum();
        let deriv = Deriv::zeros(&joints);
        StepScratch {
            start: state.clone(),
            stage: state.clone(),
            k: [
                deriv.clone(),
                deriv.clone(),
                deriv.clone(),
                deriv.clone(),
                deriv,
            ],
            torques: joints.iter().map(|&n| vec![0.0; n]).collect(),
            mid_forces: vec![Vector6::zeros(); arms.len()],
            chain: ChainScratch {
                arms: arms
                    .iter()
                    .map(|a| ArmScratch::new(a.model.nq(), a.constraint_dim))
                    .collect(),
                k: DMatrix::zeros(total, total),
                k_factor: DMatrix::zeros(total, total),
                rhs: DVector::zeros(total),
                lambda: DVector::zeros(total),
                six: DVector::zeros(6),
                qdd: joints.iter().map(|&n| vec![0.0; n]).collect(),
                object_acc: Vector3::zeros(),
                object_omega_dot: Vector3::zeros(),
                forces: vec![Vector6::zeros(); arms.len()],
            },
        }
    }
}

/// Takes `matrix` (moved out, leaving an empty matrix, which holds no allocation) into a
/// Cholesky decomposition; on failure `matrix` gets a fresh buffer of its shape back.
fn take_cholesky(matrix: &mut DMatrix<f64>) -> Option<Cholesky<f64, nalgebra::Dyn>> {
    let (rows, cols) = matrix.shape();
    let chol = Cholesky::new(std::mem::replace(matrix, DMatrix::zeros(0, 0)));
    if chol.is_none() {
        *matrix = DMatrix::zeros(rows, cols);
    }
    chol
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
            scratch: None,
        };
        plant.scratch = Some(Box::new(StepScratch::new(&plant.arms, initial)));
        plant.reset(initial)?;
        Ok(plant)
    }

    /// Accelerations and actual contact forces of the closed chain for the torques `torques`
    /// at state `s`, into `c` (`c.qdd`, `c.object_acc`, `c.object_omega_dot`, `c.forces`).
    /// Allocates nothing but on the LU fallback for a semi-definite K.
    fn closed_chain(
        &mut self,
        s: &State,
        torques: &[Vec<f64>],
        c: &mut ChainScratch,
    ) -> Result<(), PlantError> {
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
        c.k.fill(0.0);
        let mut off = 0;
        let ws = self.stabilisation;
        let friction = self.actuation.friction;
        let diverged = |what: String| PlantError::Diverged { t: s.t, what };
        for j in 0..n_arms {
            let arm = &mut self.arms[j];
            let a = &mut c.arms[j];
            let n = arm.model.nq();
            let d = arm.constraint_dim;
            let (q, v) = (&s.q[j], &s.v[j]);
            let core_error = |e: core_::Error| diverged(format!("arm {}: {e}", j + 1));
            // Placement, Jacobian, its drift, M and H from one kinematics pass.
            let (tool, drift) =
                core_::dynamics_terms(&arm.model, &mut arm.data, q, v).map_err(core_error)?;
            // A soft finger's fourth row: the tool's angular velocity about the contact normal
            // (world axes, fixed in the object).
            let normal = r * arm.object_from_tool.rotation.matrix() * Vector3::z();
            for row in 0..d {
                for col in 0..n {
                    a.jc[(row, col)] = if d == 4 && row == 3 {
                        (0..3)
                            .map(|k| normal[k] * arm.data.jacobian[(3 + k, col)])
                            .sum()
                    } else {
                        arm.data.jacobian[(row, col)]
                    };
                }
            }
            for row in 0..n {
                for col in 0..n {
                    a.mass[(row, col)] = arm.data.mass_matrix[(row, col)];
                }
            }
            let h = &arm.data.nle[..n];
            // Applied torque, the plant's joint friction and the model's own joint damping.
            for k in 0..n {
                let tau =
                    torques[j][k] + friction.smooth(v[k]) - arm.model.joints()[k].damping * v[k];
                a.free_acc[k] = tau - h[k];
            }
            a.jc.transpose_to(&mut a.minv_jt);
            let chol = take_cholesky(&mut a.mass).ok_or_else(|| {
                diverged(format!(
                    "arm {}: the joint-space mass matrix is not positive definite",
                    j + 1
                ))
            })?;
            chol.solve_mut(&mut a.minv_jt);
            chol.solve_mut(&mut a.free_acc);
            a.mass = chol.unpack_dirty();
            if !self.with_object {
                continue;
            }
            // Object side: point on the object where the tool is attached (`rp` from the
            // frame origin, `rw` from the centre of mass).
            let rp = r * arm.object_from_tool.translation.vector;
            let rw = rp - rc;
            let point = s.position + rp;
            let g = &mut a.g;
            g.fill(0.0);
            for k in 0..3 {
                g[(k, k)] = 1.0;
            }
            let skew = core_::spatial::skew(&rw);
            for p in 0..3 {
                for b in 0..3 {
                    g[(3 + p, b)] = skew[(p, b)];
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
            a.g.transpose_to(&mut a.gt);
            // Constraint error and its rate (tool − object point), linear (and angular).
            a.v.copy_from_slice(v);
            a.jc.mul_to(&a.v, &mut a.tool_twist);
            let point_vel = s.velocity + s.omega.cross(&rp);
            let bias = s.omega.cross(&s.omega.cross(&rw));
            let e = tool.translation.vector - point;
            for k in 0..3 {
                c.rhs[off + k] = (&a.jc.row(k) * &a.free_acc)[0] + drift[k] - bias[k]
                    + 2.0 * ws * (a.tool_twist[k] - point_vel[k])
                    + ws * ws * e[k];
            }
            if d == 4 {
                // nᵀ(ω_tool − ω_object) = 0 with n turning with the object: its rate adds
                // (ω_object × n)·(ω_tool − ω_object); the error is the twist about n.
                let target = r * arm.object_from_tool.rotation.matrix();
                let er = log_rotation(&(tool.rotation.matrix() * target.transpose()));
                for p in 0..3 {
                    for b in 0..n {
                        a.angular[(p, b)] = arm.data.jacobian[(3 + p, b)];
                    }
                }
                a.angular.mul_to(&a.v, &mut a.omega_tool);
                let relative =
                    Vector3::new(a.omega_tool[0], a.omega_tool[1], a.omega_tool[2]) - s.omega;
                a.angular.mul_to(&a.free_acc, &mut a.tool_acc);
                c.rhs[off + 3] = (0..3)
                    .map(|k| normal[k] * (a.tool_acc[k] + drift[3 + k]))
                    .sum::<f64>()
                    + s.omega.cross(&normal).dot(&relative)
                    + 2.0 * ws * normal.dot(&relative)
                    + ws * ws * normal.dot(&er);
            }
            if d == 6 {
                let target = r * arm.object_from_tool.rotation.matrix();
                let er = log_rotation(&(tool.rotation.matrix() * target.transpose()));
                for k in 0..3 {
                    c.rhs[off + 3 + k] = (&a.jc.row(3 + k) * &a.free_acc)[0]
                        + drift[3 + k]
                        + 2.0 * ws * (a.tool_twist[3 + k] - s.omega[k])
                        + ws * ws * er[k];
                }
            }
            let free = apply_minv(&w_free);
            c.six.copy_from_slice(free.as_slice());
            a.gt.mul_to(&c.six, &mut a.gt_x);
            for k in 0..d {
                c.rhs[off + k] -= a.gt_x[k];
            }
            // Column by column: nalgebra hands products whose four dimensions all exceed 5 (a
            // rigid grasp on a 6-joint arm) to matrixmultiply, which allocates packing buffers.
            for col in 0..d {
                a.jc.mul_to(&a.minv_jt.column(col), &mut a.jmj.column_mut(col));
            }
            c.k.view_mut((off, off), (d, d)).copy_from(&a.jmj);
            off += d;
        }
        if !self.with_object {
            for (qdd, a) in c.qdd.iter_mut().zip(&c.arms) {
                qdd.copy_from_slice(a.free_acc.as_slice());
            }
            c.object_acc = Vector3::zeros();
            c.object_omega_dot = Vector3::zeros();
            c.forces.fill(Vector6::zeros());
            return Ok(());
        }
        // Object coupling Gⱼᵀ M_o⁻¹ G_k.
        let mut oi = 0;
        for j in 0..n_arms {
            let mut ok = 0;
            let dj = self.arms[j].constraint_dim;
            for k in 0..n_arms {
                let dk = self.arms[k].constraint_dim;
                for col in 0..dk {
                    let g_col = Vector6::from_iterator(c.arms[k].g.column(col).iter().copied());
                    let acc = apply_minv(&g_col);
                    c.six.copy_from_slice(acc.as_slice());
                    let a = &mut c.arms[j];
                    a.gt.mul_to(&c.six, &mut a.gt_x);
                    for p in 0..dj {
                        c.k[(oi + p, ok + col)] += a.gt_x[p];
                    }
                }
                ok += dk;
            }
            oi += dj;
        }
        // K = J M⁻¹ Jᵀ + G M_o⁻¹ Gᵀ is positive semi-definite; LU covers a semi-definite but
        // regular K; a singular K (redundant grasp constraints) is an error, never a free fall.
        c.k_factor.copy_from(&c.k);
        c.lambda.copy_from(&c.rhs);
        match take_cholesky(&mut c.k_factor) {
            Some(chol) => {
                chol.solve_mut(&mut c.lambda);
                c.k_factor = chol.unpack_dirty();
            }
            None => {
                let solved = c.k.clone().lu().solve(&c.rhs).ok_or_else(|| {
                    diverged(
                        "the grasp constraint system is singular (redundant constraints)".into(),
                    )
                })?;
                c.lambda.copy_from(&solved);
            }
        }
        let mut wrench = w_free;
        let mut off = 0;
        for j in 0..n_arms {
            let d = self.arms[j].constraint_dim;
            let a = &mut c.arms[j];
            a.lambda.copy_from(&c.lambda.rows(off, d));
            a.minv_jt.mul_to(&a.lambda, &mut a.minv_jt_lambda);
            for (qdd, (free, correction)) in c.qdd[j]
                .iter_mut()
                .zip(a.free_acc.iter().zip(a.minv_jt_lambda.iter()))
            {
                *qdd = free - correction;
            }
            a.g.mul_to(&a.lambda, &mut a.g_lambda);
            wrench += Vector6::from_iterator(a.g_lambda.iter().copied());
            let lj = &a.lambda;
            c.forces[j] = match d {
                6 => Vector6::from_iterator(lj.iter().copied()),
                4 => {
                    let normal = r * self.arms[j].object_from_tool.rotation.matrix() * Vector3::z();
                    six(Vector3::new(lj[0], lj[1], lj[2]), normal * lj[3])
                }
                _ => Vector6::new(lj[0], lj[1], lj[2], 0.0, 0.0, 0.0),
            };
            off += d;
        }
        let nu = apply_minv(&wrench);
        let omega_dot: Vector3<f64> = nu.fixed_rows::<3>(3).into_owned();
        // The frame origin's acceleration from the centre of mass's.
        c.object_acc =
            nu.fixed_rows::<3>(0) - omega_dot.cross(&rc) - s.omega.cross(&s.omega.cross(&rc));
        c.object_omega_dot = omega_dot;
        Ok(())
    }

    fn advance_with(
        &mut self,
        sc: &mut StepScratch,
        torques: &[Vec<f64>],
        dt: f64,
    ) -> Result<(), PlantError> {
        sc.start.copy_from(&self.last.state);
        for (out, applied) in sc.torques.iter_mut().zip(self.actuation.apply(torques)) {
            out.copy_from_slice(applied);
        }
        // The orientation is integrated in the chart R = exp(φ)·R₀ of the step start, where
        // φ̇ = dexp⁻¹_φ(ω) = ω − ½ φ×ω + 1/12 φ×(φ×ω) + O(|φ|³) (world-frame ω, left chart).
        // Stage i evaluates at `sc.stage` (the start advanced along k[i − 1]) into k[i].
        let (h1, h2) = (dt / 2.0, dt);
        for (i, h) in [(0, 0.0), (1, h1), (2, h1), (3, h2)] {
            let phi = if i == 0 {
                Vector3::zeros()
            } else {
                let k = &sc.k[i - 1];
                stage_state(&mut sc.stage, &sc.start, k, h);
                k.phi_dot * h
            };
            let st = if i == 0 { &sc.start } else { &sc.stage };
            self.closed_chain(st, &sc.torques, &mut sc.chain)?;
            let c = &sc.chain;
            let k = &mut sc.k[i];
            for (out, v) in k.qd.iter_mut().zip(&st.v) {
                out.copy_from_slice(v);
            }
            for (out, qdd) in k.qdd.iter_mut().zip(&c.qdd) {
                out.copy_from_slice(qdd);
            }
            let w = st.omega;
            k.velocity = st.velocity;
            k.phi_dot = w - phi.cross(&w) * 0.5 + phi.cross(&phi.cross(&w)) / 12.0;
            k.acceleration = c.object_acc;
            k.omega_dot = c.object_omega_dot;
            if i == 1 {
                sc.mid_forces.copy_from_slice(&c.forces);
            }
        }
        let [k1, k2, k3, k4, k] = &mut sc.k;
        let combine = |out: &mut [Vec<f64>],
                       a: &[Vec<f64>],
                       b: &[Vec<f64>],
                       c: &[Vec<f64>],
                       d: &[Vec<f64>]| {
            for ((((out, a), b), c), d) in out.iter_mut().zip(a).zip(b).zip(c).zip(d) {
                for ((((o, a), b), c), d) in out.iter_mut().zip(a).zip(b).zip(c).zip(d) {
                    *o = (a + 2.0 * b + 2.0 * c + d) / 6.0;
                }
            }
        };
        combine(&mut k.qd, &k1.qd, &k2.qd, &k3.qd, &k4.qd);
        combine(&mut k.qdd, &k1.qdd, &k2.qdd, &k3.qdd, &k4.qdd);
        k.velocity = (k1.velocity + k2.velocity * 2.0 + k3.velocity * 2.0 + k4.velocity) / 6.0;
        k.phi_dot = (k1.phi_dot + k2.phi_dot * 2.0 + k3.phi_dot * 2.0 + k4.phi_dot) / 6.0;
        k.acceleration =
            (k1.acceleration + k2.acceleration * 2.0 + k3.acceleration * 2.0 + k4.acceleration)
                / 6.0;
        k.omega_dot = (k1.omega_dot + k2.omega_dot * 2.0 + k3.omega_dot * 2.0 + k4.omega_dot) / 6.0;
        let next = &mut sc.stage;
        stage_state(next, &sc.start, k, dt);
        // Re-orthonormalise the rotation (Müller's iteration, from the step start's rotation,
        // a step away: from the identity, nalgebra's default guess, it took a tenth of a run).
        next.rotation = Rotation3::from_matrix_eps(
            &next.rotation,
            f64::EPSILON,
            0,
            Rotation3::from_matrix_unchecked(sc.start.rotation),
        )
        .into_inner();
        next.t = sc.start.t + dt;
        // The forces are measured in the contact frames at the step start, as the controller
        // and the recorder see them.
        self.measure(&sc.start, &sc.mid_forces);
        self.last.saturated = self.actuation.saturated();
        if !next.is_finite() {
            return Err(PlantError::Diverged {
                t: sc.start.t,
                what: "non-finite state (object pose or joint coordinates)".into(),
            });
        }
        self.last.state.copy_from(next);
        Ok(())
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
    /// middle of the step, where the controller aimed them. Allocates nothing: every buffer
    /// is the step scratch's, sized at construction.
    fn advance(&mut self, torques: &[Vec<f64>], dt: f64) -> Result<(), PlantError> {
        // Moved out and back (a pointer), so that the chain can borrow the plant mutably.
        let mut scratch = self
            .scratch
            .take()
            .expect("the scratch is back after every step");
        let out = self.advance_with(&mut scratch, torques, dt);
        self.scratch = Some(scratch);
        out
    }
}

/// `out` = `base` advanced by `h` along the derivative `k` (in the chart of the step start).
fn stage_state(out: &mut State, base: &State, k: &Deriv, h: f64) {
    out.copy_from(base);
    for j in 0..base.q.len() {
        for i in 0..base.q[j].len() {
            out.q[j][i] += h * k.qd[j][i];
            out.v[j][i] += h * k.qdd[j][i];
        }
    }
    out.position += k.velocity * h;
    out.rotation = Rotation3::from_scaled_axis(k.phi_dot * h).matrix() * base.rotation;
    out.velocity += k.acceleration * h;
    out.omega += k.omega_dot * h;
    out.t += h;
}
