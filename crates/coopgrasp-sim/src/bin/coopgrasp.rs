//! `coopgrasp`: run, check and inspect cooperative-manipulation scenarios.
//!
//! Exit codes: 0 ok, 1 the run failed physically (infeasible, unreachable, slipping, diverged),
//! 2 bad input, 3 internal error (a bug or an I/O failure, with its own message).
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use coopgrasp_sim::build::describe;
use coopgrasp_sim::controller::Controller;
use coopgrasp_sim::output::csv::write_summary;
use coopgrasp_sim::record::summary_table;
use coopgrasp_sim::run::{self, FailureKind, RunError};
use coopgrasp_sim::scenario::{PlantKind, Scenario};
use coopgrasp_sim::state::State;

#[derive(Parser)]
#[command(
    name = "coopgrasp",
    version,
    about = "Cooperative multi-robot manipulation: the paper's simulation and more"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write summary.json and the CSV series.
    Run {
        /// Scenario file (default: the embedded paper scenario).
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Plant (overrides the scenario).
        #[arg(long, value_enum)]
        plant: Option<PlantKind>,
        /// Simulated duration in seconds (overrides the scenario).
        #[arg(long)]
        duration: Option<f64>,
        /// Write 0 for solve times so that two runs give byte-identical logs.
        #[arg(long)]
        reproducible: bool,
    },
    /// Validate a scenario and walk its trajectory: reachability and force feasibility.
    Check {
        /// Scenario file (default: the embedded paper scenario).
        scenario: Option<PathBuf>,
    },
    /// One force distribution at time T, printed.
    Distribute {
        /// Scenario file (default: the embedded paper scenario).
        scenario: Option<PathBuf>,
        /// Time (s).
        #[arg(long, default_value_t = 0.0)]
        time: f64,
    },
    /// Write a scenario's robot model in another format.
    Export {
        #[command(subcommand)]
        format: ExportFormat,
    },
}

