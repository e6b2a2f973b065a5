//! [`ForceProblem`]: a force problem prepared once for a contact geometry and solved per tick.
//!
//! `prepare` validates the whole grasp once and factorises the equilibrium's null-space
//! reduction (Z and A⁺, constant in the object frame while the arms move); per tick only what
//! changes is given and checked: the wrench (finite), and each robot's Jacobian and τ̂ through
//! [`ForceProblemOf::set_robot_state`] (finite). What depends on the robot state — torque maps,
//! objective blocks, the constraint list, the reduced Hessian and rows — is kept between solves
//! until a state is set; then only the torque rows and the Hessian are recomputed, in the
//! reduced space from the cached Z (no re-reduction; the friction, unilateral and torsion rows
//! stay). Per wrench: G₀ = A⁺W, the gradient, the bounds and the QP. For the paper's method
//! `prepare` also tabulates its three-contact line of solutions as closed-form polynomials of
//! k = F_X/F_Z (see `methods::paper`). A prepared solve is
//! bit-identical to one prepared from scratch. The result is filled in place and borrowed.
use nalgebra::{SMatrix, Vector6};

use super::problem::{DistributionOf, Settings, Status};
use super::{ForceSolverOf, Method};
use crate::error::{check_finite, Error};
use crate::grasp::{GraspOf, MAX_CONTACTS, MAX_UNKNOWNS};
use crate::qp::QP_MAX_CONSTRAINTS;
use crate::scalar::Real;
use crate::MAX_DOF;

/// The prepared problem at the default capacity (large: box it).
pub type ForceProblem<T = f64> =
    ForceProblemOf<MAX_CONTACTS, MAX_DOF, MAX_UNKNOWNS, QP_MAX_CONSTRAINTS, T>;

/// A prepared force problem; see the module documentation. It owns a
/// [`ForceSolverOf`]`<C, D, U, R>` (see there for the capacities); [`ForceProblem`] is the
/// default capacity. For a static without a stack temporary of its size, start from
/// [`ForceProblemOf::unprepared`] and prepare it in place with [`ForceProblemOf::reprepare`].
#[derive(Clone)]
pub struct ForceProblemOf<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real = f64,
> {
    grasp: GraspOf<C, D, T>,
    method: Method,
    solver: ForceSolverOf<C, D, U, R, T>,
    out: DistributionOf<C, D, T>,
}

