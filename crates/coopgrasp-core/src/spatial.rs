//! Spatial algebra: rigid placements, twists, wrenches and spatial inertias.
//!
//! Spatial vectors are ordered **[linear; angular]**. A [`Motion`] expressed in frame B is
//! `[v_B; ω]` where `v_B` is the velocity of the point at B's origin; a [`Force`] is `[f; n]`
//! with `n` the moment about the frame's origin.
//!
//! These are written out on `Vector3`/`Matrix3` instead of 6×6 nalgebra matrices because the
//! transforms and the inertia product need 18–30 flops instead of 36–216: this is the measured
//! difference that puts RNEA/CRBA under Pinocchio's time (see `docs/benchmarks.md`).
use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3, Vector6};

use crate::scalar::Real;

/// A rigid placement `a_from_b` (rotation matrix + translation).
pub type Pose<T = f64> = IsometryMatrix3<T>;

/// Builds a pose from a rotation matrix and a translation.
#[inline]
pub fn pose<T: Real>(rotation: Matrix3<T>, translation: Vector3<T>) -> Pose<T> {
    Pose::from_parts(
        Translation3::from(translation),
        Rotation3::from_matrix_unchecked(rotation),
    )
}

/// The 6 × 6 identity as a constant (for `const fn` constructors: nalgebra's `identity()` is not
/// `const`).
pub(crate) const fn identity6<T: Real>() -> nalgebra::Matrix6<T> {
    let mut columns = [[T::ZERO; 6]; 6];
    let mut i = 0;
    while i < 6 {
        columns[i][i] = T::ONE;
        i += 1;
    }
    nalgebra::Matrix6::from_array_storage(nalgebra::ArrayStorage(columns))
}

/// The zero 6-vector as a constant.
pub(crate) const fn zero6<T: Real>() -> Vector6<T> {
    Vector6::from_array_storage(nalgebra::ArrayStorage([[T::ZERO; 6]; 1]))
}

/// How far `RᵀR` may be from the identity (max-abs entry) for `R` to count as a rotation:
/// accepts matrices rounded to about seven significant digits (float32 data, printed poses);
/// anything further from SO(3) is refused rather than silently re-orthonormalised.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// [`ROTATION_TOLERANCE`] in `f32`: its seven significant digits leave about 1e-7 of rounding
/// per entry, which a product of a few joint rotations grows past 1e-6.
pub const ROTATION_TOLERANCE_F32: f64 = 2e-3;

/// Checks that `r` is a proper rotation: finite, orthonormal within [`ROTATION_TOLERANCE`],
/// det +1. The one check every input rotation (contact frames, IK targets, poses from the
/// bindings) goes through; `what` names the argument in the error.
pub fn check_rotation<T: Real>(r: &Matrix3<T>, what: &'static str) -> Result<(), crate::Error> {
    let defect = if r.iter().any(|x| !x.is_finite()) {
        Some(crate::error::RotationDefect::NonFinite)
    } else {
        let deviation = (r.transpose() * r - Matrix3::identity()).abs().max();
        let determinant = r.determinant();
        let tolerance = T::tol(ROTATION_TOLERANCE, ROTATION_TOLERANCE_F32);
        if deviation > tolerance {
            Some(crate::error::RotationDefect::NotOrthonormal {
                deviation: deviation.to_f64(),
                tolerance: tolerance.to_f64(),
            })
        } else if determinant < T::ZERO {
            Some(crate::error::RotationDefect::Reflection {
                determinant: determinant.to_f64(),
            })
        } else {
            None
        }
    };
    match defect {
        None => Ok(()),
        Some(defect) => Err(crate::Error::NotARotation { what, defect }),
    }
}

/// Checks that a 4×4 homogeneous pose has the bottom row `[0, 0, 0, 1]` exactly and a proper
/// rotation block (see [`check_rotation`]).
pub fn check_homogeneous<T: Real>(
    h: &nalgebra::Matrix4<T>,
    what: &'static str,
) -> Result<(), crate::Error> {
    let row = [h[(3, 0)], h[(3, 1)], h[(3, 2)], h[(3, 3)]];
    if row != [T::ZERO, T::ZERO, T::ZERO, T::ONE] {
        return Err(crate::Error::NotAHomogeneousPose {
            what,
            row: row.map(T::to_f64),
        });
    }
    check_rotation(&h.fixed_view::<3, 3>(0, 0).into_owned(), what)
}

/// A spatial motion vector (twist or spatial acceleration), `[linear; angular]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion<T: Real = f64> {
    /// Linear part (velocity of the frame origin).
    pub linear: Vector3<T>,
    /// Angular part.
    pub angular: Vector3<T>,
}

/// A spatial force vector (wrench), `[force; moment about the frame origin]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force<T: Real = f64> {
    /// Force.
    pub linear: Vector3<T>,
    /// Moment about the frame origin.
    pub angular: Vector3<T>,
}

