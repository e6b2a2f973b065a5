//! Roll–pitch–yaw angles as the seed paper uses them (eq. 5): `R = Rz(φ)·Ry(θ)·Rx(ψ)`, with
//! `x_r = [φ, θ, ψ]` (yaw about z, pitch about y, roll about x, all about fixed world axes).
//!
//! The paper's Ω_r (eq. 7) is printed with a typo (its last row repeats `Cφ/Cθ`). Derived here:
//! `ω = E·ẋ_r` with `E = [[0, −Sφ, CφCθ], [0, Cφ, SφCθ], [1, 0, −Sθ]]`, hence
//! `Ω_r = E⁻¹ = [[Cφ·tanθ, Sφ·tanθ, 1], [−Sφ, Cφ, 0], [Cφ/Cθ, Sφ/Cθ, 0]]`,
//! singular where cos θ = 0.
use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::Error;
use crate::math;
use crate::scalar::Real;

/// `Rz(φ)·Ry(θ)·Rx(ψ)` for `angles = [φ, θ, ψ]`.
pub fn rotation_from_rpy<T: Real>(angles: Vector3<T>) -> Matrix3<T> {
    let (sf, cf) = math::sin_cos(angles[0]);
    let (st, ct) = math::sin_cos(angles[1]);
    let (sp, cp) = math::sin_cos(angles[2]);
    Matrix3::new(
        cf * ct,
        cf * st * sp - sf * cp,
        cf * st * cp + sf * sp,
        sf * ct,
        sf * st * sp + cf * cp,
        sf * st * cp - cf * sp,
        -st,
        ct * sp,
        ct * cp,
    )
}

/// `[φ, θ, ψ]` with θ ∈ [−π/2, π/2] of a rotation matrix (inverse of [`rotation_from_rpy`]).
pub fn rpy_from_rotation<T: Real>(r: &Matrix3<T>) -> Vector3<T> {
    let rot = Rotation3::from_matrix_unchecked(*r);
    // nalgebra's euler_angles returns (roll about x, pitch about y, yaw about z) for
    // R = Rz(yaw) Ry(pitch) Rx(roll), which is exactly eq. 5.
    let (roll, pitch, yaw) = rot.euler_angles();
    Vector3::new(yaw, pitch, roll)
}

/// `E(φ, θ)`: angular velocity from RPY rates, `ω = E·[φ̇, θ̇, ψ̇]`. Never singular to evaluate.
pub fn angular_velocity_from_rpy_rates<T: Real>(angles: Vector3<T>) -> Matrix3<T> {
    let (sf, cf) = math::sin_cos(angles[0]);
    let (st, ct) = math::sin_cos(angles[1]);
    Matrix3::new(
        T::ZERO,
        -sf,
        cf * ct,
        T::ZERO,
        cf,
        sf * ct,
        T::ONE,
        T::ZERO,
        -st,
    )
}

/// `Ω_r(φ, θ) = E⁻¹`: RPY rates from angular velocity. Errors within `tolerance` of
/// cos θ = 0 rather than returning huge numbers.
pub fn rpy_rates_from_angular_velocity<T: Real>(
    angles: Vector3<T>,
    tolerance: T,
) -> Result<Matrix3<T>, Error> {
    let (sf, cf) = math::sin_cos(angles[0]);
    let (st, ct) = math::sin_cos(angles[1]);
    if math::abs(ct) < tolerance || !ct.is_finite() {
        return Err(Error::RpySingularity {
            pitch: angles[1].to_f64(),
            tolerance: tolerance.to_f64(),
        });
    }
    let t = st / ct;
    Ok(Matrix3::new(
        cf * t,
        sf * t,
        T::ONE,
        -sf,
        cf,
        T::ZERO,
        cf / ct,
        sf / ct,
        T::ZERO,
    ))
}
