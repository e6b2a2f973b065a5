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
use coopgrasp::core::{ForceProblem, ForceSolver, FrictionModel, Grasp, Method, Settings};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;
#[path = "common/force_problems.rs"]
mod force_problems;
use force_problems::{grasp, wrench};
use std::hint::black_box;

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
