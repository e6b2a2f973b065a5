//! Force distribution against Clarabel on ≥ 1000 random grasps, with an independent constraint
//! checker, plus the paper's method on the paper's setting.
mod common;
use common::{vertical_force, Rng};
use coopgrasp_core::{
    self as cg, Contact, ContactModel, ForceSolver, FrictionModel, Grasp, Method, RobotTerms,
};
use nalgebra::{Matrix3, Vector3, Vector6};

/// A right-handed contact frame with z = `normal` and a random tangent.
fn frame(rng: &mut Rng, normal: Vector3<f64>) -> Matrix3<f64> {
    let helper = if normal.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = normal.cross(&helper).normalize();
    let t2 = normal.cross(&t1);
    let a = rng.uniform(0.0, std::f64::consts::TAU);
    let x = t1 * a.cos() + t2 * a.sin();
    let y = normal.cross(&x);
    Matrix3::from_columns(&[x, y, normal])
}

struct Case {
    grasp: Grasp,
    wrench: Vector6<f64>,
}

fn random_case(
    rng: &mut Rng,
    n: usize,
    model: ContactModel,
    friction: FrictionModel,
    with_robots: bool,
) -> Case {
    let half = Vector3::new(0.2, 0.15, 0.1);
    let mut contacts = Vec::new();
    for j in 0..n {
        // Faces: alternate ±x (a squeezing grasp), then ±y, and the bottom.
        let (axis, sign) = match j % 6 {
            0 => (0, 1.0),
            1 => (0, -1.0),
            2 => (1, 1.0),
            3 => (1, -1.0),
            4 => (2, -1.0),
            _ => (0, 1.0),
        };
        let mut p = Vector3::new(
            rng.uniform(-1.0, 1.0) * half.x,
            rng.uniform(-1.0, 1.0) * half.y,
            rng.uniform(-1.0, 1.0) * half.z,
        );
        p[axis] = sign * half[axis];
        let mut normal = Vector3::zeros();
        normal[axis] = -sign; // inward
        let mu = rng.uniform(0.15, 1.0);
        let model = match model {
            ContactModel::SoftFinger { .. } => ContactModel::SoftFinger {
                torsion: rng.uniform(0.005, 0.05),
            },
            m => m,
        };
        contacts.push(Contact {
            position: p,
            rotation: frame(rng, normal),
            model,
            mu,
        });
    }
    let mut grasp = Grasp::new(&contacts).unwrap();
    grasp.friction = friction;
    grasp.f_min = if rng.uniform(0.0, 1.0) < 0.3 {
        rng.uniform(0.0, 2.0)
    } else {
        0.0
    };
    if with_robots {
        for j in 0..n {
            let nq = 6;
            let mut r = RobotTerms::new(nq).unwrap();
            for c in 0..nq {
                for row in 0..6 {
                    r.jacobian[(row, c)] = rng.uniform(-1.0, 1.0);
                }
                r.tau_max[c] = rng.uniform(5.0, 60.0);
                r.tau_hat[c] = rng.uniform(-3.0, 3.0);
                r.weights[c] = rng.uniform(0.5, 2.0);
            }
            r.limit_total_torque = rng.uniform(0.0, 1.0) < 0.5;
            grasp.robots[j] = Some(r);
        }
    }
    let mass = rng.uniform(0.5, 5.0);
    let acc = Vector3::new(
        rng.uniform(-3.0, 3.0),
        rng.uniform(-3.0, 3.0),
        rng.uniform(-3.0, 3.0),
    );
    let f = (acc + Vector3::new(0.0, 0.0, 9.81)) * mass;
    let m = Vector3::new(
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
        rng.uniform(-1.0, 1.0),
    ) * rng.uniform(0.0, 2.0);
    Case {
        grasp,
        wrench: Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z),
    }
}

