//! The grasp model: contacts on the object, contact models, the grasp matrix (seed eq. 9) and
//! the constraints of the force-distribution problem (seed eqs. 10–13, 11, 12).
//!
//! Everything is expressed in one **common frame** (typically the object frame, seed's
//! (x₀, y₀, z₀)) with positions relative to the object's centre of mass. Each contact has a frame
//! whose z axis is the **inward normal** (pointing into the object); the unknowns of contact j are
//! its force (and moment) *on the object* in that contact frame:
//!
//! | model | unknowns (contact frame) | constraints |
//! |---|---|---|
//! | point contact with friction (the paper) | f = (fₓ, f_y, f_z) | friction cone or pyramid, f_z ≥ f_min |
//! | soft finger | (fₓ, f_y, f_z, m_z) | as point, plus \|m_z\| ≤ γ f_z |
//! | rigid grasp | (f, m) ∈ ℝ⁶ | none (bilateral) |
use arrayvec::ArrayVec;
use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};

use crate::error::Error;
use crate::model::MAX_DOF;
use crate::options::{ContactKind, FrictionKind};
use crate::scalar::Real;

/// Most contacts in one grasp.
pub const MAX_CONTACTS: usize = 8;
/// Most unknowns (8 rigid grasps × 6).
pub const MAX_UNKNOWNS: usize = 6 * MAX_CONTACTS;

/// How a contact transmits force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactModel<T: Real = f64> {
    /// Point contact with Coulomb friction: a force, no moment.
    Point,
    /// Soft finger: a force plus a torsional moment about the normal, |m_z| ≤ γ·f_z beside
    /// |f_t| ≤ μ f_z (decoupled limits: the model the paper's pyramid belongs to, each friction
    /// bounded on its own).
    SoftFinger {
        /// Torsional friction coefficient γ (m).
        torsion: T,
    },
    /// Soft finger whose tangential and torsional friction share one limit surface, as a real
    /// (elliptic) contact patch: (|f_t|/μ)² + (m_z/γ)² ≤ f_z², γ > 0. The pyramid linearises it
    /// inside, |f_t|_k/μ' + |m_z|/γ ≤ f_z per facet (μ' the inscribed pyramid's); the exact
    /// second-order cone is Clarabel's.
    SoftFingerCoupled {
        /// Torsional friction coefficient γ (m), > 0.
        torsion: T,
    },
    /// Rigid (welded) grasp: any force and moment, bilateral.
    Rigid,
}

impl<T: Real> ContactModel<T> {
    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        match self {
            ContactModel::Point => 3,
            ContactModel::SoftFinger { .. } | ContactModel::SoftFingerCoupled { .. } => 4,
            ContactModel::Rigid => 6,
        }
    }
    /// Whether the contact is unilateral with friction (point and soft finger).
    pub fn is_frictional(&self) -> bool {
        !matches!(self, ContactModel::Rigid)
    }
    /// The model of `kind`; `torsion` (γ, m) is used by the soft finger only.
    pub fn from_kind(kind: ContactKind, torsion: T) -> Self {
        match kind {
            ContactKind::Point => ContactModel::Point,
            ContactKind::Soft => ContactModel::SoftFinger { torsion },
            ContactKind::SoftCoupled => ContactModel::SoftFingerCoupled { torsion },
            ContactKind::Rigid => ContactModel::Rigid,
        }
    }
    /// Torsional friction γ of either soft finger (m); `None` for point contacts and rigid
    /// grasps.
    pub fn torsion(&self) -> Option<T> {
        match *self {
            ContactModel::SoftFinger { torsion } | ContactModel::SoftFingerCoupled { torsion } => {
                Some(torsion)
            }
            _ => None,
        }
    }
    /// The model's kind, without its parameters (its name: `point`, `soft`, `soft_coupled`,
    /// `rigid`).
    pub fn kind(&self) -> ContactKind {
        match self {
            ContactModel::Point => ContactKind::Point,
            ContactModel::SoftFinger { .. } => ContactKind::Soft,
            ContactModel::SoftFingerCoupled { .. } => ContactKind::SoftCoupled,
            ContactModel::Rigid => ContactKind::Rigid,
        }
    }
}

