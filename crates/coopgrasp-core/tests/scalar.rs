//! The core in `f32` against `f64` (issue #17). The inputs are rounded to `f32` once and the `f64`
//! reference computes from the same rounded inputs, so what is compared is the arithmetic. The
//! bounds asserted here are those docs/embedded.md publishes; the force distributions computed in
//! `f32` are also certified independently, in `f64`, from the `f64` grasp (equilibrium,
//! unilateral contact, friction, torque limits) at the `f32` tolerance `Real::DEFAULT_TOLERANCE`.
mod common;
use coopgrasp_core::{
    self as cg, Contact, ContactModel, Data, ForceSolverOf, FrictionModel, GraspOf, Method, Model,
    Real, RobotTermsOf,
};
use nalgebra::{Vector3, Vector6};

/// Published bounds (docs/embedded.md), relative to `1 + max |x₆₄|` of each result.
const FK_BOUND: f64 = 2e-7;
const JACOBIAN_BOUND: f64 = 2e-7;
const RNEA_BOUND: f64 = 5e-7;
const CRBA_BOUND: f64 = 1e-6;
/// Forward dynamics solves with the mass matrix: its condition number multiplies the rounding.
const ABA_BOUND: f64 = 1e-4;
/// Contact forces of an optimal distribution, relative to `1 + |W|`: active set, minimum norm,
/// the paper's method, the exact cone (whose cutting planes stop at a cone violation of 4e-5 of
/// the wrench scale in `f32`, 1e-10 in `f64`).
const FORCE_BOUNDS: [f64; 4] = [5e-6, 5e-6, 2e-7, 2e-3];

fn max_rel(a32: impl IntoIterator<Item = f32>, a64: impl IntoIterator<Item = f64>) -> f64 {
    let (a32, a64): (Vec<f64>, Vec<f64>) = (
        a32.into_iter().map(f64::from).collect(),
        a64.into_iter().collect(),
    );
    assert_eq!(a32.len(), a64.len());
    let scale = 1.0 + a64.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a32.iter()
        .zip(&a64)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs() / scale))
}

fn round(x: &[f64]) -> (Vec<f32>, Vec<f64>) {
    let x32: Vec<f32> = x.iter().map(|&v| v as f32).collect();
    let x64 = x32.iter().map(|&v| f64::from(v)).collect();
    (x32, x64)
}

#[test]
fn robot_algorithms_in_f32_agree_with_f64() {
    let mut rng = common::Rng::new(32);
    let mut worst = [0.0f64; 5];
    for (name, model64) in common::robots() {
        // The f64 reference on the f32 model's own (rounded) numbers.
        let model32: Model<f32> = model64.cast().unwrap();
        let model64: Model<f64> = model32.cast().unwrap();
        let n = model64.nq();
        let mut d64 = Data::new(&model64);
        let mut d32 = Data::<f32>::new(&model32);
        for _ in 0..100 {
            let (q32, q64) = round(&rng.configuration(&model64));
            let (v32, v64) = round(&rng.vector(n, -1.0, 1.0));
            let (a32, a64) = round(&rng.vector(n, -2.0, 2.0));
            let (t32, t64) = round(&rng.vector(n, -5.0, 5.0));
            let p64 = cg::forward_kinematics(&model64, &mut d64, &q64).unwrap();
            let p32 = cg::forward_kinematics(&model32, &mut d32, &q32).unwrap();
            let fk = max_rel(
                p32.to_homogeneous().iter().copied(),
                p64.to_homogeneous().iter().copied(),
            );
            cg::jacobian(&model64, &mut d64, &q64).unwrap();
            cg::jacobian(&model32, &mut d32, &q32).unwrap();
            let jac = max_rel(
                d32.jacobian().iter().copied(),
                d64.jacobian().iter().copied(),
            );
            let r64 = cg::rnea(&model64, &mut d64, &q64, &v64, &a64)
                .unwrap()
                .to_vec();
            let r32 = cg::rnea(&model32, &mut d32, &q32, &v32, &a32)
                .unwrap()
                .to_vec();
            let rnea = max_rel(r32, r64);
            cg::crba(&model64, &mut d64, &q64).unwrap();
            cg::crba(&model32, &mut d32, &q32).unwrap();
            let crba = max_rel(
                d32.mass_matrix().iter().copied(),
                d64.mass_matrix().iter().copied(),
            );
            cg::forward_dynamics(&model64, &mut d64, &q64, &v64, &t64).unwrap();
            cg::forward_dynamics(&model32, &mut d32, &q32, &v32, &t32).unwrap();
            let aba = max_rel(d32.ddq().iter().copied(), d64.ddq().iter().copied());
            for (w, x) in worst.iter_mut().zip([fk, jac, rnea, crba, aba]) {
                *w = w.max(x);
            }
            assert!(
                fk <= FK_BOUND
                    && jac <= JACOBIAN_BOUND
                    && rnea <= RNEA_BOUND
                    && crba <= CRBA_BOUND
                    && aba <= ABA_BOUND,
                "{name}: fk {fk:.1e} jacobian {jac:.1e} rnea {rnea:.1e} crba {crba:.1e} aba {aba:.1e}"
            );
        }
    }
    println!(
        "f32 vs f64, worst over 3 robots x 100 states: fk {:.1e}, jacobian {:.1e}, rnea {:.1e}, \
         crba {:.1e}, forward dynamics {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

/// Three supports (the embedded example's grasp) with random robots in both scalars.
/// Tilted contact normals where `tilted` (the paper's method then does not apply).
fn grasps(
    rng: &mut common::Rng,
    tau_max: f64,
    tilted: bool,
) -> (GraspOf<3, 6, f64>, GraspOf<3, 6, f32>) {
    let tilt = if tilted { 0.2 } else { 0.0 };
    let contacts: Vec<Contact<f64>> = (0..3)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 3.0 + rng.uniform(-0.3, 0.3);
            let tilt = nalgebra::Rotation3::from_euler_angles(
                rng.uniform(-tilt, tilt),
                rng.uniform(-tilt, tilt),
                0.0,
            );
            Contact {
                position: Vector3::new(0.3 * a.cos(), 0.3 * a.sin(), -0.1).map(|x| x as f32 as f64),
                rotation: tilt.into_inner().map(|x| x as f32 as f64),
                model: ContactModel::Point,
                mu: 0.5,
            }
        })
        .collect();
    let c32: Vec<Contact<f32>> = contacts
        .iter()
        .map(|c| Contact {
            position: c.position.map(|x| x as f32),
            rotation: c.rotation.map(|x| x as f32),
            model: ContactModel::Point,
            mu: c.mu as f32,
        })
        .collect();
    let mut g64 = GraspOf::<3, 6, f64>::new(&contacts).unwrap();
    let mut g32 = GraspOf::<3, 6, f32>::new(&c32).unwrap();
    for j in 0..3 {
        let mut r64 = RobotTermsOf::<6, f64>::new(6).unwrap();
        let mut r32 = RobotTermsOf::<6, f32>::new(6).unwrap();
        for c in 0..6 {
            for row in 0..6 {
                let x = rng.uniform(-0.8, 0.8) as f32;
                r32.jacobian[(row, c)] = x;
                r64.jacobian[(row, c)] = f64::from(x);
            }
            let hat = rng.uniform(-2.0, 2.0) as f32;
            r32.tau_hat[c] = hat;
            r64.tau_hat[c] = f64::from(hat);
            r32.tau_max[c] = tau_max as f32;
            r64.tau_max[c] = f64::from(tau_max as f32);
        }
        g64.robots[j] = Some(r64);
        g32.robots[j] = Some(r32);
    }
    (g64, g32)
}