/// An independent check of a returned solution: equilibrium from the common-frame forces, and
/// every constraint re-derived from the contact-frame components.
fn check(case: &Case, d: &cg::Distribution, tol: f64, mu_scale_pyramid: bool) {
    let g = &case.grasp;
    let scale = 1.0 + case.wrench.norm();
    common::assert_normal_forces(g, d, tol * scale);
    if g.friction == FrictionModel::Cone {
        common::assert_within_cones(g, d, tol * scale);
    }
    for (j, c) in g.contacts.iter().enumerate() {
        let f = d.forces[j].fixed_rows::<3>(0).into_owned();
        let m = d.forces[j].fixed_rows::<3>(3).into_owned();
        let local = c.rotation.transpose() * f;
        let local_m = c.rotation.transpose() * m;
        match c.model {
            ContactModel::Rigid => {}
            ContactModel::SoftFingerCoupled { torsion } => {
                // The limit surface itself (what the inscribed pyramid and the cone keep inside).
                let use_ = (local.x.hypot(local.y) / c.mu).hypot(local_m.z / torsion);
                assert!(
                    use_ <= local.z + tol * scale,
                    "contact {j}: coupled surface"
                );
                assert!(local_m.x.abs() < tol * scale && local_m.y.abs() < tol * scale);
            }
            ContactModel::Point | ContactModel::SoftFinger { .. } => {
                if let FrictionModel::Pyramid { facets } = g.friction {
                    let mu_eff = if mu_scale_pyramid {
                        c.mu * (std::f64::consts::PI / facets as f64).cos()
                    } else {
                        c.mu
                    };
                    for i in 0..facets {
                        let a = std::f64::consts::TAU * i as f64 / facets as f64;
                        let v = local.x * a.cos() + local.y * a.sin() - mu_eff * local.z;
                        assert!(v <= tol * scale, "contact {j} facet {i}: {v}");
                    }
                }
                if let ContactModel::SoftFinger { torsion } = c.model {
                    assert!(
                        local_m.z.abs() <= torsion * local.z + tol * scale,
                        "contact {j}: torsion"
                    );
                    assert!(local_m.x.abs() < tol * scale && local_m.y.abs() < tol * scale);
                } else {
                    assert!(m.norm() < tol * scale);
                }
            }
        }
        if let Some(r) = &g.robots[j] {
            let jac = r.jacobian.columns(0, r.nq);
            let tau = jac.transpose() * d.forces[j];
            for k in 0..r.nq {
                let t = if r.limit_total_torque {
                    tau[k] + r.tau_hat[k]
                } else {
                    tau[k]
                };
                assert!(
                    t.abs() <= r.tau_max[k] + tol * scale,
                    "robot {j} joint {k}: {t} vs {}",
                    r.tau_max[k]
                );
            }
        }
    }
    common::assert_forces_balance(g, d, &case.wrench, tol * scale);
}

#[test]
fn active_set_and_exact_cone_agree_with_clarabel_on_random_grasps() {
    let mut rng = Rng::new(2026);
    let mut solver = Box::new(ForceSolver::new());
    solver.set_warm_start(false);
    let mut stats = [0usize; 4]; // optimal, infeasible, degenerate, total
    let models = [
        ContactModel::Point,
        ContactModel::SoftFinger { torsion: 0.02 },
        ContactModel::Rigid,
    ];
    let mut worst_rel: f64 = 0.0;
    for case_index in 0..1200 {
        let n = [2, 3, 4, 6][case_index % 4];
        let model = models[(case_index / 4) % 3];
        let cone = (case_index / 12) % 2 == 1;
        let friction = if cone {
            FrictionModel::Cone
        } else {
            FrictionModel::Pyramid {
                facets: [4, 8][(case_index / 24) % 2],
            }
        };
        let with_robots = (case_index / 48) % 2 == 1;
        let case = random_case(&mut rng, n, model, friction, with_robots);
        let ours_method = if cone {
            Method::ExactCone
        } else {
            Method::ActiveSet
        };
        let ours = solver
            .solve(&case.grasp, &case.wrench, ours_method)
            .unwrap();
        let reference = solver
            .solve(&case.grasp, &case.wrench, Method::Clarabel)
            .unwrap();
        let label = format!("case {case_index}: n={n} {model:?} {friction:?} robots={with_robots}: ours {} / clarabel {}", ours.status, reference.status);
        assert!(!matches!(ours.status, cg::Status::MaxIterations), "{label}");
        // Verdicts agree (degenerate counts as infeasible for Clarabel).
        assert_eq!(
            ours.status.is_optimal(),
            reference.status.is_optimal(),
            "{label}"
        );
        stats[3] += 1;
        match ours.status {
            cg::Status::Optimal => {
                stats[0] += 1;
                check(&case, &ours, 1e-8, true);
                let rel = (ours.objective - reference.objective).abs()
                    / reference.objective.abs().max(1.0);
                worst_rel = worst_rel.max(rel);
                assert!(
                    rel < 1e-6,
                    "{label}: objective {} vs {} (rel {rel:e})",
                    ours.objective,
                    reference.objective
                );
            }
            cg::Status::Infeasible { ref conflict } => {
                stats[1] += 1;
                assert!(
                    !conflict.is_empty(),
                    "{label}: an infeasible verdict names its constraints"
                );
            }
            cg::Status::DegenerateGrasp { .. } => stats[2] += 1,
            _ => panic!("{label}"),
        }
    }
    eprintln!("optimal {}, infeasible {}, degenerate {}, of {}; worst relative objective gap {worst_rel:e}", stats[0], stats[1], stats[2], stats[3]);
    // The generator must exercise both verdicts.
    assert!(stats[0] > 300 && stats[1] + stats[2] > 100, "{stats:?}");
}

