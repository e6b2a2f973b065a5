//! Force distribution (seed §3–4): the contact forces that give the object its wrench,
//! respecting friction, unilateral contact and joint-torque limits, at minimum cost.
//!
//! ```text
//! minimise  pᵀG + ½ GᵀQG                (seed eq. 18)
//! subject to A·G = W                     (eq. 9)
//!            friction, f_z ≥ f_min, |m_z| ≤ γ f_z, −τ_max ≤ JᵀG ≤ τ_max   (eqs. 10–13, 11, 12)
//! ```
//!
//! Methods ([`Method`]): the dual active-set QP on the null-space-reduced problem (the paper's
//! Gauss reduction, eqs. 22–26, generalised to any rank and dimension), the paper's own
//! closed-form method, the minimum-norm reference, and (feature `clarabel`) the exact cone.
//!
//! Equality elimination: a column-pivoted Householder QR of Aᵀ gives rank r, an orthonormal
//! null-space basis Z (m × (m − r)) and the minimum-norm particular solution G₀; then
//! G = G₀ + Z x. A rank-deficient but consistent A (two point contacts: rank 5) simply leaves a
//! larger null space; an inconsistent wrench is a *degenerate grasp* with the wrench component
//! that cannot be produced.
//!
//! Regularisation: the weighted-torque Q = Bᵀ J diag(w) Jᵀ B is singular when a force direction
//! produces no torque (J rank deficient); `Settings::regularization` · (1 + tr Q / m) is added to
//! its diagonal (default 1e-9), which changes the optimum by a relative O(1e-9).
use arrayvec::ArrayVec;
use nalgebra::Vector6;

use crate::error::Error;
use crate::grasp::{
    ConstraintId, FrictionModel, Grasp, LocalConstraint, MAX_CONTACTS, MAX_UNKNOWNS,
};
use crate::math;
use crate::model::MAX_DOF;
use crate::qp::{QpStatus, QpWorkspace, QP_MAX_CONSTRAINTS};

/// Which solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Dual active set on the reduced problem, linear (pyramid) friction; warm-started from the
    /// previous call's active set when `Settings::warm_start`.
    ActiveSet,
    /// The seed's method (global ratio k_xz, μ*, Gauss reduction to one variable, closed-form
    /// minimum on [b₁, b₂]); three point contacts with normals along the common z axis.
    Paper,
    /// Minimum-norm solution A⁺W (no inequality constraints): a reference that shows how
    /// internal-force-free solutions break the cones of squeezing grasps.
    MinNorm,
    /// The exact friction cones, by the active-set solver on an outer polyhedral approximation
    /// refined with tangent planes where a cone is violated (cutting planes, warm started),
    /// until every cone holds to 1e-10 relative.
    ExactCone,
    /// Clarabel's interior-point method on the exact cones or the pyramid (feature `clarabel`).
    #[cfg(feature = "clarabel")]
    Clarabel,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Reuse the previous active set.
    pub warm_start: bool,
    /// Relative diagonal regularisation of Q.
    pub regularization: f64,
    /// Feasibility tolerance used when verifying results (relative to the wrench scale).
    pub tolerance: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            warm_start: true,
            regularization: 1e-9,
            tolerance: 1e-9,
        }
    }
}

/// Why a method does not apply to a problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotApplicable {
    /// The paper's method needs exactly this many point contacts.
    ContactCount {
        /// Needed.
        expected: usize,
        /// Given.
        got: usize,
    },
    /// The paper's method needs point contacts.
    ContactModel {
        /// The contact.
        contact: usize,
    },
    /// The paper's method assumes contact normals along the common z axis.
    NormalNotVertical {
        /// The contact.
        contact: usize,
    },
    /// F_Z ≤ 0: the global ratio k_xz = F_X/F_Z is undefined or reverses the normals.
    NonPositiveVerticalForce {
        /// F_Z.
        fz: f64,
    },
    /// |k_xz| ≥ μ: no y-friction budget is left, μ* = √(μ² − k_xz²) is not real.
    RatioExceedsFriction {
        /// k_xz.
        ratio: f64,
        /// μ.
        mu: f64,
    },
    /// The interval [b₁, b₂] of the single design variable is empty.
    EmptyInterval {
        /// b₁.
        lower: f64,
        /// b₂.
        upper: f64,
    },
    /// The equalities of the paper's reduced system (eqs. 16–17) are singular for this geometry.
    SingularReduction,
    /// The minimum-norm forces break this constraint.
    ConstraintViolated {
        /// The most violated constraint.
        constraint: ConstraintId,
        /// By how much (in the constraint's units).
        violation: f64,
    },
    /// The exact cone needs the `clarabel` feature or the `exact_cone` method.
    ConeNeedsConicSolver,
}

