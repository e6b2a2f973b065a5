//! One conformance test for every plant behind the `Plant` trait, on the same scenario: a
//! static hold (the core's gravity torques keep the arms still), a free swing against the
//! core's forward dynamics, and the carried object, whose measured contact forces must move it
//! as Newton says (Σf + m·g = m·a, with a from the plant's own object velocity). The Rapier
//! plant is an independent implementation of the physics, so every check can fail for it; the
//! model plant's arm dynamics *are* the core's (CRBA, RNEA), so for it the static hold is a
//! consistency check, while the free swing (its RK4 at 1 ms against RK4 at 0.1 ms) and the
//! object balance (its constraint forces against its own integration) still can fail.
mod common;
use coopgrasp_core::{crba, Data};
use coopgrasp_sim::plant::{build, Scene};
use coopgrasp_sim::scenario::PlantKind;

const KINDS: [PlantKind; 2] = [PlantKind::Model, PlantKind::Rapier];

/// Joint-space residual |M q̈| after one step under the gravity torques, relative to the largest
/// gravity torque: the error of the plant's arm dynamics against the core's RNEA. Measured
/// 0 (model: a consistency check) and 2.4e-16 (Rapier).
#[test]
fn static_hold_under_gravity_torques() {
    let s = common::scenario("paper_three_supports.toml");
    let (system, _, state) = common::set_up(&s);
    let state = common::loaded_pose(&state);
    let dt = s.simulation.dt.0;
    let torques = common::gravity(&system, &state);
    for kind in KINDS {
        let mut plant = build(kind, &system, &s, &state, Scene::ArmsOnly).unwrap();
        let after = plant.step(&torques, dt).unwrap().state.clone();
        let mut worst = 0.0f64;
        for (j, arm) in system.arms.iter().enumerate() {
            let n = arm.model.nq();
            let mut data = Data::new(&arm.model);
            crba(&arm.model, &mut data, &state.q[j]).unwrap();
            let g_max = torques[j].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(g_max > 1.0, "the pose must load the joints");
            for a in 0..n {
                let err: f64 = (0..n)
                    .map(|b| data.mass_matrix[(a, b)] * after.v[j][b] / dt)
                    .sum();
                worst = worst.max(err.abs() / g_max);
            }
        }
        eprintln!("{kind}: static hold residual {worst:.2e} of the gravity torque");
        assert!(worst < 1e-14, "{kind}: {worst}");
        // Without the torques the arms fall (the check can fail).
        let mut plant = build(kind, &system, &s, &state, Scene::ArmsOnly).unwrap();
        let zero: Vec<Vec<f64>> = torques.iter().map(|t| vec![0.0; t.len()]).collect();
        let v = &plant.step(&zero, dt).unwrap().state.v;
        assert!(v.iter().flatten().any(|v| v.abs() > 1e-3), "{kind}");
    }
}

/// A 1 s free swing under zero torque against the core's forward dynamics (RK4 at 0.1 ms).
/// Measured: model plant (RK4 at 1 ms) 1.3e-11 rad, Rapier (semi-implicit, 1 substep)
/// 8.3e-4 rad, after 4.7 rad of travel.
#[test]
fn free_swing_matches_forward_dynamics() {
    let s = common::scenario("paper_three_supports.toml");
    let (system, _, state) = common::set_up(&s);
    let reference = common::free_swing_reference(&system, &state, 1.0, 1e-4);
    let travel = common::max_joint_difference(&reference, &state.q);
    assert!(travel > 1.0, "the arms must actually swing: {travel}");
    for (kind, bound) in [(PlantKind::Model, 1e-10), (PlantKind::Rapier, 1e-3)] {
        let err = common::free_swing_error(kind, &system, &s, &state, &reference);
        eprintln!("{kind}: free swing |q − q_core| = {err:.2e} rad after {travel:.2} rad");
        assert!(err < bound, "{kind}: {err}");
    }
}

/// The model's own joint damping (`Joint::damping`, from a URDF's `<dynamics damping>`): a 1 s
/// free swing against the core's forward dynamics with −d·q̇ at every joint, on both plants —
/// with the same bounds as the undamped swing; ignoring the damping misses by far more.
#[test]
fn free_swing_with_model_joint_damping_matches_forward_dynamics() {
    let s = common::scenario("paper_three_supports.toml");
    let (mut system, _, state) = common::set_up(&s);
    let d = 0.3;
    for arm in &mut system.arms {
        let n = arm.model.nq();
        arm.model = arm.model.clone().with_joint_damping(&vec![d; n]).unwrap();
    }
    let damped = common::free_swing_reference_with(&system, &state, 1.0, 1e-4, |v| -d * v);
    let undamped = common::free_swing_reference(&system, &state, 1.0, 1e-4);
    let effect = common::max_joint_difference(&damped, &undamped);
    assert!(effect > 0.05, "the damping must matter: {effect}");
    for (kind, bound) in [(PlantKind::Model, 1e-10), (PlantKind::Rapier, 1e-3)] {
        let err = common::free_swing_error(kind, &system, &s, &state, &damped);
        eprintln!("{kind}: damped free swing |q − q_core| = {err:.2e} rad (damping moves q by {effect:.2})");
        assert!(err < bound, "{kind}: {err}");
    }
}