/// Two point contacts squeezing an object along ±x (normals inwards), friction `mu`.
fn squeeze_contacts(mu: f64) -> [Contact; 2] {
    [
        Contact {
            position: Vector3::new(0.1, 0.0, 0.0),
            rotation: Matrix3::from_columns(&[Vector3::z(), Vector3::y(), -Vector3::x()]),
            model: ContactModel::Point,
            mu,
        },
        Contact {
            position: Vector3::new(-0.1, 0.0, 0.0),
            rotation: Matrix3::from_columns(&[Vector3::y(), Vector3::z(), Vector3::x()]),
            model: ContactModel::Point,
            mu,
        },
    ]
}

#[test]
fn two_point_contacts_are_rank_deficient_but_solvable() {
    // Squeeze an object between two point contacts on ±x: A has rank 5 (no moment about x).
    let contacts = squeeze_contacts(0.5);
    let grasp = Grasp::new(&contacts).unwrap();
    let mut solver = Box::new(ForceSolver::new());
    let w = vertical_force(9.81);
    let d = solver.solve(&grasp, &w, Method::ActiveSet).unwrap();
    assert!(d.status.is_optimal(), "{}", d.status);
    check(
        &Case {
            grasp: grasp.clone(),
            wrench: w,
        },
        &d,
        1e-9,
        true,
    );
    let c = solver.solve(&grasp, &w, Method::Clarabel).unwrap();
    assert!((d.objective - c.objective).abs() < 1e-6 * c.objective);
    // The minimum-norm distribution has no squeeze: it breaks the cones.
    let mn = solver.solve(&grasp, &w, Method::MinNorm).unwrap();
    assert!(
        matches!(
            mn.status,
            cg::Status::NotApplicable(cg::NotApplicable::ConstraintViolated { .. })
        ),
        "{}",
        mn.status
    );
    assert!(mn.friction_utilisation[0] > 1.0);
    // A moment about the line through the contacts cannot be produced at all.
    let w = Vector6::new(0.0, 0.0, 9.81, 0.3, 0.0, 0.0);
    let d = solver.solve(&grasp, &w, Method::ActiveSet).unwrap();
    match d.status {
        cg::Status::DegenerateGrasp { unproducible } => assert!(
            (unproducible - Vector6::new(0.0, 0.0, 0.0, 0.3, 0.0, 0.0)).norm() < 1e-9,
            "{unproducible}"
        ),
        ref s => panic!("expected degenerate, got {s}"),
    }
    assert!(
        d.status.to_string().contains("M = [3.0000e-1,"),
        "{}",
        d.status
    );
}

#[test]
fn infeasible_reasons_name_the_constraints() {
    // One contact on the bottom, lifting is fine; pulling sideways beyond μ is not.
    let contacts = [Contact {
        position: Vector3::new(0.0, 0.0, -0.1),
        rotation: Matrix3::identity(),
        model: ContactModel::Point,
        mu: 0.3,
    }];
    let grasp = Grasp::new(&contacts).unwrap();
    let mut solver = Box::new(ForceSolver::new());
    // F_x = 10 N with F_z = 10 N at μ = 0.3: outside the cone (the wrench has no moment issue
    // because the moment M = p × F is supplied consistently).
    let f = Vector3::new(10.0, 0.0, 10.0);
    let m = Vector3::new(0.0, 0.0, -0.1).cross(&f);
    let w = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
    let d = solver.solve(&grasp, &w, Method::ActiveSet).unwrap();
    assert_eq!(d.status.name(), "infeasible");
    assert!(
        d.status.to_string().contains("contact 1 friction facet 1"),
        "{}",
        d.status
    );
    // A torque limit too low for the wrench.
    let contacts = squeeze_contacts(0.8);
    let mut grasp = Grasp::new(&contacts).unwrap();
    let mut robot = RobotTerms::new(1).unwrap();
    robot.jacobian[(2, 0)] = 1.0; // the joint lifts the contact point along z
    robot.tau_max[0] = 1.0;
    // Moment balance splits the weight equally, so robot 1's limit alone is a certificate.
    grasp.robots[0] = Some(robot);
    let d = solver
        .solve(&grasp, &vertical_force(9.81), Method::ActiveSet)
        .unwrap();
    assert_eq!(d.status.to_string(), "infeasible: no force distribution satisfies the equilibrium together with robot 1 joint 1 upper torque");
    // Clarabel agrees on the verdict.
    assert!(solver
        .solve(&grasp, &vertical_force(9.81), Method::Clarabel)
        .unwrap()
        .status
        .is_infeasible());
}