/// The independent certificate of an `f32` distribution, computed in `f64` from the `f64` grasp
/// and the `f32` contact-frame forces: the largest violation (relative to `1 + |W|`) of
/// equilibrium, unilateral contact, the friction model's constraints and the torque limits.
fn violation(
    grasp: &GraspOf<3, 6, f64>,
    forces: &[[f32; 6]],
    wrench: &Vector6<f64>,
    friction: FrictionModel,
) -> f64 {
    let scale = 1.0 + wrench.norm();
    let mut worst = 0.0f64;
    let mut total = Vector6::zeros();
    for (j, c) in grasp.contacts.iter().enumerate() {
        let local = Vector3::new(forces[j][0], forces[j][1], forces[j][2]).map(f64::from);
        let f = c.rotation * local;
        let m = c.position.cross(&f);
        total += Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        worst = worst.max(-local.z);
        let tangential = match friction {
            FrictionModel::Cone => (local.x * local.x + local.y * local.y).sqrt() - c.mu * local.z,
            FrictionModel::Pyramid { facets: 4 } => {
                // Inscribed pyramid, facets along ±x, ±y: |f_x|, |f_y| ≤ μ cos(π/4) f_z.
                local.x.abs().max(local.y.abs()) - c.mu * std::f64::consts::FRAC_1_SQRT_2 * local.z
            }
            other => panic!("not checked: {other:?}"),
        };
        worst = worst.max(tangential);
        let robot = grasp.robots[j].as_ref().unwrap();
        for joint in 0..6 {
            let tau: f64 = (0..3).map(|r| robot.jacobian[(r, joint)] * f[r]).sum();
            worst = worst.max(tau.abs() - robot.tau_max[joint]);
        }
    }
    worst.max((total - wrench).amax()) / scale
}

