//! What a force distribution is asked and what it answers: the validated [`Settings`], the
//! outcome [`Status`] (with why a method does not apply, [`NotApplicable`], and why a solver
//! failed, [`SolverFailure`]) and the result [`Distribution`].
use arrayvec::ArrayVec;
use nalgebra::Vector6;

use crate::error::Error;
use crate::grasp::{ConstraintId, MAX_CONTACTS};
use crate::math;
use crate::model::MAX_DOF;
use crate::scalar::Real;

/// Solver settings, validated when built ([`Settings::builder`]); every field is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings<T: Real = f64> {
    warm_start: bool,
    regularization: T,
    tolerance: T,
    unproducible_force: T,
    unproducible_moment: T,
}

impl<T: Real> Settings<T> {
    /// A builder starting from the defaults.
    pub fn builder() -> SettingsBuilder<T> {
        SettingsBuilder(Settings::default())
    }
    /// Whether to start each QP from the previous call's active set.
    pub fn warm_start(&self) -> bool {
        self.warm_start
    }
    /// Relative diagonal regularisation of Q: `regularization · (1 + tr Q / m)` is added to its
    /// diagonal (default 1e-9).
    pub fn regularization(&self) -> T {
        self.regularization
    }
    /// Feasibility tolerance, relative to the wrench scale `1 + |W|` (default 1e-9): a wrench
    /// that the contacts miss by more is a degenerate grasp, and a constraint violated by more
    /// in the verification of a result is reported.
    pub fn tolerance(&self) -> T {
        self.tolerance
    }
    /// The task's tolerance on what the contacts cannot produce (N and N·m; default 0, 0): a
    /// wrench whose part outside the range of the grasp matrix is within both is distributed
    /// as its least-squares projection onto that range, the dropped part reported in
    /// [`Distribution::unproducible`]; beyond either (and beyond [`Settings::tolerance`]) it is
    /// a degenerate grasp. A caller sets them at the scale of its task (a controller: a small
    /// fraction of the object's weight, and of the weight times the grasp's size), since
    /// numerical noise in a commanded wrench is far above 1e-9 of it.
    pub fn unproducible_tolerance(&self) -> (T, T) {
        (self.unproducible_force, self.unproducible_moment)
    }
    /// A copy with another warm-start choice (a flag needs no validation).
    pub fn with_warm_start(mut self, warm_start: bool) -> Self {
        self.warm_start = warm_start;
        self
    }
}

impl<T: Real> Settings<T> {
    /// The defaults, as a constant (for `const fn` constructors).
    pub const DEFAULT: Settings<T> = Settings {
        warm_start: true,
        regularization: T::DEFAULT_REGULARIZATION,
        tolerance: T::DEFAULT_TOLERANCE,
        unproducible_force: T::ZERO,
        unproducible_moment: T::ZERO,
    };
}

impl<T: Real> Default for Settings<T> {
    fn default() -> Self {
        Settings::DEFAULT
    }
}

/// Builds [`Settings`]; [`SettingsBuilder::build`] rejects invalid values naming the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettingsBuilder<T: Real = f64>(Settings<T>);

impl<T: Real> SettingsBuilder<T> {
    /// See [`Settings::warm_start`].
    pub fn warm_start(mut self, warm_start: bool) -> Self {
        self.0.warm_start = warm_start;
        self
    }
    /// See [`Settings::regularization`]; finite and ≥ 0.
    pub fn regularization(mut self, regularization: T) -> Self {
        self.0.regularization = regularization;
        self
    }
    /// See [`Settings::tolerance`]; finite and > 0.
    pub fn tolerance(mut self, tolerance: T) -> Self {
        self.0.tolerance = tolerance;
        self
    }
    /// See [`Settings::unproducible_tolerance`]; finite and ≥ 0 each.
    pub fn unproducible_tolerance(mut self, force: T, moment: T) -> Self {
        self.0.unproducible_force = force;
        self.0.unproducible_moment = moment;
        self
    }
    /// The settings, or the first invalid field.
    pub fn build(self) -> Result<Settings<T>, Error> {
        let s = self.0;
        for (field, value) in [
            ("unproducible_force", s.unproducible_force),
            ("unproducible_moment", s.unproducible_moment),
        ] {
            if !(value.is_finite() && value >= T::ZERO) {
                return Err(Error::InvalidSetting {
                    field,
                    value: value.to_f64(),
                    message: "must be finite and non-negative",
                });
            }
        }
        if !(s.regularization.is_finite() && s.regularization >= T::ZERO) {
            return Err(Error::InvalidSetting {
                field: "regularization",
                value: s.regularization.to_f64(),
                message: "must be finite and non-negative",
            });
        }
        if !(s.tolerance.is_finite() && s.tolerance > T::ZERO) {
            return Err(Error::InvalidSetting {
                field: "tolerance",
                value: s.tolerance.to_f64(),
                message: "must be finite and positive",
            });
        }
        Ok(s)
    }
}

