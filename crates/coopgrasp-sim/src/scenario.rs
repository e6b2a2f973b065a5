//! Scenario files (TOML, schema version 1; every field in `docs/scenario.md`).
//!
//! Unknown keys, missing fields, wrong types and out-of-range values are [`ScenarioError`]s that
//! name the file, line and column and say what was expected — range checks run inside
//! deserialisation (the `Positive`/`NonNegative` newtypes) so that TOML's spans point at the
//! offending value.
use std::path::{Path, PathBuf};

pub use coopgrasp_core::ContactKind;
use coopgrasp_core::Method;
use serde::{Deserialize, Deserializer, Serialize};

/// The paper's Section 7, closest feasible three-robot version (the embedded default).
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/paper_three_supports.toml");

/// A scenario that cannot be used, with where and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.located())]
pub struct ScenarioError {
    /// The file (or `<embedded>`).
    pub file: PathBuf,
    /// 1-based line (0 when unknown).
    pub line: usize,
    /// 1-based column (0 when unknown).
    pub column: usize,
    /// What is wrong and what was expected.
    pub message: String,
}

impl ScenarioError {
    /// `file:line:column: message`, or `file: message` where the position is unknown.
    fn located(&self) -> String {
        if self.line == 0 {
            format!("{}: {}", self.file.display(), self.message)
        } else {
            format!(
                "{}:{}:{}: {}",
                self.file.display(),
                self.line,
                self.column,
                self.message
            )
        }
    }
}

macro_rules! bounded {
    ($name:ident, $check:expr, $what:literal) => {
        #[doc = concat!("A number that must be ", $what, ".")]
        #[derive(Debug, Clone, Copy, PartialEq, Serialize)]
        #[serde(transparent)]
        pub struct $name(pub f64);
        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let v = f64::deserialize(d)?;
                let ok: fn(f64) -> bool = $check;
                if ok(v) {
                    Ok($name(v))
                } else {
                    Err(serde::de::Error::custom(format!(
                        concat!("expected a number ", $what, ", got {}"),
                        v
                    )))
                }
            }
        }
    };
}
bounded!(Positive, |v| v > 0.0 && v.is_finite(), "> 0");
bounded!(NonNegative, |v| v >= 0.0 && v.is_finite(), ">= 0");
bounded!(Finite, |v| v.is_finite(), "that is finite");

impl Default for Finite {
    fn default() -> Self {
        Finite(0.0)
    }
}

/// The whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Schema version; must be 1.
    pub version: u32,
    /// Short name (used in benchmark ids and logs).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Time step, duration, plant.
    pub simulation: Simulation,
    /// The carried object.
    pub object: Object,
    /// The desired object trajectory.
    pub trajectory: Trajectory,
    /// Gains.
    pub controller: Controller,
    /// Force distribution.
    pub force_distribution: ForceDistribution,
    /// The arms and where they hold the object.
    pub robots: Vec<Robot>,
    /// Logging.
    #[serde(default)]
    pub logging: Logging,
    /// Settings of the Rapier plant (used when `simulation.plant = "rapier"`).
    #[serde(default)]
    pub rapier: RapierSettings,
    /// The plant's truth where it differs from what the controller believes (the controller
    /// never reads this table).
    #[serde(default)]
    pub plant: PlantTruth,
    /// What the controller measures, and how late and noisy.
    #[serde(default)]
    pub sensing: Sensing,
}

/// `[sensing]`: what the controller is allowed to see. Every key is optional; the defaults are
/// exact, immediate measurements of the whole state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensing {
    /// Latency of every measurement (s); rounded to whole control steps.
    #[serde(default = "zero_nn")]
    pub delay: NonNegative,
    /// Standard deviation of the joint position noise (rad or m).
    #[serde(default = "zero_nn")]
    pub position_noise: NonNegative,
    /// Standard deviation of the joint velocity noise (rad/s or m/s).
    #[serde(default = "zero_nn")]
    pub velocity_noise: NonNegative,
    /// Rate of the object pose measurement (Hz, as from motion capture); absent: every step,
    /// with the object's twist measured too. With a rate, the controller estimates the twist
    /// from the poses.
    #[serde(default)]
    pub object_rate: Option<Positive>,
    /// Standard deviation of the object position noise (m).
    #[serde(default = "zero_nn")]
    pub object_position_noise: NonNegative,
    /// Standard deviation of the object orientation noise (rad, a random rotation vector).
    #[serde(default = "zero_nn")]
    pub object_orientation_noise: NonNegative,
    /// Standard deviation of the noise on measured contact wrenches (N and N·m), as from wrist
    /// force/torque sensors.
    #[serde(default = "zero_nn")]
    pub wrench_noise: NonNegative,
    /// Seed of every noise source (sensing and the plant's torque noise): the same seed gives
    /// byte-identical runs.
    #[serde(default)]
    pub seed: u64,
}

