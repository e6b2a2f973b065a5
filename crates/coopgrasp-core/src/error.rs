//! Errors for bad input to the core algorithms and builders.
//!
//! A wrong dimension or a non-finite number is an [`enum@Error`]; a physically impossible request
//! (an unreachable pose) is reported by the algorithm's own outcome type, see [`mod@crate::ik`].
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
    /// A fixed-capacity buffer is too small for the problem (more constraints than the QP holds,
    /// ...).
    #[error("{what}: more than the capacity of {limit}")]
    CapacityExceeded {
        /// What overflowed.
        what: &'static str,
        /// The capacity.
        limit: usize,
    },
    /// A matrix that must be a rotation is not one (see [`crate::spatial::check_rotation`]).
    #[error("{what} is not a rotation matrix (a proper rotation: finite, orthonormal, det +1): {defect}")]
    NotARotation {
        /// Which argument.
        what: &'static str,
        /// How it fails.
        defect: RotationDefect,
    },
    /// A 4×4 homogeneous pose whose bottom row is not `[0 0 0 1]`.
    #[error("{what}: bottom row of the homogeneous pose must be [0, 0, 0, 1], got {row:?}")]
    NotAHomogeneousPose {
        /// Which argument.
        what: &'static str,
        /// The bottom row as given.
        row: [f64; 4],
    },
    /// A symmetric matrix that must be positive definite is not (Cholesky pivot ≤ threshold).
    #[error("{what} is not positive definite: Cholesky pivot {index} is {pivot:e}")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// The row/column where the factorisation broke down.
        index: usize,
        /// The pivot found there (before the square root).
        pivot: f64,
    },
    /// A contact of a grasp is invalid (bad rotation, μ ≤ 0, negative torsion, ...).
    #[error("contact {contact}: {message}")]
    InvalidContact {
        /// Index of the contact in the grasp.
        contact: usize,
        /// What is wrong.
        message: &'static str,
    },
    /// A grasp-wide parameter is invalid (f_min, the number of pyramid facets).
    #[error("grasp: {message}")]
    InvalidGrasp {
        /// What is wrong.
        message: &'static str,
    },
    /// A solver setting is invalid (non-finite, negative, ...).
    #[error("setting {field} = {value}: {message}")]
    InvalidSetting {
        /// The field of the settings.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What is wrong.
        message: &'static str,
    },
    /// The request needs a cargo feature this build does not have.
    #[error("{what} needs the `{feature}` feature of coopgrasp-core")]
    FeatureDisabled {
        /// What was asked for.
        what: &'static str,
        /// The feature.
        feature: &'static str,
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
    /// A finite number that the scalar converted to cannot hold (e.g. 1e39 in `f32`).
    #[error("{what}: {value:e} does not fit in {scalar} (it would become infinite)")]
    OutOfRange {
        /// Which value.
        what: &'static str,
        /// The value as given.
        value: f64,
        /// The scalar it was converted to.
        scalar: &'static str,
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

/// Why a matrix is not a rotation (see [`crate::spatial::check_rotation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RotationDefect {
    /// An entry is NaN or infinite.
    NonFinite,
    /// `max |RᵀR − I|` exceeds [`crate::spatial::ROTATION_TOLERANCE`].
    NotOrthonormal {
        /// `max |RᵀR − I|`.
        deviation: f64,
        /// The tolerance it exceeds.
        tolerance: f64,
    },
    /// Orthonormal but `det R < 0`: a reflection.
    Reflection {
        /// The determinant.
        determinant: f64,
    },
}

impl core::fmt::Display for RotationDefect {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            RotationDefect::NonFinite => write!(f, "an entry is not finite"),
            RotationDefect::NotOrthonormal {
                deviation,
                tolerance,
            } => write!(f, "max |R^T R - I| = {deviation:.3e} exceeds {tolerance:e}"),
            RotationDefect::Reflection { determinant } => {
                write!(f, "det = {determinant:.6} (a reflection)")
            }
        }
    }
}

/// Checks that `x` has length `expected` and only finite entries.
#[inline]
pub fn check_vector<T: crate::scalar::Real>(
    what: &'static str,
    x: &[T],
    expected: usize,
) -> Result<(), Error> {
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
pub fn check_finite<T: crate::scalar::Real>(what: &'static str, x: &[T]) -> Result<(), Error> {
    for (index, &value) in x.iter().enumerate() {
        if !value.is_finite() {
            return Err(Error::NonFinite {
                what,
                index,
                value: value.to_f64(),
            });
        }
    }
    Ok(())
}

/// Whether every entry of `x` is finite (no early exit: branch-free, vectorisable; for a
/// block checked every tick where only the yes/no is reported).
#[inline]
pub fn all_finite<T: crate::scalar::Real>(x: &[T]) -> bool {
    x.iter().fold(true, |all, v| all & v.is_finite())
}

/// `x` converted to the scalar `U`, or [`Error::OutOfRange`] naming `what` when a finite `x`
/// would become infinite (±∞ and NaN convert as they are).
pub fn convert<T: crate::scalar::Real, U: crate::scalar::Real>(
    what: &'static str,
    x: T,
) -> Result<U, Error> {
    let value = x.to_f64();
    let converted = U::lit(value);
    if value.is_finite() && !converted.is_finite() {
        return Err(Error::OutOfRange {
            what,
            value,
            scalar: U::NAME,
        });
    }
    Ok(converted)
}
