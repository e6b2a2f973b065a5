//! The terms of the robots' state that every method, the result and the verification need:
//! each contact's torque map `J_jᵀ B_j` and objective block `(Q_j, p_j)`. They change only with
//! the Jacobians and τ̂, so they are computed once per robot state ([`ContactTerms::compute`])
//! instead of once per use (a torque map was computed up to four times per solve).
use nalgebra::{ArrayStorage, Matrix6, SMatrix, Vector6};

use crate::spatial::{identity6, zero6};

use crate::grasp::GraspOf;
use crate::scalar::Real;

/// Torque maps and objective blocks of one grasp's robot state; see the module documentation.
#[derive(Clone)]
pub(crate) struct ContactTerms<const C: usize, const D: usize, T: Real> {
    /// `J_jᵀ B_j` (rows `0..nq`), where `has_map[j]`.
    pub(crate) maps: [SMatrix<T, D, 6>; C],
    /// Whether contact `j` has robot terms (and so a torque map).
    pub(crate) has_map: [bool; C],
    /// [`Grasp::objective_block`] of each contact.
    pub(crate) blocks: [(Matrix6<T>, Vector6<T>); C],
}

impl<const C: usize, const D: usize, T: Real> ContactTerms<C, D, T> {
    pub(crate) const fn new() -> Self {
        ContactTerms {
            maps: [SMatrix::from_array_storage(ArrayStorage([[T::ZERO; D]; 6])); C],
            has_map: [false; C],
            blocks: [(identity6(), zero6()); C],
        }
    }

    /// Computes the terms of `grasp` (bit-identical to [`Grasp::torque_map_into`] and
    /// [`Grasp::objective_block`]).
    pub(crate) fn compute(&mut self, grasp: &GraspOf<C, D, T>) {
        for j in 0..grasp.contacts.len() {
            self.has_map[j] = grasp.torque_map_into(j, &mut self.maps[j]);
            self.blocks[j] = if self.has_map[j] {
                grasp.objective_block_of_map(j, &self.maps[j])
            } else {
                grasp.objective_block(j)
            };
        }
    }

    /// Contact `j`'s torque map, if it has robot terms.
    #[inline]
    pub(crate) fn map(&self, j: usize) -> Option<&SMatrix<T, D, 6>> {
        self.has_map[j].then_some(&self.maps[j])
    }
}
