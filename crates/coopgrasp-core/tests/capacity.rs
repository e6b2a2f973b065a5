//! Capacities chosen by the user (`GraspOf<C, D>`, `ForceSolverOf<C, D, U, R>`, `DataOf<D>`,
//! `QpWorkspaceOf<N, M>`): a small capacity gives the default capacity's results bit for bit
//! (the arithmetic must not depend on the storage), a problem beyond a capacity is a typed
//! error naming it, and the sizes published in docs/embedded.md hold.
mod common;
use coopgrasp_core::{
    self as cg, Contact, ContactModel, DataOf, Distribution, DistributionOf, ForceProblem,
    ForceProblemOf, ForceSolver, ForceSolverOf, FrictionModel, Grasp, GraspOf, Method, RobotTerms,
    RobotTermsOf, Settings,
};
use nalgebra::{Matrix3, Vector3, Vector6};

/// The embedded example's capacity: three point contacts on 6-joint arms, 64 rows.
type SmallSolver = ForceSolverOf<3, 6, 9, 64>;
type SmallGrasp = GraspOf<3, 6>;
/// Room for the exact cone's cutting planes beside 36 torque rows.
type ConeSolver = ForceSolverOf<3, 6, 9, 192>;

fn contacts() -> Vec<Contact> {
    (0..3)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 3.0;
            Contact {
                position: Vector3::new(0.3 * a.cos(), 0.3 * a.sin(), -0.1),
                rotation: Matrix3::identity(),
                model: ContactModel::Point,
                mu: 0.5,
            }
        })
        .collect()
}

/// The same random robot terms into both capacities.
fn fill_robots(rng: &mut common::Rng, big: &mut Grasp, small: &mut SmallGrasp, tau_max: f64) {
    for j in 0..3 {
        let mut r = RobotTerms::new(6).unwrap();
        let mut s = RobotTermsOf::<6>::new(6).unwrap();
        for c in 0..6 {
            for row in 0..6 {
                let x = rng.uniform(-0.8, 0.8);
                r.jacobian[(row, c)] = x;
                s.jacobian[(row, c)] = x;
            }
            let hat = rng.uniform(-2.0, 2.0);
            r.tau_hat[c] = hat;
            s.tau_hat[c] = hat;
            r.tau_max[c] = tau_max;
            s.tau_max[c] = tau_max;
        }
        big.robots[j] = Some(r);
        small.robots[j] = Some(s);
    }
}

fn assert_same<const C: usize, const D: usize>(
    what: &str,
    big: &Distribution,
    small: &DistributionOf<C, D>,
) {
    assert_eq!(big.status, small.status, "{what}: status");
    assert_eq!(big.iterations, small.iterations, "{what}: iterations");
    assert_eq!(
        big.objective.to_bits(),
        small.objective.to_bits(),
        "{what}: objective"
    );
    assert_eq!(big.n_contacts, small.n_contacts);
    for j in 0..big.n_contacts {
        assert_eq!(
            big.contact_forces[j], small.contact_forces[j],
            "{what}: contact {j}"
        );
        assert_eq!(
            big.torques[j][..6],
            small.torques[j][..6],
            "{what}: torques {j}"
        );
    }
}

#[test]
fn small_capacities_give_the_default_results_bit_for_bit() {
    let mut rng = common::Rng::new(17);
    // One solver per method and capacity, so that both see the same warm-start history.
    let mut big_solvers: Vec<Box<ForceSolver>> =
        (0..4).map(|_| Box::new(ForceSolver::new())).collect();
    let mut small_solvers: Vec<Box<SmallSolver>> =
        (0..3).map(|_| Box::new(SmallSolver::new())).collect();
    let mut cone_solver = Box::new(ConeSolver::new());
    let mut compared = 0;
    let mut optimal = 0;
    for case in 0..40 {
        let mut big = Grasp::new(&contacts()).unwrap();
        let mut small = SmallGrasp::new(&contacts()).unwrap();
        // Every fourth case unlimited, the rest torque-limited (some binding).
        let tau_max = if case % 4 == 0 {
            f64::INFINITY
        } else {
            rng.uniform(3.0, 30.0)
        };
        fill_robots(&mut rng, &mut big, &mut small, tau_max);
        let w = Vector6::new(
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(5.0, 30.0),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.2, 0.2),
        );
        for (k, (method, friction)) in [
            (Method::ActiveSet, FrictionModel::Pyramid { facets: 4 }),
            (Method::MinNorm, FrictionModel::Pyramid { facets: 4 }),
            (Method::Paper, FrictionModel::Cone),
            (Method::ExactCone, FrictionModel::Cone),
        ]
        .into_iter()
        .enumerate()
        {
            big.friction = friction;
            small.friction = friction;
            let expected = big_solvers[k].solve(&big, &w, method).unwrap();
            let got = if method == Method::ExactCone {
                let cone = cone_solver.solve(&small, &w, method).unwrap();
                assert_same(&format!("case {case} {method}"), &expected, &cone);
                optimal += usize::from(expected.status.is_optimal());
                continue;
            } else {
                small_solvers[k].solve(&small, &w, method).unwrap()
            };
            assert_same(&format!("case {case} {method}"), &expected, &got);
            compared += 1;
            optimal += usize::from(expected.status.is_optimal());
        }
    }
    assert_eq!(compared, 120);
    assert!(
        optimal >= 100,
        "{optimal} of 160 optimal: the cases must exercise the solvers"
    );
}

