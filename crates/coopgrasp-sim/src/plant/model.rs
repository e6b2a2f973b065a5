//! The model plant: the arms and the object as one closed kinematic chain on the core's
//! dynamics. Each grasp is a bilateral constraint (3-D for a point contact, 4-D for a soft
//! finger — the force and the moment about the contact normal —, 6-D for a rigid grasp) solved
//! for its multipliers at every RK4 stage, with Baumgarte stabilisation; the multipliers are the
//! actual contact forces. The grasp cannot slip here: a contact that would need to pull or
//! leave its friction cone (or, for a soft finger, its torsional limit γ·f_n) is reported
//! through its utilisation.
//!
//! Time integration is RK4 (four closed-chain evaluations a step, the default) or
//! semi-implicit Euler (one; first order), `[simulation] integrator`; `docs/benchmarks.md`
//! measures both against RK4 at a tenth of the step.
//!
//! The state is the object *frame*'s pose and twist (what a controller measures); the object's
//! true centre of mass may sit off that frame's origin (`[plant] object_com_offset`), so the
//! dynamics run at the centre of mass and convert. Applied torques go through the plant's
//! [`Actuation`] (noise, effort limits) and joint friction.
use coopgrasp_core::linalg::{
    cholesky_rows_in_place, cholesky_rows_solve_in_place, dot_interleaved, invert_lower_triangular,
};
use coopgrasp_core::MAX_DOF;
use coopgrasp_core::{self as core_, spatial::log_rotation, Data, Model, Pose, RigidObject};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3, Vector6};

use super::actuation::Actuation;
use super::{ContactMeasurement, Plant, PlantError, PlantStep, Scene, PULLING};
use crate::build::SystemDescription;
use crate::scenario::{Integrator, PlantKind};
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
    integrator: Integrator,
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

/// Most grasp constraint rows of one arm (a rigid grasp).
const MAX_ROWS: usize = 6;

/// Up to [`MAX_ROWS`] vectors of up to [`MAX_DOF`] joint-space entries (the leading `d × n`
/// block is used).
type JointRows = [[f64; MAX_DOF]; MAX_ROWS];

/// One arm's share of a closed-chain evaluation, in fixed-capacity arrays (n ≤ [`MAX_DOF`]
/// joints, d ≤ [`MAX_ROWS`] constraint rows): the step allocates nothing.
struct ArmScratch {
    /// The Cholesky factor L of the joint-space mass matrix (lower triangle, n × n), its
    /// pivots' reciprocals, and L⁻¹.
    chol: [[f64; MAX_DOF]; MAX_DOF],
    reciprocal: [f64; MAX_DOF],
    inv_l: [[f64; MAX_DOF]; MAX_DOF],
    /// The constraint Jacobian's rows J_c (d × n).
    jc: JointRows,
    /// L⁻¹J_cᵀ by columns (entry `[r]` is column r): its Gram matrix is J_c M⁻¹ J_cᵀ.
    y: JointRows,
    /// M⁻¹(τ − h) (n): the arm's acceleration without the grasp.
    free_acc: [f64; MAX_DOF],
    /// The grasp map's columns G (6 × d) on the object, and M_o⁻¹G.
    g: [Vector6<f64>; MAX_ROWS],
    minv_g: [Vector6<f64>; MAX_ROWS],
}

impl ArmScratch {
    fn new() -> Self {
        ArmScratch {
            chol: [[0.0; MAX_DOF]; MAX_DOF],
            reciprocal: [0.0; MAX_DOF],
            inv_l: [[0.0; MAX_DOF]; MAX_DOF],
            jc: [[0.0; MAX_DOF]; MAX_ROWS],
            y: [[0.0; MAX_DOF]; MAX_ROWS],
            free_acc: [0.0; MAX_DOF],
            g: [Vector6::zeros(); MAX_ROWS],
            minv_g: [Vector6::zeros(); MAX_ROWS],
        }
    }
}

