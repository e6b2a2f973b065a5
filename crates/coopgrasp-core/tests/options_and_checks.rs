//! The typed options (names, parsing, serde), the validated solver settings, the one rotation
//! check, the shared Cholesky and the typed errors they report.
use coopgrasp_core::{
    self as cg, linalg, Contact, ContactKind, ContactModel, Distribution, Error, ForceSolver,
    FrictionKind, FrictionModel, Grasp, Method, Settings, Status,
};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector6};

#[test]
fn option_names_round_trip_and_unknown_names_list_the_valid_ones() {
    assert_eq!(
        Method::NAMES,
        ["active_set", "exact_cone", "paper", "min_norm", "clarabel"]
    );
    assert_eq!(FrictionKind::NAMES, ["pyramid", "cone"]);
    assert_eq!(
        ContactKind::NAMES,
        ["point", "soft", "soft_coupled", "rigid"]
    );
    for (m, name) in Method::ALL.iter().zip(Method::NAMES) {
        assert_eq!(m.to_string(), *name);
        assert_eq!(name.parse::<Method>().unwrap(), *m);
        let json = serde_json::to_string(m).unwrap();
        assert_eq!(json, format!("\"{name}\""));
        assert_eq!(serde_json::from_str::<Method>(&json).unwrap(), *m);
    }
    for (k, name) in ContactKind::ALL.iter().zip(ContactKind::NAMES) {
        assert_eq!(name.parse::<ContactKind>().unwrap(), *k);
        assert_eq!(serde_json::to_string(k).unwrap(), format!("\"{name}\""));
    }
    for (k, name) in FrictionKind::ALL.iter().zip(FrictionKind::NAMES) {
        assert_eq!(name.parse::<FrictionKind>().unwrap(), *k);
        assert_eq!(k.to_string(), *name);
    }
    // The bindings' historical alias is parsed, never written.
    assert_eq!("soft_finger".parse::<ContactKind>(), Ok(ContactKind::Soft));
    assert_eq!(
        serde_json::from_str::<ContactKind>("\"soft_finger\"").unwrap(),
        ContactKind::Soft
    );
    assert_eq!(ContactKind::Soft.to_string(), "soft");
    let e = "fast".parse::<Method>().unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown method; expected \"active_set\", \"exact_cone\", \"paper\", \"min_norm\" or \"clarabel\""
    );
    assert!("Cone".parse::<FrictionKind>().is_err(), "names are exact");
    assert!(serde_json::from_str::<Method>("\"ActiveSet\"").is_err());
}

#[test]
fn models_map_to_their_kinds_and_back() {
    for model in [
        ContactModel::Point,
        ContactModel::SoftFinger { torsion: 0.02 },
        ContactModel::Rigid,
    ] {
        assert_eq!(ContactModel::from_kind(model.kind(), 0.02), model);
    }
    for friction in [FrictionModel::Cone, FrictionModel::Pyramid { facets: 6 }] {
        assert_eq!(FrictionModel::from_kind(friction.kind(), 6), friction);
    }
    assert_eq!(Method::Paper.default_friction(), FrictionKind::Cone);
    assert_eq!(Method::ActiveSet.default_friction(), FrictionKind::Pyramid);
}

#[test]
fn settings_are_validated_naming_the_field() {
    assert_eq!(
        Settings::<f64>::builder().build().unwrap(),
        Settings::default()
    );
    let s = Settings::builder()
        .warm_start(false)
        .regularization(0.0)
        .tolerance(1e-6)
        .build()
        .unwrap();
    assert!(!s.warm_start() && s.regularization() == 0.0 && s.tolerance() == 1e-6);
    for (builder, field) in [
        (
            Settings::builder().regularization(f64::NAN),
            "regularization",
        ),
        (Settings::builder().regularization(-1e-9), "regularization"),
        (Settings::builder().tolerance(0.0), "tolerance"),
        (Settings::builder().tolerance(f64::INFINITY), "tolerance"),
    ] {
        match builder.build() {
            Err(e @ Error::InvalidSetting { field: f, .. }) => {
                assert_eq!(f, field);
                assert!(
                    e.to_string().starts_with(&format!("setting {field} = ")),
                    "{e}"
                );
            }
            other => panic!("{field}: {other:?}"),
        }
    }
}

