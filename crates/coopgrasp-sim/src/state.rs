//! The state of the whole system — what a plant has and what the controller measures: time,
//! every arm's joint positions and velocities, the object's pose and twist (world frame).
use nalgebra::{Matrix3, Vector3};

/// The state of the whole system.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Time (s).
    pub t: f64,
    /// Joint positions per arm.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities per arm.
    pub v: Vec<Vec<f64>>,
    /// Object centre of mass (m).
    pub position: Vector3<f64>,
    /// `world_from_object`.
    pub rotation: Matrix3<f64>,
    /// Object velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Object angular velocity, world axes (rad/s).
    pub omega: Vector3<f64>,
}

impl State {
    /// Whether every number of the state is finite.
    pub fn is_finite(&self) -> bool {
        self.t.is_finite()
            && self
                .q
                .iter()
                .chain(&self.v)
                .flatten()
                .all(|x| x.is_finite())
            && self.position.iter().all(|x| x.is_finite())
            && self.rotation.iter().all(|x| x.is_finite())
            && self.velocity.iter().all(|x| x.is_finite())
            && self.omega.iter().all(|x| x.is_finite())
    }

    /// Copies `other` into `self` without allocating (same shape).
    pub fn copy_from(&mut self, other: &State) {
        self.t = other.t;
        for (a, b) in self.q.iter_mut().zip(&other.q) {
            a.copy_from_slice(b);
        }
        for (a, b) in self.v.iter_mut().zip(&other.v) {
            a.copy_from_slice(b);
        }
        self.position = other.position;
        self.rotation = other.rotation;
        self.velocity = other.velocity;
        self.omega = other.omega;
    }
}