#[test]
fn bad_input_is_an_error() {
    let ok = Contact {
        position: Vector3::zeros(),
        rotation: Matrix3::identity(),
        model: ContactModel::Point,
        mu: 0.5,
    };
    assert!(Grasp::<f64>::new(&[]).is_err());
    let err = Grasp::new(&[Contact { mu: 0.0, ..ok }]).unwrap_err();
    assert!(err.to_string().contains("mu must be positive"), "{err}");
    let err = Grasp::new(&[Contact {
        rotation: Matrix3::identity() * 2.0,
        ..ok
    }])
    .unwrap_err();
    assert!(err.to_string().contains("proper rotation"), "{err}");
    let grasp = Grasp::new(&[ok]).unwrap();
    let mut solver = Box::new(ForceSolver::new());
    let err = solver
        .solve(
            &grasp,
            &Vector6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0),
            Method::ActiveSet,
        )
        .unwrap_err();
    assert!(err.to_string().contains("wrench[0] is not finite"), "{err}");
}

#[test]
fn cached_reduction_gives_the_fresh_answer() {
    // Alternate between grasps (and between methods that bypass the reduction): a reused solver
    // must give exactly what a fresh one gives.
    let mut rng = Rng::new(99);
    let cases: Vec<Case> = (0..4)
        .map(|k| {
            random_case(
                &mut rng,
                [2, 3, 4, 6][k],
                ContactModel::Point,
                FrictionModel::Pyramid { facets: 4 },
                k % 2 == 1,
            )
        })
        .collect();
    let mut reused = Box::new(ForceSolver::new());
    reused.set_warm_start(false);
    for round in 0..3 {
        for (i, case) in cases.iter().enumerate() {
            let method = [Method::ActiveSet, Method::Paper, Method::MinNorm][(round + i) % 3];
            // The second wrench on the same geometry hits the cache.
            for scale in [1.0, 0.9] {
                let w = case.wrench * scale;
                let got = reused.solve(&case.grasp, &w, method).unwrap();
                let mut fresh = Box::new(ForceSolver::new());
                fresh.set_warm_start(false);
                let want = fresh.solve(&case.grasp, &w, method).unwrap();
                assert_eq!(
                    got.status.name(),
                    want.status.name(),
                    "round {round} case {i}"
                );
                if let (
                    cg::Status::DegenerateGrasp { unproducible: a },
                    cg::Status::DegenerateGrasp { unproducible: b },
                ) = (&got.status, &want.status)
                {
                    assert!((a - b).norm() < 1e-9);
                }
                assert!(
                    (got.objective - want.objective).abs() <= 1e-9 * (1.0 + want.objective.abs()),
                    "round {round} case {i}"
                );
                for j in 0..case.grasp.contacts.len() {
                    assert!(
                        (got.forces[j] - want.forces[j]).norm() < 1e-9,
                        "round {round} case {i} contact {j}"
                    );
                }
            }
        }
    }
}

