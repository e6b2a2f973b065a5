//! The plant seam: what the controller drives. A plant owns its bodies and its state, and
//! steps from joint torques; it reports the measured state and what happened at each contact.
//!
//! - [`model`]: the arms and the object as one closed kinematic chain on the core's dynamics
//!   (bilateral grasp constraints; the contact forces are the constraint multipliers).
//! - [`rapier`]: the same arms and object in Rapier, where frictional contacts can slip.
//!
//! Both are built from a [`SystemDescription`] (arms, object, contacts) and never from the
//! controller, so the plant's truth can differ from what the controller believes.
//! [`Plant::step`] and [`Plant::reset`] check their input (shapes, finite numbers) once, here,
//! and then call the plant's own [`Plant::advance`] / [`Plant::set_state`].
use nalgebra::Vector6;

use crate::build::SystemDescription;
use crate::scenario::{PlantKind, Scenario};
use crate::state::State;

pub mod actuation;
pub mod model;
pub mod rapier;

pub use actuation::Actuation;

pub use model::ModelPlant;
pub use rapier::RapierPlant;

/// What a plant measured at one contact in its last step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactMeasurement {
    /// Force on the object, world frame, at the contact point (N); for a rigid grasp the
    /// grasp's force and moment `[f; m]`.
    pub force: Vector6<f64>,
    /// Normal force (N, ≥ 0 pushes on the object; negative = the contact pulls).
    pub normal_force: f64,
    /// Magnitude of the friction force (N).
    pub tangential_force: f64,
    /// |f_t| / (μ f_n) (0 for a rigid grasp; [`PULLING`] for a frictional contact that pulls).
    pub friction_utilisation: f64,
    /// Whether the tip touches the object (a rigid grasp always does).
    pub in_contact: bool,
    /// Tangential sliding speed of the object's material point over the tip's (m/s).
    pub slip_speed: f64,
    /// Sliding distance accumulated since the start (m).
    pub slip_distance: f64,
    /// Steps on which this contact was lost (after having been made).
    pub losses: usize,
}

/// The friction utilisation reported for a frictional contact that pulls (f_n ≤ 0), where
/// |f_t| / (μ f_n) is undefined: the largest finite number, so that logs, CSV and Python keep
/// finite numbers and a pulling contact is an event in the record (`Summary::pulling_steps`),
/// never an aborted run.
pub const PULLING: f64 = f64::MAX;

/// The result of one plant step.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantStep {
    /// The state at the end of the step.
    pub state: State,
    /// Per contact (scenario order), what the plant measured during the step.
    pub contacts: Vec<ContactMeasurement>,
    /// Joint torques the plant clipped at its own effort limits (`[plant] effort_limit`) in
    /// the step.
    pub saturated: usize,
}

/// Why a plant could not step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The caller's input is wrong (shape, non-finite number): bad input.
    #[error("plant input: {0}")]
    Input(String),
    /// The scenario asks for something this plant cannot simulate: bad input.
    #[error("{plant} plant cannot simulate this scenario: {message}")]
    Unsupported {
        /// The plant.
        plant: PlantKind,
        /// Why.
        message: String,
    },
    /// The simulated state stopped being finite, or the physics cannot be solved (a physical
    /// failure of the simulated system, e.g. a diverging controller).
    #[error("plant diverged at t = {t:.3} s: {what}")]
    Diverged {
        /// Time (s).
        t: f64,
        /// What was found.
        what: String,
    },
    /// The physics engine failed in a way that is not the scenario's fault: an internal error.
    #[error("internal error in the {plant} plant: {message}")]
    Internal {
        /// The plant.
        plant: PlantKind,
        /// What failed.
        message: String,
    },
}

/// A simulated system the controller drives by joint torques.
pub trait Plant {
    /// Which plant this is (for reports; the run loop never branches on it).
    fn kind(&self) -> PlantKind;

    /// The current state.
    fn state(&self) -> &State;

