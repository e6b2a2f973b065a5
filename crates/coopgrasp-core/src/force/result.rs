//! Fills a [`Distribution`] from the unknowns G of a solved problem: contact-frame and
//! common-frame forces, robot torques, utilisations, objective and residual.
use nalgebra::Vector6;

use super::problem::{DistributionOf, Status};
use super::terms::ContactTerms;
use super::verify::tangential;
use crate::grasp::{ContactModel, GraspOf};
use crate::math;
use crate::scalar::Real;

/// Fills `d` with the distribution of `g` (the grasp's unknowns) with `status`, in place (it
/// is a few kB: returning it by value cost a third of a 3-contact solve in copies); infeasible
/// and degenerate outcomes carry no forces. `internal_force` is the norm of g's null-space
/// part; `terms` are the grasp's torque maps and objective blocks.
pub(crate) fn fill<const C: usize, const D: usize, T: Real>(
    d: &mut DistributionOf<C, D, T>,
    grasp: &GraspOf<C, D, T>,
    terms: &ContactTerms<C, D, T>,
    wrench: &Vector6<T>,
    g: &[T],
    status: Status<T>,
    iterations: usize,
    internal_force: T,
) {
    let n = grasp.contacts.len();
    d.reset(n, status);
    d.iterations = iterations;
    if d.status.is_infeasible() {
        return;
    }
    let mut objective = T::ZERO;
    let mut off = 0;
    for j in 0..n {
        // Per contact dimension, so that every loop below has a constant length (unrolled;
        // the same operations in the same order as a loop to `dim`).
        match grasp.contacts[j].model {
            ContactModel::Point => {
                fill_contact::<3, C, D, T>(d, grasp, terms, g, j, off, &mut objective)
            }
            ContactModel::SoftFinger { .. } | ContactModel::SoftFingerCoupled { .. } => {
                fill_contact::<4, C, D, T>(d, grasp, terms, g, j, off, &mut objective)
            }
            ContactModel::Rigid => {
                fill_contact::<6, C, D, T>(d, grasp, terms, g, j, off, &mut objective)
            }
        }
        off += grasp.contacts[j].model.dim();
    }
    d.objective = objective;
    d.residual = (grasp.wrench_of(g) - wrench).norm();
    d.internal_force = internal_force;
    let finite = d.objective.is_finite()
        && d.residual.is_finite()
        && d.forces[..n]
            .iter()
            .all(|f| f.iter().all(|x| x.is_finite()));
    if !finite {
        // Overflowed forces are no result: reported, not returned.
        d.reset(
            n,
            Status::SolverFailed {
                reason: super::problem::SolverFailure::NonFiniteResult,
            },
        );
    }
}

/// Contact `j`'s entries of `d` (its unknowns at `g[off..off + DIM]`, `DIM` its model's
/// dimension), and its share of the objective added to `objective`.
#[inline(always)]
fn fill_contact<const DIM: usize, const C: usize, const D: usize, T: Real>(
    d: &mut DistributionOf<C, D, T>,
    grasp: &GraspOf<C, D, T>,
    terms: &ContactTerms<C, D, T>,
    g: &[T],
    j: usize,
    off: usize,
    objective: &mut T,
) {
    let c = &grasp.contacts[j];
    let gj: [T; DIM] = core::array::from_fn(|k| g[off + k]);
    d.contact_forces[j][..DIM].copy_from_slice(&gj);
    let mut w = Vector6::zeros();
    for (k, &gk) in gj.iter().enumerate() {
        w += grasp.contact_wrench_column(j, k) * gk;
    }
    d.forces[j] = w;
    if c.model.is_frictional() {
        let mut ft = tangential(g, off);
        if let crate::grasp::ContactModel::SoftFingerCoupled { torsion } = c.model {
            // The coupled limit surface's use: |(f_t, μ m_z/γ)| / (μ f_z).
            let m = g[off + 3] * c.mu / torsion;
            ft = crate::math::sqrt(ft * ft + m * m);
        }
        let fn_ = g[off + 2];
        d.friction_utilisation[j] = if fn_ > T::ZERO {
            ft / (c.mu * fn_)
        } else if ft > T::ZERO {
            T::INFINITY
        } else {
            T::ZERO
        };
    }
    if let (Some(robot), Some(map)) = (&grasp.robots[j], terms.map(j)) {
        for joint in 0..robot.nq {
            let tau: T = (0..DIM).map(|k| map[(joint, k)] * gj[k]).sum::<T>();
            d.torques[j][joint] = tau;
            let total = if robot.limit_total_torque {
                tau + robot.tau_hat[joint]
            } else {
                tau
            };
            d.torque_utilisation[j][joint] = math::abs(total) / robot.tau_max[joint];
        }
    }
    let (q, p) = &terms.blocks[j];
    for a in 0..DIM {
        *objective += p[a] * gj[a];
        for bb in 0..DIM {
            *objective += T::lit(0.5) * gj[a] * q[(a, bb)] * gj[bb];
        }
    }
}
