//! Display geometry of the arms: the primitives a viewer draws for each link.
//!
//! A URDF model's links are drawn from their geometry elements ([`coopgrasp_core::urdf::LinkShape`]:
//! collision elements, or visual ones where a link has none): boxes, cylinders and spheres as
//! they are, a capsule as its bounding cylinder, and a mesh as its bounding box in the mesh's
//! frame (STL files, read with `stl_io`; other formats are not read). A mesh file is looked up
//! as written (absolute, `file://`, or relative to the URDF's folder); a `package://pkg/a/b.stl`
//! under the URDF's folder, each folder above it and each folder of `ROS_PACKAGE_PATH`, with
//! the leading components of `pkg/a/b.stl` dropped one at a time (so a URDF beside a copy of
//! its package's `meshes/` folder finds it). An element that cannot be drawn is left out and
//! said in [`ArmGeometry::notes`]; a model without geometry (the paper arm, an MDH table) is
//! drawn by the log as cylinders between its joint origins.
use std::path::{Path, PathBuf};

use coopgrasp_core::urdf::{Geometry, LinkShape};
use coopgrasp_core::Pose;
use nalgebra::{Translation3, Vector3};

/// A primitive a viewer draws (Foxglove's cube, cylinder and sphere primitives; m).
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// A box with these edges, centred.
    Cube {
        /// Edges along x, y, z.
        size: Vector3<f64>,
    },
    /// A cylinder along z, centred.
    Cylinder {
        /// Diameter.
        diameter: f64,
        /// Length along z.
        length: f64,
    },
    /// A sphere, centred.
    Sphere {
        /// Diameter.
        diameter: f64,
    },
}

/// One primitive, fixed in the frame of the joint that carries it.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// The link it draws.
    pub link: String,
    /// The joint whose frame carries it (`None`: the model's base frame).
    pub joint: Option<usize>,
    /// The primitive's frame (its centre) in that joint's frame.
    pub joint_from_shape: Pose,
    /// What is drawn.
    pub primitive: Primitive,
}

/// An arm's display geometry and what could not be drawn.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArmGeometry {
    /// The primitives (empty: the model has no geometry).
    pub shapes: Vec<Shape>,
    /// One line per geometry element left out, naming the link, the file and why.
    pub notes: Vec<String>,
}

/// The display geometry of `shapes`, the link geometry of the URDF at `urdf_path`.
pub fn from_link_shapes(urdf_path: &Path, shapes: &[LinkShape]) -> ArmGeometry {
    let mut geometry = ArmGeometry::default();
    for s in shapes {
        let placed = |primitive, centre: Vector3<f64>| Shape {
            link: s.link.clone(),
            joint: s.joint,
            joint_from_shape: s.joint_from_shape * Translation3::from(centre),
            primitive,
        };
        match &s.geometry {
            Geometry::Box { size } => geometry.shapes.push(placed(
                Primitive::Cube {
                    size: Vector3::from(*size),
                },
                Vector3::zeros(),
            )),
            Geometry::Cylinder { radius, length } => geometry.shapes.push(placed(
                Primitive::Cylinder {
                    diameter: 2.0 * radius,
                    length: *length,
                },
                Vector3::zeros(),
            )),
            Geometry::Capsule { radius, length } => geometry.shapes.push(placed(
                Primitive::Cylinder {
                    diameter: 2.0 * radius,
                    length: length + 2.0 * radius,
                },
                Vector3::zeros(),
            )),
            Geometry::Sphere { radius } => geometry.shapes.push(placed(
                Primitive::Sphere {
                    diameter: 2.0 * radius,
                },
                Vector3::zeros(),
            )),
            Geometry::Mesh { filename, scale } => {
                match resolve(urdf_path, filename).and_then(|file| stl_bounds(&file)) {
                    Ok((lower, upper)) => {
                        let scale = Vector3::from(*scale);
                        let a = lower.component_mul(&scale);
                        let b = upper.component_mul(&scale);
                        geometry.shapes.push(placed(
                            Primitive::Cube {
                                size: (b - a).abs(),
                            },
                            (a + b) * 0.5,
                        ));
                    }
                    Err(why) => geometry
                        .notes
                        .push(format!("link '{}': mesh '{filename}': {why}", s.link)),
                }
            }
        }
    }
    geometry
}

/// The file a URDF mesh name refers to (see the module doc).
fn resolve(urdf_path: &Path, filename: &str) -> Result<PathBuf, String> {
    let urdf_dir = urdf_path.parent().unwrap_or(Path::new("."));
    if let Some(rest) = filename.strip_prefix("package://") {
        let components: Vec<&str> = rest.split('/').filter(|c| !c.is_empty()).collect();
        let mut roots: Vec<PathBuf> = urdf_dir.ancestors().map(Path::to_path_buf).collect();
        if let Some(paths) = std::env::var_os("ROS_PACKAGE_PATH") {
            roots.extend(std::env::split_paths(&paths));
        }
        for root in &roots {
            for k in 0..components.len() {
                let candidate = components[k..].iter().fold(root.clone(), |p, c| p.join(c));
                if candidate.is_file() {
                    return Ok(candidate);
                }
            }
        }
        return Err(format!(
            "not found under {} or the folders above it{}",
            urdf_dir.display(),
            if std::env::var_os("ROS_PACKAGE_PATH").is_some() {
                " or ROS_PACKAGE_PATH"
            } else {
                " (ROS_PACKAGE_PATH is not set)"
            }
        ));
    }
    let path = Path::new(filename.strip_prefix("file://").unwrap_or(filename));
    let path = if path.is_absolute() {
        path.to_path_buf()
    } else {
        urdf_dir.join(path)
    };
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!("{} does not exist", path.display()))
    }
}

/// The axis-aligned bounds (lower, upper corners) of the STL file `path`'s vertices.
fn stl_bounds(path: &Path) -> Result<(Vector3<f64>, Vector3<f64>), String> {
    let is_stl = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("stl"));
    if !is_stl {
        return Err(format!(
            "{}: only STL meshes are read (for their bounding box)",
            path.display()
        ));
    }
    let mut file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mesh = stl_io::read_stl(&mut file).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lower = Vector3::repeat(f64::INFINITY);
    let mut upper = Vector3::repeat(f64::NEG_INFINITY);
    for v in &mesh.vertices {
        let p = Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
        if !p.iter().all(|x| x.is_finite()) {
            return Err(format!("{}: a vertex is not finite", path.display()));
        }
        lower = lower.inf(&p);
        upper = upper.sup(&p);
    }
    if mesh.vertices.is_empty() {
        return Err(format!("{}: no vertices", path.display()));
    }
    Ok((lower, upper))
}
