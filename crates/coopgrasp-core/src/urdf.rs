//! URDF (feature `urdf`): loading the serial chain from a base link to a tip link
//! ([`from_urdf`]), and writing any model back as URDF ([`to_string`]).
//!
//! - Fixed joints are folded into the neighbouring placements.
//! - Every joint that hangs off the chain (fixed or movable) is **locked at zero** and the bodies
//!   it carries are merged rigidly into the chain body they hang from — the result equals
//!   Pinocchio's `buildReducedModel` with those joints locked at zero.
//! - Joint axes are arbitrary in URDF; each joint frame is rotated so that the axis becomes its
//!   local z (see [`crate::model`]). The tool frame is the tip link's frame.
//! - Revolute, continuous and prismatic joints on the chain; floating, planar and spherical
//!   joints on the chain are an error.
//! - [`from_urdf_with_shapes`] also returns every carried link's geometry ([`LinkShape`]: the
//!   collision elements, or the visual ones where a link has none) placed in the frame of the
//!   joint that carries it, for display; meshes are returned as their file names, to be resolved
//!   by the caller (the core reads no mesh format).
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::vec;
use std::vec::Vec;

use arrayvec::ArrayVec;
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};

use crate::model::{name, Joint, JointKind, JointLimits, Model, MAX_DOF};
use crate::spatial::{Inertia, Pose};

/// Why a URDF could not be turned into a model. Every variant names what and where.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file does not exist or cannot be read.
    #[error("{path}: cannot read URDF file: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// The XML is malformed or an attribute does not parse (e.g. a malformed number).
    #[error("{path}: malformed URDF: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The base or tip link does not exist.
    #[error("{path}: no link named '{link}' (the requested {role} link); links are: {available}")]
    UnknownLink {
        /// The file.
        path: PathBuf,
        /// The missing name.
        link: String,
        /// "base" or "tip".
        role: &'static str,
        /// The link names in the file, comma-separated.
        available: String,
    },
    /// The tip is not a descendant of the base.
    #[error("{path}: tip link '{tip}' is not below base link '{base}'")]
    TipNotBelowBase {
        /// The file.
        path: PathBuf,
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// A joint type on the chain that a serial model cannot represent.
    #[error("{path}: joint '{joint}' on the chain is {kind}; only revolute, continuous, prismatic and fixed joints are supported")]
    UnsupportedJoint {
        /// The file.
        path: PathBuf,
        /// The joint.
        joint: String,
        /// Its type.
        kind: &'static str,
    },
    /// A number that parsed but is not usable (NaN, infinite, negative mass, zero axis, ...).
    #[error("{path}: {element}: {message}")]
    InvalidValue {
        /// The file.
        path: PathBuf,
        /// e.g. "joint 'shoulder' axis" or "link 'forearm' inertial".
        element: String,
        /// What is wrong.
        message: String,
    },
    /// The model could not be built.
    #[error("{path}: {source}")]
    Model {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: crate::Error,
    },
}

fn kind_name(t: &urdf_rs::JointType) -> &'static str {
    match t {
        urdf_rs::JointType::Revolute => "revolute",
        urdf_rs::JointType::Continuous => "continuous",
        urdf_rs::JointType::Prismatic => "prismatic",
        urdf_rs::JointType::Fixed => "fixed",
        urdf_rs::JointType::Floating => "floating",
        urdf_rs::JointType::Planar => "planar",
        urdf_rs::JointType::Spherical => "spherical",
    }
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    Pose::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        Rotation3::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// The rotation taking z to `axis` (unit).
fn align_z_to(axis: &Vector3<f64>) -> Rotation3<f64> {
    let z = Vector3::z();
    if (axis - z).norm() < 1e-12 {
        Rotation3::identity()
    } else if (axis + z).norm() < 1e-12 {
        Rotation3::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI)
    } else {
        Rotation3::rotation_between(&z, axis).unwrap_or_else(Rotation3::identity)
    }
}