#[test]
fn force_distributions_in_f32_agree_with_f64_and_are_certified_in_f64() {
    let mut rng = common::Rng::new(3232);
    let mut s64 = Box::new(ForceSolverOf::<3, 6, 9, 192, f64>::new());
    let mut s32 = Box::new(ForceSolverOf::<3, 6, 9, 192, f32>::new());
    let (mut optimal, mut worst_violation) = ([0; 4], 0.0f64);
    let mut worst_force = [0.0f64; 4];
    let mut statuses_differ = Vec::new();
    for case in 0..200 {
        let tau_max = if case % 4 == 0 {
            f64::INFINITY
        } else {
            rng.uniform(3.0, 30.0)
        };
        let (mut g64, mut g32) = grasps(&mut rng, tau_max, case % 2 == 1);
        let w32 = Vector6::new(
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(5.0, 30.0),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.2, 0.2),
        )
        .map(|x| x as f32);
        let w64 = w32.map(f64::from);
        for (index, (method, friction)) in [
            (Method::ActiveSet, FrictionModel::Pyramid { facets: 4 }),
            (Method::MinNorm, FrictionModel::Pyramid { facets: 4 }),
            (Method::Paper, FrictionModel::Cone),
            (Method::ExactCone, FrictionModel::Cone),
        ]
        .into_iter()
        .enumerate()
        {
            g64.friction = friction;
            g32.friction = friction;
            let d64 = s64.solve(&g64, &w64, method).unwrap();
            let d32 = s32.solve(&g32, &w32, method).unwrap();
            if d64.status.is_optimal() != d32.status.is_optimal() {
                statuses_differ.push(format!(
                    "case {case} {method:?}: f64 {} / f32 {}",
                    d64.status, d32.status
                ));
                continue;
            }
            if !d32.status.is_optimal() {
                continue;
            }
            optimal[index] += 1;
            let scale = 1.0 + w64.norm();
            for j in 0..3 {
                for k in 0..3 {
                    let e = (f64::from(d32.contact_forces[j][k]) - d64.contact_forces[j][k]).abs();
                    worst_force[index] = worst_force[index].max(e / scale);
                }
            }
            worst_violation =
                worst_violation.max(violation(&g64, &d32.contact_forces[..3], &w64, friction));
        }
    }
    println!(
        "f32 vs f64 over 200 grasps x 4 methods: {optimal:?} optimal in both, contact forces within \
         {:?} of (1 + |W|) (active set, minimum norm, paper, exact cone), f32 results violate the f64 constraints by at most \
         {worst_violation:.1e} of (1 + |W|); statuses differing: {}",
        worst_force.map(|x| format!("{x:.1e}")),
        statuses_differ.len()
    );
    assert!(statuses_differ.is_empty(), "{statuses_differ:#?}");
    assert!(
        optimal.iter().all(|&n| n >= 50),
        "too few optimal cases per method: {optimal:?}"
    );
    for (bound, worst) in FORCE_BOUNDS.iter().zip(worst_force) {
        assert!(
            worst <= *bound,
            "forces: {:?}",
            worst_force.map(|x| format!("{x:.2e}"))
        );
    }
    let tolerance = f64::from(<f32 as Real>::DEFAULT_TOLERANCE);
    assert!(
        worst_violation <= tolerance,
        "an f32 result violates a constraint by {worst_violation:.2e} of (1 + |W|) > {tolerance:e}"
    );
}

#[test]
fn the_f32_sine_and_cosine_are_within_one_ulp_of_one() {
    // 1e6 points on [-100, 100], and the octant boundaries.
    let mut worst = 0.0f64;
    let mut check = |x: f32| {
        let (s, c) = <f32 as Real>::sin_and_cos(x);
        let (s64, c64) = f64::from(x).sin_cos();
        worst = worst
            .max((f64::from(s) - s64).abs())
            .max((f64::from(c) - c64).abs());
    };
    for i in 0..=1_000_000 {
        check(-100.0 + 200.0 * (i as f32) / 1e6);
    }
    for k in -64..=64 {
        let boundary = k as f32 * std::f32::consts::FRAC_PI_4;
        for d in [-2.0f32, -1.0, 0.0, 1.0, 2.0] {
            check(boundary + d * f32::EPSILON * boundary.abs().max(1.0));
        }
    }
    println!("f32 sin/cos: worst absolute error {worst:.2e}");
    assert!(worst <= f64::from(f32::EPSILON), "{worst:.3e}");
}

#[test]
fn a_number_the_scalar_cannot_hold_is_an_error_naming_it() {
    // Unlimited joints stay unlimited in f32 (±∞ converts as it is) ...
    let arm = cg::paper_arm();
    let unlimited = arm.cast::<f32>().unwrap();
    assert!(unlimited.joints()[0].limits.effort.is_infinite());
    // ... but a finite number beyond f32's range is refused, not turned into ∞.
    let heavy = cg::mdh::MdhJoint::new("heavy", cg::mdh::Sigma::Revolute).body(
        1e39,
        nalgebra::Vector3::zeros(),
        nalgebra::Matrix3::identity(),
    );
    match heavy.cast::<f32>() {
        Err(cg::Error::OutOfRange {
            what,
            value,
            scalar,
        }) => {
            assert_eq!((what, value, scalar), ("mass", 1e39, "f32"));
        }
        other => panic!("expected OutOfRange, got {other:?}"),
    }
    let model = cg::mdh::model_from_rows(
        "heavy",
        cg::Pose::identity(),
        &[heavy],
        cg::Pose::identity(),
        Model::<f64>::DEFAULT_GRAVITY,
    )
    .unwrap();
    let err = model.cast::<f32>().unwrap_err();
    assert!(
        err.to_string()
            .contains("joint mass: 1e39 does not fit in f32"),
        "{err}"
    );
}
