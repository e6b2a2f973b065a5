//! The Rapier plant: its link frames against the core's kinematics, the order of its
//! integration error, and the paper scenarios under frictional contact (the static hold and the
//! free swing are in the plant conformance test, shared with the model plant).
mod common;
use common::scenario;
use coopgrasp_core::{self as core_, Data};
use coopgrasp_sim::build::SystemDescription;
use coopgrasp_sim::plant::Plant;
use coopgrasp_sim::plant::{Actuation, RapierPlant, Scene};
use coopgrasp_sim::scenario::Scenario;
use coopgrasp_sim::state::State;

fn system_and_state(name: &str) -> (Scenario, SystemDescription, State) {
    let s = scenario(name);
    let (system, _, state) = common::set_up(&s);
    (s, system, state)
}

fn ideal(system: &SystemDescription) -> Actuation {
    let joints: Vec<usize> = system.arms.iter().map(|a| a.model.nq()).collect();
    Actuation::ideal(&joints)
}

fn arms_only(s: &Scenario, system: &SystemDescription, state: &State) -> RapierPlant {
    RapierPlant::new(
        system,
        &s.rapier,
        s.simulation.dt.0,
        ideal(system),
        state,
        Scene::ArmsOnly,
    )
    .unwrap()
}

/// Link poses built by Rapier from the joint coordinates equal the core's joint frames.
#[test]
fn link_frames_match_core_kinematics() {
    let (s, system, mut state) = system_and_state("paper_three_supports.toml");
    for (j, q) in state.q.iter_mut().enumerate() {
        for (k, x) in q.iter_mut().enumerate() {
            *x += 0.1 * (k as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 };
        }
    }
    let plant = arms_only(&s, &system, &state);
    let back = plant.state().clone();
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

/// Largest joint-position difference between Rapier (with `substeps`) and the core's forward
/// dynamics (RK4 at 0.1 ms) after a 1 s free swing under zero torque, over all arms.
fn free_swing_error(substeps: usize) -> f64 {
    let mut s = scenario("paper_three_supports.toml");
    s.rapier.substeps = substeps;
    let (system, _, state) = common::set_up(&s);
    let mut plant = arms_only(&s, &system, &state);
    let zero: Vec<Vec<f64>> = state.q.iter().map(|q| vec![0.0; q.len()]).collect();
    let dt = s.simulation.dt.0;
    for _ in 0..(1.0 / dt).round() as usize {
        plant.step(&zero, dt).unwrap();
    }
    let reference = common::free_swing_reference(&system, &state, 1.0, 1e-4);
    let travel = common::max_joint_difference(&reference, &state.q);
    assert!(travel > 0.1, "the arm must actually swing");
    let dq = common::max_joint_difference(&reference, &plant.state().q);
    eprintln!("{substeps} substeps: free swing travel {travel:.3}, |q_rapier − q_core| = {dq:.2e}");
    dq
}

/// Rapier's (semi-implicit, first
/// order) error shrinks with the substep: measured 2.1e-4 rad at 4 substeps and 8.3e-4 at 1,
/// after 4.7 rad of travel.
#[test]
fn free_swing_error_is_first_order_in_the_substep() {
    let e4 = free_swing_error(4);
    let e1 = free_swing_error(1);
    assert!(e4 < 5e-4, "{e4}");
    assert!(e1 < 2e-3, "{e1}");
    let order = e1 / e4;
    assert!(
        (2.5..6.0).contains(&order),
        "error ratio {order} for 4× smaller substeps"
    );
}

use common::on_rapier;

/// The feasible paper scenario (b) under real frictional contact for its whole trajectory:
/// the object is carried without slipping, lost contact or drop, and tracks the trajectory.
#[test]
fn feasible_paper_scenario_is_carried_on_rapier() {
    let s = on_rapier("paper_three_supports.toml");
    let r = coopgrasp_sim::run::run(&s, None).unwrap();
    let sum = &r.summary;
    eprintln!("{}", coopgrasp_sim::record::summary_table(sum));
    assert_eq!(sum.plant, "rapier");
    assert!((sum.simulated_time - 10.0).abs() < 1e-9 && sum.steps == 10_000);
    assert_eq!(sum.dropped_at, None);
    assert_eq!(sum.contact_losses, 0);
    // docs/rapier-plant.md: 2.4e-4 m, 1.6e-4 rad after 1 s, slip 3.2e-4 m (1.5× margin).
    assert!(sum.max_slip < 4.8e-4, "slip {}", sum.max_slip);
    assert!(
        sum.max_position_error <= 3.6e-4,
        "{}",
        sum.max_position_error
    );
    assert!(
        sum.max_orientation_error <= 2.4e-4,
        "{}",
        sum.max_orientation_error
    );
    assert!(!sum.would_slip);
    // (|f_t| ≤ μ f_n on these forces is not checked: Rapier clamps friction to its cone, so
    // such a check could not fail.)
    for x in &r.samples {
        for (j, m) in x.contacts.iter().enumerate() {
            assert!(m.in_contact, "t = {} contact {j}", x.t);
        }
    }
}

/// Two arms with rigid grasps (scenario a) on Rapier: tracking, and the fixed joints carry the
/// planned wrenches.
#[test]
fn two_robot_rigid_grasps_on_rapier() {
    let s = on_rapier("paper_two_robots.toml");
    let r = coopgrasp_sim::run::run(&s, Some(3.0)).unwrap();
    let sum = &r.summary;
    // docs/rapier-plant.md (10 s): 2.1e-5 m, 3.2e-5 rad, planned vs measured 8.7e-3 N.
    eprintln!(
        "two rigid grasps on Rapier, 3 s: {:.2e} m, {:.2e} rad, {:.2e} N",
        sum.max_position_error, sum.max_orientation_error, sum.max_planned_actual_difference
    );
    assert!(
        sum.max_position_error <= 3.2e-5,
        "{}",
        sum.max_position_error
    );
    assert!(
        sum.max_orientation_error <= 4.8e-5,
        "{}",
        sum.max_orientation_error
    );
    assert!(
        sum.max_planned_actual_difference < 1.3e-2,
        "{}",
        sum.max_planned_actual_difference
    );
    assert_eq!(sum.dropped_at, None);
    // The grasp moments too (all six rows of a rigid grasp), after the first second; measured
    // 3.6e-3 N·m of 0.15 N·m (docs/reliability.md), asserted at 1.5×.
    let moment = common::max_planned_actual_moment_difference(&r.samples, 1.0);
    eprintln!("planned vs measured grasp moment: {moment:.2e} N·m");
    assert!(moment < 5.5e-3, "{moment}");
}

/// μ too low for the trajectory: `check` flags it before the run, and in Rapier the object
/// slides on the tips and is dropped.
#[test]
fn too_little_friction_is_flagged_and_slips_on_rapier() {
    let mut s = on_rapier("paper_three_supports.toml");
    for r in &mut s.robots {
        r.contact.mu = coopgrasp_sim::scenario::Positive(0.002);
    }
    let report = coopgrasp_sim::run::check(&s).unwrap();
    let (t, reason) = report.first_infeasible.clone().expect("check must flag it");
    assert!(t < 1.0, "{t}: {reason}");
    let r = coopgrasp_sim::run::run(&s, None).unwrap();
    assert!(r.summary.would_slip);
    assert!(r.summary.max_slip > 1e-3, "{}", r.summary.max_slip);
    assert!(r.summary.dropped_at.is_some());
    // (That sliding contacts sit on the cone's surface is Rapier's clamp, not checked here.)
}

/// The measured contact wrenches are the ones that move the object in Rapier: their forces'
/// sum plus gravity equals m Δv/dt at every step, and their moments about the centre of mass
/// (with the measured grasp moments of rigid grasps) match the change of angular momentum —
/// for point contacts (three supports) and rigid grasps (two robots; this caught the grasp
/// moments read twice too large).
#[test]
fn measured_forces_balance_the_object() {
    // Measured: 5e-15 relative and 1.1e-3 N·m (three supports); 3.0e-4 relative and 1.5e-6 N·m
    // (two robots: the fixed joints' linear impulses are not the whole story at round-off, not
    // traced further). With the grasp moments read twice too large the balance was 2.2e-2 N·m.
    for (name, force_tolerance, moment_tolerance) in [
        ("paper_three_supports.toml", 1e-13, 2e-3),
        ("paper_two_robots.toml", 5e-4, 1e-5),
    ] {
        balance(name, force_tolerance, moment_tolerance);
    }
}

/// A scenario of `scenarios/` on Rapier with ideal actuation: its description, controller,
/// initial state, plant and time step.
fn on_rapier_with_controller(
    name: &str,
) -> (
    SystemDescription,
    coopgrasp_sim::controller::Controller,
    State,
    RapierPlant,
    f64,
) {
    let s = on_rapier(name);
    let (system, controller, state) = common::set_up(&s);
    let dt = s.simulation.dt.0;
    let plant = RapierPlant::new(
        &system,
        &s.rapier,
        dt,
        ideal(&system),
        &state,
        Scene::WithObject,
    )
    .unwrap();
    (system, controller, state, plant, dt)
}

fn balance(name: &str, force_tolerance: f64, moment_tolerance: f64) {
    let (system, mut controller, mut state, mut plant, dt) = on_rapier_with_controller(name);
    let m = system.object.mass;
    let (mut worst_f, mut worst_m, mut scale, mut moment_scale) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for step in 0..1000 {
        let cmd = controller.tick(&state);
        let measured = plant.step(&cmd.torques, dt).unwrap().contacts.clone();
        let next = plant.state().clone();
        let sum: nalgebra::Vector3<f64> = measured
            .iter()
            .map(|c| c.force.fixed_rows::<3>(0).into_owned())
            .sum();
        let inertia_change = m * (next.velocity - state.velocity) / dt - m * system.gravity;
        worst_f = worst_f.max((sum - inertia_change).norm());
        scale = scale.max(sum.norm());
        // Moments: contact points from the object pose (tips touch the box at the contacts).
        let i_body = system.object.inertia;
        let l = |st: &State| st.rotation * i_body * st.rotation.transpose() * st.omega;
        let moment: nalgebra::Vector3<f64> = measured
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let r = next.rotation * system.arms[j].object_from_tool.translation.vector;
                r.cross(&c.force.fixed_rows::<3>(0).into_owned()) + c.force.fixed_rows::<3>(3)
            })
            .sum();
        if step > 10 {
            worst_m = worst_m.max((moment - (l(&next) - l(&state)) / dt).norm());
            moment_scale = moment_scale.max(
                measured
                    .iter()
                    .map(|c| c.force.fixed_rows::<3>(3).norm())
                    .fold(0.0, f64::max),
            );
        }
        state = next;
    }
    eprintln!(
        "{name}: force balance {worst_f:.2e} N of {scale:.2} N; moment balance {worst_m:.2e} N·m (grasp moments up to {moment_scale:.2} N·m)"
    );
    assert!(worst_f < force_tolerance * scale, "{name}: {worst_f}");
    // Angular: a tip's contact point moves with its penetration and Rapier's gyroscopic term is
    // semi-implicit, so this is looser for point contacts.
    assert!(worst_m < moment_tolerance, "{name}: {worst_m}");
}

