//! [`ForceProblem`]: a force problem prepared once for a contact geometry and solved per tick.
//!
//! `prepare` validates the whole grasp once and factorises the equilibrium's null-space
//! reduction (Z and A⁺, constant in the object frame while the arms move); per tick only what
//! changes is given and checked: the wrench (finite), and each robot's Jacobian and τ̂ through
//! [`ForceProblem::set_robot_state`] (finite). What depends on the robot state — torque maps,
//! objective blocks, the constraint list, the reduced Hessian and rows — is kept between solves
//! until a state is set; then only the torque rows and the Hessian are recomputed, in the
//! reduced space from the cached Z (no re-reduction; the friction, unilateral and torsion rows
//! stay). Per wrench: G₀ = A⁺W, the gradient, the bounds and the QP. A prepared solve is
//! bit-identical to one prepared from scratch. The result is filled in place and borrowed.
use nalgebra::{SMatrix, Vector6};

use super::problem::{Distribution, Settings, Status};
use super::{ForceSolver, Method};
use crate::error::{check_finite, Error};
use crate::grasp::Grasp;
use crate::MAX_DOF;

/// A prepared force problem; see the module documentation. Large (it owns a [`ForceSolver`]):
/// box it.
#[derive(Clone)]
pub struct ForceProblem {
    grasp: Grasp,
    method: Method,
    solver: ForceSolver,
    out: Distribution,
}

impl ForceProblem {
    /// Validates `grasp` and prepares it for `method` with `settings`. Bad input (the grasp as
    /// [`Grasp::validate`] checks it, a method whose feature is off) is an `Err`.
    pub fn prepare(grasp: Grasp, method: Method, settings: Settings) -> Result<Self, Error> {
        grasp.validate()?;
        let mut solver = ForceSolver::with_settings(settings);
        let n = grasp.contacts.len();
        let mut out = Distribution::unsolved(n, Status::MaxIterations);
        // A first solve factorises the reduction for this geometry (its result is discarded)
        // and refuses a method that is not built in.
        solver.solve_validated(&grasp, &Vector6::zeros(), method, &mut out)?;
        solver.reset();
        Ok(ForceProblem {
            grasp,
            method,
            solver,
            out,
        })
    }

    /// The grasp as prepared (with the robot states last set).
    pub fn grasp(&self) -> &Grasp {
        &self.grasp
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Sets contact `contact`'s robot Jacobian (6 × MAX_DOF, the first `nq` columns used) and
    /// its dynamics torque τ̂ (`nq` entries); both must be finite. An error names what is wrong
    /// and leaves the problem as it was.
    pub fn set_robot_state(
        &mut self,
        contact: usize,
        jacobian: &SMatrix<f64, 6, MAX_DOF>,
        tau_hat: &[f64],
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
        if jacobian.columns(0, nq).iter().any(|x| !x.is_finite()) {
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
    pub fn producible(&mut self, wrench: &Vector6<f64>) -> Option<Vector6<f64>> {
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
    pub fn solve(&mut self, wrench: &Vector6<f64>) -> Result<&Distribution, Error> {
        check_finite("wrench", wrench.as_slice())?;
        self.solver
            .solve_validated(&self.grasp, wrench, self.method, &mut self.out)?;
        Ok(&self.out)
    }

    /// [`ForceProblem::solve`] into the caller's `out` (a controller's command buffer).
    pub fn solve_into(
        &mut self,
        wrench: &Vector6<f64>,
        out: &mut Distribution,
    ) -> Result<(), Error> {
        check_finite("wrench", wrench.as_slice())?;
        self.solver
            .solve_validated(&self.grasp, wrench, self.method, out)
    }
}