/// Why a method does not apply to a problem: its premise fails (not a solver failure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotApplicable<T: Real = f64> {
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
        fz: T,
    },
    /// |k_xz| ≥ μ: no y-friction budget is left, μ* = √(μ² − k_xz²) is not real.
    RatioExceedsFriction {
        /// k_xz.
        ratio: T,
        /// μ.
        mu: T,
    },
    /// The interval [b₁, b₂] of the single design variable is empty ([+∞, −∞] when a constraint
    /// that does not involve the design variable is violated whatever its value).
    EmptyInterval {
        /// b₁.
        lower: T,
        /// b₂.
        upper: T,
    },
    /// The paper's substitution f_x = k_xz f_z leaves equalities (eqs. 16–17) that this
    /// wrench cannot satisfy for this contact geometry.
    SingularReduction,
    /// The paper's reduced problem (more than one design variable) has no solution.
    ReducedInfeasible,
    /// The minimum-norm forces break this constraint.
    ConstraintViolated {
        /// The most violated constraint.
        constraint: ConstraintId,
        /// By how much (in the constraint's units).
        violation: T,
    },
    /// The exact cone needs the `clarabel` feature or the `exact_cone` method.
    ConeNeedsConicSolver,
    /// The exact-cone method's cutting planes are for |f_t| ≤ μ f_n; a coupled soft finger's
    /// limit surface is not that cone.
    CoupledSoftFinger {
        /// The contact.
        contact: usize,
    },
}

impl<T: Real> core::fmt::Display for NotApplicable<T> {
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
            NotApplicable::ReducedInfeasible => write!(f, "the paper's reduced problem (eqs. 16-28) has no feasible design variables"),
            NotApplicable::ConstraintViolated { constraint, violation } => write!(f, "the minimum-norm forces violate {constraint} by {violation:.3e}"),
            NotApplicable::ConeNeedsConicSolver => write!(f, "the exact friction cone needs the exact_cone or clarabel method"),
            NotApplicable::CoupledSoftFinger { contact } => write!(f, "the exact_cone method handles decoupled soft fingers only; contact {} is a coupled soft finger (use clarabel for its exact limit surface, or the pyramid)", contact + 1),
        }
    }
}

/// Why a solver failed on a problem it applies to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverFailure {
    /// The reduced Hessian of the active-set QP is not positive definite (Q singular beyond the
    /// regularisation).
    HessianNotPositiveDefinite,
    /// The normal equations of the null-space reduction broke down (pivot `index`).
    ReductionNotPositiveDefinite {
        /// The pivot's index.
        index: usize,
    },
    /// The paper's reduced QP ended with this status (other than optimal or infeasible).
    PaperReducedQp(crate::qp::QpStatus),
    /// Clarabel refused to set the problem up.
    ClarabelSetup,
    /// Clarabel ended with a status other than solved, infeasible or the iteration limit
    /// (its `Debug` name, e.g. "NumericalError", "InsufficientProgress").
    Clarabel(&'static str),
    /// The solver was called with input it rejects ([`ForceSolver::solve`](crate::ForceSolver)
    /// returned an error: e.g. a non-finite wrench or Jacobian from a diverged state); the
    /// caller keeps the error itself.
    RejectedInput,
    /// The solution overflowed (finite input, e.g. a wrench of 1e300): its forces or objective
    /// are not finite, so it is not returned as a result.
    NonFiniteResult,
}

impl core::fmt::Display for SolverFailure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            SolverFailure::HessianNotPositiveDefinite => write!(f, "the reduced Hessian is not positive definite"),
            SolverFailure::ReductionNotPositiveDefinite { index } => write!(f, "the null-space reduction's normal equations are not positive definite (pivot {index})"),
            SolverFailure::PaperReducedQp(s) => write!(f, "the paper method's reduced QP ended with {s:?}"),
            SolverFailure::ClarabelSetup => write!(f, "Clarabel rejected the problem data"),
            SolverFailure::Clarabel(status) => write!(f, "Clarabel ended with status {status}"),
            SolverFailure::RejectedInput => write!(f, "the solver rejected its input"),
            SolverFailure::NonFiniteResult => write!(f, "the solution overflowed (its forces or objective are not finite)"),
        }
    }
}

/// The outcome.
#[derive(Debug, Clone, PartialEq)]
pub enum Status<T: Real = f64> {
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
        unproducible: Vector6<T>,
    },
    /// The method does not apply.
    NotApplicable(NotApplicable<T>),
    /// The iteration limit was reached.
    MaxIterations,
    /// The solver failed on a problem the method applies to.
    SolverFailed {
        /// What failed.
        reason: SolverFailure,
    },
}

