//! Independent verification of a result: re-evaluates every linear constraint of the grasp (and
//! the exact cone with `FrictionModel::Cone`) at the forces a method returns, so that forces
//! breaking a constraint are never reported as a solution.
use crate::grasp::{ConstraintId, FrictionModel, GraspOf, LocalConstraint};
use crate::math;
use crate::scalar::Real;

/// The scale that relative tolerances multiply: `1 + |W|`.
#[inline]
pub(crate) fn wrench_scale<T: Real>(wrench: &nalgebra::Vector6<T>) -> T {
    T::ONE + wrench.norm()
}

/// The most violated linear constraint (and the cone with `FrictionModel::Cone`) at `g`, beyond
/// `tolerance · scale`, with its violation (in the constraint's units).
pub fn most_violated<const C: usize, const D: usize, T: Real>(
    grasp: &GraspOf<C, D, T>,
    g: &[T],
    tolerance: T,
    scale: T,
) -> Option<(ConstraintId, T)> {
    worst_violation(grasp, g, tolerance, scale, |each| {
        grasp.for_each_linear_constraint(each)
    })
}

/// [`most_violated`] with the grasp's linear constraints already listed (`constraints`, as
/// [`GraspOf::for_each_linear_constraint`] gives them for the current robot state): a prepared
/// problem does not recompute the torque rows to verify a result.
pub(crate) fn most_violated_among<const C: usize, const D: usize, T: Real>(
    grasp: &GraspOf<C, D, T>,
    constraints: &[LocalConstraint<T>],
    g: &[T],
    tolerance: T,
    scale: T,
) -> Option<(ConstraintId, T)> {
    worst_violation(grasp, g, tolerance, scale, |each| {
        constraints.iter().for_each(|c| each(*c))
    })
}

fn worst_violation<const C: usize, const D: usize, T: Real>(
    grasp: &GraspOf<C, D, T>,
    g: &[T],
    tolerance: T,
    scale: T,
    linear_constraints: impl FnOnce(&mut dyn FnMut(LocalConstraint<T>)),
) -> Option<(ConstraintId, T)> {
    let mut worst: Option<(ConstraintId, T)> = None;
    let tol = tolerance * scale;
    let mut consider = |id: ConstraintId, v: T| {
        if v > tol && worst.is_none_or(|(_, w)| v > w) {
            worst = Some((id, v));
        }
    };
    let (offsets, dims) = grasp.offsets_and_dims();
    linear_constraints(&mut |c: LocalConstraint<T>| {
        let (off, dim) = (offsets[c.contact], dims[c.contact]);
        // Over zipped slices: no bounds check per term, so that LLVM unrolls it (bit-identical
        // to the indexed sum: same terms, same order).
        let lhs: T = c.coeffs[..dim]
            .iter()
            .zip(&g[off..off + dim])
            .map(|(a, x)| *a * *x)
            .sum::<T>();
        consider(c.id, lhs - c.bound);
    });
    if grasp.friction == FrictionModel::Cone {
        for (j, c) in grasp.contacts.iter().enumerate() {
            if c.model.is_frictional() {
                let off = grasp.offset(j);
                // A coupled soft finger's limit surface, in the cone's units (N):
                // μ·(|(f_t/μ, m_z/γ)| − f_z).
                let excess = match c.model {
                    crate::grasp::ContactModel::SoftFingerCoupled { torsion } => {
                        let t = tangential(g, off);
                        let m = g[off + 3] * c.mu / torsion;
                        math::sqrt(t * t + m * m) - c.mu * g[off + 2]
                    }
                    _ => tangential(g, off) - c.mu * g[off + 2],
                };
                consider(ConstraintId::FrictionCone { contact: j }, excess);
            }
        }
    }
    worst
}

/// |(g[off], g[off + 1])|: the tangential force of a frictional contact.
#[inline]
pub(crate) fn tangential<T: Real>(g: &[T], off: usize) -> T {
    math::sqrt(g[off] * g[off] + g[off + 1] * g[off + 1])
}
