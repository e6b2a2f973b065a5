//! # coopgrasp-sim
//!
//! Simulation of cooperating arms carrying one object. Data flows one way:
//! scenario file ([`scenario`]) → the physical description of arms and object ([`build`]) →
//! the controller ([`controller`], following [`trajectory`]) → a plant behind the [`plant::Plant`]
//! trait ([`plant::model`], the closed chain; [`plant::rapier`], frictional contacts) → what the
//! controller may measure of it ([`sensing`]) and, beside, the recorded samples and summary
//! ([`record`]) → the writers ([`output`]: MCAP, CSV, read-back).
//! [`run`] is the loop that connects them, and `check`.
pub mod build;
pub mod controller;
pub mod output;
pub mod plant;
pub mod record;
pub mod run;
pub mod scenario;
pub mod sensing;
pub mod state;
pub mod trajectory;
