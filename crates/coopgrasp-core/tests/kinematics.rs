//! Kinematics cross-checks: Jacobians against finite differences of FK, IK round trips, and the
//! MDH convention of seed eq. 1 against an independent 4×4 product.
mod common;
use common::{axpy, for_random_configurations, robots, Rng};
use coopgrasp_core::{self as cg, Data, IkSettings};
use nalgebra::{Matrix4, Vector3, Vector6};

fn twist_fd(model: &cg::Model, data: &mut Data, q: &[f64], v: &[f64], h: f64) -> Vector6<f64> {
    let tp = cg::forward_kinematics(model, data, &axpy(q, v, h)).unwrap();
    let tm = cg::forward_kinematics(model, data, &axpy(q, v, -h)).unwrap();
    let dp = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
    let dr = cg::spatial::log_rotation(&(tp.rotation.matrix() * tm.rotation.matrix().transpose()))
        / (2.0 * h);
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// `(x(h) − x(−h)) / 2h` at h = 1e-6: the derivative of `x(s)` at s = 0.
fn central_difference(
    data: &mut Data,
    mut x: impl FnMut(f64, &mut Data) -> Vector6<f64>,
) -> Vector6<f64> {
    let h = 1e-6;
    (x(h, data) - x(-h, data)) / (2.0 * h)
}

/// `value` (named `what`) equals the finite difference `fd` to 1e-6 relative.
fn assert_matches_difference(name: &str, what: &str, value: &Vector6<f64>, fd: &Vector6<f64>) {
    assert!(
        (value - fd).norm() < 1e-6 * (1.0 + fd.norm()),
        "{name}: {what}={value} fd={fd}"
    );
}

#[test]
fn jacobian_times_velocity_is_the_derivative_of_fk() {
    for_random_configurations(11, 100, |name, model, data, rng, q| {
        let v = rng.vector(model.nq(), -1.0, 1.0);
        cg::jacobian(model, data, &q).unwrap();
        let jv = data.jacobian() * nalgebra::DVector::from_vec(v.clone());
        let fd = twist_fd(model, data, &q, &v, 1e-6);
        assert!(
            (Vector6::from_iterator(jv.iter().copied()) - fd).norm() < 1e-7,
            "{name}: Jv={jv} fd={fd}"
        );
    });
}

#[test]
fn jacobian_drift_is_the_derivative_of_jacobian_times_velocity() {
    for_random_configurations(12, 100, |name, model, data, rng, q| {
        let v = rng.vector(model.nq(), -1.0, 1.0);
        let drift = cg::jacobian_drift(model, data, &q, &v).unwrap();
        let fd = central_difference(data, |s, data| {
            cg::jacobian(model, data, &axpy(&q, &v, s)).unwrap();
            let jv = data.jacobian() * nalgebra::DVector::from_vec(v.clone());
            Vector6::from_iterator(jv.iter().copied())
        });
        assert_matches_difference(name, "drift", &drift, &fd);
    });
}

#[test]
fn analytic_jacobian_is_the_derivative_of_position_and_rpy() {
    let mut rng = Rng::new(13);
    for (name, model) in robots() {
        let mut data = Data::new(&model);
        let mut checked = 0;
        while checked < 100 {
            let q = rng.configuration(&model);
            let tool = cg::forward_kinematics(&model, &mut data, &q).unwrap();
            let rpy = cg::rpy::rpy_from_rotation(tool.rotation.matrix());
            if rpy[1].cos() < 0.2 || rpy[0].abs() > 3.0 || rpy[2].abs() > 3.0 {
                continue; // stay away from the singularity and the ±π wrap of φ, ψ
            }
            checked += 1;
            cg::analytic_jacobian_rpy(&model, &mut data, &q, 1e-6).unwrap();
            let ja = data.analytic_jacobian().into_owned();
            let v = rng.vector(model.nq(), -1.0, 1.0);
            let fd = central_difference(&mut data, |s, data| {
                let t = cg::forward_kinematics(&model, data, &axpy(&q, &v, s)).unwrap();
                let r = cg::rpy::rpy_from_rotation(t.rotation.matrix());
                Vector6::new(
                    t.translation.x,
                    t.translation.y,
                    t.translation.z,
                    r[0],
                    r[1],
                    r[2],
                )
            });
            let jv = &ja * nalgebra::DVector::from_vec(v.clone());
            let jv = Vector6::from_iterator(jv.iter().copied());
            assert_matches_difference(name, "Ja v", &jv, &fd);
        }
    }
}

#[test]
fn analytic_jacobian_refuses_the_rpy_singularity() {
    // A pose with pitch exactly π/2: the paper arm's tool pointing straight down.
    let rz = cg::rpy::rpy_rates_from_angular_velocity(
        Vector3::new(0.3, std::f64::consts::FRAC_PI_2, 0.1),
        1e-6,
    );
    match rz {
        Err(cg::Error::RpySingularity { pitch, .. }) => {
            assert!((pitch - std::f64::consts::FRAC_PI_2).abs() < 1e-15)
        }
        other => panic!("expected a singularity error, got {other:?}"),
    }
    // Away from it, Ω_r is the inverse of E.
    let angles = Vector3::new(0.7, -0.4, 1.9);
    let omega = cg::rpy::rpy_rates_from_angular_velocity(angles, 1e-6).unwrap();
    let e = cg::rpy::angular_velocity_from_rpy_rates(angles);
    assert!((omega * e - nalgebra::Matrix3::identity()).norm() < 1e-12);
    // And rpy_from_rotation inverts rotation_from_rpy (seed eq. 5).
    let r = cg::rpy::rotation_from_rpy(angles);
    assert!((cg::rpy::rpy_from_rotation(&r) - angles).norm() < 1e-12);
}

#[test]
fn ik_round_trips() {
    let mut rng = Rng::new(14);
    let settings = IkSettings::default();
    for (name, model) in robots() {
        let mut data = Data::new(&model);
        let mut solved = 0;
        for _ in 0..100 {
            let q = rng.configuration(&model);
            let target = cg::forward_kinematics(&model, &mut data, &q).unwrap();
            // Seed near the answer for the numerical solver; anywhere for the closed form.
            let seed: Vec<f64> = if cg::IkMethod::for_model(&model).is_closed_form() {
                rng.configuration(&model)
            } else {
                q.iter().map(|x| x + rng.uniform(-0.3, 0.3)).collect()
            };
            let sol = cg::ik(&model, &mut data, &target, &seed, &settings)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let reached = cg::forward_kinematics(&model, &mut data, &sol.q).unwrap();
            assert!(
                (reached.translation.vector - target.translation.vector).norm() < 1e-9,
                "{name}"
            );
            assert!(
                cg::spatial::log_rotation(
                    &(reached.rotation.matrix().transpose() * target.rotation.matrix())
                )
                .norm()
                    < 1e-9,
                "{name}"
            );
            for (x, j) in sol.q.iter().zip(model.joints()) {
                assert!(
                    *x >= j.limits.lower - 1e-12 && *x <= j.limits.upper + 1e-12,
                    "{name}: limit"
                );
            }
            solved += 1;
        }
        assert_eq!(solved, 100);
    }
}

#[test]
fn paper_arm_closed_form_returns_every_branch_and_the_nearest() {
    let model = cg::paper_arm();
    let mut data = Data::new(&model);
    let q = [0.4, 0.3, 0.5, 0.6, 0.9, -0.7];
    let target = cg::forward_kinematics(&model, &mut data, &q).unwrap();
    let closed_form = cg::PaperArmIk::for_model(&model).expect("the paper arm is recognised");
    assert_eq!(closed_form, cg::PaperArmIk::at(cg::Pose::identity()));
    let branches = closed_form.branches(&model, &mut data, &target, &q);
    assert_eq!(branches.len(), 4);
    for b in &branches {
        let t = cg::forward_kinematics(&model, &mut data, b).unwrap();
        assert!((t.translation.vector - target.translation.vector).norm() < 1e-12);
        assert!((t.rotation.matrix() - target.rotation.matrix()).norm() < 1e-12);
    }
    // The wrist-flipped branch is chosen when the seed is near it.
    let flipped = branches.iter().find(|b| (b[4] + 0.9).abs() < 1e-9).unwrap();
    let sol = cg::ik(&model, &mut data, &target, flipped, &IkSettings::default()).unwrap();
    assert!((sol.q[4] + 0.9).abs() < 1e-9, "{:?}", sol.q);
    let sol = cg::ik(&model, &mut data, &target, &q, &IkSettings::default()).unwrap();
    assert!(common::max_abs_diff(&sol.q, &q) < 1e-9);
}

#[test]
fn the_closed_form_is_chosen_for_the_paper_arm_only() {
    use cg::InverseKinematics;
    let base = cg::Pose::from_parts(
        nalgebra::Translation3::new(0.3, -0.2, 0.1),
        nalgebra::Rotation3::from_euler_angles(0.0, 0.0, 0.7),
    );
    // Built at the base, or moved there afterwards: the same closed form.
    for model in [cg::paper_arm_at(base), cg::paper_arm().with_base(base)] {
        let ik = cg::PaperArmIk::for_model(&model).expect("recognised");
        assert!(
            (ik.geometry.world_from_base.to_homogeneous() - base.to_homogeneous())
                .abs()
                .max()
                < 1e-15
        );
        let mut data = Data::new(&model);
        let q = [0.4, 0.3, 0.5, 0.6, 0.9, -0.7];
        let target = cg::forward_kinematics(&model, &mut data, &q).unwrap();
        let seed = [0.0; 6];
        let sol = ik
            .solve(
                &model,
                &mut data,
                cg::IkRequest {
                    target: &target,
                    seed: &seed,
                    settings: &IkSettings::default(),
                },
            )
            .unwrap();
        assert_eq!(sol.iterations, 0, "closed form");
        assert_eq!(
            cg::ik(&model, &mut data, &target, &seed, &IkSettings::default()).unwrap(),
            sol
        );
    }
    for (name, model) in robots().into_iter().filter(|(n, _)| *n != "paper_arm") {
        assert!(cg::PaperArmIk::for_model(&model).is_none(), "{name}");
        assert_eq!(
            cg::IkMethod::for_model(&model),
            cg::IkMethod::DampedLeastSquares
        );
    }
}

#[test]
fn unreachable_targets_are_errors_with_the_residual() {
    for (name, model) in robots() {
        let mut data = Data::new(&model);
        let q = vec![0.1; model.nq()];
        let mut target = cg::forward_kinematics(&model, &mut data, &q).unwrap();
        target.translation.vector += Vector3::new(10.0, 0.0, 0.0); // far outside any workspace
        match cg::ik(&model, &mut data, &target, &q, &IkSettings::default()) {
            Err(cg::IkError::Unreachable {
                position_residual,
                best,
                ..
            }) => {
                assert!(
                    position_residual > 5.0,
                    "{name}: residual {position_residual}"
                );
                let reached = cg::forward_kinematics(&model, &mut data, &best).unwrap();
                let actual = (reached.translation.vector - target.translation.vector).norm();
                assert!(
                    (actual - position_residual).abs() < 1e-6,
                    "{name}: residual is the best's error"
                );
            }
            other => panic!("{name}: expected Unreachable, got {other:?}"),
        }
    }
}

/// Seed eq. 1 written out independently as a product of 4×4 homogeneous matrices.
#[test]
fn mdh_follows_khalil_kleinfinger_order() {
    use cg::mdh::{MdhBuilder, MdhJoint, Sigma};
    // The elementary homogeneous transforms: a rotation by `a` in the plane of axes i → j, a
    // translation by `t` along axis i.
    let rotation = |a: f64, i: usize, j: usize| {
        let mut m = Matrix4::identity();
        m[(i, i)] = a.cos();
        m[(i, j)] = -a.sin();
        m[(j, i)] = a.sin();
        m[(j, j)] = a.cos();
        m
    };
    let translation = |t: f64, i: usize| {
        let mut m = Matrix4::identity();
        m[(i, 3)] = t;
        m
    };
    let rz = |a: f64| rotation(a, 0, 1);
    let rx = |a: f64| rotation(a, 1, 2);
    let tz = |t: f64| translation(t, 2);
    let tx = |t: f64| translation(t, 0);
    let rows = [
        (Sigma::Revolute, 0.3, 0.2, 0.5, 0.1, 0.7, 0.4),
        (Sigma::Prismatic, -0.2, 0.1, -1.1, 0.3, 0.2, 0.25),
        (Sigma::Fixed, 0.1, 0.05, 0.3, 0.0, -0.4, 0.1),
        (Sigma::Revolute, 0.0, 0.0, 1.5707963, 0.2, -0.3, 0.0),
    ];
    let mut b = MdhBuilder::new("t");
    for (k, &(s, g, bb, a, d, th, r)) in rows.iter().enumerate() {
        b = b.joint(
            MdhJoint::new(&format!("j{k}"), s)
                .geometry(g, bb, a, d, th, r)
                .body(
                    1.0,
                    Vector3::new(0.1, 0.0, 0.0),
                    nalgebra::Matrix3::identity() * 0.01,
                ),
        );
    }
    let model = b.build().unwrap();
    assert_eq!(model.nq(), 3);
    let mut data = Data::new(&model);
    let q = [0.9, 0.15, -0.6];
    let tool = cg::forward_kinematics(&model, &mut data, &q).unwrap();
    let mut expected = Matrix4::identity();
    let mut k = 0;
    for &(s, g, bb, a, d, th, r) in &rows {
        let (th, r) = match s {
            Sigma::Revolute => (th + q[k], r),
            Sigma::Prismatic => (th, r + q[k]),
            Sigma::Fixed => (th, r),
        };
        if s != Sigma::Fixed {
            k += 1;
        }
        expected *= rz(g) * tz(bb) * rx(a) * tx(d) * rz(th) * tz(r);
    }
    assert!(
        (tool.to_homogeneous() - expected).abs().max() < 1e-14,
        "{}\n{}",
        tool.to_homogeneous(),
        expected
    );
}

#[test]
fn mdh_rejects_bad_parameters() {
    use cg::mdh::{MdhBuilder, MdhJoint, Sigma};
    let err = MdhBuilder::new("t")
        .joint(MdhJoint::new("shoulder", Sigma::Revolute).body(
            -1.0,
            Vector3::zeros(),
            nalgebra::Matrix3::zeros(),
        ))
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "joint 0 (shoulder): mass must be non-negative"
    );
    let err = MdhBuilder::new("t")
        .joint(MdhJoint::new("a", Sigma::Revolute))
        .joint(MdhJoint::new("elbow", Sigma::Revolute).geometry(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0))
        .build()
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "joint 1 (elbow): geometry and inertia must be finite"
    );
    let err = MdhBuilder::new("t")
        .joint(MdhJoint::new("wrist", Sigma::Revolute).body(
            1.0,
            Vector3::zeros(),
            nalgebra::Matrix3::from_diagonal(&Vector3::new(0.3, 0.5, 0.01)),
        ))
        .build()
        .unwrap_err();
    assert!(err.to_string().contains("triangle inequality"), "{err}");
}

