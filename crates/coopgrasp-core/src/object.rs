//! Rigid-object dynamics (seed eq. 31): the wrench the contacts must apply to an object to give
//! it a prescribed motion.
use crate::scalar::Real;
use nalgebra::{Matrix3, Vector3, Vector6};

/// A rigid object: mass and the inertia tensor about its centre of mass, in object axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidObject<T: Real = f64> {
    /// Mass (kg).
    pub mass: T,
    /// Inertia about the centre of mass, object axes (kg·m²).
    pub inertia: Matrix3<T>,
}

/// `[F; M]`, world axes, moment about the centre of mass, that the contacts must apply so that
/// the object (orientation `world_from_object`) has linear acceleration `acc` of its centre of
/// mass, angular velocity `omega` and angular acceleration `omega_dot` (world axes):
/// `F = m (a − g)`, `M = I ω̇ + ω × I ω` with `I = R I_body Rᵀ`.
pub fn object_wrench<T: Real>(
    object: &RigidObject<T>,
    world_from_object: &Matrix3<T>,
    acc: &Vector3<T>,
    omega: &Vector3<T>,
    omega_dot: &Vector3<T>,
    gravity: &Vector3<T>,
) -> Vector6<T> {
    let inertia = world_from_object * object.inertia * world_from_object.transpose();
    let f = (acc - gravity) * object.mass;
    let m = inertia * omega_dot + omega.cross(&(inertia * omega));
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}
