//! The embedded example's workload, shared by the firmware (`thumbv7em-none-eabihf`, no
//! allocator) and the host build that prints the values the firmware must reproduce bit for bit.
//!
//! Three paper arms (Table 2 of the seed) hold an object on three point contacts (the paper's
//! supports). Measured, one call each: the arm model's construction, forward kinematics, the
//! Jacobian, RNEA, CRBA, forward dynamics, preparing the force problem, the active set cold,
//! warm and with new Jacobians (a tick's case), the paper's method, the minimum-norm
//! reference, and two whole controller ticks — per arm kinematics, Jacobian and inverse
//! dynamics, then one force distribution and the joint torques τ = τ̂ + Jᵀf — for three arms
//! on three contacts and for two arms squeezing the object between two contacts.
//!
//! Everything lives in one [`Workload`], built by a `const fn` into a `static` (nothing on the
//! heap, nothing of its size on the stack). Output lines: `value <label> <hex bits>` (compared
//! with the host), `measure <label> <instructions> <peak stack bytes>` (firmware only) and
//! `size <what> <bytes>`.
//!
//! The scalar is `f64`, or `f32` with the feature `f32` (a Cortex-M4F's FPU is single
//! precision). The inputs are computed in `f64` and rounded once to the scalar, so both builds
//! see the same problem; `value` lines print each result widened to `f64` (exact).
#![no_std]

use core::fmt::Write;

use coopgrasp_core::{
    self as cg, Contact, ContactModel, DataOf, DistributionOf, ForceProblemOf, FrictionModel,
    GraspOf, Method, Model, Pose, Real, RobotTermsOf, Settings, Status,
};

/// The scalar of this build.
#[cfg(not(feature = "f32"))]
pub type Scalar = f64;
/// The scalar of this build.
#[cfg(feature = "f32")]
pub type Scalar = f32;

/// `x` in the build's scalar.
fn s(x: f64) -> Scalar {
    Scalar::lit(x)
}
use nalgebra::{Matrix3, Translation3, Vector3, Vector6};

/// Joints per arm.
pub const DOF: usize = 6;
/// Contacts (= arms) at most.
pub const CONTACTS: usize = 3;
/// Unknowns: three point contacts.
pub const UNKNOWNS: usize = 9;
/// Constraint rows: 3 × (4 facets + 1 unilateral) + 2 × 18 torque limits = 51.
pub const ROWS: usize = 64;

/// The force problem at the example's capacity.
pub type Problem = ForceProblemOf<CONTACTS, DOF, UNKNOWNS, ROWS, Scalar>;
/// The grasp at the example's capacity.
pub type Grasp = GraspOf<CONTACTS, DOF, Scalar>;
/// One arm's workspace.
pub type Data = DataOf<DOF, Scalar>;
/// A distribution at the example's capacity.
pub type Distribution = DistributionOf<CONTACTS, DOF, Scalar>;

/// The measurement a platform provides around each call.
pub trait Meter {
    /// Starts a measurement (paints the stack, reads the counter).
    fn start(&mut self);
    /// Ends it: `(instructions, peak stack bytes)`, or `None` where nothing is measured.
    fn stop(&mut self) -> Option<(u64, usize)>;
}

/// A meter that measures nothing (the host).
pub struct NoMeter;

impl Meter for NoMeter {
    fn start(&mut self) {}
    fn stop(&mut self) -> Option<(u64, usize)> {
        None
    }
}

/// All the workload's state; see the module documentation.
pub struct Workload {
    arms: [Model<Scalar>; CONTACTS],
    data: Data,
    grasp: Grasp,
    problem: Problem,
    out: Distribution,
    tau: [[Scalar; DOF]; CONTACTS],
}

impl Default for Workload {
    fn default() -> Self {
        Self::new()
    }
}

impl Workload {
    /// The empty workload, at compile time.
    pub const fn new() -> Self {
        Workload {
            arms: [Model::empty(), Model::empty(), Model::empty()],
            data: Data::empty(),
            grasp: Grasp::empty(),
            problem: Problem::unprepared(),
            out: Distribution::unsolved(0, Status::MaxIterations),
            tau: [[Scalar::ZERO; DOF]; CONTACTS],
        }
    }
}

