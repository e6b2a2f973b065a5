//! The only place where Rapier's glam types meet nalgebra: every pose, vector and rotation
//! that crosses between the core (nalgebra) and the physics engine goes through these
//! functions. Rapier is used in double precision (`rapier3d-f64`), so no rounding happens here.
use coopgrasp_core::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Mat3, Pose3, Rot3, Vec3};

/// nalgebra vector → glam.
pub fn vec_to_glam(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// glam vector → nalgebra.
pub fn vec_from_glam(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra rotation matrix → glam quaternion.
pub fn rotation_to_glam(r: &Matrix3<f64>) -> Rot3 {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Rot3::from_xyzw(q.i, q.j, q.k, q.w).normalize()
}

/// glam quaternion → nalgebra rotation matrix.
pub fn rotation_from_glam(q: Rot3) -> Matrix3<f64> {
    let m = Mat3::from_quat(q);
    // glam is column-major: `col(j)` is column j.
    Matrix3::from_columns(&[
        vec_from_glam(m.col(0)),
        vec_from_glam(m.col(1)),
        vec_from_glam(m.col(2)),
    ])
}

/// nalgebra 3×3 matrix → glam (for inertia tensors).
pub fn matrix_to_glam(m: &Matrix3<f64>) -> Mat3 {
    Mat3::from_cols(
        vec_to_glam(&m.column(0).into_owned()),
        vec_to_glam(&m.column(1).into_owned()),
        vec_to_glam(&m.column(2).into_owned()),
    )
}

/// Core pose → Rapier pose.
pub fn pose_to_glam(p: &Pose) -> Pose3 {
    Pose3::from_parts(
        vec_to_glam(&p.translation.vector),
        rotation_to_glam(p.rotation.matrix()),
    )
}

/// Rapier pose → core pose.
pub fn pose_from_glam(p: &Pose3) -> Pose {
    Pose::from_parts(
        Translation3::from(vec_from_glam(p.translation)),
        Rotation3::from_matrix_unchecked(rotation_from_glam(p.rotation)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let r = *Rotation3::from_euler_angles(0.3, -1.1, 2.0).matrix();
        let back = rotation_from_glam(rotation_to_glam(&r));
        assert!((back - r).norm() < 1e-14);
        // The glam quaternion rotates vectors like the matrix does.
        let v = Vector3::new(0.2, -0.7, 1.3);
        let rv = vec_from_glam(rotation_to_glam(&r) * vec_to_glam(&v));
        assert!((rv - r * v).norm() < 1e-14);
        let p = Pose::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            Rotation3::from_matrix_unchecked(r),
        );
        let q = pose_from_glam(&pose_to_glam(&p));
        assert!((q.to_homogeneous() - p.to_homogeneous()).norm() < 1e-14);
        let m = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0);
        let g = matrix_to_glam(&m);
        assert_eq!(g.col(0).y, m[(1, 0)]);
    }
}
