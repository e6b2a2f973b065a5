//! Shared helpers of the sim crate's tests: scenarios from `scenarios/`, the controller and
//! plant set-ups, and the invariants several tests check.
#![allow(dead_code)]
use coopgrasp_sim::build::{describe, SystemDescription};
use coopgrasp_sim::controller::Controller;
use coopgrasp_sim::scenario::{PlantKind, Scenario};
use coopgrasp_sim::state::State;

/// The repository root (scenarios, test data).
pub fn repo_path(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// A scenario file of `scenarios/`.
pub fn scenario(name: &str) -> Scenario {
    Scenario::load(repo_path("scenarios").join(name)).unwrap()
}

/// The same scenario on the Rapier plant.
pub fn on_rapier(name: &str) -> Scenario {
    let mut s = scenario(name);
    s.simulation.plant = PlantKind::Rapier;
    s
}

/// The description, a controller and its initial state for `s`.
pub fn set_up(s: &Scenario) -> (SystemDescription, Controller, State) {
    let description = describe(s).unwrap();
    let mut controller = Controller::new(&description, s).unwrap();
    let state = controller.initial_state().unwrap();
    (description, controller, state)
}

/// Largest |Σ planned forces − object force| over the samples whose distribution is optimal:
/// a consistency check of the solver's own equality (A·G = W), not a validation.
pub fn max_planned_force_imbalance(samples: &[coopgrasp_sim::record::Sample]) -> f64 {
    samples
        .iter()
        .filter(|x| x.status.is_optimal())
        .map(|x| {
            let sum: nalgebra::Vector3<f64> = x
                .planned
                .iter()
                .map(|f| f.fixed_rows::<3>(0).into_owned())
                .sum();
            (sum - x.wrench.fixed_rows::<3>(0)).norm()
        })
        .fold(0.0, f64::max)
}

/// Joint positions of every arm after `duration` of free motion (zero torque) from `state`,
/// by the core's forward dynamics integrated with RK4 at `h`: the reference a plant's free
/// swing is compared with.
pub fn free_swing_reference(
    system: &SystemDescription,
    state: &State,
    duration: f64,
    h: f64,
) -> Vec<Vec<f64>> {
    reference_motion(system, state, duration, h, None, |_| 0.0).0
}

/// [`free_swing_reference`] with the joint torque `friction(q̇)` at every joint.
pub fn free_swing_reference_with(
    system: &SystemDescription,
    state: &State,
    duration: f64,
    h: f64,
    friction: impl Fn(f64) -> f64,
) -> Vec<Vec<f64>> {
    reference_motion(system, state, duration, h, None, friction).0
}

/// Joint positions and velocities of every arm after `duration` from `state` under the
/// constant `torques` (zero if `None`) plus `friction(q̇)` at every joint: the core's forward
/// dynamics integrated with RK4 at `h`.
pub fn reference_motion(
    system: &SystemDescription,
    state: &State,
    duration: f64,
    h: f64,
    torques: Option<&[Vec<f64>]>,
    friction: impl Fn(f64) -> f64,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let steps = (duration / h).round() as usize;
    let motions: Vec<(Vec<f64>, Vec<f64>)> = system
        .arms
        .iter()
        .enumerate()
        .map(|(j, arm)| {
            let model = &arm.model;
            let n = model.nq();
            let mut data = coopgrasp_core::Data::new(model);
            let mut f = |q: &[f64], v: &[f64]| -> Vec<f64> {
                let tau: Vec<f64> = v
                    .iter()
                    .enumerate()
                    .map(|(k, &x)| torques.map_or(0.0, |t| t[j][k]) + friction(x))
                    .collect();
                coopgrasp_core::forward_dynamics(model, &mut data, q, v, &tau)
                    .unwrap()
                    .to_vec()
            };
            let add = |x: &[f64], d: &[f64], s: f64| -> Vec<f64> {
                x.iter().zip(d).map(|(a, b)| a + s * b).collect()
            };
            let (mut q, mut v) = (state.q[j].clone(), state.v[j].clone());
            for _ in 0..steps {
                let a1 = f(&q, &v);
                let (q2, v2) = (add(&q, &v, h / 2.0), add(&v, &a1, h / 2.0));
                let a2 = f(&q2, &v2);
                let (q3, v3) = (add(&q, &v2, h / 2.0), add(&v, &a2, h / 2.0));
                let a3 = f(&q3, &v3);
                let (q4, v4) = (add(&q, &v3, h), add(&v, &a3, h));
                let a4 = f(&q4, &v4);
                for k in 0..n {
                    q[k] += h / 6.0 * (v[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
                    v[k] += h / 6.0 * (a1[k] + 2.0 * a2[k] + 2.0 * a3[k] + a4[k]);
                }
            }
            (q, v)
        })
        .collect();
    motions.into_iter().unzip()
}

/// Largest |a − b| over every arm's joints.
pub fn max_joint_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
