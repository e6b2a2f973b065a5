//! The named options of the core, defined once: the force-distribution [`Method`], the
//! [`FrictionKind`] and the [`ContactKind`]. Each has one snake_case name (the name scenario
//! files, the bindings and the logs use), `FromStr` (an unknown name is an [`UnknownName`] that
//! lists the valid ones), `Display` (the same name), `ALL` and `NAMES`, and with the `serde`
//! feature `Serialize`/`Deserialize` under the same names.
use core::fmt;
use core::str::FromStr;

/// A name that is none of an option's names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownName {
    /// What was being parsed ("method", "friction", "contact").
    pub what: &'static str,
    /// The valid names.
    pub expected: &'static [&'static str],
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {}; expected ", self.what)?;
        for (i, name) in self.expected.iter().enumerate() {
            match i {
                0 => {}
                _ if i + 1 == self.expected.len() => write!(f, " or ")?,
                _ => write!(f, ", ")?,
            }
            write!(f, "\"{name}\"")?;
        }
        Ok(())
    }
}

#[cfg(feature = "std")]
impl std::error::Error for UnknownName {}

/// Defines a fieldless option enum with its names, `ALL`, `NAMES`, `name()`, `FromStr`,
/// `Display` and (feature `serde`) serde under those names; `| "alias"` after a name is also
/// accepted when parsing (never written).
macro_rules! named_options {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident ($what:literal) {
            $( $(#[$vmeta:meta])* $variant:ident = $text:literal $(| $alias:literal)*, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        $vis enum $name {
            $(
                $(#[$vmeta])*
                #[cfg_attr(feature = "serde", serde(rename = $text $(, alias = $alias)*))]
                $variant,
            )+
        }

        impl $name {
            /// Every option, in documentation order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The names, in the order of `ALL`.
            pub const NAMES: &'static [&'static str] = &[$($text),+];
            /// The snake_case name.
            pub const fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $name {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                match s {
                    $($text $(| $alias)* => Ok($name::$variant),)+
                    _ => Err(UnknownName { what: $what, expected: Self::NAMES }),
                }
            }
        }
    };
}

named_options! {
    /// Which force-distribution solver ([`crate::ForceSolver::solve`]).
    pub enum Method ("method") {
        /// Dual active set on the null-space-reduced problem, linear (pyramid) friction;
        /// warm-started from the previous call's active set when `Settings::warm_start`.
        ActiveSet = "active_set",
        /// The exact friction cones, by the active-set solver on an outer polyhedral
        /// approximation refined with tangent planes where a cone is violated (cutting planes,
        /// warm started), until every cone holds to 1e-10 relative.
        ExactCone = "exact_cone",
        /// The seed's method (global ratio k_xz, μ*, Gauss reduction to one variable,
        /// closed-form minimum on [b₁, b₂]); point contacts with normals along the common z axis.
        Paper = "paper",
        /// Minimum-norm solution A⁺W (no inequality constraints): a reference that shows how
        /// internal-force-free solutions break the cones of squeezing grasps.
        MinNorm = "min_norm",
        /// Clarabel's interior-point method on the exact cones or the pyramid (needs the
        /// `clarabel` feature at solve time; without it the solve reports `NotApplicable`).
        Clarabel = "clarabel",
    }
}

named_options! {
    /// Which friction constraint, without its parameters (see [`crate::FrictionModel`]).
    pub enum FrictionKind ("friction") {
        /// The linearised friction pyramid.
        Pyramid = "pyramid",
        /// The exact (second-order) friction cone.
        Cone = "cone",
    }
}

named_options! {
    /// Which contact model, without its parameters (see [`crate::ContactModel`]).
    pub enum ContactKind ("contact") {
        /// Point contact with Coulomb friction.
        Point = "point",
        /// Soft finger: point contact plus torsional friction (also parsed from "soft_finger").
        Soft = "soft" | "soft_finger",
        /// Soft finger whose tangential and torsional friction share one limit surface,
        /// (|f_t|/μ)² + (m_n/γ)² ≤ f_n² (also parsed from "soft_finger_coupled").
        SoftCoupled = "soft_coupled" | "soft_finger_coupled",
        /// Rigid (welded) grasp.
        Rigid = "rigid",
    }
}

impl Method {
    /// The friction model a method works with when none is asked for: the exact cone for the
    /// methods that handle it (`exact_cone`, `clarabel`, `paper`), the pyramid otherwise.
    pub const fn default_friction(self) -> FrictionKind {
        match self {
            Method::ExactCone | Method::Clarabel | Method::Paper => FrictionKind::Cone,
            Method::ActiveSet | Method::MinNorm => FrictionKind::Pyramid,
        }
    }
}