/// Arm `j`'s base: on a circle of radius 0.8 m around the object, facing it.
fn base(j: usize) -> Pose<Scalar> {
    let angle = core::f64::consts::TAU * j as f64 / CONTACTS as f64;
    let pose: Pose = Pose::from_parts(
        Translation3::new(0.8 * libm::cos(angle), 0.8 * libm::sin(angle), 0.0),
        nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), angle + core::f64::consts::PI),
    );
    pose.cast::<Scalar>()
}

/// Arm `j`'s configuration at time `t`.
fn configuration(j: usize, t: f64) -> [Scalar; DOF] {
    let s = j as f64;
    let q: [f64; DOF] = [
        0.1 * s + 0.2 * libm::sin(t),
        0.3 + 0.05 * s,
        -0.6 + 0.1 * libm::cos(t),
        0.2,
        0.4 - 0.05 * s,
        0.1 * t,
    ];
    q.map(self::s)
}

/// The object wrench at time `t` (a 2 kg object, slowly moving); with two contacts on the x
/// axis the moment about it cannot be produced and is left out.
fn wrench(t: f64, contacts: usize) -> Vector6<Scalar> {
    let mx = if contacts == 2 {
        0.0
    } else {
        0.2 * libm::sin(t)
    };
    Vector6::new(
        0.5 * libm::sin(0.3 * t),
        0.4 * libm::cos(0.5 * t),
        2.0 * 9.81 + 2.0 * libm::sin(2.0 * t),
        mx,
        0.1 * libm::cos(0.7 * t),
        0.05 * libm::sin(0.3 * t),
    )
    .map(s)
}

/// Three supports under the object (the paper's setting) or two squeezing contacts.
fn contacts(n: usize) -> [Contact<Scalar>; CONTACTS] {
    let mut out = [Contact::<f64> {
        position: Vector3::zeros(),
        rotation: Matrix3::identity(),
        model: ContactModel::Point,
        mu: 0.5,
    }; CONTACTS];
    for (k, c) in out.iter_mut().enumerate().take(n) {
        if n == 3 {
            let a = core::f64::consts::TAU * k as f64 / 3.0;
            c.position = Vector3::new(0.3 * libm::cos(a), 0.3 * libm::sin(a), -0.1);
        } else {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let normal = Vector3::new(-sign, 0.0, 0.0);
            let x_axis = Vector3::z();
            c.position = Vector3::new(0.2 * sign, 0.0, 0.0);
            c.rotation = Matrix3::from_columns(&[x_axis, normal.cross(&x_axis), normal]);
        }
    }
    out.map(|c| Contact {
        position: c.position.map(s),
        rotation: c.rotation.map(s),
        model: ContactModel::Point,
        mu: s(c.mu),
    })
}

/// Prints `value <label> <bits>` for each entry.
fn values(out: &mut impl Write, label: &str, xs: impl IntoIterator<Item = Scalar>) {
    for (i, x) in xs.into_iter().enumerate() {
        let _ = writeln!(out, "value {label}[{i}] {:016x}", x.to_f64().to_bits());
    }
}

/// A distribution's outcome: status, iterations, objective and contact forces.
fn distribution(out: &mut impl Write, label: &str, d: &Distribution) {
    let _ = writeln!(out, "value {label}.status {}", d.status.name());
    let _ = writeln!(out, "value {label}.iterations {}", d.iterations);
    values(out, label, core::iter::once(d.objective));
    for j in 0..d.n_contacts {
        values(out, label, d.contact_forces[j][..3].iter().copied());
    }
}

fn report(out: &mut impl Write, meter: &mut impl Meter, label: &str) {
    if let Some((instructions, stack)) = meter.stop() {
        let _ = writeln!(out, "measure {label} {instructions} {stack}");
    }
}

fn measured<T>(
    out: &mut impl Write,
    meter: &mut impl Meter,
    label: &str,
    call: impl FnOnce() -> T,
) -> T {
    meter.start();
    let result = call();
    report(out, meter, label);
    result
}