impl core::fmt::Display for NotApplicable {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            NotApplicable::ContactCount { expected, got } => write!(f, "the paper's method needs {expected} point contacts, got {got}"),
            NotApplicable::ContactModel { contact } => write!(f, "the paper's method needs point contacts; contact {} is not", contact + 1),
            NotApplicable::NormalNotVertical { contact } => {
                write!(f, "the paper's method needs contact normals along the object z axis; contact {}'s is not", contact + 1)
            }
            NotApplicable::NonPositiveVerticalForce { fz } => write!(f, "F_Z = {fz:.6} N <= 0: the global ratio k_xz = F_X/F_Z (eq. 14) is not usable"),
            NotApplicable::RatioExceedsFriction { ratio, mu } => write!(f, "|k_xz| = {:.6} >= mu = {mu}: mu* = sqrt(mu^2 - k_xz^2) (eq. 15) is not real", math::abs(ratio)),
            NotApplicable::EmptyInterval { lower, upper } => write!(f, "the design variable's interval [b1, b2] = [{lower:.6}, {upper:.6}] is empty (eq. 29)"),
            NotApplicable::SingularReduction => write!(f, "the reduced equality system (eqs. 16-17) is singular for this contact geometry"),
            NotApplicable::ConstraintViolated { constraint, violation } => write!(f, "the minimum-norm forces violate {constraint} by {violation:.3e}"),
            NotApplicable::ConeNeedsConicSolver => write!(f, "the exact friction cone needs the exact_cone or clarabel method"),
        }
    }
}

/// The outcome.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Optimal forces that satisfy every constraint.
    Optimal,
    /// No force distribution exists; these constraints conflict (with the equilibrium).
    Infeasible {
        /// The conflicting constraints (a certificate: no forces satisfy all of them and A·G = W).
        conflict: ArrayVec<ConstraintId, 16>,
    },
    /// The contacts cannot produce the wrench at all, whatever the forces.
    DegenerateGrasp {
        /// The part of W outside the range of A (what cannot be produced), [F; M].
        unproducible: Vector6<f64>,
    },
    /// The method does not apply.
    NotApplicable(NotApplicable),
    /// The iteration limit was reached.
    MaxIterations,
}

impl Status {
    /// Optimal?
    pub fn is_optimal(&self) -> bool {
        matches!(self, Status::Optimal)
    }
    /// Infeasible or degenerate: no forces can do it.
    pub fn is_infeasible(&self) -> bool {
        matches!(
            self,
            Status::Infeasible { .. } | Status::DegenerateGrasp { .. }
        )
    }
    /// Short name: "optimal", "infeasible", "degenerate", "not_applicable", "max_iterations".
    pub fn name(&self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Infeasible { .. } => "infeasible",
            Status::DegenerateGrasp { .. } => "degenerate",
            Status::NotApplicable(_) => "not_applicable",
            Status::MaxIterations => "max_iterations",
        }
    }
}

impl core::fmt::Display for Status {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Status::Optimal => write!(f, "optimal"),
            Status::Infeasible { conflict } => {
                write!(
                    f,
                    "infeasible: no force distribution satisfies the equilibrium together with "
                )?;
                for (i, c) in conflict.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "{c}")?;
                }
                Ok(())
            }
            Status::DegenerateGrasp { unproducible } => {
                let (fv, mv) = (
                    unproducible.fixed_rows::<3>(0),
                    unproducible.fixed_rows::<3>(3),
                );
                write!(
                    f,
                    "degenerate grasp: the contacts cannot produce the wrench component F = [{:.4e}, {:.4e}, {:.4e}] N, M = [{:.4e}, {:.4e}, {:.4e}] N·m",
                    fv[0], fv[1], fv[2], mv[0], mv[1], mv[2]
                )
            }
            Status::NotApplicable(r) => write!(f, "not applicable: {r}"),
            Status::MaxIterations => write!(f, "iteration limit reached"),
        }
    }
}

/// Forces, torques and diagnostics of one distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct Distribution {
    /// Outcome.
    pub status: Status,
    /// Number of contacts.
    pub n_contacts: usize,
    /// Unknowns per contact in its contact frame (first `dim` entries: f, then m).
    pub contact_forces: [[f64; 6]; MAX_CONTACTS],
    /// `[f; m]` per contact in the common frame (moment about the contact point).
    pub forces: [Vector6<f64>; MAX_CONTACTS],
    /// `Jᵀ f` per robot (zero when the contact has no robot terms).
    pub torques: [[f64; MAX_DOF]; MAX_CONTACTS],
    /// `pᵀG + ½GᵀQG`.
    pub objective: f64,
    /// `|A·G − W|`.
    pub residual: f64,
    /// `|f_t| / (μ f_n)` per frictional contact (0 for rigid grasps).
    pub friction_utilisation: [f64; MAX_CONTACTS],
    /// `|τ| / τ_max` per robot joint.
    pub torque_utilisation: [[f64; MAX_DOF]; MAX_CONTACTS],
    /// Norm of the internal (null-space, wrench-free) part of G.
    pub internal_force: f64,
    /// Solver iterations.
    pub iterations: usize,
}

