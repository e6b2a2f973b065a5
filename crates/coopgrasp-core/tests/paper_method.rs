//! The seed's own method on its three-contact setting: its forces satisfy eqs. 10, 12 and
//! A·G = W, and its objective is compared with the exact optimum (docs/force-distribution.md).
mod common;
use common::{vertical_force, Rng};
use coopgrasp_core::{
    self as cg, Contact, ContactModel, ForceSolver, FrictionModel, Grasp, Method, NotApplicable,
    Status,
};
use nalgebra::{Matrix3, Vector3, Vector6};

/// Asserts that `status` is the paper method's refusal `reason`.
macro_rules! assert_not_applicable {
    ($status:expr, $reason:pat) => {
        assert!(
            matches!($status, Status::NotApplicable($reason)),
            "{}",
            $status
        )
    };
}

fn paper_grasp(mu: f64) -> Grasp {
    // Three supports under the object (normals +z), as the seed's hexapod-inspired setting.
    let positions = [
        Vector3::new(0.3, 0.0, -0.1),
        Vector3::new(-0.15, 0.26, -0.1),
        Vector3::new(-0.15, -0.26, -0.1),
    ];
    let contacts: Vec<Contact> = positions
        .iter()
        .map(|&p| Contact {
            position: p,
            rotation: Matrix3::identity(),
            model: ContactModel::Point,
            mu,
        })
        .collect();
    let mut g = Grasp::new(&contacts).unwrap();
    g.friction = FrictionModel::Cone;
    g
}

#[test]
fn paper_method_is_feasible_and_close_to_the_exact_optimum() {
    let mut rng = Rng::new(77);
    let mut solver = Box::new(ForceSolver::new());
    for &mu in &[0.05, 0.3, 0.8] {
        let grasp = paper_grasp(mu);
        let (mut solved, mut sum_ratio, mut worst_ratio, mut not_applicable, mut missed) =
            (0, 0.0, 1.0f64, 0, 0);
        for _ in 0..500 {
            let fz = rng.uniform(5.0, 50.0);
            let w = Vector6::new(
                rng.uniform(-0.9, 0.9) * mu * fz,
                rng.uniform(-0.5, 0.5) * mu * fz,
                fz,
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-0.3, 0.3) * mu * fz,
            );
            let paper = solver.solve(&grasp, &w, Method::Paper).unwrap();
            let exact = solver.solve(&grasp, &w, Method::ExactCone).unwrap();
            match paper.status {
                Status::Optimal => {
                    assert!(exact.status.is_optimal(), "paper feasible ⇒ exact feasible");
                    // Eq. 10 (exact cone), eq. 12 (f_min = 0) and A·G = W, checked from the
                    // returned forces.
                    assert_eq!(grasp.f_min, 0.0);
                    common::assert_normal_forces(&grasp, &paper, 1e-9);
                    common::assert_within_cones(&grasp, &paper, 1e-9);
                    common::assert_forces_balance(&grasp, &paper, &w, 1e-9 * (1.0 + w.norm()));
                    // Point contacts: no moments.
                    for j in 0..grasp.contacts.len() {
                        assert_eq!(paper.forces[j].fixed_rows::<3>(3).norm(), 0.0);
                    }
                    // The paper's feasible set is inside the cones: it cannot beat the optimum.
                    assert!(
                        paper.objective >= exact.objective * (1.0 - 1e-7),
                        "{} < {}",
                        paper.objective,
                        exact.objective
                    );
                    let ratio = paper.objective / exact.objective;
                    solved += 1;
                    sum_ratio += ratio;
                    worst_ratio = worst_ratio.max(ratio);
                }
                Status::NotApplicable(_) => {
                    not_applicable += 1;
                    if exact.status.is_optimal() {
                        missed += 1;
                    }
                }
                ref s => panic!("unexpected {s}"),
            }
        }
        eprintln!(
            "mu={mu}: paper method solved {solved}/500 (not applicable {not_applicable}, of which feasible for the exact cone {missed}); objective / exact optimum: mean {:.6}, worst {:.6}",
            sum_ratio / solved.max(1) as f64,
            worst_ratio
        );
        assert!(solved > 100);
    }
}

/// The paper method's verdict on `wrench` for `grasp`.
fn paper_status(solver: &mut ForceSolver, grasp: &Grasp, wrench: &Vector6<f64>) -> Status {
    solver.solve(grasp, wrench, Method::Paper).unwrap().status
}

#[test]
fn paper_method_reports_its_failed_premises() {
    let mut solver = Box::new(ForceSolver::new());
    let grasp = paper_grasp(0.05);
    let down = paper_status(&mut solver, &grasp, &vertical_force(-5.0));
    assert_not_applicable!(down, NotApplicable::NonPositiveVerticalForce { .. });
    assert!(
        down.to_string().contains("F_Z = -5.000000 N <= 0"),
        "{}",
        down
    );
    let sideways = paper_status(
        &mut solver,
        &grasp,
        &Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, 0.0),
    );
    assert_eq!(sideways.to_string(), "not applicable: |k_xz| = 0.100000 >= mu = 0.05: mu* = sqrt(mu^2 - k_xz^2) (eq. 15) is not real");
    let mut tilted = paper_grasp(0.5);
    tilted.contacts[1].rotation = cg::rpy::rotation_from_rpy(Vector3::new(0.0, 0.3, 0.0));
    let d = paper_status(&mut solver, &tilted, &vertical_force(10.0));
    assert_not_applicable!(d, NotApplicable::NormalNotVertical { contact: 1 });
    let mut soft = paper_grasp(0.5);
    soft.contacts[0].model = ContactModel::SoftFinger { torsion: 0.01 };
    let d = paper_status(&mut solver, &soft, &vertical_force(10.0));
    assert_not_applicable!(d, NotApplicable::ContactModel { contact: 0 });
    // A moment the supports cannot hold without tipping: the interval [b1, b2] is empty.
    let tip = paper_status(
        &mut solver,
        &grasp,
        &Vector6::new(0.0, 0.0, 10.0, 0.0, 20.0, 0.0),
    );
    assert_not_applicable!(tip, NotApplicable::EmptyInterval { .. });
    assert!(solver
        .solve(
            &grasp,
            &Vector6::new(0.0, 0.0, 10.0, 0.0, 20.0, 0.0),
            Method::ExactCone
        )
        .unwrap()
        .status
        .is_infeasible());
}
