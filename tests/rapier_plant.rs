//! The Rapier plant against the core: two independent dynamics (static torques vs RNEA, a free
//! swing vs the core's forward dynamics), then the paper scenarios under frictional contact.
use coopgrasp::core::{self as core_, Data};
use coopgrasp::sim::rapier::RapierPlant;
use coopgrasp::sim::scenario::Scenario;
use coopgrasp::sim::system::{State, System};
use std::path::Path;

fn scenario(name: &str) -> Scenario {
    Scenario::load(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

fn system_and_state(name: &str) -> (System, State) {
    let s = scenario(name);
    let mut system = System::new(&s).unwrap();
    let state = system.initial_state().unwrap();
    (system, state)
}

/// Link poses built by Rapier from the joint coordinates equal the core's joint frames.
#[test]
fn link_frames_match_core_kinematics() {
    let (system, mut state) = system_and_state("paper_three_supports.toml");
    for (j, q) in state.q.iter_mut().enumerate() {
        for (k, x) in q.iter_mut().enumerate() {
            *x += 0.1 * (k as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 };
        }
    }
    let plant = RapierPlant::arms_only(&system, &state).unwrap();
    let mut back = state.clone();
    plant.read_state(&mut back);
    for j in 0..system.arms.len() {
        let model = &system.arms[j].model;
        let mut data = Data::new(model);
        core_::forward_kinematics(model, &mut data, &state.q[j]).unwrap();
        for k in 0..model.nq() {
            let core_pose = data.world_from_joint[k];
            let rapier_pose = plant.link_pose(j, k);
            let d = (core_pose.to_homogeneous() - rapier_pose.to_homogeneous()).norm();
            assert!(d < 1e-12, "arm {j} joint {k}: {d}");
            assert!((back.q[j][k] - state.q[j][k]).abs() < 1e-12);
            assert!((back.v[j][k] - state.v[j][k]).abs() < 1e-12);
        }
    }
}

/// Holding a pose under gravity: the torques that keep Rapier's arm still are the core's
/// RNEA gravity torques. The residual acceleration after one step, mapped through the mass
/// matrix, is the torque error; it must stay within 1 % of the largest gravity torque.
#[test]
fn static_torques_match_rnea() {
    let (system, mut state) = system_and_state("paper_three_supports.toml");
    for v in state.v.iter_mut() {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
    let mut plant = RapierPlant::arms_only(&system, &state).unwrap();
    let mut torques = Vec::new();
    for (j, arm) in system.arms.iter().enumerate() {
        let mut data = Data::new(&arm.model);
        torques.push(core_::gravity_torques(&arm.model, &mut data, &state.q[j]).unwrap().to_vec());
    }
    let dt = system.scenario.simulation.dt.0;
    plant.step(&torques).unwrap();
    let mut after = state.clone();
    plant.read_state(&mut after);
    for (j, arm) in system.arms.iter().enumerate() {
        let n = arm.model.nq();
        let mut data = Data::new(&arm.model);
        core_::crba(&arm.model, &mut data, &state.q[j]).unwrap();
        let qdd: Vec<f64> = (0..n).map(|k| after.v[j][k] / dt).collect();
        let g_max = torques[j].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(g_max > 1.0, "the pose must load the joints");
        for a in 0..n {
            let err: f64 = (0..n).map(|b| data.mass_matrix[(a, b)] * qdd[b]).sum();
            eprintln!("arm {j} joint {a}: torque error {err:.2e} of {:.3}", torques[j][a]);
            assert!(
                err.abs() <= 0.01 * g_max,
                "arm {j} joint {a}: torque error {err} vs gravity torque {}",
                torques[j][a]
            );
        }
        // And the same pose without those torques does move (the check can fail).
    }
    let mut plant = RapierPlant::arms_only(&system, &state).unwrap();
    let zero: Vec<Vec<f64>> = torques.iter().map(|t| vec![0.0; t.len()]).collect();
    plant.step(&zero).unwrap();
    plant.read_state(&mut after);
    assert!(after.v.iter().flatten().any(|v| v.abs() > 1e-3));
}

/// A free swing under zero torque for 1 s matches the core's forward dynamics (RK4 at 0.1 ms).
#[test]
fn free_swing_matches_forward_dynamics() {
    let (system, state) = system_and_state("paper_three_supports.toml");
    let mut plant = RapierPlant::arms_only(&system, &state).unwrap();
    let zero: Vec<Vec<f64>> = state.q.iter().map(|q| vec![0.0; q.len()]).collect();
    let dt = system.scenario.simulation.dt.0;
    let steps = (1.0 / dt).round() as usize;
    for _ in 0..steps {
        plant.step(&zero).unwrap();
    }
    let mut rapier = state.clone();
    plant.read_state(&mut rapier);
    for (j, arm) in system.arms.iter().enumerate() {
        let model = &arm.model;
        let n = model.nq();
        let mut data = Data::new(model);
        let tau = vec![0.0; n];
        let mut f = |q: &[f64], v: &[f64]| -> Vec<f64> {
            core_::forward_dynamics(model, &mut data, q, v, &tau).unwrap().to_vec()
        };
        let (mut q, mut v) = (state.q[j].clone(), state.v[j].clone());
        let h = 1e-4;
        for _ in 0..10_000 {
            let add = |x: &[f64], d: &[f64], s: f64| -> Vec<f64> {
                x.iter().zip(d).map(|(a, b)| a + s * b).collect()
            };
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
        let dq = (0..n)
            .map(|k| (q[k] - rapier.q[j][k]).abs())
            .fold(0.0, f64::max);
        let travel = (0..n)
            .map(|k| (q[k] - state.q[j][k]).abs())
            .fold(0.0, f64::max);
        eprintln!("arm {j}: free swing travel {travel:.3}, |q_rapier − q_core| = {dq:.2e}");
        assert!(travel > 0.1, "the arm must actually swing");
        // Measured 2.1e-4 rad after 4.7 rad of travel (Rapier semi-implicit at 1 ms, 4 substeps).
        assert!(dq < 1e-3, "arm {j}: {dq}");
    }
}