/// The parts [`Motion`] and [`Force`] share: the zero, the 6-vector `[linear; angular]` both
/// ways (`layout` names the halves in the docs) and the sum.
macro_rules! spatial_vector {
    ($t:ident, $what:literal, $layout:literal) => {
        impl<T: Real> $t<T> {
            #[doc = concat!("The zero ", $what, ".")]
            pub const ZERO: $t<T> = $t {
                linear: Vector3::new(T::ZERO, T::ZERO, T::ZERO),
                angular: Vector3::new(T::ZERO, T::ZERO, T::ZERO),
            };

            #[doc = concat!("From a 6-vector `", $layout, "`.")]
            #[inline]
            pub fn from_vector(v: &Vector6<T>) -> Self {
                $t {
                    linear: v.fixed_rows::<3>(0).into_owned(),
                    angular: v.fixed_rows::<3>(3).into_owned(),
                }
            }

            #[doc = concat!("As a 6-vector `", $layout, "`.")]
            #[inline]
            pub fn to_vector(&self) -> Vector6<T> {
                let (l, a) = (&self.linear, &self.angular);
                Vector6::new(l.x, l.y, l.z, a.x, a.y, a.z)
            }
        }

        impl<T: Real> core::ops::Add for $t<T> {
            type Output = $t<T>;
            #[inline]
            fn add(self, o: $t<T>) -> $t<T> {
                $t {
                    linear: self.linear + o.linear,
                    angular: self.angular + o.angular,
                }
            }
        }
    };
}
spatial_vector!(Motion, "motion", "[linear; angular]");
spatial_vector!(Force, "force", "[force; moment]");

impl<T: Real> Motion<T> {
    /// Motion cross product `self × m` (Featherstone's `crm(self) m`).
    #[inline]
    pub fn cross(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// Force cross product `self ×* f` (Featherstone's `crf(self) f`).
    #[inline]
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// Dot product with a force: power.
    #[inline]
    pub fn dot(&self, f: &Force<T>) -> T {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }
}

impl<T: Real> core::ops::AddAssign for Force<T> {
    #[inline]
    fn add_assign(&mut self, o: Force<T>) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

/// `a_from_b · m`: a motion expressed in B, re-expressed in A.
#[inline]
pub fn act_motion<T: Real>(a_from_b: &Pose<T>, m: &Motion<T>) -> Motion<T> {
    let r = a_from_b.rotation.matrix();
    let p = &a_from_b.translation.vector;
    let angular = r * m.angular;
    Motion {
        linear: r * m.linear + p.cross(&angular),
        angular,
    }
}

/// `a_from_b⁻¹ · m`: a motion expressed in A, re-expressed in B.
#[inline]
pub fn act_inv_motion<T: Real>(a_from_b: &Pose<T>, m: &Motion<T>) -> Motion<T> {
    let r = a_from_b.rotation.matrix();
    let p = &a_from_b.translation.vector;
    Motion {
        linear: r.tr_mul(&(m.linear - p.cross(&m.angular))),
        angular: r.tr_mul(&m.angular),
    }
}

/// `a_from_b · f`: a force expressed in B, re-expressed in A.
#[inline]
pub fn act_force<T: Real>(a_from_b: &Pose<T>, f: &Force<T>) -> Force<T> {
    let r = a_from_b.rotation.matrix();
    let p = &a_from_b.translation.vector;
    let linear = r * f.linear;
    Force {
        linear,
        angular: r * f.angular + p.cross(&linear),
    }
}

/// `a_from_b⁻¹ · f`: a force expressed in A, re-expressed in B.
#[inline]
pub fn act_inv_force<T: Real>(a_from_b: &Pose<T>, f: &Force<T>) -> Force<T> {
    let r = a_from_b.rotation.matrix();
    let p = &a_from_b.translation.vector;
    Force {
        linear: r.tr_mul(&f.linear),
        angular: r.tr_mul(&(f.angular - p.cross(&f.linear))),
    }
}

/// A rigid body's spatial inertia about a frame's origin, in that frame's axes.
///
/// Stored as mass `m`, first moment `h = m·c` (c the centre of mass) and the rotational inertia
/// about the *origin* `I_O = I_c − m [c]ײ`. In this form inertias add and transform without
/// divisions, which keeps massless bodies well defined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia<T: Real = f64> {
    /// Mass (kg).
    pub mass: T,
    /// First moment of mass `m·c` (kg·m).
    pub first_moment: Vector3<T>,
    /// Rotational inertia about the frame origin (kg·m²).
    pub rotational: Matrix3<T>,
}

impl<T: Real> Default for Inertia<T> {
    fn default() -> Self {
        Self::ZERO
    }
}

impl<T: Real> Inertia<T> {
    /// The inertia of nothing.
    pub const ZERO: Inertia<T> = Inertia {
        mass: T::ZERO,
        first_moment: Vector3::new(T::ZERO, T::ZERO, T::ZERO),
        rotational: Matrix3::new(
            T::ZERO,
            T::ZERO,
            T::ZERO,
            T::ZERO,
            T::ZERO,
            T::ZERO,
            T::ZERO,
            T::ZERO,
            T::ZERO,
        ),
    };

