//! Solves one prepared problem of the force-distribution benchmarks many times, for counting a
//! solve's instructions under callgrind (deterministic, where the shared machine's timings are
//! not): run it for two iteration counts and divide the difference of the totals.
//!
//! `cargo run --release --example force_solves -- METHOD N ITERATIONS [moving|warm]`, METHOD
//! one of `paper`, `active_set`, `exact_cone`; `moving` sets new robot Jacobians before every
//! solve (the `*_moving` benchmark ids); `warm` solves with warm start along the benchmarks'
//! slowly varying wrench sequence (the `*_warm` ids).
#[path = "../benches/common/force_problems.rs"]
mod force_problems;
use coopgrasp::core::{ForceProblem, FrictionModel, Method, Settings};
use force_problems::{grasp, wrench};
use std::hint::black_box;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: force_solves paper|active_set|exact_cone N ITERATIONS [moving|warm]";
    let (Some(method), Some(n), Some(iterations)) = (
        args.first().and_then(|m| match m.as_str() {
            "paper" => Some(Method::Paper),
            "active_set" => Some(Method::ActiveSet),
            "exact_cone" => Some(Method::ExactCone),
            _ => None,
        }),
        args.get(1)
            .and_then(|n| n.parse::<usize>().ok())
            .filter(|n| [2, 3, 4, 6].contains(n)),
        args.get(2).and_then(|i| i.parse::<usize>().ok()),
    ) else {
        eprintln!("{usage}");
        return ExitCode::FAILURE;
    };
    let moving = args.get(3).map(String::as_str) == Some("moving");
    let warm = args.get(3).map(String::as_str) == Some("warm");
    let mut g = grasp(n);
    if method != Method::ActiveSet {
        g.friction = FrictionModel::Cone;
    }
    let w = wrench(0.3, n);
    let sequence: Vec<_> = (0..1000)
        .map(|k| wrench(0.3 + k as f64 * 1e-3, n))
        .collect();
    let cold = match Settings::builder().warm_start(warm).build() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let mut problem = match ForceProblem::prepare_boxed(&g, method, cold) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    // Two robot states alternate, as in the `*_moving` benchmarks.
    let states: Vec<_> = (0..2)
        .map(|s| {
            let mut g = g.clone();
            for robot in g.robots.iter_mut().flatten() {
                robot.jacobian *= 1.0 + 0.01 * s as f64;
            }
            g
        })
        .collect();
    let mut total = 0.0;
    let mut last = (0.0, 0, String::new());
    for i in 0..iterations {
        if moving {
            for (j, robot) in states[i & 1].robots.iter().enumerate() {
                if let Some(robot) = robot {
                    if let Err(e) =
                        problem.set_robot_state(j, &robot.jacobian, &robot.tau_hat[..robot.nq])
                    {
                        eprintln!("{e}");
                        return ExitCode::FAILURE;
                    }
                }
            }
        }
        let w = if warm {
            &sequence[i % sequence.len()]
        } else {
            &w
        };
        match problem.solve(black_box(w)) {
            Ok(d) => {
                total += d.objective;
                last = (d.objective, d.iterations, d.status.to_string());
            }
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        }
    }
    // The sum keeps every solve live; the last solve's objective and QP iterations identify it.
    println!(
        "{total} (last solve: {}, objective {:.12}, {} iterations)",
        last.2, last.0, last.1
    );
    ExitCode::SUCCESS
}