/// Runs the workload, printing to `out`.
pub fn run(
    w: &mut Workload,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), cg::Error> {
    let _ = writeln!(out, "scalar {}", Scalar::NAME);
    let _ = writeln!(
        out,
        "size ForceProblemOf<3,6,9,64> {}",
        core::mem::size_of::<Problem>()
    );
    let _ = writeln!(out, "size GraspOf<3,6> {}", core::mem::size_of::<Grasp>());
    let _ = writeln!(out, "size DataOf<6> {}", core::mem::size_of::<Data>());
    let _ = writeln!(out, "size Model {}", core::mem::size_of::<Model<Scalar>>());
    let _ = writeln!(out, "size Workload {}", core::mem::size_of::<Workload>());

    // Each part in a function of its own, so that this frame stays small (the deepest stack is
    // RAM the firmware must leave free).
    build_arms(w, out, meter)?;
    robot_algorithms(w, out, meter)?;
    force_methods(w, out, meter)?;
    ticks(w, out, meter)?;
    let _ = writeln!(out, "done");
    Ok(())
}

#[inline(never)]
fn build_arms(
    w: &mut Workload,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), cg::Error> {
    // The arms (the model's construction measured once).
    for j in 0..CONTACTS {
        // Built into the static (`paper_arm_at` would return the 5 kB model through this frame).
        meter.start();
        cg::paper_arm_into(base(j), &mut w.arms[j]);
        report(out, meter, "paper_arm_into");
    }
    let model = &w.arms[0];
    w.data.set_model(model)?;

    Ok(())
}

#[inline(never)]
fn robot_algorithms(
    w: &mut Workload,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), cg::Error> {
    // Kinematics and dynamics of arm 1.
    let model = &w.arms[0];
    let q = configuration(0, 0.3);
    let v = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05].map(s);
    let a = [0.5, 0.1, -0.3, 0.2, -0.1, 0.3].map(s);
    let data = &mut w.data;
    let pose = measured(out, meter, "forward_kinematics", || {
        cg::forward_kinematics(model, data, &q)
    })?;
    values(out, "fk", pose.to_homogeneous().iter().copied());
    measured(out, meter, "jacobian", || cg::jacobian(model, data, &q))?;
    values(out, "jacobian", data.jacobian().iter().copied());
    measured(out, meter, "rnea", || {
        cg::rnea(model, data, &q, &v, &a).map(|_| ())
    })?;
    values(out, "rnea", data.tau().iter().copied());
    measured(out, meter, "crba", || cg::crba(model, data, &q))?;
    values(out, "crba", data.mass_matrix().iter().copied());
    let tau = [1.0, -2.0, 3.0, 0.5, -0.5, 0.25].map(s);
    measured(out, meter, "forward_dynamics", || {
        cg::forward_dynamics(model, data, &q, &v, &tau).map(|_| ())
    })?;
    values(out, "forward_dynamics", data.ddq().iter().copied());

    Ok(())
}

#[inline(never)]
fn force_methods(
    w: &mut Workload,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), cg::Error> {
    // The force problem: three supports, each arm's Jacobian and τ̂, τ_max = 40 N·m (the arms reach over 0.8 m: the paper's 10 N·m cannot squeeze a 2 kg object).
    let three = contacts(3);
    w.grasp.contacts.clear();
    w.grasp.robots.clear();
    for c in &three {
        w.grasp.contacts.push(*c);
        let mut robot = RobotTermsOf::<DOF, Scalar>::new(DOF)?;
        robot.tau_max = [s(40.0); DOF];
        w.grasp.robots.push(Some(robot));
    }
    w.grasp.friction = FrictionModel::Pyramid { facets: 4 };
    tick_kinematics(w, 3, 0.0)?;
    let (grasp, problem) = (&w.grasp, &mut w.problem);
    measured(out, meter, "prepare/3", || {
        problem.reprepare(grasp, Method::ActiveSet, Settings::default())
    })?;
    let w0 = wrench(0.3, 3);
    w.problem.reset();
    let (problem, result) = (&mut w.problem, &mut w.out);
    measured(out, meter, "active_set/3", || {
        problem.solve_into(&w0, result)
    })?;
    distribution(out, "active_set", result);
    let w1 = wrench(0.301, 3);
    measured(out, meter, "active_set_warm/3", || {
        problem.solve_into(&w1, result)
    })?;
    distribution(out, "active_set_warm", result);
    tick_kinematics(w, 3, 0.01)?;
    let (problem, result) = (&mut w.problem, &mut w.out);
    let w2 = wrench(0.302, 3);
    measured(out, meter, "active_set_moving/3", || {
        problem.solve_into(&w2, result)
    })?;
    distribution(out, "active_set_moving", result);

    // The paper's method on the exact cone and the minimum-norm reference, same robots.
    w.grasp.friction = FrictionModel::Cone;
    w.problem
        .reprepare(&w.grasp, Method::Paper, Settings::default())?;
    let (problem, result) = (&mut w.problem, &mut w.out);
    measured(out, meter, "paper/3", || problem.solve_into(&w0, result))?;
    distribution(out, "paper", result);
    w.grasp.friction = FrictionModel::Pyramid { facets: 4 };
    w.problem
        .reprepare(&w.grasp, Method::MinNorm, Settings::default())?;
    let (problem, result) = (&mut w.problem, &mut w.out);
    measured(out, meter, "min_norm/3", || problem.solve_into(&w0, result))?;
    distribution(out, "min_norm", result);

    Ok(())
}