impl Distribution {
    /// An empty (not yet solved) distribution for `n` contacts, e.g. to preallocate buffers.
    pub fn default_for(n: usize) -> Self {
        Self::empty(n, Status::MaxIterations)
    }

    /// No forces, with `status` (for outcomes decided without solving).
    pub fn empty_with(n: usize, status: Status) -> Self {
        Self::empty(n, status)
    }

    pub(crate) fn empty(n: usize, status: Status) -> Self {
        Distribution {
            status,
            n_contacts: n,
            contact_forces: [[0.0; 6]; MAX_CONTACTS],
            forces: [Vector6::zeros(); MAX_CONTACTS],
            torques: [[0.0; MAX_DOF]; MAX_CONTACTS],
            objective: 0.0,
            residual: 0.0,
            friction_utilisation: [0.0; MAX_CONTACTS],
            torque_utilisation: [[0.0; MAX_DOF]; MAX_CONTACTS],
            internal_force: 0.0,
            iterations: 0,
        }
    }
}

/// The reusable solver: workspaces for the reduction and the QP. Large (≈ 400 kB): box it.
#[derive(Clone)]
pub struct ForceSolver {
    /// Settings.
    pub settings: Settings,
    qp: QpWorkspace,
    /// Null-space basis, `z[row][col]`, m × nz.
    z: [[f64; MAX_UNKNOWNS]; MAX_UNKNOWNS],
    nz: usize,
    g0: [f64; MAX_UNKNOWNS],
    g: [f64; MAX_UNKNOWNS],
    qz: [[f64; MAX_UNKNOWNS]; MAX_UNKNOWNS],
    /// The reduced Hessian (the QP factorises its copy in place).
    h_saved: [[f64; MAX_UNKNOWNS]; MAX_UNKNOWNS],
    /// Pseudo-inverse A⁺ (m × 6) of the cached contact geometry.
    pinv: [[f64; 6]; MAX_UNKNOWNS],
    /// The contacts Z and A⁺ were computed for.
    cached_geometry: ArrayVec<crate::grasp::Contact, MAX_CONTACTS>,
    cached_nz: usize,
    /// Objective blocks (Q_j, p_j) of the last reduced solve, reused by `finish`.
    blocks: ArrayVec<(nalgebra::SMatrix<f64, 6, 6>, Vector6<f64>), MAX_CONTACTS>,
    constraints: ArrayVec<LocalConstraint, QP_MAX_CONSTRAINTS>,
}

impl ForceSolver {
    /// A solver with default settings.
    pub fn new() -> Self {
        Self::with_settings(Settings::default())
    }

    /// A solver with `settings`.
    pub fn with_settings(settings: Settings) -> Self {
        ForceSolver {
            settings,
            qp: QpWorkspace::new(0, 0).expect("empty problem fits"),
            z: [[0.0; MAX_UNKNOWNS]; MAX_UNKNOWNS],
            nz: 0,
            g0: [0.0; MAX_UNKNOWNS],
            g: [0.0; MAX_UNKNOWNS],
            qz: [[0.0; MAX_UNKNOWNS]; MAX_UNKNOWNS],
            h_saved: [[0.0; MAX_UNKNOWNS]; MAX_UNKNOWNS],
            blocks: ArrayVec::new(),
            pinv: [[0.0; 6]; MAX_UNKNOWNS],
            cached_geometry: ArrayVec::new(),
            cached_nz: 0,
            constraints: ArrayVec::new(),
        }
    }

    /// Forgets the warm-start active set.
    pub fn reset(&mut self) {
        self.qp.clear_warm_start();
    }