impl Default for Sensing {
    fn default() -> Self {
        Sensing {
            delay: zero_nn(),
            position_noise: zero_nn(),
            velocity_noise: zero_nn(),
            object_rate: None,
            object_position_noise: zero_nn(),
            object_orientation_noise: zero_nn(),
            wrench_noise: zero_nn(),
            seed: 0,
        }
    }
}

/// `[plant]`: how the simulated world differs from the controller's model. Every key is
/// optional; the defaults are the nominal values (the plant is the controller's model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantTruth {
    /// True object mass = scale × `object.mass`.
    #[serde(default = "one")]
    pub object_mass_scale: Positive,
    /// True object inertia = scale × `object.inertia`.
    #[serde(default = "one")]
    pub object_inertia_scale: Positive,
    /// True centre of mass in the object frame, relative to where the controller puts it (m).
    #[serde(default = "zeros3")]
    pub object_com_offset: [Finite; 3],
    /// True μ of every contact = scale × the contact's μ.
    #[serde(default = "one")]
    pub mu_scale: Positive,
    /// True mass and inertia of every arm link = scale × the model's.
    #[serde(default = "one")]
    pub link_mass_scale: Positive,
    /// Viscous friction of every joint (N·m·s/rad, or N·s/m for a prismatic joint).
    #[serde(default = "zero_nn")]
    pub joint_viscous: NonNegative,
    /// Coulomb friction of every joint (N·m, or N).
    #[serde(default = "zero_nn")]
    pub joint_coulomb: NonNegative,
    /// The plant saturates every applied joint torque at this limit (N·m or N): one number
    /// for every robot, or one per robot. Absent: no plant-side limit.
    #[serde(default)]
    pub effort_limit: Option<EffortLimit>,
    /// Standard deviation of white noise added to every applied joint torque (N·m or N).
    #[serde(default = "zero_nn")]
    pub torque_noise: NonNegative,
}

impl Default for PlantTruth {
    fn default() -> Self {
        PlantTruth {
            object_mass_scale: one(),
            object_inertia_scale: one(),
            object_com_offset: zeros3(),
            mu_scale: one(),
            link_mass_scale: one(),
            joint_viscous: zero_nn(),
            joint_coulomb: zero_nn(),
            effort_limit: None,
            torque_noise: zero_nn(),
        }
    }
}

/// A plant-side torque limit: one for all robots, or one per robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum EffortLimit {
    /// The same limit for every robot.
    All(Positive),
    /// One limit per robot, in `[[robots]]` order.
    PerRobot(Vec<Positive>),
}

impl EffortLimit {
    /// The limit of robot `j`.
    pub fn of(&self, j: usize) -> f64 {
        match self {
            EffortLimit::All(x) => x.0,
            EffortLimit::PerRobot(v) => v[j].0,
        }
    }
}

/// `[rapier]`: the Rapier plant's contact and integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RapierSettings {
    /// Fingertip sphere radius (m) of point and soft-finger contacts.
    #[serde(default = "default_tip_radius")]
    pub tip_radius: Positive,
    /// Rapier substeps per control step (`num_solver_iterations`).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// Contact softness: natural frequency (Hz) of the contact's position correction.
    #[serde(default = "default_contact_frequency")]
    pub contact_frequency: Positive,
    /// Contact softness: damping ratio.
    #[serde(default = "default_contact_damping")]
    pub contact_damping_ratio: Positive,
    /// The object counts as dropped when its position error exceeds this (m).
    #[serde(default = "default_drop_distance")]
    pub drop_distance: Positive,
}

impl Default for RapierSettings {
    fn default() -> Self {
        RapierSettings {
            tip_radius: default_tip_radius(),
            substeps: default_substeps(),
            contact_frequency: default_contact_frequency(),
            contact_damping_ratio: default_contact_damping(),
            drop_distance: default_drop_distance(),
        }
    }
}

fn default_tip_radius() -> Positive {
    Positive(0.01)
}
fn default_substeps() -> usize {
    1
}
fn default_contact_frequency() -> Positive {
    Positive(30.0)
}
fn default_contact_damping() -> Positive {
    Positive(10.0)
}
fn default_drop_distance() -> Positive {
    Positive(0.05)
}