/// The contact forces Rapier reports, read from the arms' side: each arm's commanded torques
/// less the core's inverse dynamics of its own measured motion, τ − RNEA(q, q̇, Δq̇/dt) = Jᵀ w,
/// give the wrench w its tool applies — from the joints, through the core's RNEA (checked
/// against Pinocchio) and Jacobian, independently of how the plant reads contact impulses and
/// of the object's motion. For point contacts the moment part is free of torque (compared:
/// the force); for rigid grasps all six rows are compared. Measured over 1 s after the first
/// 10 ms (docs/reliability.md), asserted at 1.5×: three supports 1.12e-3 N of 6.54 N; two
/// rigid grasps 3.0e-3 N of 5.0 N and 5.2e-4 N·m of 0.148 N·m (grasp moments read twice too
/// large would be 0.15 N·m off).
#[test]
fn arm_side_wrenches_agree_with_the_measured_contact_forces() {
    for (name, force_tolerance, moment_tolerance) in [
        ("paper_three_supports.toml", 1.7e-3, 1e-12),
        ("paper_two_robots.toml", 4.5e-3, 7.8e-4),
    ] {
        arm_side(name, force_tolerance, moment_tolerance);
    }
}

fn arm_side(name: &str, force_tolerance: f64, moment_tolerance: f64) {
    let (system, mut controller, mut state, mut plant, dt) = on_rapier_with_controller(name);
    let mut data: Vec<Data> = system.arms.iter().map(|a| Data::new(&a.model)).collect();
    let (mut worst_f, mut worst_m, mut scale_f, mut scale_m) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for step in 0..1000 {
        let cmd = controller.tick(&state);
        let measured = plant.step(&cmd.torques, dt).unwrap().contacts.clone();
        let next = plant.state().clone();
        for (j, arm) in system.arms.iter().enumerate() {
            let n = arm.model.nq();
            let a: Vec<f64> = (0..n)
                .map(|k| (next.v[j][k] - state.v[j][k]) / dt)
                .collect();
            let free = core_::rnea(&arm.model, &mut data[j], &state.q[j], &state.v[j], &a)
                .unwrap()
                .to_vec();
            core_::jacobian(&arm.model, &mut data[j], &state.q[j]).unwrap();
            let jt = nalgebra::DMatrix::from_fn(n, 6, |r, c| data[j].jacobian[(c, r)]);
            let residual =
                nalgebra::DVector::from_iterator(n, (0..n).map(|k| cmd.torques[j][k] - free[k]));
            let rigid = !arm.contact_model.is_frictional();
            // τ − RNEA = Jᵀ w; for a point contact w = [f; 0], least squares over the joints.
            let w = if rigid {
                jt.clone()
                    .lu()
                    .solve(&residual)
                    .expect("a 6-joint arm's Jacobian away from singularities")
            } else {
                let jf = jt.columns(0, 3).into_owned();
                let f = (jf.transpose() * &jf)
                    .lu()
                    .solve(&(jf.transpose() * &residual))
                    .unwrap();
                nalgebra::DVector::from_iterator(6, f.iter().copied().chain([0.0; 3]))
            };
            if step > 10 {
                let c = &measured[j].force;
                worst_f = worst_f.max((w.rows(0, 3) - c.fixed_rows::<3>(0)).norm());
                scale_f = scale_f.max(c.fixed_rows::<3>(0).norm());
                if rigid {
                    worst_m = worst_m.max((w.rows(3, 3) - c.fixed_rows::<3>(3)).norm());
                    scale_m = scale_m.max(c.fixed_rows::<3>(3).norm());
                }
            }
        }
        state = next;
    }
    eprintln!("{name}: arm-side force {worst_f:.3e} N of {scale_f:.2} N; moment {worst_m:.3e} N·m of {scale_m:.3} N·m");
    assert!(worst_f < force_tolerance, "{name}: {worst_f}");
    assert!(worst_m < moment_tolerance, "{name}: {worst_m}");
}
