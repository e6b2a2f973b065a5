//! # coopgrasp-sim
//!
//! Simulation of cooperating arms carrying one object. This crate currently holds the demo that
//! the README's main command runs ([`demo`]); the scenario files, the controller loop, the model
//! plant and the Rapier plant are the subjects of the next issues.
pub mod demo;