    /// Distributes `wrench = [F; M]` (common frame, moment about the centre of mass) over the
    /// grasp with `method`. Bad input is an `Err`; an impossible request is a `Status`.
    pub fn solve(
        &mut self,
        grasp: &Grasp,
        wrench: &Vector6<f64>,
        method: Method,
    ) -> Result<Distribution, Error> {
        grasp.validate()?;
        crate::error::check_finite("wrench", wrench.as_slice())?;
        self.blocks.clear();
        match method {
            Method::Paper => return Ok(crate::paper_method::solve(self, grasp, wrench)),
            #[cfg(feature = "clarabel")]
            Method::Clarabel => return Ok(crate::clarabel_solver::solve(self, grasp, wrench)),
            Method::ActiveSet | Method::MinNorm | Method::ExactCone => {}
        }
        if method == Method::ActiveSet && grasp.friction == FrictionModel::Cone {
            return Ok(Distribution::empty(
                grasp.contacts.len(),
                Status::NotApplicable(NotApplicable::ConeNeedsConicSolver),
            ));
        }
        let m = grasp.unknowns();
        if let Err(unproducible) = self.reduce(grasp, wrench) {
            return Ok(Distribution::empty(
                grasp.contacts.len(),
                Status::DegenerateGrasp { unproducible },
            ));
        }
        if method == Method::MinNorm {
            self.g[..m].copy_from_slice(&self.g0[..m]);
            let mut d = self.finish(grasp, wrench, Status::Optimal, 0);
            if let Some((constraint, violation)) =
                most_violated(grasp, &self.g[..m], self.scale(wrench))
            {
                d.status = Status::NotApplicable(NotApplicable::ConstraintViolated {
                    constraint,
                    violation,
                });
            }
            return Ok(d);
        }
        self.load_constraints(grasp)?;
        if method == Method::ExactCone {
            return self.solve_cutting_planes(grasp, wrench);
        }
        self.solve_reduced(grasp, wrench)
    }

    fn load_constraints(&mut self, grasp: &Grasp) -> Result<(), Error> {
        self.constraints.clear();
        let mut overflow = false;
        grasp.for_each_linear_constraint(|c| {
            if self.constraints.try_push(c).is_err() {
                overflow = true;
            }
        });
        if overflow {
            return Err(Error::Dimension {
                what: "constraints (capacity)",
                expected: QP_MAX_CONSTRAINTS,
                got: QP_MAX_CONSTRAINTS + 1,
            });
        }
        Ok(())
    }

    /// Exact cones: tangent planes `u·f_t ≤ μ f_z` (outer approximation), starting with 8 per
    /// contact, plus one cut at the violating direction per violated cone per round.
    fn solve_cutting_planes(
        &mut self,
        grasp: &Grasp,
        wrench: &Vector6<f64>,
    ) -> Result<Distribution, Error> {
        // Drop any pyramid facets: the cone replaces them.
        self.constraints
            .retain(|c| !matches!(c.id, ConstraintId::Friction { .. }));
        let initial = 8;
        for (j, c) in grasp.contacts.iter().enumerate() {
            if !c.model.is_frictional() {
                continue;
            }
            for i in 0..initial {
                let (s, co) =
                    math::sin_cos(2.0 * core::f64::consts::PI * i as f64 / initial as f64);
                self.push_cut(j, c.mu, co, s, i)?;
            }
        }
        let mut total_iterations = 0;
        let warm_setting = self.settings.warm_start;
        let mut reduced = 0;
        for round in 0..60 {
            // Round 0 reduces the whole problem; later rounds only reduce the new cuts and warm
            // start from the previous active set (H, Z and the other rows are unchanged).
            self.settings.warm_start = warm_setting || round > 0;
            let d = if round == 0 {
                self.solve_reduced(grasp, wrench)
            } else if self.nz == 0 {
                self.solve_reduced(grasp, wrench)
            } else {
                self.reduce_rows(grasp, reduced);
                self.resume_qp(grasp, wrench)
            };
            reduced = self.constraints.len();
            self.settings.warm_start = warm_setting;
            let d = d?;
            total_iterations += d.iterations;
            if !d.status.is_optimal() {
                let mut d = d;
                d.iterations = total_iterations;
                if let Status::Infeasible { conflict } = &mut d.status {
                    // Report the cone, not the internal tangent plane.
                    for c in conflict.iter_mut() {
                        if let ConstraintId::Friction { contact, .. } = *c {
                            *c = ConstraintId::FrictionCone { contact };
                        }
                    }
                }
                return Ok(d);
            }
            let mut violated = false;
            for (j, c) in grasp.contacts.iter().enumerate() {
                if !c.model.is_frictional() {
                    continue;
                }
                let off = grasp.offset(j);
                let (fx, fy, fz) = (self.g[off], self.g[off + 1], self.g[off + 2]);
                let ft = math::sqrt(fx * fx + fy * fy);
                if ft > c.mu * fz + 1e-10 * (1.0 + wrench.norm()) {
                    violated = true;
                    let facet = self.constraints.len();
                    self.push_cut(j, c.mu, fx / ft, fy / ft, facet)?;
                }
            }
            if !violated {
                let mut d = d;
                d.iterations = total_iterations;
                return Ok(d);
            }
        }
        Ok(Distribution::empty(
            grasp.contacts.len(),
            Status::MaxIterations,
        ))
    }

