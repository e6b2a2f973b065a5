//! Shared helpers of the sim crate's tests: scenarios from `scenarios/`, the controller and
//! plant set-ups, and the invariants several tests check.
#![allow(dead_code)]
#[path = "../../../coopgrasp-core/tests/support/rk4.rs"]
mod rk4;
use coopgrasp_core::{gravity_torques, Data};
use coopgrasp_sim::build::{describe, SystemDescription};
use coopgrasp_sim::controller::Controller;
use coopgrasp_sim::scenario::{PlantKind, Scenario};
use coopgrasp_sim::state::State;
use rk4::rk4_step;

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
            let (mut q, mut v) = (state.q[j].clone(), state.v[j].clone());
            for _ in 0..steps {
                rk4_step(&mut q, &mut v, h, &mut f);
            }
            (q, v)
        })
        .collect();
    motions.into_iter().unzip()
}

/// Largest |q − `reference`| over the arms' joints after a plant of `kind` (arms only, built
/// from `system` and `s`) swings for 1 s from `state` under zero torque, in steps of the
/// scenario's dt.
pub fn free_swing_error(
    kind: PlantKind,
    system: &SystemDescription,
    s: &Scenario,
    state: &State,
    reference: &[Vec<f64>],
) -> f64 {
    let dt = s.simulation.dt.0;
    let mut plant = coopgrasp_sim::plant::build(
        kind,
        system,
        s,
        state,
        coopgrasp_sim::plant::Scene::ArmsOnly,
    )
    .unwrap();
    let zero: Vec<Vec<f64>> = state.q.iter().map(|q| vec![0.0; q.len()]).collect();
    for _ in 0..(1.0 / dt).round() as usize {
        plant.step(&zero, dt).unwrap();
    }
    max_joint_difference(reference, &plant.state().q)
}

/// A pose that loads every joint, at rest.
pub fn loaded_pose(state: &State) -> State {
    let mut s = state.clone();
    for q in s.q.iter_mut() {
        for (k, x) in q.iter_mut().enumerate() {
            *x += 0.4 + 0.1 * k as f64;
        }
    }
    s.v.iter_mut().flatten().for_each(|x| *x = 0.0);
    s
}

/// The gravity torques of every arm at `state`.
pub fn gravity(system: &SystemDescription, state: &State) -> Vec<Vec<f64>> {
    system
        .arms
        .iter()
        .zip(&state.q)
        .map(|(a, q)| {
            gravity_torques(&a.model, &mut Data::new(&a.model), q)
                .unwrap()
                .to_vec()
        })
        .collect()
}

/// Largest |a − b| over every arm's joints.
pub fn max_joint_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Largest |planned − measured| grasp moment (the last three rows of each contact's wrench)
/// over the samples from `after` seconds on (N·m).
pub fn max_planned_actual_moment_difference(
    samples: &[coopgrasp_sim::record::Sample],
    after: f64,
) -> f64 {
    samples
        .iter()
        .filter(|s| s.t >= after)
        .flat_map(|s| s.planned.iter().zip(&s.contacts))
        .map(|(p, c)| (p - c.force).fixed_rows::<3>(3).norm())
        .fold(0.0, f64::max)
}
