//! `Method::MinNorm`: the minimum-norm forces G₀ = A⁺W of the reduction, no inequality
//! constraints; a violated constraint makes the method not applicable (the forces are still
//! reported, for comparison).
use super::{ForceMethod, Problem, Workspace};
use crate::error::Error;
use crate::force::problem::{Distribution, NotApplicable, Status};
use crate::force::verify::most_violated;

/// The minimum-norm reference.
pub(crate) struct MinNorm;

impl ForceMethod for MinNorm {
    fn solve(&mut self, p: &Problem<'_>, ws: &mut Workspace) -> Result<Distribution, Error> {
        if let Err(d) = ws.reduce(p) {
            return Ok(d);
        }
        let m = p.grasp.unknowns();
        ws.g[..m].copy_from_slice(&ws.reduction.g0[..m]);
        let mut d = ws.distribution(p, Status::Optimal, 0, true);
        if let Some((constraint, violation)) =
            most_violated(p.grasp, &ws.g[..m], p.settings.tolerance(), p.scale)
        {
            d.status = Status::NotApplicable(NotApplicable::ConstraintViolated {
                constraint,
                violation,
            });
        }
        Ok(d)
    }
}