/// A URDF geometry element, in its own frame (URDF's conventions: a box centred, a cylinder
/// and a capsule along z; m).
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box with these edge lengths.
    Box {
        /// Edges along x, y, z.
        size: [f64; 3],
    },
    /// A cylinder along z, centred.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length along z.
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` with hemispherical caps.
    Capsule {
        /// Radius.
        radius: f64,
        /// Length of the cylindrical part.
        length: f64,
    },
    /// A sphere, centred.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A mesh file (as written in the URDF, e.g. `package://…/link1.stl`), scaled per axis.
    Mesh {
        /// The file name as written.
        filename: String,
        /// Scale along x, y, z.
        scale: [f64; 3],
    },
}

/// One geometry element of a link the model carries.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkShape {
    /// The URDF link.
    pub link: String,
    /// The joint whose frame carries it (`None`: the base, fixed in the model's base frame).
    pub joint: Option<usize>,
    /// The geometry's frame in that joint's frame (or the base frame).
    pub joint_from_shape: Pose,
    /// The geometry.
    pub geometry: Geometry,
    /// Whether it is a collision element (false: visual, for a link without collision elements).
    pub collision: bool,
}

fn read_text(path: &Path) -> Result<String, UrdfError> {
    std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Loads the chain from `base_link` to `tip_link` of the URDF file at `path`.
pub fn from_urdf(
    path: impl AsRef<Path>,
    base_link: &str,
    tip_link: &str,
) -> Result<Model, UrdfError> {
    let path = path.as_ref();
    from_urdf_str(&read_text(path)?, path, base_link, tip_link)
}

/// [`from_urdf`] and the geometry of every link the model carries (see the module doc).
pub fn from_urdf_with_shapes(
    path: impl AsRef<Path>,
    base_link: &str,
    tip_link: &str,
) -> Result<(Model, Vec<LinkShape>), UrdfError> {
    let path = path.as_ref();
    load(&read_text(path)?, path, base_link, tip_link)
}

/// Like [`from_urdf`] for URDF text; `path` is only used in messages.
pub fn from_urdf_str(
    text: &str,
    path: &Path,
    base_link: &str,
    tip_link: &str,
) -> Result<Model, UrdfError> {
    load(text, path, base_link, tip_link).map(|(model, _)| model)
}

fn load(
    text: &str,
    path: &Path,
    base_link: &str,
    tip_link: &str,
) -> Result<(Model, Vec<LinkShape>), UrdfError> {
    let p = || path.to_path_buf();
    // What the XML parser cannot take without a panic, a stack overflow or a hang.
    if let Err((line, why)) = check_xml(text, MAX_XML_DEPTH) {
        return Err(UrdfError::Parse {
            path: p(),
            message: std::format!("line {line}: {why}"),
        });
    }
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse {
        path: p(),
        message: e.to_string(),
    })?;
    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    // Names are how a URDF refers to its parts: two with one name make every reference to it
    // ambiguous (the parser keeps both).
    if link_index.len() != robot.links.len() {
        let mut seen = HashMap::new();
        let name = robot
            .links
            .iter()
            .find(|l| seen.insert(l.name.as_str(), ()).is_some())
            .map_or("", |l| l.name.as_str());
        return Err(UrdfError::InvalidValue {
            path: p(),
            element: std::format!("link '{name}'"),
            message: "two links have this name".into(),
        });
    }
    let mut joint_names = HashMap::new();
    for j in &robot.joints {
        if joint_names.insert(j.name.as_str(), ()).is_some() {
            return Err(UrdfError::InvalidValue {
                path: p(),
                element: std::format!("joint '{}'", j.name),
                message: "two joints have this name".into(),
            });
        }
    }
    let unknown = |link: &str, role| UrdfError::UnknownLink {
        path: p(),
        link: link.to_string(),
        role,
        available: robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    };
    let base = *link_index
        .get(base_link)
        .ok_or_else(|| unknown(base_link, "base"))?;
    let tip = *link_index
        .get(tip_link)
        .ok_or_else(|| unknown(tip_link, "tip"))?;

    // Validate every joint's numbers and link references.
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let element = || std::format!("joint '{}'", j.name);
        let bad = |message: String| UrdfError::InvalidValue {
            path: p(),
            element: element(),
            message,
        };
        let parent = *link_index.get(j.parent.link.as_str()).ok_or_else(|| {
            bad(std::format!(
                "parent link '{}' does not exist",
                j.parent.link
            ))
        })?;
        let child = *link_index
            .get(j.child.link.as_str())
            .ok_or_else(|| bad(std::format!("child link '{}' does not exist", j.child.link)))?;
        if parent_joint[child].is_some() {
            return Err(bad(std::format!(
                "link '{}' has two parent joints",
                j.child.link
            )));
        }
        parent_joint[child] = Some(ji);
        child_joints[parent].push(ji);
        if j.origin
            .xyz
            .iter()
            .chain(j.origin.rpy.iter())
            .any(|x| !x.is_finite())
        {
            return Err(bad("origin xyz/rpy must be finite".into()));
        }
        let axis = Vector3::from(j.axis.xyz.0);
        if matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        ) && (!axis.iter().all(|x| x.is_finite()) || axis.norm() < 1e-12)
        {
            return Err(bad("axis must be a finite non-zero vector".into()));
        }
        if let Some(d) = &j.dynamics {
            if !(d.damping.is_finite() && d.damping >= 0.0) {
                return Err(bad(std::format!(
                    "dynamics damping {} must be finite and non-negative",
                    d.damping
                )));
            }
        }
        let l = &j.limit;
        if l.lower.is_nan() || l.upper.is_nan() || l.effort.is_nan() || l.velocity.is_nan() {
            return Err(bad("limits must be numbers".into()));
        }
        if matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
        ) && l.lower > l.upper
        {
            return Err(bad(std::format!(
                "limit lower {} exceeds upper {}",
                l.lower,
                l.upper
            )));
        }
    }
    for l in &robot.links {
        let inertial = &l.inertial;
        let i = &inertial.inertia;
        let values = [
            inertial.mass.value,
            i.ixx,
            i.ixy,
            i.ixz,
            i.iyy,
            i.iyz,
            i.izz,
        ];
        let bad = |message: &str| UrdfError::InvalidValue {
            path: p(),
            element: std::format!("link '{}' inertial", l.name),
            message: message.to_string(),
        };
        if values
            .iter()
            .chain(inertial.origin.xyz.iter())
            .chain(inertial.origin.rpy.iter())
            .any(|x| !x.is_finite())
        {
            return Err(bad("mass, inertia and origin must be finite"));
        }
        crate::mdh::validate_body(inertial.mass.value, &inertia_matrix(i)).map_err(bad)?;
    }

    // The chain: walk up from the tip.
    let mut chain: Vec<usize> = Vec::new(); // joint indices, tip first
    let mut on_chain = vec![false; robot.joints.len()];
    let mut link = tip;
    while link != base {
        if chain.len() > robot.joints.len() {
            // Every link has at most one parent joint, so only a cycle walks this long (a
            // fuzzed URDF whose joint had its own child as parent hung here).
            return Err(UrdfError::InvalidValue {
                path: p(),
                element: std::format!("link '{}'", robot.links[link].name),
                message: "its parent joints form a cycle".into(),
            });
        }
        match parent_joint[link] {
            Some(ji) => {
                chain.push(ji);
                on_chain[ji] = true;
                link = link_index[robot.joints[ji].parent.link.as_str()];
            }
            None => {
                return Err(UrdfError::TipNotBelowBase {
                    path: p(),
                    base: base_link.to_string(),
                    tip: tip_link.to_string(),
                })
            }
        }
    }
    chain.reverse();

    // Placement of each link in its segment's frame; segment None = the base (fixed).
    let mut segment: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut segment_from_link: Vec<Pose> = vec![Pose::identity(); robot.links.len()];
    let mut reached = vec![false; robot.links.len()];
    let mut joints: ArrayVec<Joint, MAX_DOF> = ArrayVec::new();
    reached[base] = true;
    // Depth-first from the base; chain joints in chain order are visited because each chain
    // link is reached from its parent.
    let mut stack = vec![base];
    while let Some(parent_link) = stack.pop() {
        for &ji in &child_joints[parent_link] {
            let j = &robot.joints[ji];
            let child = link_index[j.child.link.as_str()];
            if reached[child] {
                return Err(UrdfError::InvalidValue {
                    path: p(),
                    element: std::format!("joint '{}'", j.name),
                    message: std::format!(
                        "its child link '{}' is also its ancestor (a cycle)",
                        j.child.link
                    ),
                });
            }
            let origin = segment_from_link[parent_link] * urdf_pose(&j.origin);
            let movable_chain_joint = on_chain[ji] && j.joint_type != urdf_rs::JointType::Fixed;
            if on_chain[ji] {
                if matches!(
                    j.joint_type,
                    urdf_rs::JointType::Floating
                        | urdf_rs::JointType::Planar
                        | urdf_rs::JointType::Spherical
                ) {
                    return Err(UrdfError::UnsupportedJoint {
                        path: p(),
                        joint: j.name.clone(),
                        kind: kind_name(&j.joint_type),
                    });
                }
            }
            if movable_chain_joint {
                let axis = Vector3::from(j.axis.xyz.0).normalize();
                let align = align_z_to(&axis);
                let kind = if j.joint_type == urdf_rs::JointType::Prismatic {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                };
                let limits = if j.joint_type == urdf_rs::JointType::Continuous {
                    JointLimits {
                        velocity: positive_or_inf(j.limit.velocity),
                        effort: positive_or_inf(j.limit.effort),
                        ..JointLimits::UNLIMITED
                    }
                } else {
                    JointLimits {
                        lower: j.limit.lower,
                        upper: j.limit.upper,
                        velocity: positive_or_inf(j.limit.velocity),
                        effort: positive_or_inf(j.limit.effort),
                    }
                };
                let index = joints.len();
                joints
                    .try_push(Joint {
                        name: name(&j.name),
                        kind,
                        parent: segment[parent_link],
                        placement: origin * Pose::from_parts(Translation3::identity(), align),
                        inertia: Inertia::ZERO,
                        limits,
                        damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
                    })
                    .map_err(|_| UrdfError::Model {
                        path: p(),
                        source: crate::Error::TooManyJoints { max: MAX_DOF },
                    })?;
                segment[child] = Some(index);
                segment_from_link[child] =
                    Pose::from_parts(Translation3::identity(), align.inverse());
            } else {
                // Fixed, or an off-chain joint locked at zero.
                segment[child] = segment[parent_link];
                segment_from_link[child] = origin;
            }
            reached[child] = true;
            stack.push(child);
        }
    }

    // Merge every reached link's inertia into its segment.
    for (li, l) in robot.links.iter().enumerate() {
        let (Some(seg), true) = (segment[li], reached[li]) else {
            continue;
        };
        let inertial = &l.inertial;
        if inertial.mass.value == 0.0 && inertia_matrix(&inertial.inertia).abs().max() == 0.0 {
            continue;
        }
        let frame = segment_from_link[li] * urdf_pose(&inertial.origin);
        let r = frame.rotation.matrix();
        let body = Inertia::from_com(
            inertial.mass.value,
            frame.translation.vector,
            r * inertia_matrix(&inertial.inertia) * r.transpose(),
        );
        joints[seg].inertia = joints[seg].inertia.add(&body);
    }

    let mut shapes = Vec::new();
    for (li, l) in robot.links.iter().enumerate() {
        if !reached[li] {
            continue;
        }
        let collision = !l.collision.is_empty();
        let elements: Vec<(&urdf_rs::Pose, &urdf_rs::Geometry)> = if collision {
            l.collision
                .iter()
                .map(|c| (&c.origin, &c.geometry))
                .collect()
        } else {
            l.visual.iter().map(|v| (&v.origin, &v.geometry)).collect()
        };
        for (origin, geometry) in elements {
            let element = || std::format!("link '{}' geometry", l.name);
            let bad = |message: String| UrdfError::InvalidValue {
                path: p(),
                element: element(),
                message,
            };
            if origin
                .xyz
                .iter()
                .chain(origin.rpy.iter())
                .any(|x| !x.is_finite())
            {
                return Err(bad("origin xyz/rpy must be finite".into()));
            }
            let dims: Vec<f64> = match geometry {
                urdf_rs::Geometry::Box { size } => size.0.to_vec(),
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
                urdf_rs::Geometry::Sphere { radius } => vec![*radius],
                urdf_rs::Geometry::Mesh { scale, .. } => scale.map_or(vec![1.0], |s| s.0.to_vec()),
            };
            // A mesh may be mirrored (negative scale); sizes may not be negative.
            let mesh = matches!(geometry, urdf_rs::Geometry::Mesh { .. });
            if dims.iter().any(|x| !(x.is_finite() && (mesh || *x >= 0.0))) {
                return Err(bad(std::format!(
                    "dimensions must be finite{}, got {dims:?}",
                    if mesh { "" } else { " and non-negative" }
                )));
            }
            let geometry = match geometry {
                urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
                urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
                urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
                    filename: filename.clone(),
                    scale: scale.map_or([1.0; 3], |s| s.0),
                },
            };
            shapes.push(LinkShape {
                link: l.name.clone(),
                joint: segment[li],
                joint_from_shape: segment_from_link[li] * urdf_pose(origin),
                geometry,
                collision,
            });
        }
    }

    // In a serial chain joint k's parent must be joint k−1; DFS order guarantees parents first.
    let tool = segment_from_link[tip];
    let model = Model::from_joints(&robot.name, joints, tool, tip_link)
        .map_err(|source| UrdfError::Model { path: p(), source })?;
    Ok((model, shapes))
}

