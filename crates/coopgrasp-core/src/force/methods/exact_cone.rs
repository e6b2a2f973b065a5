//! `Method::ExactCone`: the exact friction cones by cutting planes on the active-set QP,
//! accelerated by sequential-QP steps. Tangent planes `u·f_t ≤ μ f_z` (an outer
//! approximation), starting with 4 per contact, plus one cut at the violating direction per
//! violated cone per round, until every cone holds to 1e-10 relative.
//!
//! A tangent plane at the current point is the cone's linearisation there, so plain cutting
//! planes are sequential QP without the constraint's curvature: the solution sits on an edge
//! between two planes and each round halves the angle between them (the violation falls about
//! 4× per round: a dozen rounds for 6 contacts). While the largest violation is above 1e-5
//! relative, a round therefore adds the cones' curvature to the QP's Hessian,
//! `Σ_j ν_j Z_jᵀ (v vᵀ/|f_t|) Z_j` (`ν_j` the multipliers of cone j's active cuts, `v` the
//! tangential unit vector normal to `f_t`), expanded at the current solution: Newton's method
//! on the optimality conditions, which converges quadratically (violations 7e-2, 1e-2, 5e-4,
//! 5e-7, 5e-12 on a 3-contact grasp). Each such round factorises the modified Hessian and
//! re-solves warm from the active set. Once the cones hold (or the violation is small) the
//! problem itself is solved again, warm, and plain cutting planes finish: the result is always
//! the exact optimum of an outer polyhedral approximation that meets every cone to tolerance,
//! verified the same way as before. Below the threshold plain rounds are cheaper than a
//! re-factorised one (they resume the QP: 2–3 iterations each).
//!
//! With warm start ([`crate::Settings::warm_start`]) a solve also begins with the cuts active
//! at the previous solution (at most 16): a tangent plane of a friction cone holds for every
//! wrench, so the approximation stays an outer one and the result is verified the same way; along
//! a slowly varying wrench the cone is then met in a few plain rounds. Cold solves start from the
//! same 4 planes every time (bit-identical to a fresh solve).
use arrayvec::ArrayVec;

use super::active_set::{
    cone_multipliers, prepare_reduced, reduce_rows, resume_qp, reuse_prepared, solve_curved,
    solve_plain_warm, solve_prepared, ConeCurvature,
};
use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::force::problem::{DistributionOf, NotApplicable, Status};
use crate::force::verify::tangential;
use crate::grasp::{ConstraintId, ContactModel, LocalConstraint};
use crate::math;
use crate::options::Method;
use crate::scalar::Real;

/// Initial tangent planes per cone.
const INITIAL_CUTS: usize = 4;
/// Most refinement rounds.
const MAX_ROUNDS: usize = 60;
/// Most rounds with the cones' curvature in the objective; later rounds are plain cutting
/// planes (which converge whatever the start).
const MAX_CURVED_ROUNDS: usize = 12;
/// Tangential force (relative to `1 + |W|`) below which a cone's curvature is not used: at the
/// apex it is unbounded.
fn apex_tolerance<T: Real>() -> T {
    T::tol(1e-5, 4e-4)
}
/// Largest cone violation (relative to `1 + |W|`) above which a round uses the cones'
/// curvature; below it, plain cutting planes.
fn curvature_threshold<T: Real>() -> T {
    T::tol(1e-5, 4e-4)
}
/// Relative cone tolerance (to `1 + |W|`) at which the refinement stops.
fn cone_tolerance<T: Real>() -> T {
    T::tol(1e-10, 4e-5)
}

/// The tangent plane `(ux, uy)·f_t ≤ μ f_z` of contact `contact`.
fn cut<T: Real>(contact: usize, mu: T, ux: T, uy: T, facet: usize) -> LocalConstraint<T> {
    LocalConstraint {
        id: ConstraintId::Friction { contact, facet },
        contact,
        coeffs: [ux, uy, -mu, T::ZERO, T::ZERO, T::ZERO],
        bound: T::ZERO,
    }
}

/// The cutting-plane method.
pub(crate) struct ExactCone;

