//! Force distribution (seed §3–4): the contact forces that give the object its wrench,
//! respecting friction, unilateral contact and joint-torque limits, at minimum cost.
//!
//! ```text
//! minimise  pᵀG + ½ GᵀQG                (seed eq. 18)
//! subject to A·G = W                     (eq. 9)
//!            friction, f_z ≥ f_min, |m_z| ≤ γ f_z, −τ_max ≤ JᵀG ≤ τ_max   (eqs. 10–13, 11, 12)
//! ```
//!
//! Methods ([`Method`], each in its own module of `methods/` behind one internal trait): the
//! dual active-set QP on the null-space-reduced problem (the paper's
//! Gauss reduction, eqs. 22–26, generalised to any rank and dimension), the paper's own
//! closed-form method, the minimum-norm reference, and (feature `clarabel`) the exact cone.
//!
//! Equality elimination: a column-pivoted Householder QR of Aᵀ gives rank r, an orthonormal
//! null-space basis Z (m × (m − r)) and the minimum-norm particular solution G₀; then
//! G = G₀ + Z x. A rank-deficient but consistent A (two point contacts: rank 5) simply leaves a
//! larger null space; an inconsistent wrench is a *degenerate grasp* with the wrench component
//! that cannot be produced.
//!
//! [`ForceProblem`] (`prepared`) is the setup/solve split for a control loop: validated and
//! reduced once per contact geometry, then solved per tick.
//!
//! Modules: [`problem`] (settings, status, result type), `reduction` (the shared null-space
//! reduction), `terms` (the torque maps and objective blocks of a robot state, computed once
//! per state), `verify` (independent constraint check of a result), `result` (filling a
//! [`Distribution`]) and `methods` (one module per method). [`ForceSolver`] validates the input
//! and dispatches; it owns the workspaces the methods share (warm starts, the cached reduction).
//!
//! Regularisation: the weighted-torque Q = Bᵀ J diag(w) Jᵀ B is singular when a force direction
//! produces no torque (J rank deficient); [`Settings::regularization`] · (1 + tr Q / m) is added to
//! its diagonal (default 1e-9), which changes the optimum by a relative O(1e-9).
use nalgebra::Vector6;

use crate::error::Error;
use crate::grasp::{GraspOf, MAX_CONTACTS, MAX_UNKNOWNS};
use crate::qp::QP_MAX_CONSTRAINTS;
use crate::MAX_DOF;

mod methods;
mod prepared;
pub mod problem;
mod reduction;
mod result;
mod terms;
mod verify;

pub use crate::options::Method;
pub use prepared::{ForceProblem, ForceProblemOf};
pub use problem::{
    Distribution, DistributionOf, NotApplicable, Settings, SettingsBuilder, SolverFailure, Status,
};
pub use verify::most_violated;

use crate::scalar::Real;
use methods::{ForceMethod, Problem, Workspace};

/// The solver at the default capacity: [`MAX_CONTACTS`] contacts, [`MAX_DOF`] joints per robot,
/// [`MAX_UNKNOWNS`] unknowns, [`QP_MAX_CONSTRAINTS`] constraints. Large (≈ 300 kB): box it.
pub type ForceSolver<T = f64> =
    ForceSolverOf<MAX_CONTACTS, MAX_DOF, MAX_UNKNOWNS, QP_MAX_CONSTRAINTS, T>;

/// The reusable solver: settings and the workspaces of the reduction and the QP, sized for at
/// most `C` contacts, `D` joints per robot, `U` unknowns (3 per point contact, 4 per soft
/// finger, 6 per rigid grasp) and `R` linear constraints (per frictional contact its pyramid
/// facets — or, for the exact cone, 4 tangent planes plus one cut per refinement round — its
/// unilateral and torsion rows, and two per torque-limited joint). A problem beyond a capacity
/// is an `Err` naming it. [`ForceSolver`] is the default; `ForceSolverOf<3, 6, 9, 64>` (three
/// point contacts on 6-joint arms, ≈ 12 kB) fits a microcontroller, built at compile time by
/// [`ForceSolverOf::new_const`] into a `static`.
#[derive(Clone)]
pub struct ForceSolverOf<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real = f64,
> {
    settings: Settings<T>,
    workspace: Workspace<C, D, U, R, T>,
}