/// One contact between a robot and the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact<T: Real = f64> {
    /// Contact point relative to the object's centre of mass, common frame (m).
    pub position: Vector3<T>,
    /// `common_from_contact`: columns are the contact frame's axes; z is the inward normal.
    pub rotation: Matrix3<T>,
    /// Contact model.
    pub model: ContactModel<T>,
    /// Coulomb friction coefficient μ (> 0; ignored by rigid grasps).
    pub mu: T,
}

/// How the friction cone |f_t| ≤ μ f_z is represented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrictionModel {
    /// Inscribed pyramid with `facets` sides: f_t·uᵢ ≤ μ cos(π/k) f_z for uᵢ at angles 2πi/k
    /// (k = 4 gives the paper's |fₓ|, |f_y| ≤ μ√2/2 · f_z, eq. 13 read correctly).
    Pyramid {
        /// Number of facets k ≥ 3.
        facets: usize,
    },
    /// The exact second-order cone.
    Cone,
}

impl FrictionModel {
    /// The model's kind, without its parameters (its name: `pyramid`, `cone`).
    pub fn kind(&self) -> FrictionKind {
        match self {
            FrictionModel::Pyramid { .. } => FrictionKind::Pyramid,
            FrictionModel::Cone => FrictionKind::Cone,
        }
    }
    /// The model of `kind`, a pyramid with `facets` sides.
    pub fn from_kind(kind: FrictionKind, facets: usize) -> Self {
        match kind {
            FrictionKind::Pyramid => FrictionModel::Pyramid { facets },
            FrictionKind::Cone => FrictionModel::Cone,
        }
    }
}

/// The robot terms at the default capacity ([`MAX_DOF`] joints).
pub type RobotTerms<T = f64> = RobotTermsOf<MAX_DOF, T>;

/// The robot behind a contact: its contact Jacobian and torque terms (seed eq. 11, 18).
///
/// Sized for robots of at most `D` joints; [`RobotTerms`] is the default ([`MAX_DOF`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotTermsOf<const D: usize, T: Real = f64> {
    /// Joints.
    pub nq: usize,
    /// Contact Jacobian, common frame: rows 0–2 the contact point's velocity, rows 3–5 the
    /// angular velocity (needed only for soft-finger and rigid contacts).
    pub jacobian: SMatrix<T, 6, D>,
    /// Torque limits τ_max (N·m; ∞ for none).
    pub tau_max: [T; D],
    /// The robot's own dynamics torque τ̂ (gravity and inertia), for the objective and the
    /// optional total-torque limits.
    pub tau_hat: [T; D],
    /// Diagonal weights qⱼ of the weighted-torque objective.
    pub weights: [T; D],
    /// Limit the total torque τ̂ + Jᵀf instead of Jᵀf alone.
    pub limit_total_torque: bool,
}

impl<const D: usize, T: Real> RobotTermsOf<D, T> {
    /// A robot with `nq` joints, a translational Jacobian `jacobian` (3 × nq, column-major
    /// slice), no torque limits, zero τ̂, unit weights.
    pub fn new(nq: usize) -> Result<Self, Error> {
        if nq > D {
            return Err(Error::TooManyJoints { max: D });
        }
        Ok(RobotTermsOf {
            nq,
            jacobian: SMatrix::zeros(),
            tau_max: [T::INFINITY; D],
            tau_hat: [T::ZERO; D],
            weights: [T::ONE; D],
            limit_total_torque: false,
        })
    }
}

/// Which constraint a message is about. Indices are 0-based in the data and printed 1-based
/// ("contact 1" is the first contact), as in the seed ("robot 1", "robot 2").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstraintId {
    /// A facet of the friction pyramid (or a tangent plane of the cone).
    Friction {
        /// Contact.
        contact: usize,
        /// Facet.
        facet: usize,
    },
    /// The exact friction cone of a contact.
    FrictionCone {
        /// Contact.
        contact: usize,
    },
    /// f_z ≥ f_min.
    Unilateral {
        /// Contact.
        contact: usize,
    },
    /// |m_z| ≤ γ f_z, upper (`positive = true`) or lower side.
    Torsion {
        /// Contact.
        contact: usize,
        /// Which side.
        positive: bool,
    },
    /// A joint-torque limit of the robot at `contact`.
    Torque {
        /// Contact (= robot).
        contact: usize,
        /// Joint.
        joint: usize,
        /// Upper (`true`) or lower limit.
        upper: bool,
    },
}

