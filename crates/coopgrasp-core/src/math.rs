//! Float functions that work with and without `std`.
//!
//! In `no_std` builds `f64::sin` and friends do not exist; nalgebra's `ComplexField`/`RealField`
//! implementations route them to `std` or `libm`, whichever is enabled.
use nalgebra::{ComplexField, RealField};

/// sin(x)
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    ComplexField::sin(x)
}
/// cos(x)
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    ComplexField::cos(x)
}
/// (sin x, cos x), with one shared argument reduction (`libm::sincos`, musl's algorithm):
/// measured faster than separate `sin` and `cos` calls, which is what `f64::sin_cos` does.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}
/// √x
#[inline(always)]
pub fn sqrt(x: f64) -> f64 {
    ComplexField::sqrt(x)
}
/// atan2(y, x)
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    RealField::atan2(y, x)
}
/// asin(x)
#[inline(always)]
pub fn asin(x: f64) -> f64 {
    ComplexField::asin(x)
}
/// acos(x)
#[inline(always)]
pub fn acos(x: f64) -> f64 {
    ComplexField::acos(x)
}
/// |x|
#[inline(always)]
pub fn abs(x: f64) -> f64 {
    if x < 0.0 {
        -x
    } else {
        x
    }
}
/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle(x: f64) -> f64 {
    atan2(sin(x), cos(x))
}
/// ⌊x⌋
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    ComplexField::floor(x)
}