/// `[logging]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Logging {
    /// MCAP log rate (Hz).
    #[serde(default = "hundred")]
    pub rate: Positive,
}

impl Default for Logging {
    fn default() -> Self {
        Logging { rate: hundred() }
    }
}

fn hundred() -> Positive {
    Positive(100.0)
}

/// `[simulation]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Control and integration step (s).
    pub dt: Positive,
    /// Simulated time (s).
    pub duration: Positive,
    /// "model" (the closed-chain model plant) or "rapier".
    #[serde(default = "default_plant")]
    pub plant: PlantKind,
    /// Gravity, world frame (m/s²).
    #[serde(default = "default_gravity")]
    pub gravity: [Finite; 3],
    /// Baumgarte stabilisation natural frequency of the grasp constraint (rad/s).
    #[serde(default = "default_stabilisation")]
    pub constraint_stabilisation: Positive,
    /// The model plant's integrator: "rk4" (four closed-chain evaluations a step) or
    /// "semi_implicit_euler" (one; first order). The Rapier plant has its own.
    #[serde(default)]
    pub integrator: Integrator,
}

/// The model plant's time integration (`[simulation] integrator`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical Runge–Kutta, fourth order: four closed-chain evaluations a step.
    #[default]
    Rk4,
    /// Semi-implicit (symplectic) Euler: one closed-chain evaluation a step, the velocities
    /// first and the positions from the new velocities; first order.
    SemiImplicitEuler,
}

impl Integrator {
    /// The scenario file's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::SemiImplicitEuler => "semi_implicit_euler",
        }
    }
}

/// Which plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// Arms + object as one closed kinematic chain on the core's dynamics.
    Model,
    /// Rapier multibodies and frictional contacts.
    Rapier,
}

impl std::str::FromStr for PlantKind {
    type Err = String;
    /// `"model"` or `"rapier"` (the scenario file's spelling).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "model" => Ok(PlantKind::Model),
            "rapier" => Ok(PlantKind::Rapier),
            other => Err(format!("expected \"model\" or \"rapier\", got {other:?}")),
        }
    }
}

impl PlantKind {
    /// The scenario file's spelling.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Model => "model",
            PlantKind::Rapier => "rapier",
        }
    }
}

impl std::fmt::Display for PlantKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

fn default_plant() -> PlantKind {
    PlantKind::Model
}
fn default_gravity() -> [Finite; 3] {
    [Finite(0.0), Finite(0.0), Finite(-9.81)]
}
fn default_stabilisation() -> Positive {
    Positive(50.0)
}

/// `[object]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    /// Mass (kg).
    pub mass: Positive,
    /// Principal moments of inertia about the centre of mass, object axes (kg·m²).
    pub inertia: [Positive; 3],
    /// Box size (m), for display and contact placement checks.
    pub size: [Positive; 3],
}

/// A minimum-jerk waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time (s), strictly increasing along the list, the first at 0.
    pub t: NonNegative,
    /// Centre-of-mass position (m).
    pub position: [Finite; 3],
    /// [yaw, pitch, roll] (rad).
    #[serde(default = "zeros3")]
    pub rpy: [Finite; 3],
}

impl Waypoint {
    /// Coordinate `k` of (x, y, z, yaw, pitch, roll).
    pub fn coordinate(&self, k: usize) -> f64 {
        if k < 3 {
            self.position[k].0
        } else {
            self.rpy[k - 3].0
        }
    }
}

/// One coordinate `a + b·sin(ω t + φ) + c·t` (the paper's form).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coordinate {
    /// Offset.
    #[serde(default = "zero")]
    pub a: Finite,
    /// Amplitude.
    #[serde(default = "zero")]
    pub b: Finite,
    /// Angular frequency ω (rad/s).
    #[serde(default = "zero")]
    pub omega: Finite,
    /// Phase φ (rad).
    #[serde(default = "zero")]
    pub phase: Finite,
    /// Rate (units/s).
    #[serde(default = "zero")]
    pub c: Finite,
}

fn zero() -> Finite {
    Finite(0.0)
}

/// The largest coordinate, rate and acceleration a trajectory may reach (m or rad, per second,
/// per second squared): far beyond any robot's task, and far enough below f64's range that
/// inverse kinematics and the object's wrench stay finite.
pub const MAX_MOTION: f64 = 1e6;