#[derive(Subcommand)]
enum ExportFormat {
    /// A robot as URDF (its base placement in the root joints; root link `world_base`), which
    /// Pinocchio, MuJoCo and RViz load.
    Urdf {
        /// Scenario file (default: the embedded paper scenario).
        scenario: Option<PathBuf>,
        /// The robot's name in the scenario.
        #[arg(long)]
        robot: String,
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn load(path: &Option<PathBuf>) -> Result<Scenario, ExitCode> {
    match path {
        None => Ok(Scenario::default_paper()),
        Some(p) => Scenario::load(p).map_err(|e| {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }),
    }
}

fn failure(e: RunError) -> ExitCode {
    match e.kind() {
        FailureKind::BadInput => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        FailureKind::Physical | FailureKind::Interrupted => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
        FailureKind::Internal => {
            eprintln!("internal error (not the scenario's fault; please report it): {e}");
            ExitCode::from(3)
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            out,
            plant,
            duration,
            reproducible,
        } => {
            let mut s = match load(&scenario) {
                Ok(s) => s,
                Err(c) => return c,
            };
            if let Some(p) = plant {
                s.simulation.plant = p;
            }
            if let Some(d) = duration {
                if !(d > 0.0 && d.is_finite()) {
                    eprintln!("error: --duration: expected a positive number of seconds, got {d}");
                    return ExitCode::from(2);
                }
            }
            eprintln!(
                "running '{}' ({} robots, {} s at dt = {} s)…",
                s.name,
                s.robots.len(),
                duration.unwrap_or(s.simulation.duration.0),
                s.simulation.dt.0
            );
            if let Err(e) = std::fs::create_dir_all(&out) {
                eprintln!("error: --out {}: {e}", out.display());
                return ExitCode::from(2);
            }
            // What the log's scene cannot draw (a build error is reported by the run itself).
            if let Ok(description) = coopgrasp_sim::build::describe(&s) {
                for arm in &description.arms {
                    for note in &arm.geometry.notes {
                        eprintln!(
                            "warning: robot '{}': {note} (left out of the log's scene)",
                            arm.name
                        );
                    }
                }
            }
            // The CSV series are streamed and no sample is kept: the memory a run takes does
            // not grow with its duration.
            let options = run::RunOptions {
                duration,
                mcap: Some(out.join("run.mcap")),
                csv: Some(out.clone()),
                keep_every: 0,
                log_rate: None,
                reproducible,
                progress: run::Progress::Stderr,
                ..Default::default()
            };
            let result = match run::run_with(&s, &options) {
                Ok(r) => r,
                Err(e) => return failure(e),
            };
            print!("{}", summary_table(&result.summary));
            if let Err(e) = write_summary(&result.summary, &out) {
                eprintln!("error: writing the outputs into {}: {e}", out.display());
                return ExitCode::from(3);
            }
            println!(
                "wrote {}/run.mcap, summary.json, object.csv, forces.csv, joints.csv",
                out.display()
            );
            if result.summary.non_optimal_steps > 0 || result.summary.would_slip {
                eprintln!(
                    "the run failed physically: {} non-optimal force distributions, slip = {}",
                    result.summary.non_optimal_steps, result.summary.would_slip
                );
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        Command::Check { scenario } => {
            let s = match load(&scenario) {
                Ok(s) => s,
                Err(c) => return c,
            };
            match run::check(&s) {
                Ok(report) => {
                    println!("checked '{}' at {} instants", s.name, report.samples);
                    if let Some((t, why)) = &report.first_unreachable {
                        println!("first unreachable at t = {t:.2} s: {why}");
                    }
                    if let Some((sigma, t, robot)) = &report.min_singular_value {
                        let warn = if *sigma < 1e-2 {
                            " (warning: near a singularity, the computed torque is ill-conditioned)"
                        } else {
                            ""
                        };
                        println!("smallest Jacobian singular value {sigma:.3e} ({robot} at t = {t:.2} s){warn}");
                    }
                    if let Some((t, why)) = &report.first_infeasible {
                        println!("first infeasible force distribution at t = {t:.2} s: {why}");
                    }
                    if let Some((scale, t)) = report.required_mu_scale {
                        let mus: Vec<String> = s
                            .robots
                            .iter()
                            .filter(|r| {
                                r.contact.model != coopgrasp_sim::scenario::ContactKind::Rigid
                            })
                            .map(|r| format!("{:.4}", r.contact.mu.0 * scale))
                            .collect();
                        println!(
                            "friction needed: {:.3}× the contacts' μ (μ ≥ {}; hardest at t = {t:.2} s)",
                            scale,
                            mus.join(", ")
                        );
                    }
                    if let Some((scale, t)) = report.max_mass_scale {
                        println!(
                            "mass tolerated: {:.3}× the object's mass and inertia ({:+.1} %; tightest at t = {t:.2} s)",
                            scale,
                            (scale - 1.0) * 100.0
                        );
                    }
                    if report.ok() {
                        println!("ok: every robot reaches its grasp and a force distribution exists along the whole trajectory");
                        ExitCode::SUCCESS
                    } else {
                        ExitCode::from(1)
                    }
                }
                Err(e) => failure(e),
            }
        }
        Command::Export {
            format:
                ExportFormat::Urdf {
                    scenario,
                    robot,
                    out,
                },
        } => {
            let s = match load(&scenario) {
                Ok(s) => s,
                Err(c) => return c,
            };
            let description = match describe(&s) {
                Ok(d) => d,
                Err(e) => return failure(e.into()),
            };
            let Some(arm) = description.arms.iter().find(|a| a.name == robot) else {
                let names: Vec<&str> = description.arms.iter().map(|a| a.name.as_str()).collect();
                eprintln!(
                    "error: --robot: no robot '{robot}' in the scenario (robots: {})",
                    names.join(", ")
                );
                return ExitCode::from(2);
            };
            let text = coopgrasp_core::urdf::to_string(&arm.model);
            match out {
                None => {
                    print!("{text}");
                    ExitCode::SUCCESS
                }
                Some(path) => match std::fs::write(&path, text) {
                    Ok(()) => ExitCode::SUCCESS,
                    Err(e) => {
                        eprintln!("error: {}: cannot write: {e}", path.display());
                        ExitCode::from(2)
                    }
                },
            }
        }
        Command::Distribute { scenario, time } => {
            let s = match load(&scenario) {
                Ok(s) => s,
                Err(c) => return c,
            };
            if !(time.is_finite() && time >= 0.0) {
                eprintln!("error: --time: expected a non-negative number of seconds, got {time}");
                return ExitCode::from(2);
            }
            // The trajectory is the scenario's over its duration (1e308 s overflowed the
            // controller's arithmetic: an "internal error" for a bad request).
            if time > s.simulation.duration.0 {
                eprintln!(
                    "error: --time {time:?} s is beyond the scenario's duration, {:?} s",
                    s.simulation.duration.0
                );
                return ExitCode::from(2);
            }
            let mut controller = match describe(&s).and_then(|d| Controller::new(&d, &s)) {
                Ok(x) => x,
                Err(e) => return failure(e.into()),
            };
            let m = s.trajectory.at(time);
            let (q, v) = match controller
                .inverse_kinematics(&m, time, None)
                .or_else(|_| controller.initial_state().map(|st| (st.q, st.v)))
            {
                Ok(x) => x,
                Err(e) => return failure(e.into()),
            };
            let state = State {
                t: time,
                q,
                v,
                position: m.position,
                rotation: m.rotation,
                velocity: m.velocity,
                omega: m.omega,
            };
            let cmd = controller.tick(&state);
            if let Some(error) = cmd.error.clone() {
                return failure(coopgrasp_sim::run::RunError::Controller { t: time, error });
            }
            println!(
                "t = {time} s, object wrench W = {:?}",
                cmd.wrench.as_slice()
            );
            println!("status: {}", cmd.distribution.status);
            for (j, f) in cmd.planned.iter().enumerate() {
                println!("  {}: f = [{:.4}, {:.4}, {:.4}] N, m = [{:.4}, {:.4}, {:.4}] N·m, friction utilisation {:.3}", s.robots[j].name, f[0], f[1], f[2], f[3], f[4], f[5], cmd.distribution.friction_utilisation[j]);
            }
            println!(
                "objective {:.6}, residual {:.3e}, solve time {:.1} µs",
                cmd.distribution.objective,
                cmd.distribution.residual,
                cmd.solve_time * 1e6
            );
            if cmd.distribution.status.is_optimal() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
    }
}
