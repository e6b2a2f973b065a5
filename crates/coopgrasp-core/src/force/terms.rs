//! The terms of the robots' state that every method, the result and the verification need:
//! each contact's torque map `J_jᵀ B_j` and objective block `(Q_j, p_j)`. They change only with
//! the Jacobians and τ̂, so they are computed once per robot state ([`ContactTerms::compute`])
//! instead of once per use (a torque map was computed up to four times per solve).
use nalgebra::{Matrix6, SMatrix, Vector6};

use crate::grasp::{Grasp, MAX_CONTACTS};
use crate::MAX_DOF;

/// Torque maps and objective blocks of one grasp's robot state; see the module documentation.
#[derive(Clone)]
pub(crate) struct ContactTerms {
    /// `J_jᵀ B_j` (rows `0..nq`), where `has_map[j]`.
    pub(crate) maps: [SMatrix<f64, MAX_DOF, 6>; MAX_CONTACTS],
    /// Whether contact `j` has robot terms (and so a torque map).
    pub(crate) has_map: [bool; MAX_CONTACTS],
    /// [`Grasp::objective_block`] of each contact.
    pub(crate) blocks: [(Matrix6<f64>, Vector6<f64>); MAX_CONTACTS],
}

impl ContactTerms {
    pub(crate) fn new() -> Self {
        ContactTerms {
            maps: [SMatrix::zeros(); MAX_CONTACTS],
            has_map: [false; MAX_CONTACTS],
            blocks: [(Matrix6::identity(), Vector6::zeros()); MAX_CONTACTS],
        }
    }

    /// Computes the terms of `grasp` (bit-identical to [`Grasp::torque_map_into`] and
    /// [`Grasp::objective_block`]).
    pub(crate) fn compute(&mut self, grasp: &Grasp) {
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
    pub(crate) fn map(&self, j: usize) -> Option<&SMatrix<f64, MAX_DOF, 6>> {
        self.has_map[j].then_some(&self.maps[j])
    }
}