impl Trajectory {
    /// Checks that no coordinate's value, rate or acceleration can pass [`MAX_MOTION`] within
    /// `duration`, from bounds on the coefficients (|a| + |b| + |c|·T, |b ω| + |c|, |b| ω²) or
    /// on the minimum-jerk segments (|Δ|, 1.875 |Δ| / T, 5.78 |Δ| / T²); the error names the
    /// key and what passes the limit.
    pub fn check_bounds(&self, duration: f64) -> Result<(), (&'static str, String)> {
        let too_large = |what: &str, name: &str, value: f64| {
            (!(value <= MAX_MOTION)).then(|| {
                format!("trajectory.{name}: the {what} reaches {value:e}, beyond the {MAX_MOTION:e} a trajectory may take")
            })
        };
        let axes = [
            ("x", Some(&self.x)),
            ("y", Some(&self.y)),
            ("z", Some(&self.z)),
            ("yaw", self.yaw.as_ref()),
            ("pitch", self.pitch.as_ref()),
            ("roll", self.roll.as_ref()),
        ];
        for (name, c) in axes {
            let Some(c) = c else { continue };
            let (a, b, w, rate) = (c.a.0.abs(), c.b.0.abs(), c.omega.0.abs(), c.c.0.abs());
            let found = too_large("value", name, a + b + rate * duration)
                .or_else(|| too_large("rate", name, b * w + rate))
                .or_else(|| too_large("acceleration", name, b * w * w));
            if let Some(message) = found {
                return Err((name, message));
            }
        }
        let names = ["x", "y", "z", "yaw", "pitch", "roll"];
        for (i, p) in self.waypoints.iter().enumerate() {
            for (k, name) in names.iter().enumerate() {
                let step = match i.checked_sub(1) {
                    Some(h) => {
                        let previous = &self.waypoints[h];
                        Some((
                            (p.coordinate(k) - previous.coordinate(k)).abs(),
                            p.t.0 - previous.t.0,
                        ))
                    }
                    None => None,
                };
                let found = too_large("value", name, p.coordinate(k).abs()).or_else(|| {
                    let (delta, span) = step?;
                    too_large("rate", name, 1.875 * delta / span)
                        .or_else(|| too_large("acceleration", name, 5.78 * delta / (span * span)))
                });
                if let Some(message) = found {
                    return Err(("waypoints", format!("waypoint {}: {message}", i + 1)));
                }
            }
        }
        Ok(())
    }
}

impl Coordinate {
    /// Value, first and second derivatives at `t`.
    pub fn eval(&self, t: f64) -> [f64; 3] {
        let (a, b, w, p, c) = (self.a.0, self.b.0, self.omega.0, self.phase.0, self.c.0);
        let s = (w * t + p).sin();
        let co = (w * t + p).cos();
        [a + b * s + c * t, b * w * co + c, -b * w * w * s]
    }
}

/// `[trajectory]`: position of the centre of mass (world, m) and roll–pitch–yaw (seed eq. 5,
/// R = Rz(yaw)·Ry(pitch)·Rx(roll)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// x (m).
    #[serde(default)]
    pub x: Coordinate,
    /// y (m).
    #[serde(default)]
    pub y: Coordinate,
    /// z (m).
    #[serde(default)]
    pub z: Coordinate,
    /// Minimum-jerk waypoints (zero velocity and acceleration at each); when given, they
    /// replace the per-coordinate form.
    #[serde(default)]
    pub waypoints: Vec<Waypoint>,
    /// φ, about world z (rad).
    #[serde(default)]
    pub yaw: Option<Coordinate>,
    /// θ, about y (rad).
    #[serde(default)]
    pub pitch: Option<Coordinate>,
    /// ψ, about x (rad).
    #[serde(default)]
    pub roll: Option<Coordinate>,
}