    /// The last step's result (the initial state and no contact forces before the first step).
    fn last(&self) -> &PlantStep;

    /// Puts the plant in `state` (checked to have this plant's shape and finite numbers).
    fn set_state(&mut self, state: &State) -> Result<(), PlantError>;

    /// Advances by `dt` under the (checked) constant `torques`.
    fn advance(&mut self, torques: &[Vec<f64>], dt: f64) -> Result<(), PlantError>;

    /// Joints per arm.
    fn joint_counts(&self) -> Vec<usize> {
        self.state().q.iter().map(Vec::len).collect()
    }

    /// Checks `state` and puts the plant in it.
    fn reset(&mut self, state: &State) -> Result<(), PlantError> {
        check_shape(self.state(), "state.q", &state.q)?;
        check_shape(self.state(), "state.v", &state.v)?;
        if !state.is_finite() {
            return Err(PlantError::Input("state: non-finite value".into()));
        }
        self.set_state(state)
    }

    /// Checks the torques and `dt`, then advances one step; returns the step's result.
    fn step(&mut self, torques: &[Vec<f64>], dt: f64) -> Result<&PlantStep, PlantError> {
        check_shape(self.state(), "torques", torques)?;
        if let Some((j, k)) = torques
            .iter()
            .enumerate()
            .find_map(|(j, t)| t.iter().position(|x| !x.is_finite()).map(|k| (j, k)))
        {
            return Err(PlantError::Input(format!(
                "torques[{j}][{k}] is not finite ({})",
                torques[j][k]
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PlantError::Input(format!(
                "dt must be positive and finite, got {dt}"
            )));
        }
        self.advance(torques, dt)?;
        Ok(self.last())
    }
}

fn check_shape(reference: &State, what: &str, x: &[Vec<f64>]) -> Result<(), PlantError> {
    if x.len() != reference.q.len() {
        return Err(PlantError::Input(format!(
            "{what}: expected {} arms, got {}",
            reference.q.len(),
            x.len()
        )));
    }
    for (j, (row, q)) in x.iter().zip(&reference.q).enumerate() {
        if row.len() != q.len() {
            return Err(PlantError::Input(format!(
                "{what}[{j}]: expected {} joints, got {}",
                q.len(),
                row.len()
            )));
        }
    }
    Ok(())
}

/// What a plant simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scene {
    /// The arms holding the object (the run).
    WithObject,
    /// The arms alone (no object, no grasp): each arm moves under its torques and gravity
    /// only. For checking each plant's arm dynamics against the core.
    ArmsOnly,
}

/// Builds the plant of kind `kind` for `description` (with the scenario's plant settings),
/// starting in `initial`, simulating `scene`.
pub fn build(
    kind: PlantKind,
    description: &SystemDescription,
    scenario: &Scenario,
    initial: &State,
    scene: Scene,
) -> Result<Box<dyn Plant>, PlantError> {
    let joints: Vec<usize> = description.arms.iter().map(|a| a.model.nq()).collect();
    // The plant's noise stream is its own, derived from the scenario's seed.
    let actuation = Actuation::new(
        &scenario.plant,
        &joints,
        scenario.sensing.seed ^ PLANT_NOISE_STREAM,
    );
    Ok(match kind {
        PlantKind::Model => Box::new(
            ModelPlant::new(
                description,
                scenario.simulation.constraint_stabilisation.0,
                actuation,
                initial,
                scene,
            )?
            .with_integrator(scenario.simulation.integrator),
        ),
        PlantKind::Rapier => Box::new(RapierPlant::new(
            description,
            &scenario.rapier,
            scenario.simulation.dt.0,
            actuation,
            initial,
            scene,
        )?),
    })
}

/// Mixed into the scenario's seed for the plant's torque noise (sensing noise uses others).
pub const PLANT_NOISE_STREAM: u64 = 0x706c_616e_745f_6e6f;