impl core::fmt::Display for ConstraintId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ConstraintId::Friction { contact, facet } => {
                write!(f, "contact {} friction facet {}", contact + 1, facet + 1)
            }
            ConstraintId::FrictionCone { contact } => {
                write!(f, "contact {} friction cone", contact + 1)
            }
            ConstraintId::Unilateral { contact } => {
                write!(f, "contact {} normal force >= f_min", contact + 1)
            }
            ConstraintId::Torsion { contact, positive } => {
                write!(
                    f,
                    "contact {} {} torsion limit",
                    contact + 1,
                    if positive { "upper" } else { "lower" }
                )
            }
            ConstraintId::Torque {
                contact,
                joint,
                upper,
            } => {
                write!(
                    f,
                    "robot {} joint {} {} torque",
                    contact + 1,
                    joint + 1,
                    if upper { "upper" } else { "lower" }
                )
            }
        }
    }
}

/// A linear constraint local to one contact: `coeffs · g_j ≤ bound`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalConstraint<T: Real = f64> {
    /// Which one.
    pub id: ConstraintId,
    /// Contact whose unknowns it involves.
    pub contact: usize,
    /// Coefficients on that contact's unknowns (first `dim` used).
    pub coeffs: [T; 6],
    /// Right-hand side.
    pub bound: T,
}

/// The grasp at the default capacity ([`MAX_CONTACTS`] contacts, [`MAX_DOF`] joints per robot).
pub type Grasp<T = f64> = GraspOf<MAX_CONTACTS, MAX_DOF, T>;

/// The force-distribution problem: a grasp, the wrench the contacts must apply, and the limits.
///
/// Sized for at most `C` contacts whose robots have at most `D` joints each; [`Grasp`] is the
/// default ([`MAX_CONTACTS`], [`MAX_DOF`]), e.g. `GraspOf<3, 6>` the paper's three arms.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspOf<const C: usize, const D: usize, T: Real = f64> {
    /// The contacts.
    pub contacts: ArrayVec<Contact<T>, C>,
    /// Per contact, the robot terms (Jacobian, torque limits, weights) when known.
    pub robots: ArrayVec<Option<RobotTermsOf<D, T>>, C>,
    /// Friction representation.
    pub friction: FrictionModel,
    /// Minimum normal force (N, ≥ 0; the paper: 0).
    pub f_min: T,
    /// Use Q = I, p = 0 even when robot terms are present (the paper's simulation: torque
    /// limits, but no torque weighting).
    pub identity_objective: bool,
}

impl<const C: usize, const D: usize, T: Real> GraspOf<C, D, T> {
    /// A grasp with no contacts (not valid for a solve), built at compile time where it is a
    /// `static`; contacts are pushed into it, or it is the target of a `clone_from`.
    pub const fn empty() -> Self {
        GraspOf {
            contacts: ArrayVec::new_const(),
            robots: ArrayVec::new_const(),
            friction: FrictionModel::Pyramid { facets: 4 },
            f_min: T::ZERO,
            identity_objective: false,
        }
    }

    /// A grasp with the paper's defaults (4-facet pyramid, f_min = 0) and no robots.
    pub fn new(contacts: &[Contact<T>]) -> Result<Self, Error> {
        if contacts.is_empty() {
            return Err(Error::Dimension {
                what: "contacts (at least one)",
                expected: 1,
                got: 0,
            });
        }
        if contacts.len() > C {
            return Err(Error::Dimension {
                what: "contacts (capacity)",
                expected: C,
                got: contacts.len(),
            });
        }
        let mut g = GraspOf {
            contacts: contacts.iter().copied().collect(),
            robots: contacts.iter().map(|_| None).collect(),
            friction: FrictionModel::Pyramid { facets: 4 },
            f_min: T::ZERO,
            identity_objective: false,
        };
        g.friction = FrictionModel::Pyramid { facets: 4 };
        g.validate()?;
        Ok(g)
    }