    fn push_cut(
        &mut self,
        contact: usize,
        mu: f64,
        ux: f64,
        uy: f64,
        facet: usize,
    ) -> Result<(), Error> {
        self.constraints
            .try_push(LocalConstraint {
                id: ConstraintId::Friction { contact, facet },
                contact,
                coeffs: [ux, uy, -mu, 0.0, 0.0, 0.0],
                bound: 0.0,
            })
            .map_err(|_| Error::Dimension {
                what: "constraints (capacity)",
                expected: QP_MAX_CONSTRAINTS,
                got: QP_MAX_CONSTRAINTS + 1,
            })
    }

    fn scale(&self, wrench: &Vector6<f64>) -> f64 {
        1.0 + wrench.norm()
    }

    /// QR of Aᵀ with column pivoting → Z, G₀. Err(unproducible part of W) when inconsistent.
    fn reduce(&mut self, grasp: &Grasp, wrench: &Vector6<f64>) -> Result<(), Vector6<f64>> {
        let m = grasp.unknowns();
        let mut rhs = [0.0; 6];
        rhs.copy_from_slice(wrench.as_slice());
        if self.cached_geometry.as_slice() == grasp.contacts.as_slice() {
            // Same contact geometry as the last call (e.g. along a trajectory in the object
            // frame): Z and A⁺ are unchanged, only G₀ = A⁺W is new.
            self.nz = self.cached_nz;
            for i in 0..m {
                self.g0[i] = (0..6).map(|c| self.pinv[i][c] * rhs[c]).sum();
            }
        } else {
            // Aᵀ (m × 6), row-major.
            let mut at = [[0.0; 6]; MAX_UNKNOWNS];
            for j in 0..grasp.contacts.len() {
                let a = grasp.grasp_block(j);
                let off = grasp.offset(j);
                for k in 0..grasp.contacts[j].model.dim() {
                    for r in 0..6 {
                        at[off + k][r] = a[(r, k)];
                    }
                }
            }
            self.nz = reduce_equalities(
                &mut at,
                m,
                6,
                &rhs,
                &mut self.z,
                &mut self.g0,
                &mut self.pinv,
            );
            self.cached_nz = self.nz;
            self.cached_geometry = grasp.contacts.clone();
        }
        let produced = grasp.wrench_of(&self.g0[..m]);
        let missing = wrench - produced;
        if missing.norm() > 1e-9 * self.scale(wrench) {
            return Err(missing);
        }
        Ok(())
    }

    fn solve_reduced(
        &mut self,
        grasp: &Grasp,
        wrench: &Vector6<f64>,
    ) -> Result<Distribution, Error> {
        let m = grasp.unknowns();
        let nz = self.nz;
        if nz == 0 {
            self.g[..m].copy_from_slice(&self.g0[..m]);
            let status = match most_violated(grasp, &self.g[..m], self.scale(wrench)) {
                None => Status::Optimal,
                Some((id, _)) => Status::Infeasible {
                    conflict: core::iter::once(id).collect(),
                },
            };
            return Ok(self.finish(grasp, wrench, status, 0));
        }
        let nc = self.constraints.len();
        self.qp.resize(nz, nc)?;
        // Reduced Hessian and gradient: H = Zᵀ Q Z, g = Zᵀ (Q G₀ + p).
        let mut qg0p = [0.0; MAX_UNKNOWNS];
        let qz = &mut self.qz; // Q Z, m × nz
        for row in qz.iter_mut().take(m) {
            row[..nz].fill(0.0);
        }
        let mut trace = 0.0;
        for j in 0..grasp.contacts.len() {
            let (q, _) = grasp.objective_block(j);
            trace += (0..grasp.contacts[j].model.dim())
                .map(|k| q[(k, k)])
                .sum::<f64>();
        }
        let reg = self.settings.regularization * (1.0 + trace / m as f64);
        for j in 0..grasp.contacts.len() {
            let (q, p) = grasp.objective_block(j);
            let off = grasp.offset(j);
            let d = grasp.contacts[j].model.dim();
            for a in 0..d {
                let mut s = p[a];
                for b in 0..d {
                    let qab = q[(a, b)] + if a == b { reg } else { 0.0 };
                    s += qab * self.g0[off + b];
                    for col in 0..nz {
                        qz[off + a][col] += qab * self.z[off + b][col];
                    }
                }
                qg0p[off + a] = s;
            }
        }
        for r in 0..nz {
            self.qp.h[r][..nz].fill(0.0);
            self.qp.g[r] = 0.0;
        }
        for i in 0..m {
            let zi = &self.z[i];
            let qzi = &qz[i];
            for r in 0..nz {
                let zir = zi[r];
                let hr = &mut self.qp.h[r];
                for c in 0..nz {
                    hr[c] += zir * qzi[c];
                }
                self.qp.g[r] += zir * qg0p[i];
            }
        }
        for r in 0..nz {
            self.h_saved[r][..nz].copy_from_slice(&self.qp.h[r][..nz]);
        }
        self.reduce_rows(grasp, 0);
        self.run_qp(grasp, wrench)
    }