/// `[controller]`: k_p = ω_n², k_v = 2ξω_n (seed §6.1) for the object and every arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controller {
    /// Natural frequency ω_n (rad/s); give either `omega_n` (and `xi`) or `kp` and `kv`.
    #[serde(default)]
    pub omega_n: Option<Positive>,
    /// Damping ratio ξ.
    #[serde(default = "one")]
    pub xi: Positive,
    /// Proportional gain k_p (1/s²), instead of ω_n.
    #[serde(default)]
    pub kp: Option<Positive>,
    /// Derivative gain k_v (1/s), instead of ω_n.
    #[serde(default)]
    pub kv: Option<Positive>,
    /// "so3" (default) or "rpy" (the paper's RPY difference).
    #[serde(default)]
    pub orientation_error: OrientationError,
    /// Integral gain k_i (1/s³) on the object pose error (off when absent; `robust` sets
    /// k_i = k_p·ω_n / 3 with ω_n = √k_p).
    #[serde(default)]
    pub ki: Option<Positive>,
    /// Plan the contact forces with this fraction of every contact's μ (1: the full cone;
    /// `robust` sets 0.8).
    #[serde(default)]
    pub friction_margin: Option<Positive>,
    /// Estimate the object's mass online (recursive least squares with forgetting, from the
    /// measured contact forces and the commanded acceleration) and use it in eq. 31.
    #[serde(default)]
    pub estimate_mass: Option<bool>,
    /// Gain k_f (1/s) of a contact-force loop: every arm adds k_f ∫(f_planned − f_measured) to
    /// the force its computed torque applies, from the measured contact wrenches (off when
    /// absent).
    #[serde(default)]
    pub force_feedback: Option<Positive>,
    /// Time constant τ (s) of a complementary filter on the object pose: between and at
    /// motion-capture samples the pose moves with the arms' tool twists, and each sample pulls
    /// it towards the measurement by 1 − exp(−Δt/τ) (off when absent: a sample replaces the
    /// estimate; 0 turns off `robust`'s). Only acts with `[sensing] object_rate`.
    #[serde(default)]
    pub pose_filter: Option<NonNegative>,
    /// Time constant τ (s) of a joint observer: a critically damped α–β filter per joint that
    /// moves the estimate with the commanded acceleration plus its estimated gap to the realised
    /// one, and pulls it towards every measurement (docs/control.md §7; off when absent: the
    /// measurement is the estimate; 0 turns off `robust`'s).
    #[serde(default)]
    pub joint_filter: Option<NonNegative>,
    /// Estimate the object's centre of mass online (recursive least squares on the moment
    /// balance, from the measured contact wrenches) and use it in eq. 31.
    #[serde(default)]
    pub estimate_com: Option<bool>,
    /// Turn on the recommended combination (docs/control.md): integral action, a friction
    /// margin, the contact-force loop, the joint observer and the pose filter, each unless set
    /// explicitly.
    #[serde(default)]
    pub robust: bool,
}

/// `robust`'s pose-filter time constant (s).
const ROBUST_POSE_FILTER: f64 = 0.1;
/// `robust`'s joint-observer time constant (s).
const ROBUST_JOINT_FILTER: f64 = 0.02;

fn one() -> Positive {
    Positive(1.0)
}

impl Controller {
    /// The integral gain in force: the explicit `ki`, or `robust`'s k_p·√k_p / 3, or none.
    pub fn integral_gain(&self) -> Option<f64> {
        let (kp, _) = self.gains();
        self.ki
            .map(|k| k.0)
            .or((self.robust).then(|| kp * kp.sqrt() / 3.0))
    }

    /// The fraction of μ the force distribution plans with.
    pub fn friction_margin(&self) -> f64 {
        self.friction_margin
            .map_or(if self.robust { 0.8 } else { 1.0 }, |m| m.0)
    }

    /// The contact-force loop's gain: the explicit `force_feedback`, or `robust`'s 150 /s.
    pub fn force_feedback_gain(&self) -> Option<f64> {
        self.force_feedback
            .map(|k| k.0)
            .or(self.robust.then_some(150.0))
    }

    /// The pose filter's time constant: the explicit `pose_filter`, or `robust`'s 0.1 s.
    pub fn pose_filter_time(&self) -> Option<f64> {
        self.pose_filter
            .map(|k| k.0)
            .or(self.robust.then_some(ROBUST_POSE_FILTER))
            .filter(|&tau| tau > 0.0)
    }

    /// The joint observer's time constant: the explicit `joint_filter`, or `robust`'s.
    pub fn joint_filter_time(&self) -> Option<f64> {
        self.joint_filter
            .map(|k| k.0)
            .or(self.robust.then_some(ROBUST_JOINT_FILTER))
            .filter(|&tau| tau > 0.0)
    }

    /// Whether the object's centre of mass is estimated online (off unless asked for).
    pub fn estimates_com(&self) -> bool {
        self.estimate_com.unwrap_or(false)
    }

    /// Whether the object's mass is estimated online (off unless asked for: `robust` does not
    /// turn it on, see docs/control.md §4 for its bias on compliant contacts).
    pub fn estimates_mass(&self) -> bool {
        self.estimate_mass.unwrap_or(false)
    }

