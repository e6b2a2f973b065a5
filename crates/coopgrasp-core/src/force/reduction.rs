//! The shared null-space reduction of the equilibrium `A·G = W`: a column-pivoted QR of Aᵀ
//! ([`crate::linalg::null_space_qr`]) gives the orthonormal null-space basis Z (m × nz), the
//! minimum-norm particular solution G₀ and the pseudo-inverse A⁺, so that G = G₀ + Z x. Z and
//! A⁺ are cached for the contact geometry: along a trajectory in the object frame only
//! G₀ = A⁺W is new.
use arrayvec::ArrayVec;
use nalgebra::Vector6;

use crate::grasp::{Contact, GraspOf};
use crate::linalg::{self, NotPositiveDefinite};
use crate::scalar::Real;

/// Why the equilibrium cannot be reduced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ReductionError<T: Real> {
    /// A·G = W is inconsistent: this part of W is outside the range of A.
    Unproducible(Vector6<T>),
    /// The normal equations broke down (cannot happen for a rank decided by the QR).
    Factorisation(NotPositiveDefinite),
}

/// The reduction workspace; see the module documentation.
#[derive(Clone)]
pub(crate) struct Reduction<const C: usize, const U: usize, T: Real> {
    /// Null-space basis, `z[row][col]`, m × nz.
    pub(crate) z: [[T; U]; U],
    /// Dimension of the null space of the last reduced grasp.
    pub(crate) nz: usize,
    /// The particular solution G₀ = A⁺W.
    pub(crate) g0: [T; U],
    /// Pseudo-inverse A⁺ (m × 6) of the cached contact geometry.
    pinv: [[T; 6]; U],
    /// The contacts Z and A⁺ were computed for.
    cached_geometry: ArrayVec<Contact<T>, C>,
    cached_nz: usize,
}

impl<const C: usize, const U: usize, T: Real> Reduction<C, U, T> {
    pub(crate) const fn new() -> Self {
        Reduction {
            z: [[T::ZERO; U]; U],
            nz: 0,
            g0: [T::ZERO; U],
            pinv: [[T::ZERO; 6]; U],
            cached_geometry: ArrayVec::new_const(),
            cached_nz: 0,
        }
    }

    /// Reduces `A·G = wrench` for `grasp` (reusing Z and A⁺ when the contacts are unchanged);
    /// inconsistent beyond `tolerance · scale` is [`ReductionError::Unproducible`].
    pub(crate) fn reduce<const D: usize>(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        wrench: &Vector6<T>,
        tolerance: T,
        scale: T,
    ) -> Result<(), ReductionError<T>> {
        let m = grasp.unknowns();
        let mut rhs = [T::ZERO; 6];
        rhs.copy_from_slice(wrench.as_slice());
        if self.cached_geometry.as_slice() == grasp.contacts.as_slice() {
            self.nz = self.cached_nz;
            for i in 0..m {
                self.g0[i] = (0..6).map(|c| self.pinv[i][c] * rhs[c]).sum::<T>();
            }
        } else {
            // Aᵀ (m × 6), row-major.
            let mut at = [[T::ZERO; 6]; U];
            for j in 0..grasp.contacts.len() {
                let a = grasp.grasp_block(j);
                let off = grasp.offset(j);
                for k in 0..grasp.contacts[j].model.dim() {
                    for r in 0..6 {
                        at[off + k][r] = a[(r, k)];
                    }
                }
            }
            // Forget the cache first: a failed factorisation leaves Z and A⁺ unusable.
            self.cached_geometry.clear();
            let e = linalg::null_space_qr(
                &mut at,
                m,
                6,
                &rhs,
                &mut self.z,
                &mut self.g0,
                Some(&mut self.pinv),
            )
            .map_err(ReductionError::Factorisation)?;
            self.nz = e.nullity;
            self.cached_nz = self.nz;
            self.cached_geometry = grasp.contacts.clone();
        }
        let produced = grasp.wrench_of(&self.g0[..m]);
        let missing = wrench - produced;
        if missing.norm() > tolerance * scale {
            return Err(ReductionError::Unproducible(missing));
        }
        Ok(())
    }

    /// The least-squares projection A·A⁺·`wrench` of `wrench` onto what `grasp` can produce
    /// (reusing the cached A⁺); `None` only if the reduction's factorisation failed.
    pub(crate) fn producible<const D: usize>(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        wrench: &Vector6<T>,
    ) -> Option<Vector6<T>> {
        self.reduce(grasp, wrench, T::INFINITY, T::ONE).ok()?;
        Some(grasp.wrench_of(&self.g0[..grasp.unknowns()]))
    }

    /// |Zᵀ g| (= |Z Zᵀ g|, Z orthonormal): the internal, wrench-free part of `g`.
    pub(crate) fn internal_force(&self, g: &[T]) -> T {
        let mut internal = T::ZERO;
        for col in 0..self.nz {
            let s: T = (0..g.len()).map(|i| self.z[i][col] * g[i]).sum::<T>();
            internal += s * s;
        }
        crate::math::sqrt(internal)
    }
}