    /// Reduces constraints `from..` into QP rows: `a·g_j ≤ b` → `(−a Z_j) x ≥ −(b − a·G₀_j)`.
    fn reduce_rows(&mut self, grasp: &Grasp, from: usize) {
        let nz = self.nz;
        for (ci, con) in self.constraints.iter().enumerate().skip(from) {
            let off = grasp.offset(con.contact);
            let d = grasp.contacts[con.contact].model.dim();
            let row = &mut self.qp.c[ci];
            row[..nz].fill(0.0);
            for k in 0..d {
                let a = con.coeffs[k];
                if a != 0.0 {
                    let zrow = &self.z[off + k];
                    for col in 0..nz {
                        row[col] -= a * zrow[col];
                    }
                }
            }
            let ag0: f64 = (0..d).map(|k| con.coeffs[k] * self.g0[off + k]).sum();
            self.qp.b[ci] = -(con.bound - ag0);
        }
    }

    /// Continues the last QP with the constraints appended since.
    fn resume_qp(&mut self, grasp: &Grasp, wrench: &Vector6<f64>) -> Result<Distribution, Error> {
        let status = self.qp.resume(self.constraints.len());
        self.qp_outcome(grasp, wrench, status)
    }

    /// Solves the reduced QP whose Hessian is in `h_saved` and rows in `qp.c`, `qp.b`.
    fn run_qp(&mut self, grasp: &Grasp, wrench: &Vector6<f64>) -> Result<Distribution, Error> {
        let nz = self.nz;
        self.qp.resize(nz, self.constraints.len())?;
        for r in 0..nz {
            self.qp.h[r][..nz].copy_from_slice(&self.h_saved[r][..nz]);
        }
        let status = self.qp.solve(self.settings.warm_start);
        self.qp_outcome(grasp, wrench, status)
    }

    fn qp_outcome(
        &mut self,
        grasp: &Grasp,
        wrench: &Vector6<f64>,
        status: QpStatus,
    ) -> Result<Distribution, Error> {
        let m = grasp.unknowns();
        let nz = self.nz;
        for i in 0..m {
            self.g[i] = self.g0[i] + (0..nz).map(|k| self.z[i][k] * self.qp.x[k]).sum::<f64>();
        }
        let iterations = self.qp.iterations;
        let status = match status {
            QpStatus::Optimal => Status::Optimal,
            QpStatus::Infeasible => Status::Infeasible {
                conflict: self
                    .qp
                    .conflict()
                    .iter()
                    .take(16)
                    .map(|&i| self.constraints[i].id)
                    .collect(),
            },
            QpStatus::MaxIterations => Status::MaxIterations,
            QpStatus::NotConvex => Status::NotApplicable(NotApplicable::SingularReduction),
        };
        Ok(self.finish(grasp, wrench, status, iterations))
    }