    /// (k_p, k_v): ω_n², 2ξω_n, or the explicit gains.
    pub fn gains(&self) -> (f64, f64) {
        match (self.omega_n, self.kp, self.kv) {
            (_, Some(kp), Some(kv)) => (kp.0, kv.0),
            (Some(w), _, _) => (w.0 * w.0, 2.0 * self.xi.0 * w.0),
            _ => (0.0, 0.0),
        }
    }
}

/// How orientation errors are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrientationError {
    /// log(R_d Rᵀ).
    #[default]
    So3,
    /// E(rpy)·(rpy_d − rpy), the paper's difference of angles.
    Rpy,
}

/// `[force_distribution]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceDistribution {
    /// "active_set", "exact_cone", "paper", "min_norm", "clarabel" (core's `Method` names).
    #[serde(deserialize_with = "method_by_name")]
    pub method: Method,
    /// Pyramid facets (active set, paper's k = 4).
    #[serde(default = "four")]
    pub facets: usize,
    /// Minimum normal force (N).
    #[serde(default = "zero_nn")]
    pub f_min: NonNegative,
    /// "identity" (Q = I, p = 0, the paper's simulation) or "weighted_torque" (eq. 18).
    #[serde(default)]
    pub objective: Objective,
}

fn four() -> usize {
    4
}
fn zero_nn() -> NonNegative {
    NonNegative(0.0)
}

/// The objective of the force distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// ½|G|².
    #[default]
    Identity,
    /// ½ Σ |τ̂ + Jᵀf|² (unit weights).
    WeightedTorque,
}

/// One `[[robots]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Name.
    pub name: String,
    /// "paper_arm", or a URDF.
    pub model: RobotModel,
    /// Base position in the world (m).
    pub base_xyz: [Finite; 3],
    /// Base orientation, roll–pitch–yaw (rad) as [yaw, pitch, roll] (eq. 5).
    #[serde(default = "zeros3")]
    pub base_rpy: [Finite; 3],
    /// Limit on |Jᵀf| per joint (N·m; seed eq. 11).
    pub tau_max: Positive,
    /// Joint weights qⱼ of the weighted-torque objective (eq. 18); default 1 per joint.
    #[serde(default)]
    pub weights: Option<Vec<NonNegative>>,
    /// Where and how the robot touches the object.
    pub contact: ContactSpec,
    /// The configuration the robot starts near (rad or m, one per joint): the IK at t = 0
    /// starts from it and keeps the solution on its branch of every joint wider than a turn.
    /// Absent: the middle of the limits (clipped to ±1).
    #[serde(default)]
    pub q0: Option<Vec<Finite>>,
    /// Which deterministic sequence of restarts the IK at t = 0 tries when the solve from `q0`
    /// does not reach the grasp (any integer; the same one gives the same configuration).
    #[serde(default)]
    pub ik_seed: u64,
}

fn zeros3() -> [Finite; 3] {
    [Finite(0.0); 3]
}

/// The robot model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum RobotModel {
    /// The seed's arm (docs/paper-arm.md).
    PaperArm,
    /// A modified-DH table (Khalil–Kleinfinger, seed eq. 1).
    Mdh {
        /// Rows `[sigma, gamma, b, alpha, d, theta, r, mass, cx, cy, cz, ixx, iyy, izz]`
        /// (σ: 0 revolute, 1 prismatic, 2 fixed; centre of mass and principal inertias in the
        /// row's frame).
        joints: Vec<[Finite; 14]>,
        /// Tool offset along the last frame (m).
        #[serde(default = "zeros3")]
        tool: [Finite; 3],
    },
    /// A URDF chain.
    Urdf {
        /// File (relative to the scenario file).
        path: PathBuf,
        /// Base link.
        base_link: String,
        /// Tip link (the contact point is its origin).
        tip_link: String,
    },
}

/// `[robots.contact]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// Contact point relative to the object's centre of mass, object frame (m).
    pub position: [Finite; 3],
    /// Contact frame in the object frame as [yaw, pitch, roll] (rad); its z axis is the inward
    /// normal.
    pub rpy: [Finite; 3],
    /// "point", "soft" (decoupled torsional friction), "soft_coupled" (one limit surface for
    /// tangential and torsional friction) or "rigid".
    pub model: ContactKind,
    /// Friction coefficient μ.
    pub mu: Positive,
    /// Torsional friction γ (m) of a soft finger (> 0 for a coupled one).
    #[serde(default = "zero_nn")]
    pub torsion: NonNegative,
}

