//! The desired object trajectory: pose, twist and acceleration from the scenario's per-coordinate
//! form, with analytic derivatives; orientation as the paper's roll–pitch–yaw (eq. 5).
use coopgrasp_core::rpy;
use nalgebra::{Matrix3, Vector3};

use crate::scenario::{Coordinate, Trajectory};

/// The object's desired motion at one instant (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectMotion {
    /// Centre-of-mass position (m).
    pub position: Vector3<f64>,
    /// `world_from_object` rotation.
    pub rotation: Matrix3<f64>,
    /// [yaw, pitch, roll] (rad).
    pub rpy: Vector3<f64>,
    /// Linear velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Angular velocity (rad/s, world axes).
    pub omega: Vector3<f64>,
    /// Linear acceleration (m/s²).
    pub acceleration: Vector3<f64>,
    /// Angular acceleration (rad/s², world axes).
    pub omega_dot: Vector3<f64>,
}

fn eval(c: &Option<Coordinate>, t: f64) -> [f64; 3] {
    c.as_ref().map_or([0.0; 3], |c| c.eval(t))
}

impl Trajectory {
    /// The motion at time `t`.
    pub fn at(&self, t: f64) -> ObjectMotion {
        let (x, y, z) = (self.x.eval(t), self.y.eval(t), self.z.eval(t));
        let (f, th, p) = (
            eval(&self.yaw, t),
            eval(&self.pitch, t),
            eval(&self.roll, t),
        );
        let angles = Vector3::new(f[0], th[0], p[0]);
        let rates = Vector3::new(f[1], th[1], p[1]);
        let accs = Vector3::new(f[2], th[2], p[2]);
        let e = rpy::angular_velocity_from_rpy_rates(angles);
        // Ė from differentiating E(φ, θ) entry by entry.
        let (sf, cf) = angles[0].sin_cos();
        let (st, ct) = angles[1].sin_cos();
        let (df, dt) = (rates[0], rates[1]);
        let e_dot = Matrix3::new(
            0.0,
            -cf * df,
            -sf * df * ct - cf * st * dt,
            0.0,
            -sf * df,
            cf * df * ct - sf * st * dt,
            0.0,
            0.0,
            -ct * dt,
        );
        ObjectMotion {
            position: Vector3::new(x[0], y[0], z[0]),
            rotation: rpy::rotation_from_rpy(angles),
            rpy: angles,
            velocity: Vector3::new(x[1], y[1], z[1]),
            omega: e * rates,
            acceleration: Vector3::new(x[2], y[2], z[2]),
            omega_dot: e * accs + e_dot * rates,
        }
    }
}
