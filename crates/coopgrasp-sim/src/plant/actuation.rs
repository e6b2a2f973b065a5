//! What stands between the commanded and the applied joint torques in a plant: torque noise
//! (white, held over the step), the plant's own effort limits (saturation, counted), and joint
//! friction (viscous and Coulomb), all from the scenario's `[plant]` table. Both plants use it,
//! so they honour the same keys the same way.
//!
//! Friction laws: viscous `−b·q̇`; Coulomb `−c·tanh(q̇ / v_s)` with `v_s = 0.01` rad/s (or m/s)
//! in the model plant, whose RK4 integrator needs a smooth law; the Rapier plant solves the
//! exact Coulomb law (a joint motor at zero velocity whose force is capped at `c`) and its
//! viscous friction implicitly (the multibody's joint damping).
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::scenario::PlantTruth;

/// The smoothing speed of the model plant's Coulomb friction (rad/s or m/s).
pub const COULOMB_SMOOTHING: f64 = 0.01;

/// Joint friction coefficients, the same for every joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointFriction {
    /// Viscous coefficient b (N·m·s/rad or N·s/m).
    pub viscous: f64,
    /// Coulomb level c (N·m or N).
    pub coulomb: f64,
}

impl JointFriction {
    /// The smoothed friction torque at joint velocity `v` (model plant).
    pub fn smooth(&self, v: f64) -> f64 {
        // tanh is a tenth of a model-plant step: skipped where it is multiplied by 0.
        if self.coulomb == 0.0 {
            -self.viscous * v
        } else {
            -self.viscous * v - self.coulomb * (v / COULOMB_SMOOTHING).tanh()
        }
    }
}

/// Noise and saturation of the applied torques; see the module documentation.
pub struct Actuation {
    /// Plant-side effort limit per robot (`None`: no plant-side limit).
    limits: Option<Vec<f64>>,
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
    applied: Vec<Vec<f64>>,
    saturated: usize,
    /// Joint friction.
    pub friction: JointFriction,
}

impl Actuation {
    /// From the `[plant]` table, for arms with `joints[j]` joints; `seed` seeds the noise.
    pub fn new(truth: &PlantTruth, joints: &[usize], seed: u64) -> Self {
        let limits = truth
            .effort_limit
            .as_ref()
            .map(|l| (0..joints.len()).map(|j| l.of(j)).collect());
        let sigma = truth.torque_noise.0;
        Actuation {
            limits,
            // σ is validated finite and ≥ 0 by the scenario parser; σ = 0 means no noise.
            noise: (sigma > 0.0).then(|| Normal::new(0.0, sigma).expect("σ > 0 and finite")),
            rng: ChaCha8Rng::seed_from_u64(seed),
            applied: joints.iter().map(|&n| vec![0.0; n]).collect(),
            saturated: 0,
            friction: JointFriction {
                viscous: truth.joint_viscous.0,
                coulomb: truth.joint_coulomb.0,
            },
        }
    }

    /// The ideal actuators of the controller's model: no noise, no limit, no friction.
    pub fn ideal(joints: &[usize]) -> Self {
        Self::new(&PlantTruth::default(), joints, 0)
    }

    /// The torques applied over the next step for `commanded` (noise added, then saturated at
    /// the plant's limits); the saturations are counted in [`Actuation::saturated`].
    pub fn apply(&mut self, commanded: &[Vec<f64>]) -> &[Vec<f64>] {
        self.saturated = 0;
        for (j, (out, cmd)) in self.applied.iter_mut().zip(commanded).enumerate() {
            for (o, &c) in out.iter_mut().zip(cmd) {
                let mut u = c;
                if let Some(n) = &self.noise {
                    u += n.sample(&mut self.rng);
                }
                if let Some(limits) = &self.limits {
                    let l = limits[j];
                    if u.abs() > l {
                        self.saturated += 1;
                        u = u.clamp(-l, l);
                    }
                }
                *o = u;
            }
        }
        &self.applied
    }

    /// Joint torques clipped at the plant's effort limits in the last step.
    pub fn saturated(&self) -> usize {
        self.saturated
    }
}