/// Mid-range seed (0 clamped into the limits), as a scenario without `q0` gets.
fn mid_seed(model: &cg::Model) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| 0.0f64.clamp(j.limits.lower, j.limits.upper))
        .collect()
}

fn assert_reaches(name: &str, model: &cg::Model, data: &mut Data, q: &[f64], target: &cg::Pose) {
    let reached = cg::forward_kinematics(model, data, q).unwrap();
    let dp = (reached.translation.vector - target.translation.vector).norm();
    let dr = cg::spatial::log_rotation(
        &(reached.rotation.matrix().transpose() * target.rotation.matrix()),
    )
    .norm();
    assert!(dp < 1e-9 && dr < 1e-9, "{name}: {dp:.2e} m, {dr:.2e} rad");
    for (x, j) in q.iter().zip(model.joints()) {
        assert!(
            *x >= j.limits.lower - 1e-12 && *x <= j.limits.upper + 1e-12,
            "{name}: limit"
        );
    }
}

#[test]
fn multi_start_ik_reaches_what_one_start_misses_on_the_seed_branch() {
    let mut rng = Rng::new(16);
    let one_start = IkSettings {
        starts: 1,
        ..IkSettings::default()
    };
    for (name, model) in [("ur5", common::ur5()), ("panda", common::panda())] {
        let mut data = Data::new(&model);
        let seed = mid_seed(&model);
        let mut missed = 0;
        for _ in 0..100 {
            let q = rng.configuration(&model);
            let target = cg::forward_kinematics(&model, &mut data, &q).unwrap();
            let request = cg::IkRequest {
                target: &target,
                seed: &seed,
                settings: &one_start,
            };
            missed += cg::ik_dls(&model, &mut data, request).is_err() as usize;
            let sol = cg::ik(&model, &mut data, &target, &seed, &IkSettings::default())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_reaches(name, &model, &mut data, &sol.q, &target);
            // On ±2π joints the answer is the turn nearest the seed (UR5: within π of 0).
            for ((x, s), j) in sol.q.iter().zip(&seed).zip(model.joints()) {
                if j.limits.upper - j.limits.lower >= 4.0 * std::f64::consts::PI - 1e-9 {
                    assert!(
                        (x - s).abs() <= std::f64::consts::PI + 1e-9,
                        "{name}: {x} vs {s}"
                    );
                }
            }
        }
        println!("{name}: one start from the mid seed missed {missed} of 100 targets");
        // Otherwise this test would not show what the restarts add.
        assert!(missed >= 10, "{name}: one start missed only {missed}");
    }
}

