//! # coopgrasp-sim
//!
//! Simulation of cooperating arms carrying one object. Data flows one way:
//! scenario file ([`scenario`]) → the physical description of arms and object ([`build`]) →
//! the controller ([`controller`], following [`trajectory`]) → a plant behind the [`plant::Plant`]
//! trait ([`plant::model`], the closed chain; [`plant::rapier`], frictional contacts) → what the
//! controller may measure of it ([`sensing`]) and, beside, the recorded samples and summary
//! ([`record`]) → the writers ([`output`]: MCAP, CSV, read-back).
//! [`run`] is the loop that connects them (showing its [`progress`]), and `check`.
//!
//! ## Example
//! ```
//! use coopgrasp_sim::run::{check, run};
//! use coopgrasp_sim::scenario::{Positive, Scenario};
//! // The paper's simulation (three arms, the seed's force distribution), shortened.
//! let mut scenario = Scenario::default_paper();
//! scenario.simulation.duration = Positive(0.2);
//! assert!(check(&scenario)?.ok());
//! let result = run(&scenario, None)?;
//! assert!(result.summary.max_position_error < 1e-6 && result.summary.non_optimal_steps == 0);
//! # Ok::<(), coopgrasp_sim::run::RunError>(())
//! ```
pub mod build;
pub mod controller;
pub mod geometry;
pub mod output;
pub mod plant;
pub mod progress;
pub mod record;
pub mod run;
pub mod scenario;
pub mod sensing;
pub mod state;
pub mod trajectory;