/// The prepared path (`ForceProblem`: validated and reduced once, the Jacobians and τ̂ changed
/// every third tick, the wrench every tick) gives what a fresh solver gives on the same grasp,
/// tick by tick, for the active set, the exact cone and the paper's method; reusing its rows,
/// Hessian and objective while the robot state is unchanged and refreshing only the torque
/// rows and the Hessian when it changes (the torque rows alone with the identity objective,
/// whose Hessian and factor are kept), it gives bit for bit what a twin prepared from scratch
/// for each tick's grasp gives; a bad robot state is an error that leaves the problem as it
/// was.
#[test]
fn prepared_problem_gives_the_fresh_answer_on_changing_jacobians_and_wrenches() {
    let mut rng = Rng::new(7);
    // The last three cases have torque limits just below what the optimum needs, so that the
    // torque rows (the part refreshed when the robot state changes) are active.
    // The last three have the identity objective (Q = I, p = 0): the prepared problem then
    // keeps its Hessian, and the QP its factor, across robot states.
    for (k, (n, method, torque_limited, identity)) in [
        (3, Method::ActiveSet, false, false),
        (3, Method::ExactCone, false, false),
        (4, Method::ActiveSet, false, false),
        (6, Method::ActiveSet, false, false),
        (3, Method::Paper, false, false),
        (3, Method::ActiveSet, true, false),
        (6, Method::ActiveSet, true, false),
        (3, Method::ExactCone, true, false),
        (3, Method::ActiveSet, true, true),
        (6, Method::ActiveSet, true, true),
        (3, Method::ExactCone, true, true),
    ]
    .into_iter()
    .enumerate()
    {
        let friction = if method == Method::ExactCone || method == Method::Paper {
            FrictionModel::Cone
        } else {
            FrictionModel::Pyramid { facets: 4 }
        };
        let settings = cg::Settings::builder().warm_start(false).build().unwrap();
        // A grasp that can carry its wrench (the first such draw: deterministic).
        let case = (0..1000)
            .map(|_| {
                let mut case = random_case(&mut rng, n, ContactModel::Point, friction, true);
                case.grasp.identity_objective = identity;
                if method == Method::Paper {
                    // The paper's setting: supports under the object, normals along z.
                    for (j, c) in case.grasp.contacts.iter_mut().enumerate() {
                        let a = std::f64::consts::TAU * j as f64 / 3.0 + rng.uniform(-0.3, 0.3);
                        c.position = Vector3::new(0.3 * a.cos(), 0.3 * a.sin(), -0.1);
                        c.rotation = Matrix3::identity();
                    }
                    case.grasp.f_min = 0.0;
                    case.wrench = Vector6::new(
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(10.0, 30.0),
                        rng.uniform(-0.3, 0.3),
                        rng.uniform(-0.3, 0.3),
                        rng.uniform(-0.1, 0.1),
                    );
                }
                case
            })
            .filter_map(|mut case| {
                if torque_limited {
                    // Limits on Jᵀf alone (τ̂ is redrawn as the arms move), 2 % below the
                    // torques the unlimited optimum needs.
                    for robot in case.grasp.robots.iter_mut().flatten() {
                        robot.limit_total_torque = false;
                    }
                    let mut probe = Box::new(ForceSolver::with_settings(settings));
                    let d = probe.solve(&case.grasp, &case.wrench, method).unwrap();
                    if !d.status.is_optimal() {
                        return None;
                    }
                    let peak = (0..n)
                        .flat_map(|j| d.torque_utilisation[j][..6].to_vec())
                        .fold(0.0, f64::max);
                    for robot in case.grasp.robots.iter_mut().flatten() {
                        for limit in robot.tau_max[..robot.nq].iter_mut() {
                            *limit *= 0.98 * peak;
                        }
                    }
                }
                Some(case)
            })
            .find(|case| {
                let mut probe = Box::new(ForceSolver::with_settings(settings));
                let d = probe.solve(&case.grasp, &case.wrench, method).unwrap();
                d.status.is_optimal()
            })
            .expect("a feasible grasp among 1000 draws");
        let mut prepared =
            Box::new(cg::ForceProblem::prepare(case.grasp.clone(), method, settings).unwrap());
        let mut at_a_torque_limit = 0;
        let mut grasp = case.grasp.clone();
        let mut optimal = 0;
        for tick in 0..100 {
            // Every third tick, move every arm a little: new Jacobians and τ̂.
            let moved = tick % 3 == 0;
            for j in 0..n {
                let robot = grasp.robots[j].as_mut().unwrap();
                // (drawn every tick, so that the cases see the same random stream as before)
                for c in 0..robot.nq {
                    for r in 0..6 {
                        let step =
                            if torque_limited { 0.002 } else { 0.01 } * rng.uniform(-1.0, 1.0);
                        if moved {
                            robot.jacobian[(r, c)] += step;
                        }
                    }
                    let hat = rng.uniform(-1.0, 1.0);
                    // (τ̂ enters the objective: where the limits are tight it is kept, so that
                    // the optimum stays at them)
                    if moved && !torque_limited {
                        robot.tau_hat[c] = hat;
                    }
                }
                let (jac, hat) = (robot.jacobian, robot.tau_hat);
                if moved {
                    prepared.set_robot_state(j, &jac, &hat[..robot.nq]).unwrap();
                }
            }
            // A twin prepared from scratch for this tick's grasp builds every row anew.
            let mut rebuilt =
                Box::new(cg::ForceProblem::prepare(grasp.clone(), method, settings).unwrap());
            // (smaller swings where the torque limits are tight, so that most ticks stay feasible)
            let swing = if torque_limited { 0.03 } else { 0.2 };
            let w = case.wrench * (1.0 + swing * (0.1 * tick as f64).sin());
            let mut fresh = Box::new(ForceSolver::with_settings(settings));
            let want = fresh.solve(&grasp, &w, method).unwrap();
            let got = prepared.solve(&w).unwrap();
            assert_eq!(
                got,
                rebuilt.solve(&w).unwrap(),
                "case {k} tick {tick}: reused and rebuilt robot terms differ"
            );
            // The same path but for G₀: the prepared reduction applies its cached A⁺ to W, a
            // fresh one solves the least squares (rounding apart: 1e-9, as for the solver's own
            // cache).
            assert_eq!(
                got.status.name(),
                want.status.name(),
                "case {k} tick {tick}"
            );
            assert!(
                (got.objective - want.objective).abs() <= 1e-9 * (1.0 + want.objective.abs()),
                "case {k} tick {tick}: {} vs {}",
                got.objective,
                want.objective
            );
            for j in 0..n {
                assert!(
                    (got.forces[j] - want.forces[j]).norm() <= 1e-9 * (1.0 + w.norm()),
                    "case {k} tick {tick} contact {j}"
                );
            }
            optimal += usize::from(got.status.is_optimal());
            at_a_torque_limit += usize::from(
                got.status.is_optimal()
                    && (0..n).any(|j| {
                        got.torque_utilisation[j][..6]
                            .iter()
                            .any(|&u| u > 1.0 - 1e-9)
                    }),
            );
        }
        assert!(
            optimal > 50,
            "case {k}: only {optimal} optimal ticks: the comparison is weak"
        );
        if torque_limited {
            assert!(
                at_a_torque_limit > 50,
                "case {k}: only {at_a_torque_limit} optimal ticks at a torque limit"
            );
        }
    }
    // A bad state is refused, naming it, and changes nothing.
    let case = random_case(
        &mut rng,
        3,
        ContactModel::Point,
        FrictionModel::Pyramid { facets: 4 },
        true,
    );
    let mut prepared = Box::new(
        cg::ForceProblem::prepare(
            case.grasp.clone(),
            Method::ActiveSet,
            cg::Settings::default(),
        )
        .unwrap(),
    );
    let before = prepared.solve(&case.wrench).unwrap().clone();
    let mut bad = case.grasp.robots[1].as_ref().unwrap().jacobian;
    bad[(0, 0)] = f64::NAN;
    let nq = case.grasp.robots[1].as_ref().unwrap().nq;
    let e = prepared
        .set_robot_state(1, &bad, &vec![0.0; nq])
        .unwrap_err();
    assert!(
        e.to_string().contains("robot Jacobian must be finite"),
        "{e}"
    );
    let e = prepared
        .set_robot_state(1, &bad, &[0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("tau_hat"), "{e}");
    let e = prepared
        .solve(&Vector6::new(f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert!(e.to_string().contains("wrench[0] is not finite"), "{e}");
    prepared.reset();
    assert_eq!(prepared.solve(&case.wrench).unwrap().forces, before.forces);
}

/// Finite input whose solution overflows (a wrench of 1e300) is a `solver_failed` status naming
/// the overflow, never an "optimal" result with a NaN objective.
#[test]
fn an_overflowing_solution_is_reported_not_returned() {
    let mut rng = Rng::new(3);
    let case = random_case(
        &mut rng,
        3,
        ContactModel::Point,
        FrictionModel::Pyramid { facets: 4 },
        false,
    );
    let w = Vector6::new(1e300, 1e300, 1e300, 0.0, 0.0, 0.0);
    for method in [Method::MinNorm, Method::ActiveSet, Method::Paper] {
        let d = ForceSolver::new().solve(&case.grasp, &w, method).unwrap();
        assert!(
            !d.status.is_optimal() && d.objective.is_finite(),
            "{method}: {} (objective {})",
            d.status,
            d.objective
        );
        if d.status.name() == "solver_failed" {
            assert!(d.status.to_string().contains("overflowed"), "{}", d.status);
        }
    }
}

#[test]
fn a_negligible_unproducible_moment_is_projected_away_and_reported() {
    // The squeeze: no moment about x (the line through the contacts) can be produced. A wrench
    // with 1e-7 N·m of it, plus a producible moment about y and z.
    let contacts = squeeze_contacts(0.5);
    let grasp = Grasp::new(&contacts).unwrap();
    let w = Vector6::new(0.2, -0.1, 9.81, 1e-7, 0.05, -0.02);
    // Independently: the part of M along the contact line u is (M·u) u.
    let u = (contacts[0].position - contacts[1].position).normalize();
    let along = u * w.fixed_rows::<3>(3).dot(&u);
    let expected = Vector6::new(0.0, 0.0, 0.0, along.x, along.y, along.z);
    for method in [Method::ActiveSet, Method::ExactCone, Method::Clarabel] {
        // Default settings: 1e-7 N·m is beyond 1e-9·(1 + |W|) ≈ 1.1e-8: no forces (degenerate;
        // Clarabel, which does not reduce, says infeasible).
        let mut strict = Box::new(ForceSolver::new());
        let d = strict.solve(&grasp, &w, method).unwrap();
        assert!(d.status.is_infeasible(), "{method:?}: {}", d.status);
        // With the task's tolerance (1e-6 N, 1e-6 N·m): distributed, the moment reported.
        let settings = cg::Settings::builder()
            .unproducible_tolerance(1e-6, 1e-6)
            .build()
            .unwrap();
        let mut tolerant = Box::new(ForceSolver::with_settings(settings));
        let d = tolerant.solve(&grasp, &w, method).unwrap();
        assert!(d.status.is_optimal(), "{method:?}: {}", d.status);
        assert!(
            (d.unproducible - expected).norm() < 1e-12,
            "{method:?}: {}",
            d.unproducible
        );
        // The forces produce the rest, about the centre of mass (moments of point forces r × f).
        let mut produced = Vector6::zeros();
        for (c, f) in contacts.iter().zip(&d.forces) {
            let force = f.fixed_rows::<3>(0).into_owned();
            let moment = c.position.cross(&force);
            produced += Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        }
        assert!(
            (produced - (w - expected)).norm() < 1e-9,
            "{method:?}: {produced}"
        );
        // A moment the task notices (1e-4 N·m) stays a degenerate grasp.
        let w_big = Vector6::new(0.0, 0.0, 9.81, 1e-4, 0.0, 0.0);
        let d = tolerant.solve(&grasp, &w_big, method).unwrap();
        assert!(d.status.is_infeasible(), "{method:?}: {}", d.status);
        assert_eq!(d.unproducible, Vector6::zeros());
    }
    let bad = cg::Settings::builder()
        .unproducible_tolerance(-1.0, 0.0)
        .build();
    assert!(bad.unwrap_err().to_string().contains("unproducible_force"));
}

/// The column accessors the solver's hot path uses (`grasp_column`, `contact_wrench_column`)
/// are the columns of the full blocks, bit for bit, for every contact model.
#[test]
fn grasp_columns_are_the_blocks_columns() {
    let mut rng = Rng::new(11);
    for model in [
        ContactModel::Point,
        ContactModel::SoftFinger { torsion: 0.02 },
        ContactModel::SoftFingerCoupled { torsion: 0.02 },
        ContactModel::Rigid,
    ] {
        for _ in 0..50 {
            let case = random_case(
                &mut rng,
                4,
                model,
                FrictionModel::Pyramid { facets: 4 },
                false,
            );
            let g = &case.grasp;
            let mut unknowns = vec![0.0; g.unknowns()];
            for x in unknowns.iter_mut() {
                *x = rng.uniform(-5.0, 5.0);
            }
            let mut by_blocks = Vector6::zeros();
            for j in 0..g.contacts.len() {
                let (a, b) = (g.grasp_block(j), g.contact_wrench_map(j));
                for k in 0..g.contacts[j].model.dim() {
                    assert_eq!(g.grasp_column(j, k), a.column(k).into_owned(), "{model:?}");
                    assert_eq!(
                        g.contact_wrench_column(j, k),
                        b.column(k).into_owned(),
                        "{model:?}"
                    );
                    by_blocks += a.column(k) * unknowns[g.offset(j) + k];
                }
            }
            assert_eq!(g.wrench_of(&unknowns), by_blocks, "{model:?}");
        }
    }
}

/// The exact cone warm started along a slowly varying wrench (the cuts active at the last
/// solution carried over): every result meets the cones and equilibrium by the independent
/// check, agrees with Clarabel as closely as the cold solve does on the 1200 random grasps, and
/// the carried cuts save refinement rounds (a mutant that drops them fails the last assertion).
/// The cold solves' QP iterations are bounded too: the rounds with the cones' curvature
/// converge quadratically (measured 2800, 9989, 7664 iterations over the 200 ticks for n = 3,
/// 4, 6; the bounds are 15 % above. With the curvature's weight set to zero, n = 3 takes 9446,
/// which its bound rejects).
#[test]
fn warm_cutting_planes_along_a_trajectory_agree_with_clarabel_and_save_rounds() {
    let mut rng = Rng::new(23);
    for n in [3usize, 4, 6] {
        let case = (0..1000)
            .map(|_| random_case(&mut rng, n, ContactModel::Point, FrictionModel::Cone, true))
            .find(|case| {
                let mut probe = Box::new(ForceSolver::new());
                probe
                    .solve(&case.grasp, &case.wrench, Method::ExactCone)
                    .unwrap()
                    .status
                    .is_optimal()
            })
            .expect("a feasible grasp");
        let warm_settings = cg::Settings::default();
        assert!(warm_settings.warm_start());
        let cold_settings = cg::Settings::builder().warm_start(false).build().unwrap();
        let mut warm = Box::new(
            cg::ForceProblem::prepare(case.grasp.clone(), Method::ExactCone, warm_settings)
                .unwrap(),
        );
        let mut cold = Box::new(
            cg::ForceProblem::prepare(case.grasp.clone(), Method::ExactCone, cold_settings)
                .unwrap(),
        );
        let mut reference = Box::new(ForceSolver::new());
        let (mut warm_iterations, mut cold_iterations, mut worst_rel) = (0, 0, 0.0f64);
        for k in 0..200 {
            // 1 kHz samples of a slow motion: 2 % of the wrench, period 1 s.
            let t = k as f64 * 1e-3;
            let s = 1.0 + 0.02 * (std::f64::consts::TAU * t).sin();
            let wrench = Vector6::from_fn(|i, _| {
                case.wrench[i] * s + 0.01 * case.wrench.norm() * (t * (i + 1) as f64).cos()
            });
            let ticked = Case {
                grasp: case.grasp.clone(),
                wrench,
            };
            let label = format!("n={n} tick {k}");
            let w = warm.solve(&wrench).unwrap().clone();
            let c = cold.solve(&wrench).unwrap().clone();
            let r = reference
                .solve(&case.grasp, &wrench, Method::Clarabel)
                .unwrap();
            assert!(
                w.status.is_optimal() && c.status.is_optimal(),
                "{label}: {} / {}",
                w.status,
                c.status
            );
            assert!(r.status.is_optimal(), "{label}: clarabel {}", r.status);
            check(&ticked, &w, 1e-8, true);
            let rel = (w.objective - r.objective).abs() / r.objective.abs().max(1.0);
            worst_rel = worst_rel.max(rel);
            assert!(
                rel < 1e-6,
                "{label}: warm {} vs clarabel {} (rel {rel:e})",
                w.objective,
                r.objective
            );
            warm_iterations += w.iterations;
            cold_iterations += c.iterations;
        }
        eprintln!(
            "n={n}: QP iterations over 200 ticks warm {warm_iterations}, cold {cold_iterations}; worst relative objective gap to Clarabel {worst_rel:e}"
        );
        let cold_bound = match n {
            3 => 3200,
            4 => 11500,
            _ => 8800,
        };
        assert!(
            cold_iterations <= cold_bound,
            "n={n}: cold {cold_iterations} QP iterations (bound {cold_bound})"
        );
        // Measured: warm 1375, 4622, 6849 (1.1–2.2× fewer; docs/benchmarks.md); without the
        // carried cuts, equal.
        assert!(
            warm_iterations < cold_iterations,
            "n={n}: warm {warm_iterations} vs cold {cold_iterations}"
        );
    }
}