    /// Checks every number: finite positions, orthonormal right-handed rotations, μ > 0,
    /// γ ≥ 0, f_min ≥ 0, k ≥ 3, finite Jacobians, τ_max > 0.
    pub fn validate(&self) -> Result<(), Error> {
        let bad =
            |contact: usize, message: &'static str| Error::InvalidContact { contact, message };
        if self.robots.len() != self.contacts.len() {
            return Err(Error::Dimension {
                what: "robots (one entry per contact)",
                expected: self.contacts.len(),
                got: self.robots.len(),
            });
        }
        for (i, c) in self.contacts.iter().enumerate() {
            if c.position.iter().any(|x| !x.is_finite()) {
                return Err(bad(i, "position must be finite"));
            }
            crate::spatial::check_rotation(&c.rotation, "contact rotation").map_err(|_| {
                bad(
                    i,
                    "rotation must be a proper rotation matrix (orthonormal, det +1, finite)",
                )
            })?;
            if c.model.is_frictional() && !(c.mu > T::ZERO && c.mu.is_finite()) {
                return Err(bad(
                    i,
                    "friction coefficient mu must be positive and finite",
                ));
            }
            // A rigid grasp does not use μ, but a negative or non-finite one is a mistake in
            // the input all the same (it used to be accepted silently).
            if !c.model.is_frictional() && !(c.mu >= T::ZERO && c.mu.is_finite()) {
                return Err(bad(
                    i,
                    "friction coefficient mu must be non-negative and finite (a rigid grasp does not use it)",
                ));
            }
            if let ContactModel::SoftFinger { torsion } = c.model {
                if !(torsion >= T::ZERO && torsion.is_finite()) {
                    return Err(bad(
                        i,
                        "torsional friction coefficient must be non-negative and finite",
                    ));
                }
            }
            if let ContactModel::SoftFingerCoupled { torsion } = c.model {
                if !(torsion > T::ZERO && torsion.is_finite()) {
                    return Err(bad(
                        i,
                        "a coupled soft finger's torsional friction coefficient must be positive and finite",
                    ));
                }
            }
            if let Some(robot) = &self.robots[i] {
                if robot.nq > D {
                    return Err(Error::TooManyJoints { max: D });
                }
                if robot
                    .jacobian
                    .columns(0, robot.nq)
                    .iter()
                    .any(|x| !x.is_finite())
                    || robot.tau_hat[..robot.nq].iter().any(|x| !x.is_finite())
                {
                    return Err(bad(i, "robot Jacobian and tau_hat must be finite"));
                }
                if robot.tau_max[..robot.nq].iter().any(|x| !(*x > T::ZERO)) {
                    return Err(bad(
                        i,
                        "torque limits must be positive (use infinity for none)",
                    ));
                }
                if robot.weights[..robot.nq]
                    .iter()
                    .any(|x| !(*x >= T::ZERO && x.is_finite()))
                {
                    return Err(bad(i, "weights must be non-negative and finite"));
                }
            }
        }
        if !(self.f_min >= T::ZERO && self.f_min.is_finite()) {
            return Err(Error::InvalidGrasp {
                message: "f_min must be non-negative and finite",
            });
        }
        if let FrictionModel::Pyramid { facets } = self.friction {
            if !(3..=64).contains(&facets) {
                return Err(Error::InvalidGrasp {
                    message: "a friction pyramid needs 3 to 64 facets",
                });
            }
        }
        Ok(())
    }

    /// Whether the objective (Q, p) depends on the robots' state: false with
    /// [`GraspOf::identity_objective`] or without robot terms, where every block is (I, 0).
    pub fn objective_follows_robot_state(&self) -> bool {
        !self.identity_objective && self.robots.iter().any(Option::is_some)
    }

    /// Total number of unknowns.
    pub fn unknowns(&self) -> usize {
        self.contacts.iter().map(|c| c.model.dim()).sum()
    }

    /// Per contact, the offset of its unknowns in G and their number (for loops over many
    /// constraints: [`Grasp::offset`] sums over the contacts before).
    pub(crate) fn offsets_and_dims(&self) -> ([usize; C], [usize; C]) {
        let mut offsets = [0usize; C];
        let mut dims = [0usize; C];
        let mut off = 0;
        for (j, c) in self.contacts.iter().enumerate() {
            offsets[j] = off;
            dims[j] = c.model.dim();
            off += dims[j];
        }
        (offsets, dims)
    }

    /// Offset of contact `j`'s unknowns in G.
    pub fn offset(&self, j: usize) -> usize {
        self.contacts[..j].iter().map(|c| c.model.dim()).sum()
    }

    /// `B_j`: contact-frame unknowns → `[f; m]` at the contact point, common frame (6 × dim).
    pub fn contact_wrench_map(&self, j: usize) -> SMatrix<T, 6, 6> {
        let c = &self.contacts[j];
        let mut b = SMatrix::<T, 6, 6>::zeros();
        b.fixed_view_mut::<3, 3>(0, 0).copy_from(&c.rotation);
        match c.model {
            ContactModel::Point => {}
            ContactModel::SoftFinger { .. } | ContactModel::SoftFingerCoupled { .. } => b
                .fixed_view_mut::<3, 1>(3, 3)
                .copy_from(&c.rotation.column(2)),
            ContactModel::Rigid => b.fixed_view_mut::<3, 3>(3, 3).copy_from(&c.rotation),
        }
        b
    }