/// Most grasp constraint rows of all arms together (the force distribution's capacity).
const MAX_GRASP_ROWS: usize = coopgrasp_core::grasp::MAX_UNKNOWNS;

/// The constraint system's matrix K in fixed-capacity storage (the leading `total × total`
/// block is used).
type GraspMatrix = [[f64; MAX_GRASP_ROWS]; MAX_GRASP_ROWS];

/// A closed-chain evaluation's buffers and its result: the arms' accelerations `qdd`, the
/// object frame's acceleration, and the grasp forces (world, on the object).
struct ChainScratch {
    arms: Vec<ArmScratch>,
    /// The number of grasp constraint rows, all arms together.
    total: usize,
    /// K = J M⁻¹ Jᵀ + G M_o⁻¹ Gᵀ (total × total; its lower triangle) factorised in place, its
    /// pivots' reciprocals, the right-hand side and the multipliers.
    k: Box<GraspMatrix>,
    k_reciprocal: [f64; MAX_GRASP_ROWS],
    rhs: [f64; MAX_GRASP_ROWS],
    lambda: [f64; MAX_GRASP_ROWS],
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
                arms: arms.iter().map(|_| ArmScratch::new()).collect(),
                total,
                k: Box::new([[0.0; MAX_GRASP_ROWS]; MAX_GRASP_ROWS]),
                k_reciprocal: [0.0; MAX_GRASP_ROWS],
                rhs: [0.0; MAX_GRASP_ROWS],
                lambda: [0.0; MAX_GRASP_ROWS],
                qdd: joints.iter().map(|&n| vec![0.0; n]).collect(),
                object_acc: Vector3::zeros(),
                object_omega_dot: Vector3::zeros(),
                forces: vec![Vector6::zeros(); arms.len()],
            },
        }
    }
}

/// `out` = `L⁻¹x` (the leading `n` entries), `inverse` holding L⁻¹ from
/// [`invert_lower_triangular`].
#[inline(always)]
fn lower_times(inverse: &[[f64; MAX_DOF]; MAX_DOF], n: usize, x: &[f64], out: &mut [f64]) {
    for i in 0..n {
        out[i] = dot_interleaved(&inverse[i], x, i + 1);
    }
}

/// `out` = `L⁻ᵀx` (the leading `n` entries).
#[inline(always)]
fn lower_transpose_times(
    inverse: &[[f64; MAX_DOF]; MAX_DOF],
    n: usize,
    x: &[f64],
    out: &mut [f64],
) {
    for i in 0..n {
        out[i] = (i..n).map(|k| inverse[k][i] * x[k]).sum();
    }
}

