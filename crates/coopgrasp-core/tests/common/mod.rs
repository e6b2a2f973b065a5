//! Shared helpers of the core's integration tests: the test robots, a small deterministic PRNG
//! and the invariants every force distribution must satisfy.
#![allow(dead_code)]
use coopgrasp_core::{self as cg, Data, Model};

pub fn data_path(name: &str) -> std::path::PathBuf {
    // The robot descriptions live at the workspace root (shared with the Python tests).
    std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data")).join(name)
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

/// Runs `check(name, model, data, rng, q)` on `samples` random configurations `q` of every test
/// robot, all drawn from one `Rng::new(seed)` (each sample's configuration first, then whatever
/// `check` draws).
pub fn for_random_configurations(
    seed: u64,
    samples: usize,
    mut check: impl FnMut(&str, &Model, &mut Data, &mut Rng, Vec<f64>),
) {
    let mut rng = Rng::new(seed);
    for (name, model) in robots() {
        let mut data = Data::new(&model);
        for _ in 0..samples {
            let q = rng.configuration(&model);
            check(name, &model, &mut data, &mut rng, q);
        }
    }
}

/// `x + s k`, element-wise.
pub fn axpy(x: &[f64], k: &[f64], s: f64) -> Vec<f64> {
    x.iter().zip(k).map(|(a, b)| a + s * b).collect()
}

/// The wrench of a pure vertical force `F_z = fz` (no moment).
pub fn vertical_force(fz: f64) -> nalgebra::Vector6<f64> {
    nalgebra::Vector6::new(0.0, 0.0, fz, 0.0, 0.0, 0.0)
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The invariants every force distribution must satisfy, re-derived from the returned
/// common-frame forces (independent of the solver's own bookkeeping).
///
/// Equilibrium: Σ [f_j; p_j × f_j + m_j] = W within `tol` (absolute).
pub fn assert_forces_balance(
    grasp: &cg::Grasp,
    d: &cg::Distribution,
    wrench: &nalgebra::Vector6<f64>,
    tol: f64,
) {
    let mut total = nalgebra::Vector6::zeros();
    for (j, c) in grasp.contacts.iter().enumerate() {
        let f = d.forces[j].fixed_rows::<3>(0).into_owned();
        let m = d.forces[j].fixed_rows::<3>(3).into_owned();
        let moment = c.position.cross(&f) + m;
        total += nalgebra::Vector6::new(f.x, f.y, f.z, moment.x, moment.y, moment.z);
    }
    assert!(
        (total - wrench).norm() < tol,
        "equilibrium: {} vs {}",
        total,
        wrench
    );
}

/// Unilateral contact: every frictional contact's normal force (contact frame) ≥ f_min − `tol`.
pub fn assert_normal_forces(grasp: &cg::Grasp, d: &cg::Distribution, tol: f64) {
    for (j, c) in grasp.contacts.iter().enumerate() {
        if c.model.is_frictional() {
            let local = c.rotation.transpose() * d.forces[j].fixed_rows::<3>(0);
            assert!(
                local.z >= grasp.f_min - tol,
                "contact {j}: normal force {} < f_min",
                local.z
            );
        }
    }
}

/// The exact friction cones: |f_t| ≤ μ f_z + `tol` at every frictional contact (contact frame).
pub fn assert_within_cones(grasp: &cg::Grasp, d: &cg::Distribution, tol: f64) {
    for (j, c) in grasp.contacts.iter().enumerate() {
        if c.model.is_frictional() {
            let local = c.rotation.transpose() * d.forces[j].fixed_rows::<3>(0);
            let ft = (local.x * local.x + local.y * local.y).sqrt();
            assert!(
                ft <= c.mu * local.z + tol,
                "contact {j}: cone {ft} > {}",
                c.mu * local.z
            );
        }
    }
}
