//! # coopgrasp
//!
//! Cooperative multi-robot manipulation: robot kinematics and Newton–Euler dynamics, the grasp
//! model and optimal contact-force distribution, and simulation. This facade re-exports the
//! workspace crates:
//! - [`core`] (`coopgrasp-core`, `no_std`): models, kinematics, dynamics;
//! - [`sim`] (`coopgrasp-sim`): simulation.
//!
//! ## Example
//! ```
//! use coopgrasp::core::{forward_kinematics, paper_arm, Data};
//! let model = paper_arm();
//! let mut data = Data::new(&model);
//! let world_from_tool = forward_kinematics(&model, &mut data, &[0.0; 6])?;
//! assert!(world_from_tool.translation.vector.iter().all(|x| x.is_finite()));
//! # Ok::<(), coopgrasp::core::Error>(())
//! ```
pub use coopgrasp_core as core;
pub use coopgrasp_sim as sim;
