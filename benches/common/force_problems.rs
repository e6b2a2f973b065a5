//! The force problems of `benches/force_distribution.rs`, shared with
//! `examples/force_solves.rs` (which counts a solve's instructions under callgrind): n = 3 is
//! the paper's setting, n = 2, 4, 6 squeezing grasps; every robot a random 6-joint Jacobian and
//! τ_max = 10 N·m.
use coopgrasp::core::{Contact, ContactModel, Grasp, RobotTerms};
use nalgebra::{Matrix3, Vector3, Vector6};

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

pub fn grasp(n: usize) -> Grasp {
    let mut contacts = Vec::new();
    if n == 3 {
        for k in 0..3 {
            let a = std::f64::consts::TAU * k as f64 / 3.0;
            contacts.push(Contact {
                position: Vector3::new(0.3 * a.cos(), 0.3 * a.sin(), -0.1),
                rotation: Matrix3::identity(),
                model: ContactModel::Point,
                mu: 0.5,
            });
        }
    } else {
        for k in 0..n {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let y = 0.1 * ((k / 2) as f64 - ((n / 2 - 1) as f64) / 2.0);
            let normal = Vector3::new(-sign, 0.0, 0.0);
            let x_axis = Vector3::z();
            let y_axis = normal.cross(&x_axis);
            contacts.push(Contact {
                position: Vector3::new(0.2 * sign, y, 0.0),
                rotation: Matrix3::from_columns(&[x_axis, y_axis, normal]),
                model: ContactModel::Point,
                mu: 0.5,
            });
        }
    }
    let mut g = Grasp::new(&contacts).unwrap();
    let mut state = 42u64;
    for j in 0..n {
        let mut r = RobotTerms::new(6).unwrap();
        for c in 0..6 {
            for row in 0..3 {
                r.jacobian[(row, c)] = 0.8 * lcg(&mut state);
            }
            r.tau_max[c] = 10.0;
        }
        g.robots[j] = Some(r);
    }
    g
}

/// A slowly varying object wrench; with two contacts on the x axis the moment about that axis
/// cannot be produced, so it is left out there.
pub fn wrench(t: f64, n: usize) -> Vector6<f64> {
    let f = Vector3::new(
        0.5 * (0.3 * t).sin(),
        0.4 * (0.5 * t).cos(),
        2.0 * 9.81 + 2.0 * (2.0 * t).sin(),
    );
    let mx = if n == 2 { 0.0 } else { 0.2 * t.sin() };
    let m = Vector3::new(mx, 0.1 * (0.7 * t).cos(), 0.05 * (0.3 * t).sin());
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}
