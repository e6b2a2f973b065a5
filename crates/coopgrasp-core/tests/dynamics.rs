//! Dynamics cross-checks: algorithms against each other and against finite differences.
mod common;
#[path = "support/rk4.rs"]
mod rk4;
use common::{for_random_configurations, max_abs_diff, robots, Rng};
use coopgrasp_core::{self as cg, Data};
use nalgebra::{DMatrix, Vector6};
use rk4::rk4_step;

#[test]
fn crba_columns_equal_rnea_differences() {
    for_random_configurations(1, 100, |name, model, data, _, q| {
        let n = model.nq();
        let zero = vec![0.0; n];
        cg::crba(model, data, &q).unwrap();
        let m = data.mass_matrix().into_owned();
        let g = cg::rnea(model, data, &q, &zero, &zero).unwrap().to_vec();
        for i in 0..n {
            let mut e = zero.clone();
            e[i] = 1.0;
            let tau = cg::rnea(model, data, &q, &zero, &e).unwrap();
            for r in 0..n {
                let col = tau[r] - g[r];
                assert!(
                    (m[(r, i)] - col).abs() < 1e-10,
                    "{name}: M[{r},{i}]={} vs {col}",
                    m[(r, i)]
                );
            }
        }
    });
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for_random_configurations(2, 100, |name, model, data, rng, q| {
        cg::crba(model, data, &q).unwrap();
        let m = DMatrix::from_fn(model.nq(), model.nq(), |r, c| data.mass_matrix[(r, c)]);
        assert!(
            (&m - m.transpose()).abs().max() < 1e-14,
            "{name}: M not symmetric"
        );
        let eig = m.clone().symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "{name}: M not positive definite: {eig}");
        // And the quadratic form is twice the kinetic energy.
        let v = rng.vector(model.nq(), -2.0, 2.0);
        let vv = nalgebra::DVector::from_vec(v.clone());
        let ke = cg::kinetic_energy(model, data, &q, &v).unwrap();
        assert!(
            (0.5 * vv.dot(&(&m * &vv)) - ke).abs() < 1e-10 * (1.0 + ke),
            "{name}: ½vᵀMv ≠ KE"
        );
    });
}

#[test]
fn nonlinear_effects_and_gravity_are_rnea_special_cases() {
    for_random_configurations(3, 50, |name, model, data, rng, q| {
        let n = model.nq();
        let v = rng.vector(n, -2.0, 2.0);
        let zero = vec![0.0; n];
        let h = cg::rnea(model, data, &q, &v, &zero).unwrap().to_vec();
        let nle = cg::nonlinear_effects(model, data, &q, &v).unwrap().to_vec();
        assert!(max_abs_diff(&h, &nle) < 1e-12, "{name}");
        let g = cg::rnea(model, data, &q, &zero, &zero).unwrap().to_vec();
        let gt = cg::gravity_torques(model, data, &q).unwrap().to_vec();
        assert!(max_abs_diff(&g, &gt) < 1e-12, "{name}");
    });
}

#[test]
fn gravity_torques_are_the_gradient_of_potential_energy() {
    for_random_configurations(4, 30, |name, model, data, _, q| {
        let g = cg::gravity_torques(model, data, &q).unwrap().to_vec();
        for i in 0..model.nq() {
            let h = 1e-6;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[i] += h;
            qm[i] -= h;
            let d = (cg::potential_energy(model, data, &qp).unwrap()
                - cg::potential_energy(model, data, &qm).unwrap())
                / (2.0 * h);
            assert!(
                (d - g[i]).abs() < 1e-6 * (1.0 + g[i].abs()),
                "{name}: ∂U/∂q{i}={d} vs g={}",
                g[i]
            );
        }
    });
}

#[test]
fn tool_wrench_adds_jacobian_transpose_times_wrench() {
    for_random_configurations(5, 50, |name, model, data, rng, q| {
        let n = model.nq();
        let v = rng.vector(n, -1.0, 1.0);
        let a = rng.vector(n, -1.0, 1.0);
        let w = Vector6::from_vec(rng.vector(6, -10.0, 10.0));
        let plain = cg::rnea(model, data, &q, &v, &a).unwrap().to_vec();
        let with = cg::rnea_with_tool_wrench(model, data, &q, &v, &a, &w)
            .unwrap()
            .to_vec();
        cg::jacobian(model, data, &q).unwrap();
        let jtw = data.jacobian().transpose() * w;
        for i in 0..n {
            assert!(
                (with[i] - plain[i] - jtw[i]).abs() < 1e-10,
                "{name}: joint {i}"
            );
        }
    });
}