/// `out` = `M⁻¹b` = L⁻ᵀ(L⁻¹b) (the leading `n` entries).
#[inline(always)]
fn solve_with_inverse(
    inverse: &[[f64; MAX_DOF]; MAX_DOF],
    n: usize,
    b: &[f64; MAX_DOF],
    out: &mut [f64; MAX_DOF],
) {
    let mut z = [0.0; MAX_DOF];
    lower_times(inverse, n, b, &mut z);
    lower_transpose_times(inverse, n, &z, out);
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
        let rows: usize = arms.iter().map(|a| a.constraint_dim).sum();
        if rows > MAX_GRASP_ROWS {
            return Err(PlantError::Unsupported {
                plant: PlantKind::Model,
                message: format!(
                    "{rows} grasp constraint rows, more than the {MAX_GRASP_ROWS} it holds \
                     ({} rigid grasps)",
                    MAX_GRASP_ROWS / 6
                ),
            });
        }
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
            integrator: Integrator::Rk4,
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

    /// The plant with time integration `integrator` (RK4 unless set).
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// Accelerations and actual contact forces of the closed chain for the torques `torques`
    /// at state `s`, into `c` (`c.qdd`, `c.object_acc`, `c.object_omega_dot`, `c.forces`).
    ///
    /// Per arm one Cholesky factorisation M = L Lᵀ (and L⁻¹, so that what follows are
    /// products) serves the free acceleration M⁻¹(τ − h), Y = L⁻¹J_cᵀ, the arm's block
    /// J_c M⁻¹ J_cᵀ = YᵀY of the constraint system and the correction M⁻¹J_cᵀλ = L⁻ᵀ(Yλ);
    /// then one factorisation of K gives the multipliers λ. Allocates nothing but on the LU
    /// fallback for a semi-definite K.
    fn closed_chain(
        &mut self,
        s: &State,
        torques: &[Vec<f64>],
        c: &mut ChainScratch,
    ) -> Result<(), PlantError> {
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
        let free_object = apply_minv(&w_free);
        let ws = self.stabilisation;
        let friction = self.actuation.friction;
        let diverged = |what: String| PlantError::Diverged { t: s.t, what };
        let mut off = 0;
        for (j, (arm, a)) in self.arms.iter_mut().zip(&mut c.arms).enumerate() {
            let n = arm.model.nq();
            let d = arm.constraint_dim;
            let (q, v) = (&s.q[j], &s.v[j]);
            let core_error = |e: core_::Error| diverged(format!("arm {}: {e}", j + 1));
            // Placement, Jacobian, its drift, M and H from one kinematics pass.
            let (tool, drift) =
                core_::dynamics_terms(&arm.model, &mut arm.data, q, v).map_err(core_error)?;
            let data = &arm.data;
            for row in 0..n {
                for col in 0..=row {
                    a.chol[row][col] = data.mass_matrix[(row, col)];
                }
            }
            // Applied torque, the plant's joint friction and the model's own joint damping.
            for k in 0..n {
                let tau =
                    torques[j][k] + friction.smooth(v[k]) - arm.model.joints()[k].damping * v[k];
                a.free_acc[k] = tau - data.nle[k];
            }
            cholesky_rows_in_place(&mut a.chol, n, 0.0, &mut a.reciprocal).map_err(|_| {
                diverged(format!(
                    "arm {}: the joint-space mass matrix is not positive definite",
                    j + 1
                ))
            })?;
            invert_lower_triangular(&a.chol, n, &a.reciprocal, &mut a.inv_l);
            let free = a.free_acc;
            solve_with_inverse(&a.inv_l, n, &free, &mut a.free_acc);
            if !self.with_object {
                c.qdd[j].copy_from_slice(&a.free_acc[..n]);
                continue;
            }
            // The tool's twist J q̇ and its acceleration without the grasp J M⁻¹(τ − h).
            let (mut twist, mut tool_acc) = (Vector6::zeros(), Vector6::zeros());
            for col in 0..n {
                let column = data.jacobian.column(col);
                twist += column * v[col];
                tool_acc += column * a.free_acc[col];
            }
            // A soft finger's fourth row: the tool's angular velocity about the contact normal
            // (world axes, fixed in the object).
            let target = r * arm.object_from_tool.rotation.matrix();
            let normal = target * Vector3::z();
            for col in 0..n {
                for row in 0..3 {
                    a.jc[row][col] = data.jacobian[(row, col)];
                }
                if d == 6 {
                    for row in 3..6 {
                        a.jc[row][col] = data.jacobian[(row, col)];
                    }
                } else if d == 4 {
                    a.jc[3][col] = normal.x * data.jacobian[(3, col)]
                        + normal.y * data.jacobian[(4, col)]
                        + normal.z * data.jacobian[(5, col)];
                }
            }
            for row in 0..d {
                lower_times(&a.inv_l, n, &a.jc[row], &mut a.y[row]);
            }
            // Object side: point on the object where the tool is attached (`rp` from the
            // frame origin, `rw` from the centre of mass). G = [I 0; [rw]× I] (its first d
            // columns; a soft finger's fourth column is [0; n]).
            let rp = r * arm.object_from_tool.translation.vector;
            let rw = rp - rc;
            let point = s.position + rp;
            for col in 0..3 {
                let e = Vector3::ith(col, 1.0);
                a.g[col] = six(e, rw.cross(&e));
            }
            if d == 6 {
                for col in 0..3 {
                    a.g[3 + col] = six(Vector3::zeros(), Vector3::ith(col, 1.0));
                }
            } else if d == 4 {
                a.g[3] = six(Vector3::zeros(), normal);
            }
            for col in 0..d {
                a.minv_g[col] = apply_minv(&a.g[col]);
            }
            // Constraint error and its rate (tool − object point), linear (and angular).
            let rhs = &mut c.rhs[off..off + d];
            let point_vel = s.velocity + s.omega.cross(&rp);
            let bias = s.omega.cross(&s.omega.cross(&rw));
            let e = tool.translation.vector - point;
            for k in 0..3 {
                rhs[k] = tool_acc[k] + drift[k] - bias[k]
                    + 2.0 * ws * (twist[k] - point_vel[k])
                    + ws * ws * e[k];
            }
            if d == 4 {
                // nᵀ(ω_tool − ω_object) = 0 with n turning with the object: its rate adds
                // (ω_object × n)·(ω_tool − ω_object); the error is the twist about n.
                let er = log_rotation(&(tool.rotation.matrix() * target.transpose()));
                let relative = Vector3::new(twist[3], twist[4], twist[5]) - s.omega;
                rhs[3] = (0..3)
                    .map(|k| normal[k] * (tool_acc[3 + k] + drift[3 + k]))
                    .sum::<f64>()
                    + s.omega.cross(&normal).dot(&relative)
                    + 2.0 * ws * normal.dot(&relative)
                    + ws * ws * normal.dot(&er);
            }
            if d == 6 {
                let er = log_rotation(&(tool.rotation.matrix() * target.transpose()));
                for k in 0..3 {
                    rhs[3 + k] = tool_acc[3 + k]
                        + drift[3 + k]
                        + 2.0 * ws * (twist[3 + k] - s.omega[k])
                        + ws * ws * er[k];
                }
            }
            for (row, g) in rhs.iter_mut().zip(&a.g[..d]) {
                *row -= g.dot(&free_object);
            }
            off += d;
        }
        if !self.with_object {
            c.object_acc = Vector3::zeros();
            c.object_omega_dot = Vector3::zeros();
            c.forces.fill(Vector6::zeros());
            return Ok(());
        }
        // The lower triangle of K: the arms' blocks YᵀY on the diagonal plus the object's
        // coupling Gⱼᵀ M_o⁻¹ G_k.
        let total = c.total;
        let assemble = |k_matrix: &mut GraspMatrix, arms: &[ArmScratch]| {
            let mut oi = 0;
            for (j, aj) in arms.iter().enumerate() {
                let (dj, n) = (self.arms[j].constraint_dim, self.arms[j].model.nq());
                let mut ok = 0;
                for (k, ak) in arms[..=j].iter().enumerate() {
                    let dk = self.arms[k].constraint_dim;
                    for p in 0..dj {
                        let columns = if j == k { p + 1 } else { dk };
                        let row = &mut k_matrix[oi + p][ok..ok + columns];
                        for (col, entry) in row.iter_mut().enumerate() {
                            *entry = aj.g[p].dot(&ak.minv_g[col]);
                            if j == k {
                                *entry += dot_interleaved(&aj.y[p], &aj.y[col], n);
                            }
                        }
                    }
                    ok += dk;
                }
                oi += dj;
            }
        };
        assemble(&mut c.k, &c.arms);
        // K is positive semi-definite; LU covers a semi-definite but regular K; a singular K
        // (redundant grasp constraints) is an error, never a free fall.
        c.lambda[..total].copy_from_slice(&c.rhs[..total]);
        if cholesky_rows_in_place(&mut c.k[..], total, 0.0, &mut c.k_reciprocal).is_ok() {
            cholesky_rows_solve_in_place(&c.k[..], total, &c.k_reciprocal, &mut c.lambda);
        } else {
            // The factorisation overwrote K: assembled again, both triangles, for LU (this
            // failure path allocates).
            assemble(&mut c.k, &c.arms);
            let k = DMatrix::from_fn(total, total, |i, j| c.k[i.max(j)][i.min(j)]);
            let solved = k
                .lu()
                .solve(&DVector::from_column_slice(&c.rhs[..total]))
                .ok_or_else(|| {
                    diverged(
                        "the grasp constraint system is singular (redundant constraints)".into(),
                    )
                })?;
            c.lambda[..total].copy_from_slice(solved.as_slice());
        }
        let mut wrench = w_free;
        let mut off = 0;
        for (j, a) in c.arms.iter().enumerate() {
            let (d, n) = (self.arms[j].constraint_dim, self.arms[j].model.nq());
            let lj = &c.lambda[off..off + d];
            // q̈ = M⁻¹(τ − h) − M⁻¹J_cᵀλ, with M⁻¹J_cᵀλ = L⁻ᵀ(Yλ).
            let mut y_lambda = [0.0; MAX_DOF];
            for (y, l) in a.y[..d].iter().zip(lj) {
                for (out, y) in y_lambda[..n].iter_mut().zip(&y[..n]) {
                    *out += y * l;
                }
            }
            let mut correction = [0.0; MAX_DOF];
            lower_transpose_times(&a.inv_l, n, &y_lambda, &mut correction);
            for ((qdd, free), correction) in c.qdd[j].iter_mut().zip(&a.free_acc).zip(&correction) {
                *qdd = free - correction;
            }
            for (g, l) in a.g[..d].iter().zip(lj) {
                wrench += g * *l;
            }
            c.forces[j] = match d {
                6 => Vector6::from_column_slice(lj),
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
        match self.integrator {
            Integrator::Rk4 => self.rk4(sc, dt)?,
            Integrator::SemiImplicitEuler => self.semi_implicit_euler(sc, dt)?,
        }
        let next = &mut sc.stage;
        // Re-orthonormalise the rotation: one Newton step of the polar decomposition,
        // R ← R(3I − RᵀR)/2, which squares the small orthogonality error a step leaves (≈ 1e-16;
        // Müller's iteration to convergence was a twentieth of a run).
        let r = next.rotation;
        next.rotation = r * (Matrix3::identity() * 3.0 - r.transpose() * r) * 0.5;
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

    /// One semi-implicit Euler step from `sc.start` into `sc.stage`: one closed-chain
    /// evaluation at the step start; the velocities advance by its accelerations, then the
    /// positions by the new velocities (the orientation by exp(dt·ω₊)·R). The forces reported
    /// are that evaluation's.
    fn semi_implicit_euler(&mut self, sc: &mut StepScratch, dt: f64) -> Result<(), PlantError> {
        self.closed_chain(&sc.start, &sc.torques, &mut sc.chain)?;
        let c = &sc.chain;
        sc.mid_forces.copy_from_slice(&c.forces);
        let (start, next) = (&sc.start, &mut sc.stage);
        for j in 0..start.q.len() {
            for i in 0..start.q[j].len() {
                let v = start.v[j][i] + dt * c.qdd[j][i];
                next.v[j][i] = v;
                next.q[j][i] = start.q[j][i] + dt * v;
            }
        }
        next.velocity = start.velocity + c.object_acc * dt;
        next.omega = start.omega + c.object_omega_dot * dt;
        next.position = start.position + next.velocity * dt;
        next.rotation = Rotation3::from_scaled_axis(next.omega * dt).matrix() * start.rotation;
        Ok(())
    }

    /// One RK4 step from `sc.start` into `sc.stage`; the forces reported are those of the
    /// second stage, the middle of the step, where the controller aimed them.
    fn rk4(&mut self, sc: &mut StepScratch, dt: f64) -> Result<(), PlantError> {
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
        stage_state(&mut sc.stage, &sc.start, k, dt);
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

    /// Advances by `dt` under constant torques (RK4, orientation on SO(3) through a
    /// rotation-vector chart at the step start, the contact forces reported those at the
    /// middle of the step, where the controller aimed them; or semi-implicit Euler, the
    /// forces those at the step start). Allocates nothing: every buffer is the step
    /// scratch's, sized at construction.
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