/// Deepest element nesting accepted in a URDF file.
pub const MAX_XML_DEPTH: usize = 64;

/// `Err((line, why))` where XML `text` first nests elements deeper than `limit`, or uses a
/// namespace prefix it has not declared (or declares the reserved prefix `xmlns`): the XML
/// parser panics on those ("No namespace prefix bound", found by fuzzing) and recurses per
/// element (20,000 levels overflowed its stack). A scan of tags only: quoted attribute values,
/// comments, CDATA, declarations and processing instructions are skipped; whether the XML is
/// otherwise well formed is the parser's business.
fn check_xml(text: &str, limit: usize) -> Result<(), (usize, String)> {
    let bytes = text.as_bytes();
    let line_at = |i: usize| 1 + bytes[..i].iter().filter(|&&b| b == b'\n').count();
    let skip_to = |from: usize, end: &[u8]| -> usize {
        bytes[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(bytes.len(), |k| from + k + end.len())
    };
    // The prefixes declared by each open element.
    let mut declared: Vec<Vec<&[u8]>> = Vec::new();
    let mut i = 0usize;
    while i < bytes.len() {
        if bytes[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &bytes[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            declared.pop();
            i = skip_to(i + 2, b">");
        } else {
            // A start tag: its names (outside quoted values) up to `>`; `/>` closes it at once.
            let start = i;
            let mut names: Vec<(&[u8], bool)> = Vec::new(); // (name, is an attribute)
            let mut quote = None;
            let mut token_start = None;
            i += 1;
            while i < bytes.len() {
                let c = bytes[i];
                match quote {
                    Some(q) if c == q => quote = None,
                    Some(_) => {}
                    None => {
                        let name_char = c.is_ascii_alphanumeric()
                            || matches!(c, b':' | b'_' | b'-' | b'.')
                            || c >= 0x80;
                        match (token_start, name_char) {
                            (None, true) => token_start = Some(i),
                            (Some(t), false) => {
                                names.push((&bytes[t..i], !names.is_empty()));
                                token_start = None;
                            }
                            _ => {}
                        }
                        if c == b'"' || c == b'\'' {
                            quote = Some(c);
                        } else if c == b'>' {
                            break;
                        }
                    }
                }
                i += 1;
            }
            let self_closing = i > start && bytes[i - 1] == b'/';
            let mut mine: Vec<&[u8]> = Vec::new();
            for (name, _) in &names {
                if let Some(prefix) = name.strip_prefix(b"xmlns:") {
                    if prefix == b"xmlns" || prefix.is_empty() {
                        return Err((
                            line_at(start),
                            "the namespace prefix 'xmlns' is reserved".into(),
                        ));
                    }
                    mine.push(prefix);
                }
            }
            for (name, _) in &names {
                if let Some(colon) = name.iter().position(|&b| b == b':') {
                    let prefix = &name[..colon];
                    let known = prefix == b"xmlns"
                        || prefix == b"xml"
                        || mine.contains(&prefix)
                        || declared.iter().any(|d| d.contains(&prefix));
                    if !known {
                        return Err((
                            line_at(start),
                            std::format!(
                                "namespace prefix '{}' is not declared",
                                String::from_utf8_lossy(prefix)
                            ),
                        ));
                    }
                }
            }
            if !self_closing {
                declared.push(mine);
                if declared.len() > limit {
                    return Err((
                        line_at(start),
                        std::format!("elements nested deeper than {limit} levels; a URDF needs 5"),
                    ));
                }
            }
            i += 1;
        }
    }
    Ok(())
}

fn positive_or_inf(x: f64) -> f64 {
    if x > 0.0 {
        x
    } else {
        f64::INFINITY
    }
}

fn inertia_matrix(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// The root link of a URDF written by [`to_string`]: the model's world frame (its base
/// placement is in the root joints' origins).
pub const ROOT_LINK: &str = "world_base";

/// `model` as URDF text that Pinocchio, MuJoCo and RViz load: the root link [`ROOT_LINK`]
/// (the world frame), one link per joint named `<joint>_link` carrying the joint body's mass,
/// centre of mass and inertia about it, the joints with their origins (`parent_from_joint`,
/// axis z), limits (an unbounded revolute joint is `continuous`; an unbounded prismatic
/// joint's limits are written ±1e9 m, URDF having no infinity; an unbounded effort or velocity
/// is written 0, URDF's "no limit") and damping, and the tool frame as the link
/// `model.tool_name` on a fixed joint. Gravity is not part of URDF. Loading it back with
/// [`from_urdf_str`] from [`ROOT_LINK`] to [`tool_link_name`] gives the same kinematics and
/// dynamics to rounding (rotations travel as roll-pitch-yaw; tested to 1e-12, and in Pinocchio
/// to 1e-9).
pub fn to_string(model: &Model) -> String {
    use core::fmt::Write as _;
    let fmt = |x: f64| -> String { std::format!("{x}") };
    let vec3 = |v: &Vector3<f64>| std::format!("{} {} {}", fmt(v.x), fmt(v.y), fmt(v.z));
    let origin = |p: &Pose| {
        let (roll, pitch, yaw) = urdf_rpy(p.rotation.matrix());
        std::format!(
            "<origin xyz=\"{}\" rpy=\"{} {} {}\"/>",
            vec3(&p.translation.vector),
            fmt(roll),
            fmt(pitch),
            fmt(yaw)
        )
    };
    let link_of = |k: usize| std::format!("{}_link", model.joints()[k].name);
    let tool_link = tool_link_name(model);
    let mut out = String::new();
    let _ = writeln!(out, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        out,
        "<!-- written by coopgrasp from the model '{}' -->",
        escape(&model.name)
    );
    let _ = writeln!(out, "<robot name=\"{}\">", escape(&model.name));
    let _ = writeln!(out, "  <link name=\"{ROOT_LINK}\"/>");
    for (k, joint) in model.joints().iter().enumerate() {
        let link = link_of(k);
        let _ = writeln!(out, "  <link name=\"{}\">", escape(&link));
        let body = &joint.inertia;
        if body.mass > 0.0 {
            let c = body.first_moment / body.mass;
            // About the centre of mass (parallel axes), in the link frame's axes.
            let i = body.rotational
                - (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * body.mass;
            let _ = writeln!(out, "    <inertial>");
            let _ = writeln!(out, "      <origin xyz=\"{}\" rpy=\"0 0 0\"/>", vec3(&c));
            let _ = writeln!(out, "      <mass value=\"{}\"/>", fmt(body.mass));
            let _ = writeln!(
                out,
                "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>",
                fmt(i[(0, 0)]),
                fmt(i[(0, 1)]),
                fmt(i[(0, 2)]),
                fmt(i[(1, 1)]),
                fmt(i[(1, 2)]),
                fmt(i[(2, 2)])
            );
            let _ = writeln!(out, "    </inertial>");
        }
        let _ = writeln!(out, "  </link>");
        let limits = joint.limits;
        let unbounded = !limits.lower.is_finite() && !limits.upper.is_finite();
        let kind = match joint.kind {
            JointKind::Revolute if unbounded => "continuous",
            JointKind::Revolute => "revolute",
            JointKind::Prismatic => "prismatic",
        };
        let parent = joint.parent.map_or(ROOT_LINK.to_string(), link_of);
        let _ = writeln!(
            out,
            "  <joint name=\"{}\" type=\"{kind}\">",
            escape(&joint.name)
        );
        let _ = writeln!(out, "    <parent link=\"{}\"/>", escape(&parent));
        let _ = writeln!(out, "    <child link=\"{}\"/>", escape(&link));
        let _ = writeln!(out, "    {}", origin(&joint.placement));
        let _ = writeln!(out, "    <axis xyz=\"0 0 1\"/>");
        let finite_or = |x: f64, unbounded: f64| if x.is_finite() { x } else { unbounded };
        let rate = |x: f64| if x.is_finite() { x } else { 0.0 };
        let position = if kind == "continuous" {
            String::new()
        } else {
            std::format!(
                " lower=\"{}\" upper=\"{}\"",
                fmt(finite_or(limits.lower, -1e9)),
                fmt(finite_or(limits.upper, 1e9))
            )
        };
        let _ = writeln!(
            out,
            "    <limit{position} effort=\"{}\" velocity=\"{}\"/>",
            fmt(rate(limits.effort)),
            fmt(rate(limits.velocity))
        );
        let _ = writeln!(
            out,
            "    <dynamics damping=\"{}\" friction=\"0\"/>",
            fmt(joint.damping)
        );
        let _ = writeln!(out, "  </joint>");
    }
    if let Some(last) = model.nq().checked_sub(1) {
        let _ = writeln!(out, "  <link name=\"{}\"/>", escape(&tool_link));
        let _ = writeln!(
            out,
            "  <joint name=\"{}_fixed\" type=\"fixed\">",
            escape(&tool_link)
        );
        let _ = writeln!(out, "    <parent link=\"{}\"/>", escape(&link_of(last)));
        let _ = writeln!(out, "    <child link=\"{}\"/>", escape(&tool_link));
        let _ = writeln!(out, "    {}", origin(&model.tool));
        let _ = writeln!(out, "  </joint>");
    }
    let _ = writeln!(out, "</robot>");
    out
}

/// The link name of the tool frame in [`to_string`]'s URDF (the model's tool name, suffixed
/// `_tool` if a joint link or the root already has it).
pub fn tool_link_name(model: &Model) -> String {
    let mut tool_link = model.tool_name.to_string();
    if tool_link == ROOT_LINK
        || (0..model.nq()).any(|k| std::format!("{}_link", model.joints()[k].name) == tool_link)
    {
        tool_link.push_str("_tool");
    }
    tool_link
}

/// URDF's (roll, pitch, yaw) of `r` = Rz(yaw)·Ry(pitch)·Rx(roll), accurate to rounding even
/// next to pitch = ±π/2 (URDF files put joints there: the UR5's π/2 − 1.8e-9): pitch from atan2
/// (not asin), yaw from the first column, and roll solved from what is left, so that the three
/// reproduce `r` whatever precision yaw alone has there.
fn urdf_rpy(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let cos_pitch = r[(0, 0)].hypot(r[(1, 0)]);
    let pitch = (-r[(2, 0)]).atan2(cos_pitch);
    let yaw = if cos_pitch > 0.0 {
        r[(1, 0)].atan2(r[(0, 0)])
    } else {
        0.0
    };
    let rest = (Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), pitch))
    .matrix()
    .transpose()
        * r;
    let roll = rest[(2, 1)].atan2(rest[(1, 1)]);
    (roll, pitch, yaw)
}

/// XML attribute text.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
