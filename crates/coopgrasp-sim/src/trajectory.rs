//! The desired object trajectory: pose, twist and acceleration from the scenario's per-coordinate
//! form, with analytic derivatives; orientation as the paper's roll–pitch–yaw (eq. 5).
use coopgrasp_core::rpy;
use nalgebra::{Matrix3, Vector3};

use crate::scenario::{Coordinate, Trajectory, Waypoint};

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

/// Minimum-jerk interpolation between waypoints: value, rate and acceleration of the six
/// coordinates (x, y, z, yaw, pitch, roll), at rest at every waypoint.
fn min_jerk(w: &[Waypoint], t: f64) -> [[f64; 3]; 6] {
    let mut out = [[0.0; 3]; 6];
    let last = w.len() - 1;
    let i = w.windows(2).position(|p| t < p[1].t.0).unwrap_or(last);
    if i >= last {
        for (k, o) in out.iter_mut().enumerate() {
            *o = [w[last].coordinate(k), 0.0, 0.0];
        }
        return out;
    }
    let (a, b) = (&w[i], &w[i + 1]);
    let span = b.t.0 - a.t.0;
    let s = ((t - a.t.0) / span).clamp(0.0, 1.0);
    let h = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
    let dh = (30.0 * s.powi(2) - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / span;
    let ddh = (60.0 * s - 180.0 * s.powi(2) + 120.0 * s.powi(3)) / (span * span);
    for (k, o) in out.iter_mut().enumerate() {
        let d = b.coordinate(k) - a.coordinate(k);
        *o = [a.coordinate(k) + d * h, d * dh, d * ddh];
    }
    out
}

impl Trajectory {
    /// The motion at time `t`.
    pub fn at(&self, t: f64) -> ObjectMotion {
        let (x, y, z, f, th, p) = if self.waypoints.is_empty() {
            (
                self.x.eval(t),
                self.y.eval(t),
                self.z.eval(t),
                eval(&self.yaw, t),
                eval(&self.pitch, t),
                eval(&self.roll, t),
            )
        } else {
            let c = min_jerk(&self.waypoints, t);
            (c[0], c[1], c[2], c[3], c[4], c[5])
        };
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