#[test]
fn multi_start_ik_finds_a_ur5_tool_turned_about_its_normal_and_reports_the_best_miss() {
    let model = common::ur5();
    let mut data = Data::new(&model);
    let seed = mid_seed(&model);
    let q = [0.3, -1.2, 1.4, -1.8, -1.57, 0.4];
    let turned = cg::forward_kinematics(&model, &mut data, &q).unwrap()
        * cg::Pose::from_parts(
            nalgebra::Translation3::identity(),
            nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        );
    let sol = cg::ik(&model, &mut data, &turned, &seed, &IkSettings::default()).unwrap();
    assert_reaches("ur5 turned", &model, &mut data, &sol.q, &turned);
    // Out of reach (3 m away): every start fails, and the error carries the best of them.
    let far = cg::Pose::from_parts(
        nalgebra::Translation3::new(3.0, 0.0, 0.5),
        nalgebra::Rotation3::identity(),
    );
    let one = cg::ik_dls(
        &model,
        &mut data,
        cg::IkRequest {
            target: &far,
            seed: &seed,
            settings: &IkSettings::default(),
        },
    );
    let many = cg::ik(&model, &mut data, &far, &seed, &IkSettings::default());
    match (one, many) {
        (
            Err(cg::IkError::Unreachable {
                position_residual: p1,
                ..
            }),
            Err(cg::IkError::Unreachable {
                position_residual: pm,
                best,
                ..
            }),
        ) => {
            assert!(pm <= p1 + 1e-12 && pm > 2.0, "{pm} vs {p1}");
            let reached = cg::forward_kinematics(&model, &mut data, &best).unwrap();
            let d = (reached.translation.vector - far.translation.vector).norm();
            assert!(
                (d - pm).abs() < 1e-9,
                "the residual is the best configuration's"
            );
        }
        other => panic!("expected two unreachable outcomes, got {other:?}"),
    }
}