#[inline(never)]
fn ticks(w: &mut Workload, out: &mut impl Write, meter: &mut impl Meter) -> Result<(), cg::Error> {
    // Whole ticks: three arms on three supports, then two arms squeezing.
    w.problem
        .reprepare(&w.grasp, Method::ActiveSet, Settings::default())?;
    let _ = w.problem.solve_into(&wrench(0.4, 3), &mut w.out)?;
    meter.start();
    tick(w, 3, 0.41)?;
    report(out, meter, "tick/3");
    distribution(out, "tick3", &w.out);
    for j in 0..3 {
        values(out, "tick3.tau", w.tau[j].iter().copied());
    }
    let two = contacts(2);
    w.grasp.contacts.truncate(2);
    w.grasp.robots.truncate(2);
    w.grasp.contacts[..2].copy_from_slice(&two[..2]);
    tick_kinematics(w, 2, 0.5)?;
    w.problem
        .reprepare(&w.grasp, Method::ActiveSet, Settings::default())?;
    let _ = w.problem.solve_into(&wrench(0.5, 2), &mut w.out)?;
    meter.start();
    tick(w, 2, 0.51)?;
    report(out, meter, "tick/2");
    distribution(out, "tick2", &w.out);
    for j in 0..2 {
        values(out, "tick2.tau", w.tau[j].iter().copied());
    }
    Ok(())
}

/// Per arm: kinematics, Jacobian and inverse dynamics at time `t`, into the grasp's robot terms
/// (for preparing) — the robot-state half of a tick.
fn tick_kinematics(w: &mut Workload, arms: usize, t: f64) -> Result<(), cg::Error> {
    for j in 0..arms {
        let model = &w.arms[j];
        let q = configuration(j, t);
        let v = [Scalar::ZERO; DOF];
        cg::jacobian(model, &mut w.data, &q)?;
        let mut tau_hat = [Scalar::ZERO; DOF];
        tau_hat.copy_from_slice(cg::rnea(model, &mut w.data, &q, &v, &v)?);
        let robot = w.grasp.robots[j].as_mut().expect("set");
        robot.tau_hat[..DOF].copy_from_slice(&tau_hat);
        robot.jacobian = w.data.jacobian;
        if w.problem.grasp().contacts.len() == arms {
            w.problem.set_robot_state(j, &w.data.jacobian, &tau_hat)?;
        }
    }
    Ok(())
}

/// One controller tick at time `t`: per arm kinematics, Jacobian and inverse dynamics (the
/// prepared problem gets the new state), one force distribution, then τ = τ̂ + Jᵀf per arm.
fn tick(w: &mut Workload, arms: usize, t: f64) -> Result<(), cg::Error> {
    let mut tau_hat = [[Scalar::ZERO; DOF]; CONTACTS];
    for (j, hat) in tau_hat.iter_mut().enumerate().take(arms) {
        let model = &w.arms[j];
        let q = configuration(j, t);
        let v = [s(0.01 * j as f64); DOF];
        let a = [Scalar::ZERO; DOF];
        cg::forward_kinematics(model, &mut w.data, &q)?;
        cg::jacobian(model, &mut w.data, &q)?;
        hat.copy_from_slice(cg::rnea(model, &mut w.data, &q, &v, &a)?);
        w.problem.set_robot_state(j, &w.data.jacobian, hat)?;
    }
    w.problem.solve_into(&wrench(t, arms), &mut w.out)?;
    for j in 0..arms {
        for k in 0..DOF {
            w.tau[j][k] = tau_hat[j][k] + w.out.torques[j][k];
        }
    }
    Ok(())
}