#[test]
fn forward_dynamics_inverts_rnea() {
    for_random_configurations(6, 50, |name, model, data, rng, q| {
        let n = model.nq();
        let v = rng.vector(n, -2.0, 2.0);
        let a = rng.vector(n, -2.0, 2.0);
        let tau = cg::rnea(model, data, &q, &v, &a).unwrap().to_vec();
        let a2 = cg::forward_dynamics(model, data, &q, &v, &tau)
            .unwrap()
            .to_vec();
        assert!(max_abs_diff(&a, &a2) < 1e-8, "{name}: {a:?} vs {a2:?}");
    });
}

/// Without gravity and torques, forward dynamics conserves kinetic energy (RK4, small step).
#[test]
fn forward_dynamics_conserves_energy_without_gravity() {
    let mut rng = Rng::new(7);
    for (name, model) in robots() {
        let model = model.with_gravity(nalgebra::Vector3::zeros());
        let n = model.nq();
        let mut data = Data::new(&model);
        let mut q = rng.configuration(&model);
        let mut v = rng.vector(n, -1.0, 1.0);
        let zero = vec![0.0; n];
        let e0 = cg::kinetic_energy(&model, &mut data, &q, &v).unwrap();
        let dt = 1e-3;
        let f = |q: &[f64], v: &[f64], data: &mut Data| {
            cg::forward_dynamics(&model, data, q, v, &zero)
                .unwrap()
                .to_vec()
        };
        for _ in 0..500 {
            rk4_step(&mut q, &mut v, dt, |q, v| f(q, v, &mut data));
        }
        let e1 = cg::kinetic_energy(&model, &mut data, &q, &v).unwrap();
        assert!(
            (e1 - e0).abs() < 1e-8 * e0.max(1e-3),
            "{name}: KE {e0} → {e1}"
        );
    }
}

#[test]
fn total_energy_is_conserved_with_gravity() {
    let mut rng = Rng::new(8);
    for (name, model) in robots() {
        let n = model.nq();
        let mut data = Data::new(&model);
        let mut q = rng.configuration(&model);
        let mut v = rng.vector(n, -0.5, 0.5);
        let zero = vec![0.0; n];
        let energy = |q: &[f64], v: &[f64], data: &mut Data| {
            cg::kinetic_energy(&model, data, q, v).unwrap()
                + cg::potential_energy(&model, data, q).unwrap()
        };
        let e0 = energy(&q, &v, &mut data);
        let dt = 5e-4;
        for _ in 0..1000 {
            // Semi-implicit Euler is symplectic: bounded energy error O(dt).
            let a = cg::forward_dynamics(&model, &mut data, &q, &v, &zero)
                .unwrap()
                .to_vec();
            for i in 0..n {
                v[i] += dt * a[i];
                q[i] += dt * v[i];
            }
        }
        let e1 = energy(&q, &v, &mut data);
        let scale = model.total_mass() * 9.81;
        assert!((e1 - e0).abs() < 1e-2 * scale, "{name}: E {e0} → {e1}");
    }
}

#[test]
fn dimension_and_nan_errors() {
    let model = cg::paper_arm();
    let mut data = Data::new(&model);
    let err = cg::rnea(&model, &mut data, &[0.0; 5], &[0.0; 6], &[0.0; 6]).unwrap_err();
    assert_eq!(
        err,
        cg::Error::Dimension {
            what: "q",
            expected: 6,
            got: 5
        }
    );
    assert_eq!(err.to_string(), "q: expected length 6, got 5");
    let mut v = [0.0; 6];
    v[3] = f64::NAN;
    let err = cg::rnea(&model, &mut data, &[0.0; 6], &v, &[0.0; 6]).unwrap_err();
    assert!(
        matches!(
            err,
            cg::Error::NonFinite {
                what: "v",
                index: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().starts_with("v[3] is not finite"));
}

#[test]
fn object_wrench_matches_newton_euler() {
    use nalgebra::{Matrix3, Vector3};
    let object = cg::RigidObject {
        mass: 2.0,
        inertia: Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, 0.3)),
    };
    let r = cg::rpy::rotation_from_rpy(Vector3::new(0.3, -0.2, 0.5));
    let g = Vector3::new(0.0, 0.0, -9.81);
    // At rest: the contacts carry the weight, no moment.
    let w = cg::object_wrench(
        &object,
        &r,
        &Vector3::zeros(),
        &Vector3::zeros(),
        &Vector3::zeros(),
        &g,
    );
    assert!((w - Vector6::new(0.0, 0.0, 19.62, 0.0, 0.0, 0.0)).norm() < 1e-12);
    // Moment = d/dt (I ω) by finite differences along a rotation at constant ω (I changes with R).
    let omega = Vector3::new(0.4, -0.7, 1.1);
    let w = cg::object_wrench(
        &object,
        &r,
        &Vector3::zeros(),
        &omega,
        &Vector3::zeros(),
        &g,
    );
    let h = 1e-6;
    let momentum = |t: f64| {
        let rt = nalgebra::Rotation3::from_scaled_axis(omega * t).matrix() * r;
        rt * object.inertia * rt.transpose() * omega
    };
    let dl = (momentum(h) - momentum(-h)) / (2.0 * h);
    assert!(
        (w.fixed_rows::<3>(3) - dl).norm() < 1e-6,
        "{} vs {dl}",
        w.fixed_rows::<3>(3)
    );
}