    /// Fills the result from `self.g`.
    pub(crate) fn finish(
        &mut self,
        grasp: &Grasp,
        wrench: &Vector6<f64>,
        status: Status,
        iterations: usize,
    ) -> Distribution {
        let n = grasp.contacts.len();
        let m = grasp.unknowns();
        let mut d = Distribution::empty(n, status);
        d.iterations = iterations;
        if d.status.is_infeasible() {
            return d;
        }
        let g = &self.g[..m];
        let mut objective = 0.0;
        for j in 0..n {
            let off = grasp.offset(j);
            let dim = grasp.contacts[j].model.dim();
            let c = &grasp.contacts[j];
            d.contact_forces[j][..dim].copy_from_slice(&g[off..off + dim]);
            let b = grasp.contact_wrench_map(j);
            let mut w = Vector6::zeros();
            for k in 0..dim {
                w += b.column(k) * g[off + k];
            }
            d.forces[j] = w;
            if c.model.is_frictional() {
                let ft = math::sqrt(g[off] * g[off] + g[off + 1] * g[off + 1]);
                let fn_ = g[off + 2];
                d.friction_utilisation[j] = if fn_ > 0.0 {
                    ft / (c.mu * fn_)
                } else if ft > 0.0 {
                    f64::INFINITY
                } else {
                    0.0
                };
            }
            if let (Some(robot), Some(map)) = (&grasp.robots[j], grasp.torque_map(j)) {
                for joint in 0..robot.nq {
                    let tau: f64 = (0..dim).map(|k| map[(joint, k)] * g[off + k]).sum();
                    d.torques[j][joint] = tau;
                    let total = if robot.limit_total_torque {
                        tau + robot.tau_hat[joint]
                    } else {
                        tau
                    };
                    d.torque_utilisation[j][joint] = math::abs(total) / robot.tau_max[joint];
                }
            }
            let (q, p) = if self.blocks.len() == n {
                self.blocks[j]
            } else {
                grasp.objective_block(j)
            };
            for a in 0..dim {
                objective += p[a] * g[off + a];
                for bb in 0..dim {
                    objective += 0.5 * g[off + a] * q[(a, bb)] * g[off + bb];
                }
            }
        }
        d.objective = objective;
        d.residual = (grasp.wrench_of(g) - wrench).norm();
        // Internal force: the null-space component Zᵀ G (|Z Zᵀ G| = |Zᵀ G|, Z orthonormal).
        let mut internal = 0.0;
        for col in 0..self.nz {
            let s: f64 = (0..m).map(|i| self.z[i][col] * g[i]).sum();
            internal += s * s;
        }
        d.internal_force = math::sqrt(internal);
        d
    }

    pub(crate) fn set_solution(&mut self, g: &[f64]) {
        self.g[..g.len()].copy_from_slice(g);
        self.nz = 0;
    }
}

impl Default for ForceSolver {
    fn default() -> Self {
        Self::new()
    }
}

/// The most violated linear constraint (and the cone with `FrictionModel::Cone`) at `g`, beyond
/// a tolerance of 1e-9 · `scale`.
pub fn most_violated(grasp: &Grasp, g: &[f64], scale: f64) -> Option<(ConstraintId, f64)> {
    let mut worst: Option<(ConstraintId, f64)> = None;
    let tol = 1e-9 * scale;
    let mut consider = |id: ConstraintId, v: f64| {
        if v > tol && worst.is_none_or(|(_, w)| v > w) {
            worst = Some((id, v));
        }
    };
    grasp.for_each_linear_constraint(|c| {
        let off = grasp.offset(c.contact);
        let dim = grasp.contacts[c.contact].model.dim();
        let lhs: f64 = (0..dim).map(|k| c.coeffs[k] * g[off + k]).sum();
        consider(c.id, lhs - c.bound);
    });
    if grasp.friction == FrictionModel::Cone {
        for (j, c) in grasp.contacts.iter().enumerate() {
            if c.model.is_frictional() {
                let off = grasp.offset(j);
                let ft = math::sqrt(g[off] * g[off] + g[off + 1] * g[off + 1]);
                consider(
                    ConstraintId::FrictionCone { contact: j },
                    ft - c.mu * g[off + 2],
                );
            }
        }
    }
    worst
}