    /// Grasp-matrix block `A_j` (6 × dim, seed eq. 9 generalised): the object wrench about the
    /// centre of mass produced by contact `j`'s unknowns.
    pub fn grasp_block(&self, j: usize) -> SMatrix<T, 6, 6> {
        let b = self.contact_wrench_map(j);
        let p = crate::spatial::skew(&self.contacts[j].position);
        let mut a = b;
        let moment = p * b.fixed_view::<3, 6>(0, 0) + b.fixed_view::<3, 6>(3, 0);
        a.fixed_view_mut::<3, 6>(3, 0).copy_from(&moment);
        a
    }

    /// Column `k` of [`Grasp::contact_wrench_map`] (`[f; m]` at the contact point per unit of
    /// unknown `k`), without building the 6 × 6 map.
    #[inline]
    pub fn contact_wrench_column(&self, j: usize, k: usize) -> Vector6<T> {
        let c = &self.contacts[j];
        let r = &c.rotation;
        let (force, moment) = match (c.model, k) {
            (_, 0..=2) => (r.column(k).into_owned(), Vector3::zeros()),
            (ContactModel::SoftFinger { .. } | ContactModel::SoftFingerCoupled { .. }, 3) => {
                (Vector3::zeros(), r.column(2).into_owned())
            }
            (ContactModel::Rigid, 3..=5) => (Vector3::zeros(), r.column(k - 3).into_owned()),
            _ => (Vector3::zeros(), Vector3::zeros()),
        };
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// Column `k` of [`Grasp::grasp_block`] (the object wrench about the centre of mass per unit
    /// of unknown `k`), without building the block; the same arithmetic, so the same bits.
    #[inline]
    pub fn grasp_column(&self, j: usize, k: usize) -> Vector6<T> {
        let b = self.contact_wrench_column(j, k);
        let p = &self.contacts[j].position;
        let f = Vector3::new(b[0], b[1], b[2]);
        // skew(p)·f written out: the block's product sums the same two non-zero terms.
        let pf = Vector3::new(
            -p.z * f.y + p.y * f.z,
            p.z * f.x + -p.x * f.z,
            -p.y * f.x + p.x * f.y,
        );
        Vector6::new(b[0], b[1], b[2], pf.x + b[3], pf.y + b[4], pf.z + b[5])
    }

    /// The object wrench `A·G` of a stacked unknown vector `g`.
    pub fn wrench_of(&self, g: &[T]) -> Vector6<T> {
        let mut w = Vector6::zeros();
        let mut off = 0;
        for j in 0..self.contacts.len() {
            // A constant length per contact model, so that the loop unrolls (the same sum).
            let g_j = &g[off..];
            match self.contacts[j].model {
                ContactModel::Point => self.add_contact_wrench::<3>(j, g_j, &mut w),
                ContactModel::SoftFinger { .. } | ContactModel::SoftFingerCoupled { .. } => {
                    self.add_contact_wrench::<4>(j, g_j, &mut w)
                }
                ContactModel::Rigid => self.add_contact_wrench::<6>(j, g_j, &mut w),
            }
            off += self.contacts[j].model.dim();
        }
        w
    }

    /// Adds contact `j`'s object wrench for its unknowns `g_j` (the first `N`, its dimension).
    #[inline(always)]
    fn add_contact_wrench<const N: usize>(&self, j: usize, g_j: &[T], w: &mut Vector6<T>) {
        for (k, &x) in g_j[..N].iter().enumerate() {
            *w += self.grasp_column(j, k) * x;
        }
    }

    /// The joint torques `J_jᵀ B_j g_j` that contact `j`'s unknowns cost its robot (rows beyond
    /// the robot's `nq` are zero). Uses the block structure of `B_j` (≈ 10× fewer flops than the
    /// dense product, measured: it dominated the solve time).
    pub fn torque_map(&self, j: usize) -> Option<SMatrix<T, D, 6>> {
        let mut map = SMatrix::<T, D, 6>::zeros();
        self.torque_map_into(j, &mut map).then_some(map)
    }

    /// [`Grasp::torque_map`] into `map` (rows `0..nq` written, all six columns; the rows
    /// beyond left as they are), false without robot terms: the hot paths fill a buffer
    /// instead of moving a 768-byte matrix.
    #[inline]
    pub fn torque_map_into(&self, j: usize, map: &mut SMatrix<T, D, 6>) -> bool {
        let Some(robot) = self.robots[j].as_ref() else {
            return false;
        };
        let c = &self.contacts[j];
        let r = &c.rotation;
        for k in 0..robot.nq {
            // Rows `row..row + 3` of the Jacobian's column k.
            let rows3 = |row: usize| {
                Vector3::new(
                    robot.jacobian[(row, k)],
                    robot.jacobian[(row + 1, k)],
                    robot.jacobian[(row + 2, k)],
                )
            };
            let f = r.tr_mul(&rows3(0));
            map[(k, 0)] = f.x;
            map[(k, 1)] = f.y;
            map[(k, 2)] = f.z;
            map[(k, 3)] = T::ZERO;
            map[(k, 4)] = T::ZERO;
            map[(k, 5)] = T::ZERO;
            match c.model {
                ContactModel::Point => {}
                ContactModel::SoftFinger { .. } | ContactModel::SoftFingerCoupled { .. } => {
                    map[(k, 3)] = r.column(2).dot(&rows3(3));
                }
                ContactModel::Rigid => {
                    let m = r.tr_mul(&rows3(3));
                    map[(k, 3)] = m.x;
                    map[(k, 4)] = m.y;
                    map[(k, 5)] = m.z;
                }
            }
        }
        true
    }

    /// Every linear constraint (pyramid facets, unilateral, torsion, torque limits), in order.
    /// With `FrictionModel::Cone` the friction rows are left out (the cone is not linear).
    pub fn for_each_linear_constraint(&self, mut f: impl FnMut(LocalConstraint<T>)) {
        // The facet directions are the same for every contact: computed once per call (for up
        // to 16 facets; the trigonometry was a twentieth of a 3-contact solve).
        const CACHED: usize = 16;
        let mut map = SMatrix::<T, D, 6>::zeros();
        let mut directions = [(T::ZERO, T::ZERO); CACHED];
        let mut inscribed = T::ONE;
        if let FrictionModel::Pyramid { facets } = self.friction {
            let k = T::lit(facets as f64);
            inscribed = crate::math::cos(T::pi() / k);
            for (i, d) in directions.iter_mut().enumerate().take(facets) {
                *d = crate::math::sin_cos(T::lit(2.0) * T::pi() * T::lit(i as f64) / k);
            }
        }
        for (j, c) in self.contacts.iter().enumerate() {
            if c.model.is_frictional() {
                if let FrictionModel::Pyramid { facets } = self.friction {
                    let k = T::lit(facets as f64);
                    let mu_eff = c.mu * inscribed;
                    // A coupled soft finger's facets also carry the torsion, with either sign:
                    // t_k·f_t + σ (μ'/γ) m_z ≤ μ' f_z (2k facets, numbered k·(σ < 0) + i).
                    let coupling = match c.model {
                        ContactModel::SoftFingerCoupled { torsion } => Some(mu_eff / torsion),
                        _ => None,
                    };
                    let signs: &[T] = if coupling.is_some() {
                        &[T::ONE, -T::ONE]
                    } else {
                        &[T::ZERO]
                    };
                    for (half, sign) in signs.iter().enumerate() {
                        for i in 0..facets {
                            let (s, co) = if i < CACHED {
                                directions[i]
                            } else {
                                crate::math::sin_cos(T::lit(2.0) * T::pi() * T::lit(i as f64) / k)
                            };
                            f(LocalConstraint {
                                id: ConstraintId::Friction {
                                    contact: j,
                                    facet: half * facets + i,
                                },
                                contact: j,
                                coeffs: [
                                    co,
                                    s,
                                    -mu_eff,
                                    *sign * coupling.unwrap_or(T::ZERO),
                                    T::ZERO,
                                    T::ZERO,
                                ],
                                bound: T::ZERO,
                            });
                        }
                    }
                }
                f(LocalConstraint {
                    id: ConstraintId::Unilateral { contact: j },
                    contact: j,
                    coeffs: [T::ZERO, T::ZERO, -T::ONE, T::ZERO, T::ZERO, T::ZERO],
                    bound: -self.f_min,
                });
                // Both soft fingers bound the torsion by γ f_z (for the coupled one it is the
                // limit surface's own bound at f_t = 0, kept so that the exact cone — which
                // leaves the facets out — sees it).
                if let Some(torsion) = c.model.torsion() {
                    for positive in [true, false] {
                        let sign = if positive { T::ONE } else { -T::ONE };
                        f(LocalConstraint {
                            id: ConstraintId::Torsion {
                                contact: j,
                                positive,
                            },
                            contact: j,
                            coeffs: [T::ZERO, T::ZERO, -torsion, sign, T::ZERO, T::ZERO],
                            bound: T::ZERO,
                        });
                    }
                }
            }
            if let (Some(robot), true) = (&self.robots[j], self.torque_map_into(j, &mut map)) {
                for joint in 0..robot.nq {
                    if !robot.tau_max[joint].is_finite() {
                        continue;
                    }
                    for upper in [true, false] {
                        f(Self::torque_constraint(j, robot, joint, upper, &map));
                    }
                }
            }
        }
    }

    /// The torque limit of `joint` of the robot at contact `j` (`robot`, its torque map `map`),
    /// upper (`τ ≤ τ_max`) or lower: `±map[joint]·g_j ≤ τ_max ∓ τ̂` (τ̂ only with
    /// `limit_total_torque`), as [`Grasp::for_each_linear_constraint`] lists it.
    pub(crate) fn torque_constraint(
        j: usize,
        robot: &RobotTermsOf<D, T>,
        joint: usize,
        upper: bool,
        map: &SMatrix<T, D, 6>,
    ) -> LocalConstraint<T> {
        let limit = robot.tau_max[joint];
        let hat = if robot.limit_total_torque {
            robot.tau_hat[joint]
        } else {
            T::ZERO
        };
        let mut row = [T::ZERO; 6];
        for (k, r) in row.iter_mut().enumerate() {
            *r = map[(joint, k)];
        }
        let id = ConstraintId::Torque {
            contact: j,
            joint,
            upper,
        };
        if upper {
            LocalConstraint {
                id,
                contact: j,
                coeffs: row,
                bound: limit - hat,
            }
        } else {
            LocalConstraint {
                id,
                contact: j,
                coeffs: row.map(|x| -x),
                bound: limit + hat,
            }
        }
    }

    /// The objective's block for contact `j`: `(Q_j, p_j)` in contact-frame unknowns. With robot
    /// terms: `Q_j = Bᵀ J diag(w) Jᵀ B`, `p_j = Bᵀ J diag(w) τ̂` (seed eq. 18); without: `Q = I`,
    /// `p = 0` (the paper's simulation).
    pub fn objective_block(&self, j: usize) -> (SMatrix<T, 6, 6>, Vector6<T>) {
        if self.identity_objective {
            return (SMatrix::identity(), Vector6::zeros());
        }
        let mut map = SMatrix::<T, D, 6>::zeros();
        if self.torque_map_into(j, &mut map) {
            self.objective_block_of_map(j, &map)
        } else {
            (SMatrix::identity(), Vector6::zeros())
        }
    }

    /// [`Grasp::objective_block`] from contact `j`'s torque map, already computed by
    /// [`Grasp::torque_map_into`] (the force solver computes each map once per robot state).
    pub fn objective_block_of_map(
        &self,
        j: usize,
        map: &SMatrix<T, D, 6>,
    ) -> (SMatrix<T, 6, 6>, Vector6<T>) {
        match &self.robots[j] {
            Some(robot) if !self.identity_objective => {
                // Only the contact's dim × dim block is non-zero (symmetric).
                let d = self.contacts[j].model.dim();
                let mut q = SMatrix::<T, 6, 6>::zeros();
                let mut p = Vector6::zeros();
                for joint in 0..robot.nq {
                    let w = robot.weights[joint];
                    let wt = w * robot.tau_hat[joint];
                    for a in 0..d {
                        let ra = map[(joint, a)];
                        p[a] += ra * wt;
                        let wa = w * ra;
                        for b in a..d {
                            q[(a, b)] += wa * map[(joint, b)];
                        }
                    }
                }
                for a in 0..d {
                    for b in 0..a {
                        q[(a, b)] = q[(b, a)];
                    }
                }
                (q, p)
            }
            _ => (SMatrix::identity(), Vector6::zeros()),
        }
    }
}