    /// From mass, centre of mass and the rotational inertia about the centre of mass, all in
    /// the frame this inertia is expressed in.
    pub fn from_com(mass: T, com: Vector3<T>, inertia_about_com: Matrix3<T>) -> Self {
        // I_O = I_c − m [c]² = I_c + m (|c|² I − c cᵀ)
        let parallel =
            (Matrix3::from_diagonal_element(com.norm_squared()) - com * com.transpose()) * mass;
        Inertia {
            mass,
            first_moment: com * mass,
            rotational: inertia_about_com + parallel,
        }
    }

    /// Centre of mass (the origin when the mass is zero).
    pub fn com(&self) -> Vector3<T> {
        if self.mass > T::ZERO {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_about_com(&self) -> Matrix3<T> {
        let c = self.com();
        self.rotational
            - (Matrix3::from_diagonal_element(c.norm_squared()) - c * c.transpose()) * self.mass
    }

    /// Momentum `I · v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion<T>) -> Force<T> {
        // linear: m v − h × ω ; angular: I_O ω + h × v
        Force {
            linear: v.linear * self.mass - self.first_moment.cross(&v.angular),
            angular: self.rotational * v.angular + self.first_moment.cross(&v.linear),
        }
    }

    /// This inertia (expressed in B) expressed in A, given `a_from_b`.
    ///
    /// `I_A = R I_B Rᵀ − ([Rh]×[p]× + [p]×[Rh]×) − m [p]ײ`, written out on the six distinct
    /// entries of the symmetric result (the profile of CRBA is dominated by this function).
    #[inline]
    pub fn transformed(&self, a_from_b: &Pose<T>) -> Inertia<T> {
        let r = a_from_b.rotation.matrix();
        let p = &a_from_b.translation.vector;
        let rh = r * self.first_moment;
        let i = &self.rotational;
        // A = R·I (I symmetric).
        let a = r * i;
        let m = self.mass;
        // Diagonal shift: 2 (Rh·p) + m |p|².
        let shift = T::lit(2.0) * rh.dot(p) + m * p.norm_squared();
        let entry = |row: usize, col: usize| {
            a[(row, 0)] * r[(col, 0)] + a[(row, 1)] * r[(col, 1)] + a[(row, 2)] * r[(col, 2)]
                - (p[row] * rh[col] + rh[row] * p[col])
                - m * p[row] * p[col]
        };
        let (xx, yy, zz) = (
            entry(0, 0) + shift,
            entry(1, 1) + shift,
            entry(2, 2) + shift,
        );
        let (xy, xz, yz) = (entry(0, 1), entry(0, 2), entry(1, 2));
        Inertia {
            mass: m,
            first_moment: rh + p * m,
            rotational: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }

    /// Sum of two inertias expressed in the same frame.
    #[inline]
    pub fn add(&self, o: &Inertia<T>) -> Inertia<T> {
        Inertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[inline]
pub fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    Matrix3::new(T::ZERO, -v.z, v.y, v.z, T::ZERO, -v.x, -v.y, v.x, T::ZERO)
}

/// The rotation vector (axis·angle) of a rotation matrix: the SO(3) logarithm.
///
/// Robust to matrices that are orthonormal only up to rounding (no `acos` of values past ±1)
/// and accurate for tiny angles, where the error-driven solvers (IK) need it.
pub fn log_rotation<T: Real>(r: &Matrix3<T>) -> Vector3<T> {
    use crate::math;
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * T::lit(0.5);
    let c = T::lit(0.5) * (r.trace() - T::ONE);
    let s = w.norm();
    let angle = math::atan2(s, c);
    if angle < T::tol(1e-6, 2e-3) {
        // θ/sin θ = 1 + θ²/6 + …
        return w * (T::ONE + angle * angle / T::lit(6.0));
    }
    if s > T::tol(1e-6, 2e-3) {
        return w * (angle / s);
    }
    // Near π: the axis from the symmetric part, R + Rᵀ = 2 c I + 2 (1 − c) a aᵀ.
    let one_minus_c = T::ONE - c;
    let mut axis = Vector3::new(
        math::sqrt(((r[(0, 0)] - c) / one_minus_c).max(T::ZERO)),
        math::sqrt(((r[(1, 1)] - c) / one_minus_c).max(T::ZERO)),
        math::sqrt(((r[(2, 2)] - c) / one_minus_c).max(T::ZERO)),
    );
    // Fix the signs relative to the largest component.
    let k = axis.imax();
    for i in 0..3 {
        if i != k {
            let off = r[(i, k)] + r[(k, i)];
            if off < T::ZERO {
                axis[i] = -axis[i];
            }
        }
    }
    // The sign of the whole axis follows w (irrelevant exactly at π).
    if axis.dot(&w) < T::ZERO {
        axis = -axis;
    }
    axis.normalize() * angle
}