#[test]
fn an_in_place_prepared_problem_equals_a_prepared_one() {
    let mut rng = common::Rng::new(5);
    let mut big = Grasp::new(&contacts()).unwrap();
    let mut small = SmallGrasp::new(&contacts()).unwrap();
    fill_robots(&mut rng, &mut big, &mut small, 12.0);
    let mut prepared = Box::new(
        ForceProblem::prepare(big.clone(), Method::ActiveSet, Settings::default()).unwrap(),
    );
    let mut in_place: Box<ForceProblemOf<3, 6, 9, 64>> = Box::new(ForceProblemOf::unprepared());
    // Unprepared: a typed error, not a panic or a zero result; so is preparing no contacts.
    let err = in_place
        .solve(&Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0))
        .unwrap_err();
    assert!(err.to_string().contains("reprepare"), "{err}");
    let err = in_place
        .reprepare(&SmallGrasp::empty(), Method::ActiveSet, Settings::default())
        .unwrap_err();
    assert!(err.to_string().contains("contacts"), "{err}");
    in_place
        .reprepare(&small, Method::ActiveSet, Settings::default())
        .unwrap();
    for k in 0..20 {
        let t = 0.05 * k as f64;
        // A moving robot state every other tick.
        if k % 2 == 1 {
            for j in 0..3 {
                let mut jac_big = big.robots[j].as_ref().unwrap().jacobian;
                let mut jac_small = small.robots[j].as_ref().unwrap().jacobian;
                jac_big[(0, 0)] += 0.01 * t;
                jac_small[(0, 0)] += 0.01 * t;
                let hat = [0.1 * t; 6];
                prepared.set_robot_state(j, &jac_big, &hat).unwrap();
                in_place.set_robot_state(j, &jac_small, &hat).unwrap();
            }
        }
        let w = Vector6::new(0.3 * t, -0.2, 19.6 + t, 0.1 * t, -0.05, 0.02);
        let expected = prepared.solve(&w).unwrap().clone();
        let got = in_place.solve(&w).unwrap();
        assert_same(&format!("tick {k}"), &expected, got);
    }
}

#[test]
fn a_problem_beyond_a_capacity_is_an_error_naming_it() {
    // A fourth contact into a 3-contact grasp.
    let mut four = contacts();
    four.push(four[0]);
    let err = SmallGrasp::new(&four).unwrap_err();
    assert!(err.to_string().contains("capacity"), "{err}");
    // A 7-joint robot into 6-joint terms.
    assert!(matches!(
        RobotTermsOf::<6>::new(7),
        Err(cg::Error::TooManyJoints { max: 6 })
    ));
    // Rows: an 8-facet pyramid with 36 torque rows needs 3 × 9 + 36 = 63 rows; 48 are too few.
    let mut rng = common::Rng::new(1);
    let mut big = Grasp::new(&contacts()).unwrap();
    let mut small = SmallGrasp::new(&contacts()).unwrap();
    fill_robots(&mut rng, &mut big, &mut small, 10.0);
    small.friction = FrictionModel::Pyramid { facets: 8 };
    let mut tight = Box::new(ForceSolverOf::<3, 6, 9, 48>::new());
    let w = Vector6::new(0.0, 0.0, 19.6, 0.0, 0.0, 0.0);
    let err = tight.solve(&small, &w, Method::ActiveSet).unwrap_err();
    assert!(
        matches!(err, cg::Error::CapacityExceeded { limit: 48, .. }),
        "{err}"
    );
    // Rows too few even for the friction rows: every method says so.
    let mut tiny = Box::new(ForceSolverOf::<3, 6, 9, 8>::new());
    for (method, friction) in [
        (Method::ActiveSet, FrictionModel::Pyramid { facets: 4 }),
        (Method::ExactCone, FrictionModel::Cone),
        (Method::Paper, FrictionModel::Cone),
    ] {
        small.friction = friction;
        let err = tiny.solve(&small, &w, method).unwrap_err();
        assert!(
            matches!(err, cg::Error::CapacityExceeded { limit: 8, .. }),
            "{method}: {err}"
        );
    }
    // Unknowns: a rigid grasp has 6 per contact; 9 are too few for two.
    let rigid: Vec<Contact> = contacts()
        .into_iter()
        .take(2)
        .map(|c| Contact {
            model: ContactModel::Rigid,
            ..c
        })
        .collect();
    let g = SmallGrasp::new(&rigid).unwrap();
    let err = SmallSolver::new()
        .solve(&g, &w, Method::ActiveSet)
        .unwrap_err();
    assert!(matches!(err, cg::Error::CapacityExceeded { .. }), "{err}");
    // Joints: a 6-joint workspace refuses the 7-joint Panda.
    let panda = common::panda();
    assert_eq!(panda.nq(), 7);
    assert!(matches!(
        DataOf::<6>::for_model(&panda),
        Err(cg::Error::TooManyJoints { max: 6 })
    ));
    let mut data = DataOf::<6>::new(&panda);
    // The accessors stay within the capacity (no panic before or after a refused call).
    assert_eq!(data.tau().len(), 6);
    assert!(matches!(
        data.set_model(&panda),
        Err(cg::Error::TooManyJoints { max: 6 })
    ));
    let q = [0.1; 7];
    assert!(matches!(
        cg::rnea(&panda, &mut data, &q, &q, &q),
        Err(cg::Error::TooManyJoints { max: 6 })
    ));
    assert!(matches!(
        cg::forward_kinematics(&panda, &mut data, &q),
        Err(cg::Error::TooManyJoints { max: 6 })
    ));
}