#[test]
fn the_tolerance_setting_decides_what_is_producible() {
    // One point contact cannot produce a moment: a 1e-6 N·m moment is unproducible at the
    // default tolerance (1e-9 relative) and within a 1e-3 one.
    let grasp = Grasp::new(&[Contact {
        position: Vector3::zeros(),
        rotation: Matrix3::identity(),
        model: ContactModel::Point,
        mu: 0.5,
    }])
    .unwrap();
    let w = Vector6::new(0.0, 0.0, 1.0, 1e-6, 0.0, 0.0);
    let mut strict = ForceSolver::new();
    let d = strict.solve(&grasp, &w, Method::ActiveSet).unwrap();
    assert!(
        matches!(d.status, Status::DegenerateGrasp { .. }),
        "{}",
        d.status
    );
    let loose = Settings::<f64>::builder().tolerance(1e-3).build().unwrap();
    let mut loose = ForceSolver::with_settings(loose);
    let d = loose.solve(&grasp, &w, Method::ActiveSet).unwrap();
    assert!(d.status.is_optimal(), "{}", d.status);
    assert!((d.forces[0][2] - 1.0).abs() < 1e-12);
}

#[test]
fn solver_failures_are_a_typed_status_and_unsolved_is_the_empty_distribution() {
    let d = Distribution::<f64>::unsolved(2, Status::MaxIterations);
    assert_eq!(d.n_contacts, 2);
    assert_eq!(d.status, Status::MaxIterations);
    assert!(d.forces.iter().all(|f| f.norm() == 0.0));
    let failed = Status::<f64>::SolverFailed {
        reason: cg::SolverFailure::Clarabel("NumericalError"),
    };
    assert_eq!(failed.name(), "solver_failed");
    assert_eq!(
        failed.to_string(),
        "solver failed: Clarabel ended with status NumericalError"
    );
}

#[test]
fn rotations_are_checked_once_with_a_typed_defect() {
    use cg::error::RotationDefect;
    let check = |r: Matrix3<f64>| cg::spatial::check_rotation(&r, "r");
    assert!(check(Matrix3::identity()).is_ok());
    let slightly_off = Matrix3::identity() * (1.0 + 1e-8);
    assert!(
        check(slightly_off).is_ok(),
        "within the documented tolerance"
    );
    let defect = |r| match check(r) {
        Err(Error::NotARotation { what: "r", defect }) => defect,
        other => panic!("{other:?}"),
    };
    assert!(matches!(
        defect(Matrix3::identity() * 2.0),
        RotationDefect::NotOrthonormal { .. }
    ));
    assert!(matches!(
        defect(Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))),
        RotationDefect::Reflection { .. }
    ));
    let mut nan = Matrix3::identity();
    nan[(1, 2)] = f64::NAN;
    assert_eq!(defect(nan), RotationDefect::NonFinite);
    let e = check(Matrix3::identity() * 2.0).unwrap_err().to_string();
    assert!(e.contains("not a rotation matrix"), "{e}");
    // Homogeneous poses: the bottom row exactly [0, 0, 0, 1].
    assert!(cg::spatial::check_homogeneous(&Matrix4::<f64>::identity(), "pose").is_ok());
    let mut h = Matrix4::identity();
    h[(3, 0)] = 1e-3;
    assert!(matches!(
        cg::spatial::check_homogeneous(&h, "pose"),
        Err(Error::NotAHomogeneousPose { what: "pose", .. })
    ));
    // The IK target goes through the same check.
    let model = cg::paper_arm();
    let mut data = cg::Data::new(&model);
    let bad = cg::spatial::pose(Matrix3::identity() * 2.0, Vector3::zeros());
    let e = cg::ik(
        &model,
        &mut data,
        &bad,
        &[0.0; 6],
        &cg::IkSettings::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("target rotation is not a rotation matrix"),
        "{e}"
    );
}

#[test]
fn one_cholesky_reports_where_it_breaks_down() {
    let a = nalgebra::Matrix3::new(4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0);
    let mut l = a;
    linalg::cholesky_in_place(&mut l, 3, 0.0).unwrap();
    let mut x = [1.0f64, -2.0, 0.5];
    linalg::cholesky_solve_in_place(&l, 3, &mut x);
    let expected = a.cholesky().unwrap().solve(&Vector3::new(1.0, -2.0, 0.5));
    for i in 0..3 {
        assert!((x[i] - expected[i]).abs() < 1e-14);
    }
    let mut singular = [[1.0, 1.0], [1.0, 1.0]];
    let e = linalg::cholesky_in_place(&mut singular, 2, 0.0).unwrap_err();
    assert_eq!(e.index, 1);
    assert_eq!(e.pivot, 0.0);
    // A massless chain: forward dynamics names the matrix.
    let massless = cg::MdhBuilder::new("massless")
        .joint(cg::MdhJoint::new("j", cg::mdh::Sigma::Revolute))
        .build()
        .unwrap();
    let mut data = cg::Data::new(&massless);
    match cg::forward_dynamics(&massless, &mut data, &[0.0], &[0.0], &[1.0]) {
        Err(e @ Error::NotPositiveDefinite { index: 0, .. }) => {
            assert!(e.to_string().contains("mass matrix"), "{e}")
        }
        other => panic!("{other:?}"),
    }
}

