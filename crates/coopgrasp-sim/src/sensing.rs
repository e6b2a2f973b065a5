//! What the controller is allowed to see (`[sensing]`): the plant's state and contact wrenches
//! as measurements — late by `delay`, with white noise on the joints, the object pose sampled at
//! `object_rate` (like motion capture) with position and orientation noise, and contact wrenches
//! with `wrench_noise` (like wrist force/torque sensors). Without a rate the object's pose and
//! twist are measured every step; with one, only its pose, and the controller estimates the
//! twist itself. Every noise source draws from one seeded stream: the same seed gives the same
//! run, byte for byte.
//!
//! The sensor keeps the last `delay / dt` plant states in a ring of preallocated states, so a
//! measurement allocates nothing.
use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::plant::ContactMeasurement;
use crate::scenario::Sensing;
use crate::state::State;

/// Mixed into the scenario's seed for the sensing noise (the plant's torque noise uses another).
pub const SENSING_NOISE_STREAM: u64 = 0x7365_6e73_696e_6731;

/// One measurement, as the controller receives it.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Time the controller receives it (s); it describes the plant at `t − delay`.
    pub t: f64,
    /// Latency (s).
    pub delay: f64,
    /// Joint positions per arm (rad or m).
    pub q: Vec<Vec<f64>>,
    /// Joint velocities per arm.
    pub v: Vec<Vec<f64>>,
    /// Whether this tick carries a new object pose sample.
    pub object_pose_fresh: bool,
    /// The last object pose sample: position (m) and `world_from_object`.
    pub object_position: Vector3<f64>,
    /// See `object_position`.
    pub object_rotation: Matrix3<f64>,
    /// The object's twist (velocity, angular velocity; world), when it is measured (no
    /// `object_rate`); `None` when the controller must estimate it.
    pub object_twist: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Measured contact wrenches `[f; m]` on the object (world), per contact.
    pub wrenches: Vec<Vector6<f64>>,
}

impl Measurement {
    /// The measurement of `state` itself (no delay, no noise, everything measured).
    pub fn exact(state: &State, wrenches: &[Vector6<f64>]) -> Self {
        Measurement {
            t: state.t,
            delay: 0.0,
            q: state.q.clone(),
            v: state.v.clone(),
            object_pose_fresh: true,
            object_position: state.position,
            object_rotation: state.rotation,
            object_twist: Some((state.velocity, state.omega)),
            wrenches: wrenches.to_vec(),
        }
    }
}

/// A plant state and its contact wrenches, as recorded for a delayed measurement.
#[derive(Clone)]
struct Snapshot {
    state: State,
    wrenches: Vec<Vector6<f64>>,
}

/// Turns the plant's true state into measurements; see the module documentation.
pub struct Sensor {
    ring: Vec<Snapshot>,
    /// Index of the newest snapshot in `ring`.
    newest: usize,
    delay: f64,
    position_noise: Option<Normal<f64>>,
    velocity_noise: Option<Normal<f64>>,
    object_position_noise: Option<Normal<f64>>,
    object_orientation_noise: Option<Normal<f64>>,
    wrench_noise: Option<Normal<f64>>,
    /// Sampling period of the object pose (s), when it has a rate.
    object_period: Option<f64>,
    /// Index of the last object pose sample (time / period, rounded down).
    last_sample: Option<i64>,
    rng: ChaCha8Rng,
    out: Measurement,
}

fn normal(sigma: f64) -> Option<Normal<f64>> {
    // σ is validated finite and ≥ 0 by the scenario parser; 0 means exact.
    (sigma > 0.0).then(|| Normal::new(0.0, sigma).expect("σ > 0 and finite"))
}

impl Sensor {
    /// A sensor for `sensing` at the control step `dt`, starting from the plant's `initial`
    /// state (the plant is taken to have been there for the first `delay`).
    pub fn new(sensing: &Sensing, dt: f64, initial: &State) -> Self {
        let delay_steps = (sensing.delay.0 / dt).round() as usize;
        let n = initial.q.len();
        let snapshot = Snapshot {
            state: initial.clone(),
            wrenches: vec![Vector6::zeros(); n],
        };
        Sensor {
            ring: vec![snapshot; delay_steps + 1],
            newest: 0,
            delay: delay_steps as f64 * dt,
            position_noise: normal(sensing.position_noise.0),
            velocity_noise: normal(sensing.velocity_noise.0),
            object_position_noise: normal(sensing.object_position_noise.0),
            object_orientation_noise: normal(sensing.object_orientation_noise.0),
            wrench_noise: normal(sensing.wrench_noise.0),
            object_period: sensing.object_rate.map(|r| 1.0 / r.0),
            last_sample: None,
            rng: ChaCha8Rng::seed_from_u64(sensing.seed ^ SENSING_NOISE_STREAM),
            out: Measurement::exact(initial, &vec![Vector6::zeros(); n]),
        }
    }

    /// The last measurement.
    pub fn last(&self) -> &Measurement {
        &self.out
    }

    /// Records the plant's `state` (and the contacts measured in the step that led to it) and
    /// returns what the controller sees now.
    pub fn measure(&mut self, state: &State, contacts: &[ContactMeasurement]) -> &Measurement {
        let len = self.ring.len();
        self.newest = (self.newest + 1) % len;
        let slot = &mut self.ring[self.newest];
        slot.state.copy_from(state);
        for (w, c) in slot.wrenches.iter_mut().zip(contacts) {
            *w = c.force;
        }
        // The oldest snapshot is `delay` old.
        let oldest = (self.newest + 1) % len;
        let seen = &self.ring[oldest];
        let out = &mut self.out;
        out.t = state.t;
        out.delay = self.delay;
        let rng = &mut self.rng;
        let mut noisy = |x: f64, n: &Option<Normal<f64>>| match n {
            Some(n) => x + n.sample(rng),
            None => x,
        };
        for (o, s) in out.q.iter_mut().zip(&seen.state.q) {
            for (a, &b) in o.iter_mut().zip(s) {
                *a = noisy(b, &self.position_noise);
            }
        }
        for (o, s) in out.v.iter_mut().zip(&seen.state.v) {
            for (a, &b) in o.iter_mut().zip(s) {
                *a = noisy(b, &self.velocity_noise);
            }
        }
        for (o, w) in out.wrenches.iter_mut().zip(&seen.wrenches) {
            for k in 0..6 {
                o[k] = noisy(w[k], &self.wrench_noise);
            }
        }
        // The object pose: every step, or when the (delayed) time reaches the next sample.
        let sample = match self.object_period {
            None => true,
            Some(period) => {
                let index = (seen.state.t / period + 1e-9).floor() as i64;
                let fresh = self.last_sample != Some(index);
                self.last_sample = Some(index);
                fresh
            }
        };
        out.object_pose_fresh = sample;
        if sample {
            let p = seen.state.position;
            out.object_position = Vector3::new(
                noisy(p.x, &self.object_position_noise),
                noisy(p.y, &self.object_position_noise),
                noisy(p.z, &self.object_position_noise),
            );
            let turn = Vector3::new(
                noisy(0.0, &self.object_orientation_noise),
                noisy(0.0, &self.object_orientation_noise),
                noisy(0.0, &self.object_orientation_noise),
            );
            out.object_rotation = Rotation3::from_scaled_axis(turn).matrix() * seen.state.rotation;
        }
        out.object_twist = match self.object_period {
            None => Some((seen.state.velocity, seen.state.omega)),
            Some(_) => None,
        };
        &self.out
    }
}