/// A force-distribution method by its name, with the scenario's message for an unknown one.
fn method_by_name<'de, D: Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
    let name = String::deserialize(d)?;
    name.parse().map_err(|_| {
        serde::de::Error::custom(format!(
            "unknown force-distribution method {name:?}; expected one of {}",
            Method::NAMES.join(", ")
        ))
    })
}

/// The smallest time step a scenario may ask for (s).
pub const MIN_DT: f64 = 1e-6;
/// The most steps one run may take (a run records every step: bounded work and memory).
pub const MAX_STEPS: f64 = 1e8;

/// Checks that `dt` and `duration` give a bounded run that is not empty: `dt ≥ MIN_DT`, at
/// least one step and `duration / dt ≤ MAX_STEPS`, with the limit in the message.
pub fn check_steps(dt: f64, duration: f64) -> Result<(), String> {
    if dt < MIN_DT {
        return Err(format!(
            "dt = {dt:?} s is below the smallest supported step, {MIN_DT:?} s"
        ));
    }
    if !((duration / dt).round() >= 1.0) {
        return Err(format!(
            "duration {duration:?} s is shorter than one step, dt = {dt:?} s: the run would be empty"
        ));
    }
    if duration / dt > MAX_STEPS {
        return Err(format!(
            "duration {duration:?} s at dt = {dt:?} s is {:.3e} steps, more than the {MAX_STEPS:.0e} a run may take",
            duration / dt
        ));
    }
    Ok(())
}

fn position_of(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.chars().count(), |i| before[i + 1..].chars().count())
        + 1;
    (line, column)
}

impl Scenario {
    /// Applies the uncertainty case `case` of docs/robustness.md on top of this scenario
    /// (0: none). U1: object mass ×1.3, centre of mass 1 cm off along x, μ ×0.7. U2: U1 +
    /// 2 ms delay, joint noise 1e-4 rad / 1e-3 rad/s, object pose at 250 Hz with 0.1 mm /
    /// 1 mrad noise. U3: U2 + joint viscous friction 0.5 N·m·s/rad and Coulomb 0.5 N·m.
    pub fn apply_uncertainty(&mut self, case: usize) {
        if case >= 1 {
            self.plant.object_mass_scale = Positive(1.3);
            self.plant.object_com_offset = [Finite(0.01), Finite(0.0), Finite(0.0)];
            self.plant.mu_scale = Positive(0.7);
        }
        if case >= 2 {
            self.sensing.delay = NonNegative(0.002);
            self.sensing.position_noise = NonNegative(1e-4);
            self.sensing.velocity_noise = NonNegative(1e-3);
            self.sensing.object_rate = Some(Positive(250.0));
            self.sensing.object_position_noise = NonNegative(1e-4);
            self.sensing.object_orientation_noise = NonNegative(1e-3);
        }
        if case >= 3 {
            self.plant.joint_viscous = NonNegative(0.5);
            self.plant.joint_coulomb = NonNegative(0.5);
        }
    }

