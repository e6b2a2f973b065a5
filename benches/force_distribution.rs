//! Force-distribution benchmarks: `force_distribution/<method>/<n>` for the paper's method,
//! the active set (cold and warm along a slowly varying wrench sequence), the exact cone (cold,
//! and warm along the same sequence: `exact_cone_warm/<n>`, starting from the last solve's cuts),
//! Clarabel and the minimum-norm reference, on the same problems in one run. Each id times the
//! per-tick solve of a prepared `ForceProblem` (validated and reduced once); beside them
//! `force_distribution/unprepared_active_set/<n>` (`ForceSolver::solve_into`, validating every
//! call), `force_distribution/prepare/<n>` (the set-up) and
//! `force_distribution/{active_set,paper}_moving/<n>` (new robot Jacobians before every solve:
//! a controller's tick, where the robot-state terms cannot be reused).
//!
//! Problems: n = 3 is the paper's setting (three supports, normals along the object z axis);
//! n = 2, 4, 6 are squeezing grasps on the side faces. Every contact's robot has a random 6-joint
//! Jacobian and τ_max = 10 N·m (the paper's value), i.e. 12 torque rows per contact.
use coopgrasp::core::{
    Contact, ContactModel, ForceProblem, ForceSolver, FrictionModel, Grasp, Method, RobotTerms,
    Settings,
};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector3, Vector6};
use std::hint::black_box;

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn grasp(n: usize) -> Grasp {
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
fn wrench(t: f64, n: usize) -> Vector6<f64> {
    let f = Vector3::new(
        0.5 * (0.3 * t).sin(),
        0.4 * (0.5 * t).cos(),
        2.0 * 9.81 + 2.0 * (2.0 * t).sin(),
    );
    let mx = if n == 2 { 0.0 } else { 0.2 * t.sin() };
    let m = Vector3::new(mx, 0.1 * (0.7 * t).cos(), 0.05 * (0.3 * t).sin());
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}

fn bench(c: &mut Criterion) {
    let mut solver = Box::new(ForceSolver::new());
    for n in [2usize, 3, 4, 6] {
        let pyramid = grasp(n);
        let mut cone = pyramid.clone();
        cone.friction = FrictionModel::Cone;
        let w = wrench(0.3, n);
        let mut methods: Vec<(&str, Method, &Grasp)> = vec![
            ("active_set", Method::ActiveSet, &pyramid),
            ("exact_cone", Method::ExactCone, &cone),
            ("clarabel", Method::Clarabel, &cone),
            ("min_norm", Method::MinNorm, &pyramid),
        ];
        if n == 3 {
            methods.insert(0, ("paper", Method::Paper, &cone));
        }
        for (name, method, g) in methods {
            let d = solver.solve(g, &w, method).unwrap();
            eprintln!(
                "force_distribution/{name}/{n}: status {}, objective {:.6}, iterations {}",
                d.status, d.objective, d.iterations
            );
            // The prepared problem, cold: what a control loop calls per tick.
            let cold = Settings::builder().warm_start(false).build().unwrap();
            let mut prepared = Box::new(ForceProblem::prepare(g.clone(), method, cold).unwrap());
            c.bench_function(&format!("force_distribution/{name}/{n}"), |b| {
                b.iter(|| prepared.solve(black_box(&w)).unwrap().objective)
            });
            if name == "active_set" || name == "paper" {
                // What a controller pays per tick: the arms moved, so each robot's Jacobian is
                // set anew (the torque rows, the objective and the reduced Hessian are rebuilt)
                // before the solve. Two states alternate, so nothing is reused.
                let moved: Vec<_> = (0..2)
                    .map(|s| {
                        let mut g = g.clone();
                        for robot in g.robots.iter_mut().flatten() {
                            robot.jacobian *= 1.0 + 0.01 * s as f64;
                        }
                        g
                    })
                    .collect();
                let mut tick = 0;
                c.bench_function(&format!("force_distribution/{name}_moving/{n}"), |b| {
                    b.iter(|| {
                        tick ^= 1;
                        for (j, robot) in moved[tick].robots.iter().enumerate() {
                            let robot = robot.as_ref().unwrap();
                            prepared
                                .set_robot_state(j, &robot.jacobian, &robot.tau_hat[..robot.nq])
                                .unwrap();
                        }
                        prepared.solve(black_box(&w)).unwrap().objective
                    })
                });
            }
            if name == "active_set" {
                // The same solve through `ForceSolver` (validation every call), into a
                // preallocated result.
                solver.set_warm_start(false);
                let mut out = d.clone();
                c.bench_function(&format!("force_distribution/unprepared_{name}/{n}"), |b| {
                    b.iter(|| {
                        solver
                            .solve_into(black_box(g), black_box(&w), method, &mut out)
                            .unwrap();
                        out.objective
                    })
                });
                c.bench_function(&format!("force_distribution/prepare/{n}"), |b| {
                    b.iter(|| {
                        ForceProblem::prepare(black_box(g.clone()), method, cold)
                            .unwrap()
                            .method()
                    })
                });
            }
        }
        // Warm: a slowly varying sequence (1 kHz samples of the trajectory).
        let sequence: Vec<Vector6<f64>> = (0..1000)
            .map(|k| wrench(0.3 + k as f64 * 1e-3, n))
            .collect();
        solver.set_warm_start(true);
        let mut k = 0;
        let mut prepared = Box::new(
            ForceProblem::prepare(pyramid.clone(), Method::ActiveSet, Settings::default()).unwrap(),
        );
        prepared.set_warm_start(true);
        c.bench_function(&format!("force_distribution/active_set_warm/{n}"), |b| {
            b.iter(|| {
                k = (k + 1) % sequence.len();
                prepared.solve(black_box(&sequence[k])).unwrap().objective
            })
        });
        // The exact cone along the same sequence, warm: each solve starts from the cuts active
        // at the last one (and the last active set).
        let mut prepared_cone = Box::new(
            ForceProblem::prepare(cone.clone(), Method::ExactCone, Settings::default()).unwrap(),
        );
        let mut k = 0;
        c.bench_function(&format!("force_distribution/exact_cone_warm/{n}"), |b| {
            b.iter(|| {
                k = (k + 1) % sequence.len();
                prepared_cone
                    .solve(black_box(&sequence[k]))
                    .unwrap()
                    .objective
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
