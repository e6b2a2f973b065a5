//! # coopgrasp
//!
//! Cooperative multi-robot manipulation: robot kinematics and Newton–Euler dynamics, the grasp
//! model and optimal contact-force distribution, and simulation. This facade re-exports the
//! workspace crates:
//! - [`core`] (`coopgrasp-core`, `no_std`): models, kinematics, dynamics;
//! - [`sim`] (`coopgrasp-sim`): simulation.
pub use coopgrasp_core as core;
pub use coopgrasp_sim as sim;