    /// Reads and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| ScenarioError {
            file: path.to_path_buf(),
            line: 0,
            column: 0,
            message: format!("cannot read scenario: {e}"),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            // Where the first byte that is not UTF-8 is, as the parser's errors say it.
            let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let valid = std::str::from_utf8(valid).expect("valid up to here");
            let (line, column) = position_of(valid, valid.len());
            ScenarioError {
                file: path.to_path_buf(),
                line,
                column,
                message: format!(
                    "byte {} is not UTF-8 text (a TOML file is UTF-8)",
                    valid.len()
                ),
            }
        })?;
        let mut s = Self::from_toml_str(&text, path)?;
        // URDF paths are relative to the scenario file.
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        for r in &mut s.robots {
            if let RobotModel::Urdf { path, .. } = &mut r.model {
                if path.is_relative() {
                    *path = dir.join(&*path);
                }
            }
        }
        Ok(s)
    }

    /// The embedded default (the paper's simulation, three supports).
    pub fn default_paper() -> Self {
        Self::from_toml_str(DEFAULT_SCENARIO, Path::new("<embedded>"))
            .expect("the embedded scenario is valid")
    }

    /// Parses and validates TOML text; `file` is used in messages.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|s| position_of(text, s.start))
                .unwrap_or((0, 0));
            ScenarioError {
                file: file.to_path_buf(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        let err = |key: &str, message: String| {
            // Point at the key when it can be found in the text.
            let offset = text.find(key).unwrap_or(0);
            let (line, column) = if text.contains(key) {
                position_of(text, offset)
            } else {
                (0, 0)
            };
            ScenarioError {
                file: file.to_path_buf(),
                line,
                column,
                message,
            }
        };
        if scenario.version != 1 {
            return Err(err(
                "version",
                format!(
                    "unsupported scenario version {}; expected 1",
                    scenario.version
                ),
            ));
        }
        if scenario.robots.is_empty() {
            return Err(err(
                "robots",
                "expected at least one [[robots]] entry".into(),
            ));
        }
        if scenario.robots.len() > coopgrasp_core::MAX_CONTACTS {
            return Err(err(
                "robots",
                format!("at most {} robots", coopgrasp_core::MAX_CONTACTS),
            ));
        }
        if !(3..=64).contains(&scenario.force_distribution.facets) {
            return Err(err(
                "facets",
                format!(
                    "facets must be between 3 and 64, got {}",
                    scenario.force_distribution.facets
                ),
            ));
        }
        let c = &scenario.controller;
        if !(c.omega_n.is_some() || (c.kp.is_some() && c.kv.is_some()))
            || (c.omega_n.is_some() && (c.kp.is_some() || c.kv.is_some()))
        {
            return Err(err(
                "[controller]",
                "give either omega_n (and xi) or both kp and kv".into(),
            ));
        }
        // Gains a loop at dt cannot realise (k_v·dt > 2 makes even the damping term alone
        // overshoot each step): beyond them the computed torques grow without bound and the
        // arithmetic overflows (found by scripts/cli_campaign.py: ξ = 1e30).
        let dt = scenario.simulation.dt.0;
        let (kp, kv) = c.gains();
        let gains = [
            ("kv", "k_v·dt", kv * dt, 2.0),
            ("kp", "k_p·dt²", kp * dt * dt, 1.0),
            (
                "ki",
                "k_i·dt³",
                c.integral_gain().unwrap_or(0.0) * dt.powi(3),
                1.0,
            ),
            (
                "force_feedback",
                "k_f·dt",
                c.force_feedback_gain().unwrap_or(0.0) * dt,
                2.0,
            ),
        ];
        for (key, what, value, limit) in gains {
            if !(value <= limit) {
                let key = if c.omega_n.is_some() && matches!(key, "kp" | "kv") {
                    "omega_n"
                } else {
                    key
                };
                return Err(err(
                    key,
                    format!("controller gains: {what} = {value:e} exceeds {limit}: a loop at dt = {dt} s cannot realise gains this high"),
                ));
            }
        }
        if let Err((key, message)) = scenario
            .trajectory
            .check_bounds(scenario.simulation.duration.0)
        {
            return Err(err(key, message));
        }
        if scenario
            .controller
            .friction_margin
            .is_some_and(|m| m.0 > 1.0)
        {
            return Err(err(
                "friction_margin",
                format!(
                    "controller.friction_margin must be in (0, 1], got {}",
                    scenario.controller.friction_margin.map_or(0.0, |m| m.0)
                ),
            ));
        }
        let w = &scenario.trajectory.waypoints;
        if !w.is_empty() {
            if w[0].t.0 != 0.0 || w.windows(2).any(|p| p[1].t.0 <= p[0].t.0) {
                return Err(err(
                    "waypoints",
                    "waypoint times must start at 0 and increase strictly".into(),
                ));
            }
        }
        for r in &scenario.robots {
            if let RobotModel::Mdh { joints, .. } = &r.model {
                if let Some(bad) = joints
                    .iter()
                    .position(|row| ![0.0, 1.0, 2.0].contains(&row[0].0))
                {
                    return Err(err("mdh", format!("robot '{}': mdh row {}: sigma must be 0 (revolute), 1 (prismatic) or 2 (fixed)", r.name, bad + 1)));
                }
            }
        }
        if let Some(EffortLimit::PerRobot(v)) = &scenario.plant.effort_limit {
            if v.len() != scenario.robots.len() {
                return Err(err(
                    "effort_limit",
                    format!(
                        "plant.effort_limit: expected one number or {} (one per robot), got {}",
                        scenario.robots.len(),
                        v.len()
                    ),
                ));
            }
        }
        if scenario.simulation.dt.0 > scenario.simulation.duration.0 {
            return Err(err(
                "dt",
                format!(
                    "dt = {} s is longer than the duration {} s",
                    scenario.simulation.dt.0, scenario.simulation.duration.0
                ),
            ));
        }
        if let Err(message) = check_steps(scenario.simulation.dt.0, scenario.simulation.duration.0)
        {
            return Err(err("duration", message));
        }
        Ok(scenario)
    }
}