impl<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>
    ForceSolverOf<C, D, U, R, T>
{
    /// A solver with default settings.
    pub fn new() -> Self {
        Self::with_settings(Settings::default())
    }

    /// A solver with default settings, as a `const fn` (for a `static`: no stack temporary).
    pub const fn new_const() -> Self {
        ForceSolverOf {
            settings: Settings::DEFAULT,
            workspace: Workspace::new(),
        }
    }

    /// A solver with `settings` (validated when they were built).
    pub fn with_settings(settings: Settings<T>) -> Self {
        ForceSolverOf {
            settings,
            workspace: Workspace::new(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &Settings<T> {
        &self.settings
    }

    /// Replaces the settings.
    pub fn set_settings(&mut self, settings: Settings<T>) {
        self.settings = settings;
        self.workspace.invalidate();
    }

    /// Whether to warm start (see [`Settings::warm_start`]).
    pub fn set_warm_start(&mut self, warm_start: bool) {
        self.settings = self.settings.with_warm_start(warm_start);
    }

    /// Forgets what was computed from the robots' Jacobians and τ̂ (the next solve refreshes
    /// it; what depends on the geometry alone is kept).
    pub(crate) fn invalidate_robot_state(&mut self) {
        self.workspace.invalidate_robot_state();
    }

    /// Forgets the warm-start active set.
    pub fn reset(&mut self) {
        self.workspace.reduced_qp.clear_warm_start();
    }

    /// Distributes `wrench = [F; M]` (common frame, moment about the centre of mass) over the
    /// grasp with `method`. Bad input is an `Err`; an impossible request is a `Status`.
    pub fn solve(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        wrench: &Vector6<T>,
        method: Method,
    ) -> Result<DistributionOf<C, D, T>, Error> {
        let mut out = DistributionOf::unsolved(grasp.contacts.len(), Status::MaxIterations);
        self.solve_into(grasp, wrench, method, &mut out)?;
        Ok(out)
    }

    /// [`ForceSolverOf::solve`] into `out` (a few kB: filled in place, not returned by value —
    /// what a control loop calls). On `Err` (bad input, found before any work, or a capacity
    /// exceeded on the way) `out` holds no result.
    pub fn solve_into(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        wrench: &Vector6<T>,
        method: Method,
        out: &mut DistributionOf<C, D, T>,
    ) -> Result<(), Error> {
        grasp.validate()?;
        crate::error::check_finite("wrench", wrench.as_slice())?;
        // Any grasp may come here: nothing computed from the last one's robots is kept.
        self.workspace.invalidate();
        self.solve_validated(grasp, wrench, method, out)
    }

    /// Builds the paper method's closed-form table for `grasp`'s geometry (three point
    /// contacts with normals along z; nothing otherwise).
    pub(crate) fn tabulate_paper(&mut self, grasp: &GraspOf<C, D, T>) {
        self.workspace.paper.tabulate(grasp);
    }

    /// See [`ForceProblemOf::producible`].
    pub(crate) fn producible(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        wrench: &Vector6<T>,
    ) -> Option<Vector6<T>> {
        self.workspace.reduction.producible(grasp, wrench)
    }

    /// The solve of a grasp and a finite wrench already checked ([`ForceProblem`]'s path: what
    /// the workspace computed from the robot state is reused unless `invalidate`
    /// was called since).
    pub(crate) fn solve_validated(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        wrench: &Vector6<T>,
        method: Method,
        out: &mut DistributionOf<C, D, T>,
    ) -> Result<(), Error> {
        if grasp.unknowns() > U {
            return Err(Error::CapacityExceeded {
                what: "force-distribution unknowns",
                limit: U,
            });
        }
        let scale = verify::wrench_scale(wrench);
        let ws = &mut self.workspace;
        ws.ensure_terms(grasp);
        // Within the task's tolerance, what the contacts cannot produce is dropped: the
        // least-squares projection of W onto the range of A is distributed instead.
        let (force_tol, moment_tol) = self.settings.unproducible_tolerance();
        let mut dropped = Vector6::zeros();
        if force_tol > T::ZERO || moment_tol > T::ZERO {
            if let Err(reduction::ReductionError::Unproducible(missing)) =
                ws.reduction
                    .reduce(grasp, wrench, self.settings.tolerance(), scale)
            {
                if missing.fixed_rows::<3>(0).norm() <= force_tol
                    && missing.fixed_rows::<3>(3).norm() <= moment_tol
                {
                    dropped = missing;
                }
            }
        }
        let distributed = wrench - dropped;
        let problem = Problem {
            grasp,
            wrench: &distributed,
            settings: &self.settings,
            scale,
        };
        let outcome = match method {
            Method::ActiveSet => methods::active_set::ActiveSet.solve(&problem, ws, out),
            Method::ExactCone => methods::exact_cone::ExactCone.solve(&problem, ws, out),
            Method::MinNorm => methods::min_norm::MinNorm.solve(&problem, ws, out),
            Method::Paper => methods::paper::Paper.solve(&problem, ws, out),
            #[cfg(feature = "clarabel")]
            Method::Clarabel => methods::clarabel::Clarabel.solve(&problem, ws, out),
            #[cfg(not(feature = "clarabel"))]
            Method::Clarabel => Err(Error::FeatureDisabled {
                what: "the clarabel method",
                feature: "clarabel",
            }),
        };
        out.unproducible = dropped;
        outcome
    }
}

/// Solvers whose empty value ([`ForceSolverOf::new_const`]) is a compile-time constant in
/// read-only data, which [`ForceSolverOf::boxed`] copies: those on `f32` and `f64` (a generic
/// scalar could have interior mutability, which a `&'static` constant cannot hold).
pub trait EmptySolver: Sized + 'static {
    /// The empty solver.
    const EMPTY: &'static Self;
}

macro_rules! empty_solver {
    ($($scalar:ty),*) => {$(
        impl<const C: usize, const D: usize, const U: usize, const R: usize> EmptySolver
            for ForceSolverOf<C, D, U, R, $scalar>
        {
            const EMPTY: &'static Self = &Self::new_const();
        }
    )*};
}
empty_solver!(f32, f64);

#[cfg(feature = "alloc")]
impl<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>
    ForceSolverOf<C, D, U, R, T>
where
    Self: EmptySolver,
{
    /// A solver with default settings on the heap (feature `alloc`), copied from a compile-time
    /// constant: no stack temporary of its size, even in an unoptimised build.
    #[cfg(feature = "alloc")]
    pub fn boxed() -> alloc::boxed::Box<Self> {
        let mut boxed = alloc::boxed::Box::<Self>::new_uninit();
        // SAFETY: `write_empty` writes a whole valid `Self` before `assume_init`.
        unsafe {
            Self::write_empty(boxed.as_mut_ptr());
            boxed.assume_init()
        }
    }

    /// Writes [`ForceSolverOf::new_const`]'s solver to `dst` by copying one compile-time
    /// constant (the only copy of it in the binary: ≈ 360 kB at the default capacity).
    ///
    /// # Safety
    /// `dst` must be valid for writes and aligned; what it held is overwritten, not dropped.
    #[cfg(feature = "alloc")]
    pub(crate) unsafe fn write_empty(dst: *mut Self) {
        // SAFETY: `EMPTY` is a valid `Self`, and its bitwise copy a valid owned value (the
        // constant itself is never dropped); the caller vouches for `dst`.
        unsafe { core::ptr::copy_nonoverlapping(Self::EMPTY, dst, 1) }
    }
}

impl<const C: usize, const D: usize, const U: usize, const R: usize, T: Real> Default
    for ForceSolverOf<C, D, U, R, T>
{
    fn default() -> Self {
        Self::new()
    }
}
