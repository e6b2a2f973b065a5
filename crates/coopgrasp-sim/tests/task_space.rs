//! The controller's task-to-joint map `q̈ = J⁻¹ ẍ` (square J) against nalgebra's SVD, an
//! independent solver: random Jacobians, one that needs row exchanges, and a singular one
//! (which must be flagged and fall back to the damped pseudo-inverse).
use coopgrasp_core::MAX_DOF;
use coopgrasp_sim::controller::task_to_joint_checked;
use nalgebra::{Matrix6, SMatrix, Vector6};

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn padded(square: &Matrix6<f64>) -> SMatrix<f64, 6, MAX_DOF> {
    let mut j = SMatrix::<f64, 6, MAX_DOF>::zeros();
    j.fixed_columns_mut::<6>(0).copy_from(square);
    j
}

#[test]
fn square_jacobians_agree_with_the_svd() {
    let mut state = 7u64;
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let square = Matrix6::from_fn(|_, _| lcg(&mut state));
        let x = Vector6::from_fn(|_, _| lcg(&mut state));
        let svd = square.svd(true, true);
        let cond = svd.singular_values.max() / svd.singular_values.min();
        if cond > 1e6 {
            continue;
        }
        let reference = svd.solve(&x, 0.0).unwrap();
        let (y, ill) = task_to_joint_checked(&padded(&square), 6, &x);
        assert!(!ill);
        assert!(y.as_slice()[6..].iter().all(|v| *v == 0.0));
        let err = (y.fixed_rows::<6>(0) - reference).norm() / (reference.norm() * cond);
        worst = worst.max(err);
    }
    // The forward error of a backward-stable solve is about κ·ε.
    eprintln!("relative error / condition number: {worst:.1e}");
    assert!(
        worst < 1e-14,
        "relative error / condition number {worst:.1e}"
    );
}

#[test]
fn a_jacobian_with_zero_leading_pivots_is_solved_by_row_exchanges() {
    // A permutation of a diagonal: Gaussian elimination without pivoting divides by zero.
    let mut square = Matrix6::zeros();
    for (r, c) in [(0, 3), (1, 0), (2, 5), (3, 1), (4, 2), (5, 4)] {
        square[(r, c)] = (r + 2) as f64;
    }
    let x = Vector6::new(1.0, -2.0, 3.0, -4.0, 5.0, -6.0);
    let (y, ill) = task_to_joint_checked(&padded(&square), 6, &x);
    assert!(!ill);
    let reference = square.svd(true, true).solve(&x, 0.0).unwrap();
    assert!((y.fixed_rows::<6>(0) - reference).norm() <= 1e-15 * reference.norm());
}

#[test]
fn a_singular_jacobian_is_flagged_and_damped() {
    let mut state = 11u64;
    let mut square = Matrix6::from_fn(|_, _| lcg(&mut state));
    let c = square.column(1).into_owned();
    square.set_column(4, &(c * 2.0));
    let x = Vector6::from_fn(|_, _| lcg(&mut state));
    let (y, ill) = task_to_joint_checked(&padded(&square), 6, &x);
    assert!(ill, "a rank-5 J is not inverted");
    assert!(y.iter().all(|v| v.is_finite()));
    // The damped least-squares solution: its residual is J's least-squares residual (the
    // SVD's, with the zero singular value dropped), up to the damping.
    let reference = square.svd(true, true).solve(&x, 1e-9).unwrap();
    let r_damped = (square * y.fixed_rows::<6>(0) - x).norm();
    let r_ls = (square * reference - x).norm();
    assert!(
        r_damped <= r_ls + 1e-6,
        "damped {r_damped:.3e}, least squares {r_ls:.3e}"
    );
}
