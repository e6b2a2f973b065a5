//! `Method::ExactCone`: the exact friction cones by cutting planes on the active-set QP. Tangent
//! planes `u·f_t ≤ μ f_z` (an outer approximation), starting with 8 per contact, plus one cut at
//! the violating direction per violated cone per round, warm started from the previous round's
//! active set, until every cone holds to 1e-10 relative.
//!
//! With warm start ([`crate::Settings::warm_start`]) a solve also begins with the cuts active
//! at the previous solution (at most 16): a tangent plane of a friction cone holds for every
//! wrench, so the approximation stays an outer one and the result is verified the same way; along
//! a slowly varying wrench the cone is then met in one or two rounds instead of a dozen. Cold
//! solves start from the same 8 planes every time (bit-identical to a fresh solve).
use super::active_set::{prepare_reduced, reduce_rows, resume_qp, reuse_prepared, solve_prepared};
use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::force::problem::{DistributionOf, NotApplicable, Status};
use crate::force::verify::tangential;
use crate::grasp::{ConstraintId, ContactModel, LocalConstraint};
use crate::math;
use crate::options::Method;
use crate::scalar::Real;

/// Initial tangent planes per cone.
const INITIAL_CUTS: usize = 8;
/// Most refinement rounds.
const MAX_ROUNDS: usize = 60;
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
                reduce_rows(p, ws, prepared_len);
            }
        } else {
            ws.reduced_qp.warm_cuts.clear();
        }
        let mut total_iterations = 0;
        let mut reduced = 0;
        for round in 0..MAX_ROUNDS {
            // Round 0 reduces the whole problem; later rounds only reduce the new cuts and warm
            // start from the previous active set (H, Z and the other rows are unchanged).
            let warm = p.settings.warm_start() || round > 0;
            if round == 0 || ws.reduction.nz == 0 {
                solve_prepared(p, ws, warm, out)?;
            } else {
                reduce_rows(p, ws, reduced);
                resume_qp(p, ws, out)?;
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
            for (j, c) in grasp.contacts.iter().enumerate() {
                if !c.model.is_frictional() {
                    continue;
                }
                let off = grasp.offset(j);
                let (fx, fy, fz) = (ws.g[off], ws.g[off + 1], ws.g[off + 2]);
                let ft = tangential(&ws.g, off);
                if ft > c.mu * fz + cone_tolerance::<T>() * p.scale {
                    violated = true;
                    let facet = ws.reduced_qp.constraints.len();
                    ws.reduced_qp
                        .push_constraint(cut(j, c.mu, fx / ft, fy / ft, facet))?;
                }
            }
            if !violated {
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