/// The row-major Cholesky with kept reciprocals, its solve, the triangular inverse and the
/// interleaved dot product against nalgebra's own Cholesky and plain sums, on random
/// symmetric positive-definite matrices of every size up to 16 (the model plant's mass
/// matrices and constraint systems). Measured worst: 6.6e-16 (factor, relative to √|A|),
/// 4.9e-15 (solve, relative to |x|), 2.2e-16 (L·L⁻¹ − I).
#[test]
fn row_cholesky_inverse_and_dot_agree_with_nalgebra() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut worst_factor, mut worst_solve, mut worst_inverse) = (0.0f64, 0.0f64, 0.0f64);
    for n in 1..=16usize {
        for _ in 0..20 {
            let b = nalgebra::DMatrix::from_fn(n, n, |_, _| uniform());
            let a = &b * b.transpose() + nalgebra::DMatrix::identity(n, n) * 0.1;
            let rhs = nalgebra::DVector::from_fn(n, |_, _| uniform());
            let mut rows = [[0.0f64; 16]; 16];
            for i in 0..n {
                for j in 0..=i {
                    rows[i][j] = a[(i, j)];
                }
            }
            let mut reciprocal = [0.0; 16];
            linalg::cholesky_rows_in_place(&mut rows, n, 0.0, &mut reciprocal).unwrap();
            let reference = a.clone().cholesky().unwrap();
            let l = reference.l();
            let scale = a.norm();
            for i in 0..n {
                for j in 0..=i {
                    worst_factor = worst_factor.max((rows[i][j] - l[(i, j)]).abs() / scale.sqrt());
                }
                assert_eq!(reciprocal[i], 1.0 / rows[i][i]);
            }
            let mut x = [0.0; 16];
            x[..n].copy_from_slice(rhs.as_slice());
            linalg::cholesky_rows_solve_in_place(&rows, n, &reciprocal, &mut x);
            let expected = reference.solve(&rhs);
            let x_scale = expected.norm();
            for i in 0..n {
                worst_solve = worst_solve.max((x[i] - expected[i]).abs() / x_scale);
            }
            let mut inverse = [[0.0f64; 16]; 16];
            linalg::invert_lower_triangular(&rows, n, &reciprocal, &mut inverse);
            for i in 0..n {
                for j in 0..n {
                    let product: f64 = (0..n)
                        .filter(|&k| k <= i && j <= k)
                        .map(|k| rows[i][k] * inverse[k][j])
                        .sum();
                    let identity = if i == j { 1.0 } else { 0.0 };
                    worst_inverse = worst_inverse.max((product - identity).abs());
                }
            }
            let plain: f64 = (0..n).map(|k| b[(k, 0)] * b[(0, k)]).sum();
            let interleaved = linalg::dot_interleaved(
                b.column(0).as_slice(),
                b.transpose().column(0).as_slice(),
                n,
            );
            assert!((plain - interleaved).abs() <= 1e-14 * (1.0 + plain.abs()));
        }
    }
    eprintln!("factor {worst_factor:.1e}, solve {worst_solve:.1e}, inverse {worst_inverse:.1e}");
    assert!(worst_factor < 2e-15, "{worst_factor}");
    assert!(worst_solve < 2e-14, "{worst_solve}");
    assert!(worst_inverse < 1e-15, "{worst_inverse}");
    // The same failure rule as `cholesky_in_place`: where, and the pivot found.
    let mut singular = [[1.0, 0.0], [1.0, 1.0]];
    let mut reciprocal = [0.0; 2];
    let e = linalg::cholesky_rows_in_place(&mut singular, 2, 0.0, &mut reciprocal).unwrap_err();
    assert_eq!((e.index, e.pivot), (1, 0.0));
}