/// |RᵀR − I| of the object's orientation over the carried object's 2 s, both plants
/// (measured 3.3e-16 model, 2.2e-16 Rapier; without the model plant's re-orthonormalisation
/// the rounding of 2000 steps adds up past it).
const ORTHOGONALITY: f64 = 1e-15;

/// The controller carries the object on both plants, and the plant's measured contact forces
/// are what moves it: |Σf + m·g − m·Δv/dt| over 2 s, relative to the largest |Σf|.
/// Measured: model plant 5.3e-8 (its forces are the mid-step constraint forces, the velocity
/// change the RK4 average), Rapier 5.9e-15; tracking after 1 s 1.9e-8 m and 2.4e-4 m.
#[test]
fn carried_object_moves_by_the_measured_forces() {
    let s = common::scenario("paper_three_supports.toml");
    let dt = s.simulation.dt.0;
    for (kind, bound) in [(PlantKind::Model, 1e-7), (PlantKind::Rapier, 1e-13)] {
        let (system, mut controller, state) = common::set_up(&s);
        let mut plant = build(kind, &system, &s, &state, Scene::WithObject).unwrap();
        let m = system.object.mass;
        let (mut worst, mut scale, mut worst_tracking) = (0.0f64, 0.0f64, 0.0f64);
        let mut worst_orthogonality = 0.0f64;
        for step in 0..2000 {
            let before = plant.state().clone();
            let torques = controller.tick(&before).torques.clone();
            let after = plant.step(&torques, dt).unwrap();
            let sum: nalgebra::Vector3<f64> = after
                .contacts
                .iter()
                .map(|c| c.force.fixed_rows::<3>(0).into_owned())
                .sum();
            let newton = m * (after.state.velocity - before.velocity) / dt - m * system.gravity;
            worst = worst.max((sum - newton).norm());
            let r = after.state.rotation;
            worst_orthogonality =
                worst_orthogonality.max((r.transpose() * r - nalgebra::Matrix3::identity()).amax());
            scale = scale.max(sum.norm());
            if step >= 1000 {
                let d = controller.trajectory().at(after.state.t);
                worst_tracking = worst_tracking.max((d.position - after.state.position).norm());
            }
        }
        eprintln!(
            "{kind}: |Σf + mg − m a| ≤ {:.2e} of {scale:.2} N; tracking after 1 s {worst_tracking:.2e} m; |RᵀR − I| ≤ {worst_orthogonality:.1e}",
            worst / scale
        );
        assert!(
            worst_orthogonality < ORTHOGONALITY,
            "{kind}: {worst_orthogonality}"
        );
        assert!(scale > 1.0);
        assert!(worst < bound * scale, "{kind}: {}", worst / scale);
        assert!(worst_tracking < 5e-3, "{kind}: {worst_tracking}");
    }
}

/// More grasp constraint rows than the model plant's fixed-capacity constraint system holds
/// (nine rigid grasps: 54 rows, capacity 48) is a typed refusal at construction naming the
/// count, never a panic in a step. (Scenarios refuse more than eight robots before; a
/// hand-built description can still ask.)
#[test]
fn too_many_grasp_rows_is_refused_by_the_model_plant() {
    use coopgrasp_sim::plant::{Actuation, ModelPlant, PlantError};
    let s = common::scenario("paper_two_robots.toml");
    let (mut system, _, state) = common::set_up(&s);
    let arm = system.arms[0].clone();
    while system.arms.len() < 9 {
        system.arms.push(arm.clone());
    }
    let joints: Vec<usize> = system.arms.iter().map(|a| a.model.nq()).collect();
    let refused = ModelPlant::new(
        &system,
        s.simulation.constraint_stabilisation.0,
        Actuation::ideal(&joints),
        &state,
        Scene::WithObject,
    );
    match refused {
        Err(e @ PlantError::Unsupported { .. }) => {
            assert!(e.to_string().contains("54 grasp constraint rows"), "{e}")
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("nine rigid grasps were accepted"),
    }
}