/// `dynamics_terms` (one kinematics pass) gives, bit for bit, what four of the five
/// algorithms give one by one — each checked against Pinocchio and finite differences
/// elsewhere —, and the drift `jacobian_drift` gives to rounding: it comes from RNEA's velocity
/// pass with gravity taken out. Measured worst 4.6e-16 of 1 + |J̇q̇| + |g|.
#[test]
fn dynamics_terms_equal_the_separate_algorithms_bit_for_bit() {
    let mut worst_drift = 0.0f64;
    for_random_configurations(41, 20, |name, model, data, rng, q| {
        let n = model.nq();
        let v: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let mut separate = Data::new(model);
        let tool = cg::forward_kinematics(model, &mut separate, &q).unwrap();
        cg::jacobian(model, &mut separate, &q).unwrap();
        let drift = cg::jacobian_drift(model, &mut separate, &q, &v).unwrap();
        cg::crba(model, &mut separate, &q).unwrap();
        let nle = cg::nonlinear_effects(model, &mut separate, &q, &v)
            .unwrap()
            .to_vec();
        let (tool_once, drift_once) = cg::dynamics_terms(model, data, &q, &v).unwrap();
        assert_eq!(tool_once.to_homogeneous(), tool.to_homogeneous(), "{name}");
        let scale = 1.0 + drift.norm() + model.gravity.norm();
        let off = (drift_once - drift).amax() / scale;
        worst_drift = worst_drift.max(off);
        assert!(off < 2e-15, "{name}: drift off by {off:.1e} of {scale:.1}");
        assert_eq!(data.jacobian, separate.jacobian, "{name}");
        assert_eq!(data.mass_matrix, separate.mass_matrix, "{name}");
        assert_eq!(&data.nle[..n], &nle[..], "{name}");
    });
    eprintln!("drift: worst {worst_drift:.1e} of 1 + |J̇q̇| + |g|");
    // The same checks of its input as the algorithms it replaces.
    let model = cg::paper_arm();
    let mut data = Data::new(&model);
    let e = cg::dynamics_terms(&model, &mut data, &[0.0; 5], &[0.0; 6]).unwrap_err();
    assert!(e.to_string().contains("q: expected length 6, got 5"), "{e}");
}

/// The `_from_placements` variants (the controller's: one kinematics pass per arm and tick)
/// give, bit for bit, what the full algorithms give after a `jacobian` at the same q.
#[test]
fn from_placements_variants_equal_the_full_algorithms_bit_for_bit() {
    for_random_configurations(43, 20, |name, model, data, rng, q| {
        let n = model.nq();
        let v: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.uniform(-5.0, 5.0)).collect();
        let w = Vector6::from_fn(|_, _| rng.uniform(-10.0, 10.0));
        let mut full = Data::new(model);
        let drift = cg::jacobian_drift(model, &mut full, &q, &v).unwrap();
        let tau = cg::rnea_with_tool_wrench(model, &mut full, &q, &v, &a, &w)
            .unwrap()
            .to_vec();
        cg::jacobian(model, data, &q).unwrap();
        let drift_placed = cg::jacobian_drift_from_placements(model, data, &v).unwrap();
        let tau_placed = cg::rnea_with_tool_wrench_from_placements(model, data, &v, &a, &w)
            .unwrap()
            .to_vec();
        assert_eq!(drift_placed, drift, "{name}");
        assert_eq!(tau_placed, tau, "{name}");
    });
    let model = cg::paper_arm();
    let mut data = Data::new(&model);
    let e = cg::rnea_with_tool_wrench_from_placements(
        &model,
        &mut data,
        &[0.0; 6],
        &[0.0; 5],
        &Vector6::zeros(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("a: expected length 6, got 5"), "{e}");
}
