//! Proves the hot paths allocate nothing after `Data::new`: a counting global allocator.
mod common;
use coopgrasp_core::{self as cg, Data};
#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::ALLOCATIONS;
use std::sync::atomic::Ordering;

#[test]
fn hot_paths_do_not_allocate() {
    for (name, model) in common::robots() {
        let n = model.nq();
        let mut data = Data::new(&model);
        // A configuration inside the limits.
        let mut q = [0.0; cg::MAX_DOF];
        for (x, j) in q.iter_mut().zip(model.joints()) {
            *x = 0.5 * (j.limits.lower.max(-3.0) + j.limits.upper.min(3.0)) + 0.1;
        }
        let v = [0.2; cg::MAX_DOF];
        let a = [-0.1; cg::MAX_DOF];
        let w = nalgebra::Vector6::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3);
        let target = cg::forward_kinematics(&model, &mut data, &q[..n]).unwrap();
        let mut seed = q;
        for x in seed.iter_mut() {
            *x += 0.05;
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..10 {
            cg::forward_kinematics(&model, &mut data, &q[..n]).unwrap();
            cg::jacobian(&model, &mut data, &q[..n]).unwrap();
            cg::jacobian_drift(&model, &mut data, &q[..n], &v[..n]).unwrap();
            cg::rnea(&model, &mut data, &q[..n], &v[..n], &a[..n]).unwrap();
            cg::rnea_with_tool_wrench(&model, &mut data, &q[..n], &v[..n], &a[..n], &w).unwrap();
            cg::crba(&model, &mut data, &q[..n]).unwrap();
            cg::nonlinear_effects(&model, &mut data, &q[..n], &v[..n]).unwrap();
            cg::gravity_torques(&model, &mut data, &q[..n]).unwrap();
            cg::forward_dynamics(&model, &mut data, &q[..n], &v[..n], &a[..n]).unwrap();
            let sol = cg::ik(
                &model,
                &mut data,
                &target,
                &seed[..n],
                &cg::IkSettings::default(),
            )
            .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(cg::IkMethod::for_model(&model).is_closed_form() || sol.iterations > 0);
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(after - before, 0, "{name}: {} allocations", after - before);
    }
}

#[test]
fn force_distribution_does_not_allocate() {
    use nalgebra::{Matrix3, Vector3, Vector6};
    // Three supports under the object (the paper's setting), with robots behind the contacts.
    let contacts: Vec<cg::Contact> = [
        Vector3::new(0.3, 0.0, -0.1),
        Vector3::new(-0.15, 0.26, -0.1),
        Vector3::new(-0.15, -0.26, -0.1),
    ]
    .iter()
    .map(|&position| cg::Contact {
        position,
        rotation: Matrix3::identity(),
        model: cg::ContactModel::Point,
        mu: 0.5,
    })
    .collect();
    let mut grasp = cg::Grasp::new(&contacts).unwrap();
    for j in 0..3 {
        let mut r = cg::RobotTerms::new(6).unwrap();
        for c in 0..6 {
            r.jacobian[(c, c)] = 1.0;
        }
        grasp.robots[j] = Some(r);
    }
    let mut solver = Box::new(cg::ForceSolver::new());
    let w = Vector6::new(0.5, -0.3, 20.0, 0.1, -0.2, 0.05);
    let methods = [
        (
            cg::Method::ActiveSet,
            cg::FrictionModel::Pyramid { facets: 4 },
        ),
        (
            cg::Method::MinNorm,
            cg::FrictionModel::Pyramid { facets: 4 },
        ),
        (cg::Method::ExactCone, cg::FrictionModel::Cone),
        (cg::Method::Paper, cg::FrictionModel::Cone),
    ];
    for (method, friction) in methods {
        grasp.friction = friction;
        solver.solve(&grasp, &w, method).unwrap(); // caches the reduction
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 0..10 {
            let d = solver
                .solve(&grasp, &(w * (1.0 + 0.01 * k as f64)), method)
                .unwrap();
            assert!(
                d.status.is_optimal() || method == cg::Method::MinNorm,
                "{method}: {}",
                d.status
            );
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{method}: {} allocations",
            after - before
        );
    }
    // A prepared exact cone, warm: the carried cuts and the new Jacobians allocate nothing.
    grasp.friction = cg::FrictionModel::Cone;
    let mut prepared = Box::new(
        cg::ForceProblem::prepare(
            grasp.clone(),
            cg::Method::ExactCone,
            cg::Settings::default(),
        )
        .unwrap(),
    );
    prepared.solve(&w).unwrap();
    let jacobian = grasp.robots[0].as_ref().unwrap().jacobian;
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..10 {
        prepared
            .set_robot_state(0, &(jacobian * (1.0 + 0.01 * k as f64)), &[0.0; 6])
            .unwrap();
        let d = prepared.solve(&(w * (1.0 + 0.01 * k as f64))).unwrap();
        assert!(d.status.is_optimal(), "warm exact cone: {}", d.status);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "warm exact cone: {} allocations",
        after - before
    );
}
