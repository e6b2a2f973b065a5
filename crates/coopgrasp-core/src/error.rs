//! Errors for bad input to the core algorithms and builders.
//!
//! A wrong dimension or a non-finite number is an [`Error`]; a physically impossible request
//! (an unreachable pose) is reported by the algorithm's own outcome type, see [`crate::ik`].
use thiserror::Error;

/// Bad input: wrong dimensions, non-finite numbers, an ill-formed model description.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// An input slice or array has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// The model's dimension.
        expected: usize,
        /// What was passed.
        got: usize,
    },
    /// An input contains NaN or an infinity.
    #[error("{what}[{index}] is not finite ({value})")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// The index of the first offending entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// More joints than [`crate::MAX_DOF`].
    #[error("the chain has more than {max} movable joints")]
    TooManyJoints {
        /// The capacity.
        max: usize,
    },
    /// A model parameter is invalid (negative mass, non-symmetric inertia, lower > upper, ...).
    #[error("joint {joint} ({name}): {message}")]
    InvalidParameter {
        /// Index of the joint in the description.
        joint: usize,
        /// The joint's name.
        name: arrayvec::ArrayString<64>,
        /// What is wrong.
        message: &'static str,
    },
    /// The roll–pitch–yaw analytic Jacobian is singular (pitch θ = ±π/2).
    #[error(
        "roll-pitch-yaw representation singular: pitch {pitch} rad is within {tolerance} of ±π/2"
    )]
    RpySingularity {
        /// The pitch angle.
        pitch: f64,
        /// The distance to ±π/2 below which the representation is refused.
        tolerance: f64,
    },
}

/// Checks that `x` has length `expected` and only finite entries.
#[inline]
pub fn check_vector(what: &'static str, x: &[f64], expected: usize) -> Result<(), Error> {
    if x.len() != expected {
        return Err(Error::Dimension {
            what,
            expected,
            got: x.len(),
        });
    }
    check_finite(what, x)
}

/// Checks that every entry of `x` is finite.
#[inline]
pub fn check_finite(what: &'static str, x: &[f64]) -> Result<(), Error> {
    for (index, &value) in x.iter().enumerate() {
        if !value.is_finite() {
            return Err(Error::NonFinite { what, index, value });
        }
    }
    Ok(())
}
