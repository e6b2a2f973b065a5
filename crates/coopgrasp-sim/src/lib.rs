//! # coopgrasp-sim
//!
//! Simulation of cooperating arms carrying one object: scenario files ([`scenario`]), the
//! desired trajectory ([`trajectory`]), the controller and the model plant ([`system`]), the
//! Rapier plant ([`rapier`]), the run loop with its summary and CSV series ([`run`]); [`demo`] prints the paper arm's
//! kinematics and dynamics.
pub mod demo;
pub mod log;
pub mod rapier;
pub mod run;
pub mod scenario;
pub mod system;
pub mod trajectory;
