//! Float functions that work with and without `std`.
//!
//! In `no_std` builds `f64::sin` and friends do not exist; nalgebra's `ComplexField`/`RealField`
//! implementations route them to `std` or `libm`, whichever is enabled.
use nalgebra::{ComplexField, RealField};

use crate::scalar::Real;

/// sin(x)
#[inline(always)]
pub fn sin<T: Real>(x: T) -> T {
    ComplexField::sin(x)
}
/// cos(x)
#[inline(always)]
pub fn cos<T: Real>(x: T) -> T {
    ComplexField::cos(x)
}
/// (sin x, cos x), with one shared argument reduction (`libm::sincos`/`sincosf`, musl's algorithm):
/// measured faster than separate `sin` and `cos` calls, which is what `T::sin_cos` does.
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    x.sin_and_cos()
}
/// √x
#[inline(always)]
pub fn sqrt<T: Real>(x: T) -> T {
    ComplexField::sqrt(x)
}
/// atan2(y, x)
#[inline(always)]
pub fn atan2<T: Real>(y: T, x: T) -> T {
    RealField::atan2(y, x)
}
/// asin(x)
#[inline(always)]
pub fn asin<T: Real>(x: T) -> T {
    ComplexField::asin(x)
}
/// acos(x)
#[inline(always)]
pub fn acos<T: Real>(x: T) -> T {
    ComplexField::acos(x)
}
/// |x|
#[inline(always)]
pub fn abs<T: Real>(x: T) -> T {
    if x < T::ZERO {
        -x
    } else {
        x
    }
}
/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle<T: Real>(x: T) -> T {
    atan2(sin(x), cos(x))
}
/// ⌊x⌋
#[inline(always)]
pub fn floor<T: Real>(x: T) -> T {
    ComplexField::floor(x)
}
