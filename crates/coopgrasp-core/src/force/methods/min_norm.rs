//! `Method::MinNorm`: the minimum-norm forces G₀ = A⁺W of the reduction, no inequality
//! constraints; a violated constraint makes the method not applicable (the forces are still
//! reported, for comparison).
use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::force::problem::{DistributionOf, NotApplicable, Status};
use crate::force::verify::most_violated;
use crate::scalar::Real;

/// The minimum-norm reference.
pub(crate) struct MinNorm;

impl<const C: usize, const D: usize, const U: usize, const R: usize> ForceMethod<C, D, U, R>
    for MinNorm
{
    fn solve<T: Real>(
        &mut self,
        p: &Problem<'_, C, D, T>,
        ws: &mut Workspace<C, D, U, R, T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Outcome {
        if let Err(status) = ws.reduce(p) {
            out.reset(p.grasp.contacts.len(), status);
            return Ok(());
        }
        let m = p.grasp.unknowns();
        ws.g[..m].copy_from_slice(&ws.reduction.g0[..m]);
        ws.distribution(p, Status::Optimal, 0, true, out);
        if !out.status.is_optimal() {
            return Ok(()); // an overflowed result, reported as such
        }
        if let Some((constraint, violation)) =
            most_violated(p.grasp, &ws.g[..m], p.settings.tolerance(), p.scale)
        {
            out.status = Status::NotApplicable(NotApplicable::ConstraintViolated {
                constraint,
                violation,
            });
        }
        Ok(())
    }
}