#[test]
fn a_six_joint_workspace_gives_the_default_results_bit_for_bit() {
    let model = cg::paper_arm();
    let mut big = cg::Data::new(&model);
    let mut small = DataOf::<6>::for_model(&model).unwrap();
    let mut rng = common::Rng::new(3);
    for _ in 0..50 {
        let q = rng.configuration(&model);
        let v = rng.vector(6, -1.0, 1.0);
        let a = rng.vector(6, -1.0, 1.0);
        let fk_big = cg::forward_kinematics(&model, &mut big, &q).unwrap();
        let fk_small = cg::forward_kinematics(&model, &mut small, &q).unwrap();
        assert_eq!(fk_big, fk_small);
        cg::jacobian(&model, &mut big, &q).unwrap();
        cg::jacobian(&model, &mut small, &q).unwrap();
        assert_eq!(big.jacobian(), small.jacobian());
        let tau_big = cg::rnea(&model, &mut big, &q, &v, &a).unwrap().to_vec();
        let tau_small = cg::rnea(&model, &mut small, &q, &v, &a).unwrap().to_vec();
        assert_eq!(tau_big, tau_small);
        cg::crba(&model, &mut big, &q).unwrap();
        cg::crba(&model, &mut small, &q).unwrap();
        assert_eq!(big.mass_matrix(), small.mass_matrix());
        let ddq_big = cg::forward_dynamics(&model, &mut big, &q, &v, &a)
            .unwrap()
            .to_vec();
        let ddq_small = cg::forward_dynamics(&model, &mut small, &q, &v, &a)
            .unwrap()
            .to_vec();
        assert_eq!(ddq_big, ddq_small);
    }
}

/// The sizes docs/embedded.md publishes for this (64-bit) host; the firmware prints the
/// 32-bit ones, which are smaller.
#[test]
fn small_capacities_are_small() {
    use std::mem::size_of;
    assert!(
        size_of::<SmallSolver>() <= 24 * 1024,
        "{}",
        size_of::<SmallSolver>()
    );
    assert!(
        size_of::<SmallGrasp>() <= 2 * 1024,
        "{}",
        size_of::<SmallGrasp>()
    );
    assert!(
        size_of::<DataOf<6>>() <= 5 * 1024,
        "{}",
        size_of::<DataOf<6>>()
    );
    // And the default is what it was: the capacities are a choice, not a change.
    assert!(size_of::<ForceSolver>() > 300 * 1024);
}

/// The heap constructors build the default capacity (≈ 365 kB) without a stack temporary of
/// its size, even unoptimised: prepared and solved in a thread with a 256 kB stack (built on
/// the stack and boxed, a debug build nests several copies: ≈ 2 MB). They give the results of
/// `prepare` and `ForceSolver::new` bit for bit.
#[test]
fn boxed_constructors_need_no_stack_of_the_problems_size() {
    let mut rng = common::Rng::new(9);
    let mut big = Grasp::new(&contacts()).unwrap();
    let mut small = SmallGrasp::new(&contacts()).unwrap();
    fill_robots(&mut rng, &mut big, &mut small, 12.0);
    let w = Vector6::new(0.3, -0.2, 19.6, 0.1, -0.05, 0.02);
    let expected = ForceProblem::prepare(big.clone(), Method::ActiveSet, Settings::default())
        .unwrap()
        .solve(&w)
        .unwrap()
        .clone();
    let mut stack_solver = Box::new(ForceSolver::new());
    let expected_solver = stack_solver.solve(&big, &w, Method::ActiveSet).unwrap();
    let (boxed_problem, boxed_solver) = std::thread::Builder::new()
        .stack_size(256 * 1024)
        .spawn(move || {
            let mut problem =
                ForceProblem::prepare_boxed(&big, Method::ActiveSet, Settings::default()).unwrap();
            let from_problem = problem.solve(&w).unwrap().clone();
            let mut solver = ForceSolver::boxed();
            let from_solver = solver.solve(&big, &w, Method::ActiveSet).unwrap();
            (from_problem, from_solver)
        })
        .unwrap()
        .join()
        .expect("no stack overflow");
    assert_same("prepare_boxed", &expected, &boxed_problem);
    assert_same("ForceSolver::boxed", &expected_solver, &boxed_solver);
}
