//! The force-distribution methods behind one internal contract, [`ForceMethod`]: each gets the
//! validated [`Problem`] and the shared [`Workspace`] (the null-space [`Reduction`], the reduced
//! QP and the unknowns G) and returns the [`Distribution`]. Methods never call back into
//! [`super::ForceSolver`], which only validates the input and dispatches.
use nalgebra::Vector6;

use super::problem::{DistributionOf, Settings, SolverFailure, Status};
use super::reduction::{Reduction, ReductionError};
use super::terms::ContactTerms;
use crate::error::Error;
use crate::grasp::GraspOf;
use crate::scalar::Real;

pub(crate) mod active_set;
#[cfg(feature = "clarabel")]
pub(crate) mod clarabel;
pub(crate) mod exact_cone;
pub(crate) mod min_norm;
pub(crate) mod paper;

/// A validated problem: the grasp (already checked), a finite wrench, the settings.
pub(crate) struct Problem<'a, const C: usize, const D: usize, T: Real> {
    pub(crate) grasp: &'a GraspOf<C, D, T>,
    pub(crate) wrench: &'a Vector6<T>,
    pub(crate) settings: &'a Settings<T>,
    /// `1 + |W|`, the scale of relative tolerances.
    pub(crate) scale: T,
}

/// The state the methods share between calls (warm starts, the cached reduction, the terms of
/// the robot state and the reduced QP built from them).
#[derive(Clone)]
pub(crate) struct Workspace<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>
{
    pub(crate) reduction: Reduction<C, U, T>,
    /// Torque maps and objective blocks of the robot state being solved (valid while
    /// `terms_valid`).
    pub(crate) terms: ContactTerms<C, D, T>,
    /// Whether `terms` (and the reduced QP's prepared rows) belong to the grasp being solved:
    /// only [`crate::ForceProblem`] keeps them between solves, until a robot state changes.
    pub(crate) terms_valid: bool,
    pub(crate) reduced_qp: active_set::ReducedQp<U, R, T>,
    /// The paper method's reduction buffers.
    pub(crate) paper: paper::Scratch<U, T>,
    /// The unknowns G of the last solution.
    pub(crate) g: [T; U],
}

impl<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>
    Workspace<C, D, U, R, T>
{
    pub(crate) const fn new() -> Self {
        Workspace {
            reduction: Reduction::new(),
            terms: ContactTerms::new(),
            terms_valid: false,
            reduced_qp: active_set::ReducedQp::new(),
            paper: paper::Scratch::new(),
            g: [T::ZERO; U],
        }
    }

    /// Forgets everything computed from the robot state (the terms and the reduced QP's rows):
    /// the next solve rebuilds them.
    pub(crate) fn invalidate(&mut self) {
        self.terms_valid = false;
        self.reduced_qp.invalidate();
    }

    /// Forgets the terms of the robot state and marks the reduced QP's torque rows stale (the
    /// rows of the geometry stay): a robot's Jacobian or τ̂ changed.
    pub(crate) fn invalidate_robot_state(&mut self) {
        self.terms_valid = false;
        self.reduced_qp.invalidate_robot_state();
    }

    /// Computes the terms of `grasp`'s robot state unless they are still valid.
    pub(crate) fn ensure_terms(&mut self, grasp: &GraspOf<C, D, T>) {
        if !self.terms_valid {
            self.terms.compute(grasp);
            self.terms_valid = true;
        }
    }

    /// Reduces the equilibrium; an inconsistent wrench or a failed factorisation is the status
    /// to return instead.
    pub(crate) fn reduce(&mut self, p: &Problem<'_, C, D, T>) -> Result<(), Status<T>> {
        self.reduction
            .reduce(p.grasp, p.wrench, p.settings.tolerance(), p.scale)
            .map_err(|e| match e {
                ReductionError::Unproducible(unproducible) => {
                    Status::DegenerateGrasp { unproducible }
                }
                ReductionError::Factorisation(f) => Status::SolverFailed {
                    reason: SolverFailure::ReductionNotPositiveDefinite { index: f.index },
                },
            })
    }

    /// Fills `out` with the distribution of the current G (`internal` chooses whether its
    /// null-space part is measured: only for methods that work in the reduction's null space).
    pub(crate) fn distribution(
        &self,
        p: &Problem<'_, C, D, T>,
        status: Status<T>,
        iterations: usize,
        internal: bool,
        out: &mut DistributionOf<C, D, T>,
    ) {
        let m = p.grasp.unknowns();
        let g = &self.g[..m];
        let internal_force = if internal {
            self.reduction.internal_force(g)
        } else {
            T::ZERO
        };
        super::result::fill(
            out,
            p.grasp,
            &self.terms,
            p.wrench,
            g,
            status,
            iterations,
            internal_force,
        )
    }
}

/// A method's result: the distribution is in `out`; `Err` is bad input found on the way.
pub(crate) type Outcome = Result<(), Error>;

/// One force-distribution method.
pub(crate) trait ForceMethod<const C: usize, const D: usize, const U: usize, const R: usize> {
    /// Solves `p` using (and updating) the shared workspace, into `out`.
    fn solve<T: Real>(
        &mut self,
        p: &Problem<'_, C, D, T>,
        ws: &mut Workspace<C, D, U, R, T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Outcome;
}
