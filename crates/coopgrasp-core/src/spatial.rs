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

/// A rigid placement `a_from_b` (rotation matrix + translation).
pub type Pose = IsometryMatrix3<f64>;

/// Builds a pose from a rotation matrix and a translation.
#[inline]
pub fn pose(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Pose {
    Pose::from_parts(
        Translation3::from(translation),
        Rotation3::from_matrix_unchecked(rotation),
    )
}

/// The 6 × 6 identity as a constant (for `const fn` constructors: nalgebra's `identity()` is not
/// `const`).
pub(crate) const IDENTITY6: nalgebra::Matrix6<f64> = {
    let mut columns = [[0.0; 6]; 6];
    let mut i = 0;
    while i < 6 {
        columns[i][i] = 1.0;
        i += 1;
    }
    nalgebra::Matrix6::from_array_storage(nalgebra::ArrayStorage(columns))
};

/// The zero 6-vector as a constant.
pub(crate) const ZERO6: Vector6<f64> =
    Vector6::from_array_storage(nalgebra::ArrayStorage([[0.0; 6]; 1]));

/// How far `RᵀR` may be from the identity (max-abs entry) for `R` to count as a rotation:
/// accepts matrices rounded to about seven significant digits (float32 data, printed poses);
/// anything further from SO(3) is refused rather than silently re-orthonormalised.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// Checks that `r` is a proper rotation: finite, orthonormal within [`ROTATION_TOLERANCE`],
/// det +1. The one check every input rotation (contact frames, IK targets, poses from the
/// bindings) goes through; `what` names the argument in the error.
pub fn check_rotation(r: &Matrix3<f64>, what: &'static str) -> Result<(), crate::Error> {
    let defect = if r.iter().any(|x| !x.is_finite()) {
        Some(crate::error::RotationDefect::NonFinite)
    } else {
        let deviation = (r.transpose() * r - Matrix3::identity()).abs().max();
        let determinant = r.determinant();
        if deviation > ROTATION_TOLERANCE {
            Some(crate::error::RotationDefect::NotOrthonormal {
                deviation,
                tolerance: ROTATION_TOLERANCE,
            })
        } else if determinant < 0.0 {
            Some(crate::error::RotationDefect::Reflection { determinant })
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
pub fn check_homogeneous(
    h: &nalgebra::Matrix4<f64>,
    what: &'static str,
) -> Result<(), crate::Error> {
    let row = [h[(3, 0)], h[(3, 1)], h[(3, 2)], h[(3, 3)]];
    if row != [0.0, 0.0, 0.0, 1.0] {
        return Err(crate::Error::NotAHomogeneousPose { what, row });
    }
    check_rotation(&h.fixed_view::<3, 3>(0, 0).into_owned(), what)
}

/// A spatial motion vector (twist or spatial acceleration), `[linear; angular]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Linear part (velocity of the frame origin).
    pub linear: Vector3<f64>,
    /// Angular part.
    pub angular: Vector3<f64>,
}

/// A spatial force vector (wrench), `[force; moment about the frame origin]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Force.
    pub linear: Vector3<f64>,
    /// Moment about the frame origin.
    pub angular: Vector3<f64>,
}

/// The parts [`Motion`] and [`Force`] share: the zero, the 6-vector `[linear; angular]` both
/// ways (`layout` names the halves in the docs) and the sum.
macro_rules! spatial_vector {
    ($t:ident, $what:literal, $layout:literal) => {
        impl $t {
            #[doc = concat!("The zero ", $what, ".")]
            pub const ZERO: $t = $t {
                linear: Vector3::new(0.0, 0.0, 0.0),
                angular: Vector3::new(0.0, 0.0, 0.0),
            };

            #[doc = concat!("From a 6-vector `", $layout, "`.")]
            #[inline]
            pub fn from_vector(v: &Vector6<f64>) -> Self {
                $t {
                    linear: v.fixed_rows::<3>(0).into_owned(),
                    angular: v.fixed_rows::<3>(3).into_owned(),
                }
            }

            #[doc = concat!("As a 6-vector `", $layout, "`.")]
            #[inline]
            pub fn to_vector(&self) -> Vector6<f64> {
                let (l, a) = (&self.linear, &self.angular);
                Vector6::new(l.x, l.y, l.z, a.x, a.y, a.z)
            }
        }

        impl core::ops::Add for $t {
            type Output = $t;
            #[inline]
            fn add(self, o: $t) -> $t {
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

impl Motion {
    /// Motion cross product `self × m` (Featherstone's `crm(self) m`).
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// Force cross product `self ×* f` (Featherstone's `crf(self) f`).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// Dot product with a force: power.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }
}

impl core::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

/// `a_from_b · m`: a motion expressed in B, re-expressed in A.
#[inline]
pub fn act_motion(a_from_b: &Pose, m: &Motion) -> Motion {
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
pub fn act_inv_motion(a_from_b: &Pose, m: &Motion) -> Motion {
    let r = a_from_b.rotation.matrix();
    let p = &a_from_b.translation.vector;
    Motion {
        linear: r.tr_mul(&(m.linear - p.cross(&m.angular))),
        angular: r.tr_mul(&m.angular),
    }
}

/// `a_from_b · f`: a force expressed in B, re-expressed in A.
#[inline]
pub fn act_force(a_from_b: &Pose, f: &Force) -> Force {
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
pub fn act_inv_force(a_from_b: &Pose, f: &Force) -> Force {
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
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// First moment of mass `m·c` (kg·m).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame origin (kg·m²).
    pub rotational: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Inertia {
    /// The inertia of nothing.
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, centre of mass and the rotational inertia about the centre of mass, all in
    /// the frame this inertia is expressed in.
    pub fn from_com(mass: f64, com: Vector3<f64>, inertia_about_com: Matrix3<f64>) -> Self {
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
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_about_com(&self) -> Matrix3<f64> {
        let c = self.com();
        self.rotational
            - (Matrix3::from_diagonal_element(c.norm_squared()) - c * c.transpose()) * self.mass
    }

    /// Momentum `I · v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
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
    pub fn transformed(&self, a_from_b: &Pose) -> Inertia {
        let r = a_from_b.rotation.matrix();
        let p = &a_from_b.translation.vector;
        let rh = r * self.first_moment;
        let i = &self.rotational;
        // A = R·I (I symmetric).
        let a = r * i;
        let m = self.mass;
        // Diagonal shift: 2 (Rh·p) + m |p|².
        let shift = 2.0 * rh.dot(p) + m * p.norm_squared();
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
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The rotation vector (axis·angle) of a rotation matrix: the SO(3) logarithm.
///
/// Robust to matrices that are orthonormal only up to rounding (no `acos` of values past ±1)
/// and accurate for tiny angles, where the error-driven solvers (IK) need it.
pub fn log_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    use crate::math;
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let c = 0.5 * (r.trace() - 1.0);
    let s = w.norm();
    let angle = math::atan2(s, c);
    if angle < 1e-6 {
        // θ/sin θ = 1 + θ²/6 + …
        return w * (1.0 + angle * angle / 6.0);
    }
    if s > 1e-6 {
        return w * (angle / s);
    }
    // Near π: the axis from the symmetric part, R + Rᵀ = 2 c I + 2 (1 − c) a aᵀ.
    let one_minus_c = 1.0 - c;
    let mut axis = Vector3::new(
        math::sqrt(((r[(0, 0)] - c) / one_minus_c).max(0.0)),
        math::sqrt(((r[(1, 1)] - c) / one_minus_c).max(0.0)),
        math::sqrt(((r[(2, 2)] - c) / one_minus_c).max(0.0)),
    );
    // Fix the signs relative to the largest component.
    let k = axis.imax();
    for i in 0..3 {
        if i != k {
            let off = r[(i, k)] + r[(k, i)];
            if off < 0.0 {
                axis[i] = -axis[i];
            }
        }
    }
    // The sign of the whole axis follows w (irrelevant exactly at π).
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis.normalize() * angle
}