impl<const C: usize, const D: usize, const U: usize, const R: usize> ForceMethod<C, D, U, R>
    for ExactCone
{
    fn solve<T: Real>(
        &mut self,
        p: &Problem<'_, C, D, T>,
        ws: &mut Workspace<C, D, U, R, T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Outcome {
        let grasp = p.grasp;
        if let Some(contact) = grasp
            .contacts
            .iter()
            .position(|c| matches!(c.model, ContactModel::SoftFingerCoupled { .. }))
        {
            out.reset(
                grasp.contacts.len(),
                Status::NotApplicable(NotApplicable::CoupledSoftFinger { contact }),
            );
            return Ok(());
        }
        if let Err(status) = ws.reduce(p) {
            out.reset(grasp.contacts.len(), status);
            return Ok(());
        }
        // The base rows and the initial tangent planes are the prepared problem; a previous
        // solve's cuts are dropped — cold, every solve refines from the same start; warm, the
        // ones active at its solution come back below.
        if !reuse_prepared(p, ws, Method::ExactCone)? {
            ws.reduced_qp.load_constraints(p)?;
            // Drop any pyramid facets: the cone replaces them.
            ws.reduced_qp
                .constraints
                .retain(|c| !matches!(c.id, ConstraintId::Friction { .. }));
            let mut directions = [(T::ZERO, T::ZERO); INITIAL_CUTS];
            for (i, d) in directions.iter_mut().enumerate() {
                let (s, co) = math::sin_cos(
                    T::lit(2.0) * T::pi() * T::lit(i as f64) / T::lit(INITIAL_CUTS as f64),
                );
                *d = (co, s);
            }
            for (j, c) in grasp.contacts.iter().enumerate() {
                if !c.model.is_frictional() {
                    continue;
                }
                for (i, &(co, s)) in directions.iter().enumerate() {
                    ws.reduced_qp.push_constraint(cut(j, c.mu, co, s, i))?;
                }
            }
            if ws.reduction.nz > 0 {
                prepare_reduced(p, ws)?;
            }
            ws.reduced_qp.mark_prepared(Method::ExactCone);
        }
        // Warm: the cuts active at the last solution, after the prepared rows.
        let prepared_len = ws.reduced_qp.constraints.len();
        if p.settings.warm_start() {
            let warm = ws.reduced_qp.warm_cuts.clone();
            for (contact, [ux, uy]) in warm {
                let facet = ws.reduced_qp.constraints.len();
                let mu = grasp.contacts[contact].mu;
                ws.reduced_qp
                    .push_constraint(cut(contact, mu, ux, uy, facet))?;
            }
            if ws.reduction.nz > 0 {
                reduce_rows(p, ws, prepared_len, usize::MAX);
            }
        } else {
            ws.reduced_qp.warm_cuts.clear();
        }
        let mut total_iterations = 0;
        let mut reduced = 0;
        // Whether the last solve had the cones' curvature in its objective.
        let mut curved = false;
        let mut curved_rounds = 0;
        let mut nu = [T::ZERO; C];
        let mut cones: ArrayVec<ConeCurvature<T>, C> = ArrayVec::new();
        let mut new_cuts: ArrayVec<(usize, T, T), C> = ArrayVec::new();
        for round in 0..MAX_ROUNDS {
            if round == 0 || ws.reduction.nz == 0 {
                // Round 0 solves the whole problem (warm from the last solve's active set
                // with warm start).
                solve_prepared(p, ws, p.settings.warm_start(), out)?;
            } else {
                // Later rounds only reduce the new cuts (H, Z and the other rows are unchanged).
                reduce_rows(p, ws, reduced, usize::MAX);
                if !cones.is_empty() {
                    solve_curved(p, ws, &cones, out)?;
                    curved = true;
                    curved_rounds += 1;
                } else if curved {
                    solve_plain_warm(p, ws, out)?;
                    curved = false;
                } else {
                    resume_qp(p, ws, out)?;
                }
            }
            reduced = ws.reduced_qp.constraints.len();
            total_iterations += out.iterations;
            if !out.status.is_optimal() {
                out.iterations = total_iterations;
                if let Status::Infeasible { conflict } = &mut out.status {
                    // Report the cone, not the internal tangent plane.
                    for c in conflict.iter_mut() {
                        if let ConstraintId::Friction { contact, .. } = *c {
                            *c = ConstraintId::FrictionCone { contact };
                        }
                    }
                }
                return Ok(());
            }
            let mut violated = false;
            let mut worst = T::ZERO;
            new_cuts.clear();
            for (j, c) in grasp.contacts.iter().enumerate() {
                if !c.model.is_frictional() {
                    continue;
                }
                let off = grasp.offset(j);
                let (fx, fy, fz) = (ws.g[off], ws.g[off + 1], ws.g[off + 2]);
                let ft = tangential(&ws.g, off);
                let excess = ft - c.mu * fz;
                if excess > cone_tolerance::<T>() * p.scale {
                    violated = true;
                    worst = worst.max(excess);
                    new_cuts.push((j, fx / ft, fy / ft));
                }
            }
            // The next round's curvature: every cone with active cuts, while the rounds
            // last and the largest violation is above the threshold.
            // (Without null space, nz = 0, there is no QP and no round changes anything.)
            cones.clear();
            if violated
                && ws.reduction.nz > 0
                && curved_rounds < MAX_CURVED_ROUNDS
                && worst > curvature_threshold::<T>() * p.scale
            {
                cone_multipliers(ws, &mut nu);
                for (j, c) in grasp.contacts.iter().enumerate() {
                    let off = grasp.offset(j);
                    let ft = tangential(&ws.g, off);
                    if c.model.is_frictional()
                        && nu[j] > T::ZERO
                        && ft > apex_tolerance::<T>() * p.scale
                    {
                        cones.push(ConeCurvature {
                            contact: j,
                            weight: nu[j] / ft,
                            normal: [-ws.g[off + 1] / ft, ws.g[off] / ft],
                        });
                    }
                }
            }
            // Before a solve from scratch (curved, or the plain one after curved rounds) a new
            // cut takes the slot of an inactive one of its cone: fewer rows to scan, and no
            // pile of nearly parallel planes for the QP to add and drop. A resumed QP keeps its
            // rows, so there cuts are appended (and plain cutting planes converge as ever).
            let solve_from_scratch = !cones.is_empty() || curved;
            for &(j, ux, uy) in &new_cuts {
                let mu = grasp.contacts[j].mu;
                // The solve from scratch re-adds the last active set first: there the new cut
                // (the cone's linearisation at the current point) stands in for the cone's
                // weakest active cut, which it supersedes, so that the QP does not add that one
                // only to drop it again.
                let weakest = if solve_from_scratch {
                    ws.reduced_qp.weakest_active_cut(j)
                } else {
                    None
                };
                let slot = if solve_from_scratch {
                    ws.reduced_qp.inactive_cut(j, prepared_len)
                } else {
                    None
                };
                let index = match slot {
                    Some(i) => {
                        ws.reduced_qp.constraints[i] = cut(j, mu, ux, uy, i);
                        if ws.reduction.nz > 0 {
                            reduce_rows(p, ws, i, i + 1);
                        }
                        i
                    }
                    None => {
                        let facet = ws.reduced_qp.constraints.len();
                        ws.reduced_qp.push_constraint(cut(j, mu, ux, uy, facet))?;
                        facet
                    }
                };
                if let Some(old) = weakest {
                    ws.reduced_qp.substitute_warm_start(old, index);
                }
            }
            if !violated {
                if curved {
                    // The cones hold at the curved objective's minimum: the next round solves
                    // the problem itself (with its curvature, x would be the minimum of a
                    // neighbouring objective), and any cone it still violates is refined by
                    // plain cutting planes from there.
                    cones.clear();
                    curved_rounds = MAX_CURVED_ROUNDS;
                    continue;
                }
                out.iterations = total_iterations;
                if p.settings.warm_start() {
                    ws.reduced_qp.keep_active_cuts(prepared_len);
                }
                return Ok(());
            }
        }
        out.reset(grasp.contacts.len(), Status::MaxIterations);
        Ok(())
    }
}