impl<T: Real> Status<T> {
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
    /// Short name: "optimal", "infeasible", "degenerate", "not_applicable", "max_iterations",
    /// "solver_failed".
    pub fn name(&self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Infeasible { .. } => "infeasible",
            Status::DegenerateGrasp { .. } => "degenerate",
            Status::NotApplicable(_) => "not_applicable",
            Status::MaxIterations => "max_iterations",
            Status::SolverFailed { .. } => "solver_failed",
        }
    }
}

impl<T: Real> core::fmt::Display for Status<T> {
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
            Status::SolverFailed { reason } => write!(f, "solver failed: {reason}"),
        }
    }
}

/// The distribution at the default capacity ([`MAX_CONTACTS`] contacts, [`MAX_DOF`] joints).
pub type Distribution<T = f64> = DistributionOf<MAX_CONTACTS, MAX_DOF, T>;

/// Forces, torques and diagnostics of one distribution.
///
/// Sized for at most `C` contacts and `D` joints per robot, like the [`crate::GraspOf`] it
/// distributes; [`Distribution`] is the default capacity.
#[derive(Debug, Clone, PartialEq)]
pub struct DistributionOf<const C: usize, const D: usize, T: Real = f64> {
    /// Outcome.
    pub status: Status<T>,
    /// Number of contacts.
    pub n_contacts: usize,
    /// Unknowns per contact in its contact frame (first `dim` entries: f, then m).
    pub contact_forces: [[T; 6]; C],
    /// `[f; m]` per contact in the common frame (moment about the contact point).
    pub forces: [Vector6<T>; C],
    /// `Jᵀ f` per robot (zero when the contact has no robot terms).
    pub torques: [[T; D]; C],
    /// `pᵀG + ½GᵀQG`.
    pub objective: T,
    /// `|A·G − W|`, W the wrench distributed (the request less [`Distribution::unproducible`]).
    pub residual: T,
    /// The part `[F; M]` of the requested wrench outside what the contacts can produce, dropped
    /// before distributing because it is within [`Settings::unproducible_tolerance`] (zero when
    /// the request was producible).
    pub unproducible: Vector6<T>,
    /// `|f_t| / (μ f_n)` per frictional contact (0 for rigid grasps; for a coupled soft finger
    /// the use of its limit surface, `|(f_t, μ m_z/γ)| / (μ f_n)`).
    pub friction_utilisation: [T; C],
    /// `|τ| / τ_max` per robot joint.
    pub torque_utilisation: [[T; D]; C],
    /// Norm of the internal (null-space, wrench-free) part of G; 0 for the methods that do not
    /// work in the grasp's null space (`paper`, `clarabel`).
    pub internal_force: T,
    /// Solver iterations.
    pub iterations: usize,
}

impl<const C: usize, const D: usize, T: Real> DistributionOf<C, D, T> {
    /// Makes this the unsolved distribution of `n` contacts with `status` in place (what
    /// [`Distribution::unsolved`] builds), zeroing only the entries that can be non-zero: those
    /// of the first max(n, previous count) contacts.
    pub fn reset(&mut self, n: usize, status: Status<T>) {
        let used = n.max(self.n_contacts).min(C);
        self.status = status;
        self.n_contacts = n;
        for j in 0..used {
            self.contact_forces[j] = [T::ZERO; 6];
            self.forces[j] = Vector6::zeros();
            self.torques[j] = [T::ZERO; D];
            self.friction_utilisation[j] = T::ZERO;
            self.torque_utilisation[j] = [T::ZERO; D];
        }
        self.objective = T::ZERO;
        self.residual = T::ZERO;
        self.unproducible = Vector6::zeros();
        self.internal_force = T::ZERO;
        self.iterations = 0;
    }

    /// Zero forces for `n` contacts with `status`: an outcome decided without forces, or a
    /// buffer to fill later (e.g. `Distribution::unsolved(n, Status::MaxIterations)`).
    pub const fn unsolved(n: usize, status: Status<T>) -> Self {
        DistributionOf {
            status,
            n_contacts: n,
            contact_forces: [[T::ZERO; 6]; C],
            forces: [crate::spatial::zero6(); C],
            torques: [[T::ZERO; D]; C],
            objective: T::ZERO,
            residual: T::ZERO,
            unproducible: crate::spatial::zero6(),
            friction_utilisation: [T::ZERO; C],
            torque_utilisation: [[T::ZERO; D]; C],
            internal_force: T::ZERO,
            iterations: 0,
        }
    }
}
