//! Shared helpers of the integration tests: the test robots and a small deterministic PRNG.
#![allow(dead_code)]
use coopgrasp::core::{self as cg, Model};

pub fn data_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A scenario file of `scenarios/`.
pub fn scenario(name: &str) -> coopgrasp::sim::scenario::Scenario {
    coopgrasp::sim::scenario::Scenario::load(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

pub fn ur5() -> Model {
    cg::urdf::from_urdf(data_path("ur5_robot.urdf"), "base_link", "tool0").unwrap()
}

pub fn panda() -> Model {
    cg::urdf::from_urdf(data_path("panda.urdf"), "panda_link0", "panda_hand_tcp").unwrap()
}

/// The test robots: the paper arm (prismatic joint), UR5, Panda (off-chain finger joints locked).
pub fn robots() -> Vec<(&'static str, Model)> {
    vec![
        ("paper_arm", cg::paper_arm()),
        ("ur5", ur5()),
        ("panda", panda()),
    ]
}

/// xorshift64*: reproducible random numbers without a dependency.
pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1)
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * x
    }
    pub fn vector(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
    /// A configuration inside the joint limits (±π where unlimited).
    pub fn configuration(&mut self, model: &Model) -> Vec<f64> {
        model
            .joints()
            .iter()
            .map(|j| {
                let lo = j.limits.lower.max(-std::f64::consts::PI);
                let hi = j.limits.upper.min(std::f64::consts::PI);
                self.uniform(lo, hi)
            })
            .collect()
    }
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
