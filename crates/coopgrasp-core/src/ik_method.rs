//! Which inverse-kinematics solver a model gets: [`IkMethod`] names the solvers the core has
//! (the general damped least squares, the paper arm's closed form) and [`ik`] uses the one
//! [`IkMethod::for_model`] picks. Callers that know their robot construct the solver directly.
use crate::ik::{DampedLeastSquares, IkError, IkSettings, IkSolution, InverseKinematics};
use crate::model::{Data, Model};
use crate::paper_arm::PaperArmIk;
use crate::spatial::Pose;

/// An inverse-kinematics solver chosen for a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkMethod {
    /// [`DampedLeastSquares`]: any model, locally from the seed.
    DampedLeastSquares,
    /// The paper arm's closed form (every branch, the one nearest to the seed), polished.
    PaperArm(PaperArmIk),
}

impl IkMethod {
    /// The closed form when the model has the paper arm's kinematics
    /// ([`PaperArmIk::for_model`]), damped least squares otherwise.
    pub fn for_model(model: &Model) -> Self {
        match PaperArmIk::for_model(model) {
            Some(closed_form) => IkMethod::PaperArm(closed_form),
            None => IkMethod::DampedLeastSquares,
        }
    }

    /// The solver.
    pub fn solver(&self) -> &dyn InverseKinematics {
        match self {
            IkMethod::DampedLeastSquares => &DampedLeastSquares,
            IkMethod::PaperArm(closed_form) => closed_form,
        }
    }

    /// Whether this is a closed form (which reports 0 iterations).
    pub fn is_closed_form(&self) -> bool {
        matches!(self, IkMethod::PaperArm(_))
    }
}

/// Inverse kinematics of the tool frame with the solver [`IkMethod::for_model`] picks: the
/// paper arm's closed form for a model with its kinematics (then polished by the numerical
/// solver), otherwise [`crate::ik_dls`] from `seed`.
pub fn ik(
    model: &Model,
    data: &mut Data,
    target: &Pose,
    seed: &[f64],
    settings: &IkSettings,
) -> Result<IkSolution, IkError> {
    IkMethod::for_model(model).solver().solve(
        model,
        data,
        crate::ik::IkRequest {
            target,
            seed,
            settings,
        },
    )
}
