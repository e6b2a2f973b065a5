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
    let mut worst = Worst::new(grasp, g, tolerance, scale);
    grasp.for_each_linear_constraint(|c| worst.linear(&c));
    worst.finish(grasp)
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
    let mut worst = Worst::new(grasp, g, tolerance, scale);
    for c in constraints {
        worst.linear(c);
    }
    worst.finish(grasp)
}

/// The running worst violation beyond `tol`, over constraints given one at a time (a generic
/// closure per caller rather than `dyn`: an indirect call per constraint was a third of the
/// verification of a 3-contact result).
struct Worst<'a, const C: usize, T: Real> {
    g: &'a [T],
    tol: T,
    offsets: [usize; C],
    dims: [usize; C],
    worst: Option<(ConstraintId, T)>,
}

impl<'a, const C: usize, T: Real> Worst<'a, C, T> {
    fn new<const D: usize>(grasp: &GraspOf<C, D, T>, g: &'a [T], tolerance: T, scale: T) -> Self {
        let (offsets, dims) = grasp.offsets_and_dims();
        Worst {
            g,
            tol: tolerance * scale,
            offsets,
            dims,
            worst: None,
        }
    }

    #[inline(always)]
    fn consider(&mut self, id: ConstraintId, v: T) {
        if v > self.tol && self.worst.is_none_or(|(_, w)| v > w) {
            self.worst = Some((id, v));
        }
    }

    #[inline(always)]
    fn linear(&mut self, c: &LocalConstraint<T>) {
        let (off, dim) = (self.offsets[c.contact], self.dims[c.contact]);
        // Over arrays of the contact's constant dimension (3, 4 or 6): no bounds check per
        // term, unrolled (bit-identical to the indexed sum: same terms, same order).
        let g = &self.g[off..];
        let lhs = match dim {
            3 => dot::<3, T>(&c.coeffs, g),
            4 => dot::<4, T>(&c.coeffs, g),
            _ => dot::<6, T>(&c.coeffs, g),
        };
        self.consider(c.id, lhs - c.bound);
    }

    /// The exact cones (with `FrictionModel::Cone`), then the worst of all.
    fn finish<const D: usize>(mut self, grasp: &GraspOf<C, D, T>) -> Option<(ConstraintId, T)> {
        let g = self.g;
        if grasp.friction == FrictionModel::Cone {
            for (j, c) in grasp.contacts.iter().enumerate() {
                if c.model.is_frictional() {
                    let off = self.offsets[j];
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
                    self.consider(ConstraintId::FrictionCone { contact: j }, excess);
                }
            }
        }
        self.worst
    }
}

/// Σ a_k x_k over the first `N` entries of each, in order (`x` has at least `N`).
#[inline(always)]
fn dot<const N: usize, T: Real>(a: &[T; 6], x: &[T]) -> T {
    a[..N].iter().zip(&x[..N]).map(|(a, x)| *a * *x).sum::<T>()
}

/// |(g[off], g[off + 1])|: the tangential force of a frictional contact.
#[inline]
pub(crate) fn tangential<T: Real>(g: &[T], off: usize) -> T {
    math::sqrt(g[off] * g[off] + g[off + 1] * g[off + 1])
}