/// Eliminates `k ≤ 6` linear equations `E g = rhs` on `m` unknowns, given `Eᵀ` in `et`
/// (m × k, destroyed): fills an orthonormal null-space basis `z` (m × nz, returned nz) and the
/// minimum-norm least-squares solution `g0`. Column-pivoted Householder QR of Eᵀ; the rank is
/// where the pivot falls below 1e-10 of the first.
pub(crate) fn reduce_equalities(
    et: &mut [[f64; 6]; MAX_UNKNOWNS],
    m: usize,
    k_eq: usize,
    rhs: &[f64; 6],
    z: &mut [[f64; MAX_UNKNOWNS]; MAX_UNKNOWNS],
    g0: &mut [f64; MAX_UNKNOWNS],
    pinv: &mut [[f64; 6]; MAX_UNKNOWNS],
) -> usize {
    let mut perm = [0usize, 1, 2, 3, 4, 5];
    let mut vs = [[0.0; MAX_UNKNOWNS]; 6];
    let mut betas = [0.0; 6];
    let mut rank = 0;
    let mut r00 = 0.0;
    for k in 0..m.min(k_eq) {
        let mut best = k;
        let mut best_norm = -1.0;
        for c in k..k_eq {
            let nrm: f64 = (k..m).map(|i| et[i][c] * et[i][c]).sum();
            if nrm > best_norm {
                best_norm = nrm;
                best = c;
            }
        }
        if best != k {
            perm.swap(k, best);
            for row in et.iter_mut().take(m) {
                row.swap(k, best);
            }
        }
        let norm = math::sqrt(best_norm.max(0.0));
        if k == 0 {
            r00 = norm;
        }
        if norm <= 1e-10 * r00 || norm == 0.0 {
            break;
        }
        rank += 1;
        let alpha = if et[k][k] > 0.0 { -norm } else { norm };
        let v = &mut vs[k];
        for i in 0..m {
            v[i] = if i < k { 0.0 } else { et[i][k] };
        }
        v[k] -= alpha;
        let vnorm2: f64 = (k..m).map(|i| v[i] * v[i]).sum();
        betas[k] = if vnorm2 > 0.0 { 2.0 / vnorm2 } else { 0.0 };
        // w = vᵀ E (rows k..m), E −= β v wᵀ: loops ordered so the inner one runs over
        // independent columns (vectorised, no floating-point dependency chain).
        let mut w = [0.0; 6];
        for i in k..m {
            for c in k..k_eq {
                w[c] += v[i] * et[i][c];
            }
        }
        for i in k..m {
            let s = betas[k] * v[i];
            for c in k..k_eq {
                et[i][c] -= s * w[c];
            }
        }
    }
    // Q = H₀ H₁ … H_{r−1}: accumulate backwards on the identity, Q ← H_k Q.
    let q = &mut *z; // reuse z as the m × m work matrix, then shift the null-space columns left
    for (i, row) in q.iter_mut().enumerate().take(m) {
        row[..m].fill(0.0);
        row[i] = 1.0;
    }
    for k in (0..rank).rev() {
        let v = &vs[k];
        let mut w = [0.0; MAX_UNKNOWNS];
        let w = &mut w[..m];
        for i in k..m {
            let vi = v[i];
            for (wc, &e) in w.iter_mut().zip(&q[i][..m]) {
                *wc += vi * e;
            }
        }
        for i in k..m {
            let s = betas[k] * v[i];
            for (e, &wc) in q[i][..m].iter_mut().zip(w.iter()) {
                *e -= s * wc;
            }
        }
    }
    // First `rank` columns span range(Eᵀ); the rest, null(E).
    let mut q1 = [[0.0; 6]; MAX_UNKNOWNS];
    for i in 0..m {
        for c in 0..rank {
            q1[i][c] = q[i][c];
        }
        q[i].copy_within(rank..m, 0);
    }
    // Least squares (R₁R₁ᵀ) y = R₁ Πᵀ rhs, G₀ = Q₁ y.
    let mut wp = [0.0; 6];
    for (k, &p) in perm.iter().enumerate().take(k_eq) {
        wp[k] = rhs[p];
    }
    let mut nrm = [[0.0; 6]; 6];
    let mut b = [0.0; 6];
    for a in 0..rank {
        for bb in 0..rank {
            nrm[a][bb] = (a.max(bb)..k_eq).map(|c| et[a][c] * et[bb][c]).sum();
        }
        b[a] = (a..k_eq).map(|c| et[a][c] * wp[c]).sum();
    }
    let mut factor = nrm;
    let y = cholesky_solve(&mut factor, &mut b, rank);
    for i in 0..m {
        g0[i] = (0..rank).map(|k| q1[i][k] * y[k]).sum();
    }
    // The pseudo-inverse E⁺ = Q₁ (R₁R₁ᵀ)⁻¹ R₁ Πᵀ, column by column, so that later right-hand
    // sides cost one m × k product.
    for (c, &p) in perm.iter().enumerate().take(k_eq) {
        let mut unit = [0.0; 6];
        for a in 0..rank {
            unit[a] = et[a][c];
        }
        let mut f = nrm;
        let yc = cholesky_solve(&mut f, &mut unit, rank);
        for i in 0..m {
            pinv[i][p] = (0..rank).map(|k| q1[i][k] * yc[k]).sum();
        }
    }
    m - rank
}

/// Solves the SPD system in place (n ≤ 6); returns the solution.
fn cholesky_solve(a: &mut [[f64; 6]; 6], b: &mut [f64; 6], n: usize) -> [f64; 6] {
    for k in 0..n {
        let mut d = a[k][k];
        for p in 0..k {
            d -= a[k][p] * a[k][p];
        }
        let l = math::sqrt(d.max(1e-300));
        a[k][k] = l;
        for i in (k + 1)..n {
            let mut s = a[i][k];
            for p in 0..k {
                s -= a[i][p] * a[k][p];
            }
            a[i][k] = s / l;
        }
    }
    let mut y = [0.0; 6];
    for i in 0..n {
        let mut s = b[i];
        for p in 0..i {
            s -= a[i][p] * y[p];
        }
        y[i] = s / a[i][i];
    }
    for i in (0..n).rev() {
        let mut s = y[i];
        for p in (i + 1)..n {
            s -= a[p][i] * y[p];
        }
        y[i] = s / a[i][i];
    }
    y
}