impl<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>
    ForceProblemOf<C, D, U, R, T>
{
    /// Validates `grasp` and prepares it for `method` with `settings`. Bad input (the grasp as
    /// [`GraspOf::validate`] checks it, a method whose feature is off) is an `Err`.
    pub fn prepare(
        grasp: GraspOf<C, D, T>,
        method: Method,
        settings: Settings<T>,
    ) -> Result<Self, Error> {
        grasp.validate()?;
        let mut solver = ForceSolverOf::with_settings(settings);
        let n = grasp.contacts.len();
        let mut out = DistributionOf::unsolved(n, Status::MaxIterations);
        // A first solve factorises the reduction for this geometry (its result is discarded)
        // and refuses a method that is not built in.
        solver.solve_validated(&grasp, &Vector6::zeros(), method, &mut out)?;
        solver.reset();
        if method == Method::Paper {
            solver.tabulate_paper(&grasp);
        }
        Ok(ForceProblemOf {
            grasp,
            method,
            solver,
            out,
        })
    }

    /// A problem with no grasp, built at compile time where it is a `static` (no stack
    /// temporary of its size); [`ForceProblemOf::reprepare`] gives it one. Until then a solve
    /// is an error.
    pub const fn unprepared() -> Self {
        ForceProblemOf {
            grasp: GraspOf::empty(),
            method: Method::ActiveSet,
            solver: ForceSolverOf::new_const(),
            out: DistributionOf::unsolved(0, Status::MaxIterations),
        }
    }

    /// [`ForceProblemOf::prepare`] in place: validates `grasp`, copies it in and prepares it
    /// for `method` with `settings`, reusing this problem's storage. On `Err` the problem is
    /// left unprepared (a solve is an error until a successful call).
    pub fn reprepare(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        method: Method,
        settings: Settings<T>,
    ) -> Result<(), Error> {
        self.grasp.contacts.clear();
        self.grasp.robots.clear();
        if grasp.contacts.is_empty() {
            return Err(Error::Dimension {
                what: "contacts (at least one)",
                expected: 1,
                got: 0,
            });
        }
        // `solve_into` validates the grasp (and refuses a disabled method) before any work.
        self.solver.set_settings(settings);
        self.solver.reset();
        let n = grasp.contacts.len();
        self.out.reset(n, Status::MaxIterations);
        self.solver
            .solve_into(grasp, &Vector6::zeros(), method, &mut self.out)?;
        self.solver.reset();
        if method == Method::Paper {
            self.solver.tabulate_paper(grasp);
        }
        self.grasp.clone_from(grasp);
        self.method = method;
        Ok(())
    }

    /// The grasp as prepared (with the robot states last set).
    pub fn grasp(&self) -> &GraspOf<C, D, T> {
        &self.grasp
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Sets contact `contact`'s robot Jacobian (6 × D, the first `nq` columns used) and
    /// its dynamics torque τ̂ (`nq` entries); both must be finite. An error names what is wrong
    /// and leaves the problem as it was.
    pub fn set_robot_state(
        &mut self,
        contact: usize,
        jacobian: &SMatrix<T, 6, D>,
        tau_hat: &[T],
    ) -> Result<(), Error> {
        let robot = self
            .grasp
            .robots
            .get_mut(contact)
            .ok_or(Error::InvalidContact {
                contact,
                message: "no such contact",
            })?
            .as_mut()
            .ok_or(Error::InvalidContact {
                contact,
                message: "this contact has no robot terms",
            })?;
        let nq = robot.nq;
        if tau_hat.len() != nq {
            return Err(Error::Dimension {
                what: "tau_hat (one entry per joint)",
                expected: nq,
                got: tau_hat.len(),
            });
        }
        // The first nq columns are the storage's first 6·nq entries (column-major).
        if !crate::error::all_finite(&jacobian.as_slice()[..6 * nq]) {
            return Err(Error::InvalidContact {
                contact,
                message: "robot Jacobian must be finite",
            });
        }
        check_finite("tau_hat", tau_hat)?;
        robot
            .jacobian
            .columns_mut(0, nq)
            .copy_from(&jacobian.columns(0, nq));
        robot.tau_hat[..nq].copy_from_slice(tau_hat);
        // The torque rows and the objective follow the new state.
        self.solver.invalidate_robot_state();
        Ok(())
    }

    /// Forgets the warm-start active set.
    pub fn reset(&mut self) {
        self.solver.reset();
    }

    /// The part of `wrench` the contacts can produce: its least-squares projection A·A⁺·W onto
    /// the range of the grasp matrix (the cached reduction; a few dozen flops). A controller
    /// passes its feedback wrench through this, since a correction the grasp cannot produce —
    /// a rotation about the line through two point contacts — cannot be made by any forces.
    /// `None` only if the reduction's factorisation failed (a solve then says why).
    pub fn producible(&mut self, wrench: &Vector6<T>) -> Option<Vector6<T>> {
        if !wrench.iter().all(|x| x.is_finite()) {
            return None;
        }
        self.solver.producible(&self.grasp, wrench)
    }

    /// Whether to warm start from the last solve's active set.
    pub fn set_warm_start(&mut self, warm_start: bool) {
        self.solver.set_warm_start(warm_start);
    }

    /// Distributes `wrench = [F; M]` (the grasp's frame, moment about its origin): the wrench
    /// is checked (finite), nothing else is re-validated. Bad input is an `Err`; an impossible
    /// request is the result's status.
    pub fn solve(&mut self, wrench: &Vector6<T>) -> Result<&DistributionOf<C, D, T>, Error> {
        check_finite("wrench", wrench.as_slice())?;
        self.check_prepared()?;
        self.solver
            .solve_validated(&self.grasp, wrench, self.method, &mut self.out)?;
        Ok(&self.out)
    }

    /// [`ForceProblemOf::solve`] into the caller's `out` (a controller's command buffer).
    pub fn solve_into(
        &mut self,
        wrench: &Vector6<T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Result<(), Error> {
        check_finite("wrench", wrench.as_slice())?;
        self.check_prepared()?;
        self.solver
            .solve_validated(&self.grasp, wrench, self.method, out)
    }

    /// An unprepared problem (no contacts) is an error naming what to call.
    fn check_prepared(&self) -> Result<(), Error> {
        if self.grasp.contacts.is_empty() {
            return Err(Error::Dimension {
                what: "contacts of the prepared problem (call reprepare first)",
                expected: 1,
                got: 0,
            });
        }
        Ok(())
    }
}

#[cfg(feature = "alloc")]
impl<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>
    ForceProblemOf<C, D, U, R, T>
where
    ForceSolverOf<C, D, U, R, T>: super::EmptySolver,
{
    /// [`ForceProblemOf::prepare`] on the heap (feature `alloc`), with no stack temporary of the
    /// problem's size even in an unoptimised build (the default capacity is ≈ 365 kB: built on
    /// the stack and moved into a box, a debug build's frames nest several copies of it).
    #[cfg(feature = "alloc")]
    pub fn prepare_boxed(
        grasp: &GraspOf<C, D, T>,
        method: Method,
        settings: Settings<T>,
    ) -> Result<alloc::boxed::Box<Self>, Error> {
        let mut problem = Self::boxed_unprepared();
        problem.reprepare(grasp, method, settings)?;
        Ok(problem)
    }

    /// [`ForceProblemOf::unprepared`] on the heap, field by field (the solver copied from its
    /// compile-time constant): no stack temporary of the problem's size.
    #[cfg(feature = "alloc")]
    pub fn boxed_unprepared() -> alloc::boxed::Box<Self> {
        let mut boxed = alloc::boxed::Box::<Self>::new_uninit();
        let p = boxed.as_mut_ptr();
        // SAFETY: every field of the allocation is written once with a valid value (the grasp,
        // method and result by value — a few kB — and the solver by `write_empty`) before
        // `assume_init`; `addr_of_mut!` takes the fields' places without reading them.
        unsafe {
            core::ptr::addr_of_mut!((*p).grasp).write(GraspOf::empty());
            core::ptr::addr_of_mut!((*p).method).write(Method::ActiveSet);
            ForceSolverOf::write_empty(core::ptr::addr_of_mut!((*p).solver));
            core::ptr::addr_of_mut!((*p).out)
                .write(DistributionOf::unsolved(0, Status::MaxIterations));
            boxed.assume_init()
        }
    }
}
