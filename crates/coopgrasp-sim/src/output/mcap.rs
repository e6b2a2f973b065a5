//! MCAP logs for Foxglove: well-known schemas in JSON encoding (schema encoding `jsonschema`),
//! plus coopgrasp schemas for what Foxglove has no type for.
//!
//! Topics: `/tf` (foxglove.FrameTransforms: every joint frame, the object, the contact frames),
//! `/scene` (foxglove.SceneUpdate: a URDF arm's link geometry as boxes, cylinders and spheres
//! ([`crate::geometry`]), other arms' links as cylinders between joint origins, the object as a
//! box, planned force arrows, friction cones), `/robot<j>/joint_states` (foxglove.JointStates), `/object/desired`
//! and `/object/actual` (foxglove.PoseInFrame), `/object/error` (coopgrasp.ObjectError),
//! `/contacts` (coopgrasp.Contacts: planned forces, split along the normal beside the cone's
//! limit μ·f_n), `/solver` (coopgrasp.Solver), `/contacts/actual` (coopgrasp.ContactsActual:
//! the forces the plant measured, with the cone's limit; slip and contact state, which only
//! the Rapier plant can change). `foxglove/coopgrasp-layout.json` is the Foxglove layout for
//! these topics.
//!
//! Log time = simulated time in nanoseconds from the Unix epoch (a run starts at 1970-01-01 in
//! Foxglove; this keeps logs reproducible byte for byte). Frame ids have no leading slash. A
//! non-finite number is never written: it stops the run with the topic and field. The file is
//! flushed every simulated second, so a killed run loses at most its last second.
//!
//! Messages are typed records (`#[derive(Serialize)]`, fields in alphabetical order: the bytes
//! of the `serde_json::Value` encoding they replaced) serialised into one reused buffer; the
//! scene's primitive lists and the frames' placements are reused between samples (the small
//! per-message record lists that borrow names are still built per sample, on the writer
//! thread). Chunks are zstd level 1 (the writer thread is
//! what a logged run waits for).
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use coopgrasp_core::spatial::log_rotation;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::Serialize;
use serde_json::Value;

use super::error::LogError;
use super::read::LoggedMessage;
use crate::build::{ArmDescription, SystemDescription};
use crate::geometry::Primitive;
use crate::record::{Sample, Summary};
use crate::scenario::Scenario;

const SCHEMAS: [(&str, &str); 8] = [
    (
        "foxglove.FrameTransforms",
        include_str!("../../schemas/foxglove/FrameTransforms.json"),
    ),
    (
        "foxglove.SceneUpdate",
        include_str!("../../schemas/foxglove/SceneUpdate.json"),
    ),
    (
        "foxglove.JointStates",
        include_str!("../../schemas/foxglove/JointStates.json"),
    ),
    (
        "foxglove.PoseInFrame",
        include_str!("../../schemas/foxglove/PoseInFrame.json"),
    ),
    (
        "coopgrasp.ObjectError",
        include_str!("../../schemas/coopgrasp.ObjectError.json"),
    ),
    (
        "coopgrasp.Contacts",
        include_str!("../../schemas/coopgrasp.Contacts.json"),
    ),
    (
        "coopgrasp.Solver",
        include_str!("../../schemas/coopgrasp.Solver.json"),
    ),
    (
        "coopgrasp.ContactsActual",
        include_str!("../../schemas/coopgrasp.ContactsActual.json"),
    ),
];

/// An open MCAP log.
pub struct McapLog {
    out: Output,
    last_flush: f64,
    /// What the scene draws: the arms (as the scenario describes them) and the object's size.
    arms: Vec<ArmDescription>,
    object_size: Vector3<f64>,
    /// Per arm: its joint frames' ids, then its tool's, then its contact frame's.
    frame_ids: Vec<Vec<String>>,
    /// Per arm: its joint-state topic.
    joint_topics: Vec<String>,
    scratch: Scratch,
}

/// Where encoded messages go, with what numbers them (apart from the scene, so that a message
/// borrowing the log's arms can be written).
struct Output {
    sink: Sink,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    /// The encoding buffer (reused).
    bytes: Vec<u8>,
}

impl Output {
    /// Encodes `msg` and writes it on `topic` at `t`; a non-finite number is an error naming
    /// the field.
    fn write(&mut self, topic: &str, t: f64, msg: &impl Serialize) -> Result<(), LogError> {
        let mut bytes = std::mem::take(&mut self.bytes);
        bytes.clear();
        serde_json::to_writer(&mut bytes, msg).expect("log messages serialise");
        // serde_json writes a non-finite number as `null`, and these messages have no other
        // null: only where one appears (or a name holds the word) is the message parsed back
        // to find the field.
        if bytes.windows(4).any(|w| w == b"null") {
            let value: Value =
                serde_json::from_slice(&bytes).expect("serde_json reads its own output");
            let mut field = String::new();
            if find_null(&value, &mut field) {
                return Err(LogError::NonFinite {
                    topic: topic.into(),
                    field: field.trim_start_matches('.').to_string(),
                    t,
                });
            }
        }
        let ns = (t * 1e9).round().max(0.0) as u64;
        self.sequence += 1;
        let result = match &mut self.sink {
            Sink::File(writer) => {
                let header = mcap::records::MessageHeader {
                    channel_id: self.channels[topic],
                    sequence: self.sequence,
                    log_time: ns,
                    publish_time: ns,
                };
                writer
                    .write_to_known_channel(&header, &bytes)
                    .map_err(LogError::from)
            }
            Sink::Memory(messages) => {
                if topic != "/scene" {
                    messages.push(LoggedMessage {
                        topic: topic.to_string(),
                        log_time: ns,
                        data: String::from_utf8(bytes.clone()).expect("JSON is UTF-8"),
                    });
                }
                Ok(())
            }
        };
        self.bytes = bytes;
        result
    }
}

/// Where messages go: an MCAP file, or memory (what `coopgrasp.run` hands to Python: the same
/// messages without `/scene`, which only viewers need).
enum Sink {
    File(Box<mcap::Writer<BufWriter<File>>>),
    Memory(Vec<LoggedMessage>),
}

// The messages as typed records, serialised straight to bytes (they were `serde_json::Value`
// trees: a map allocation per object, a third of the writer thread's time). Fields are listed
// in alphabetical order so that the bytes are those of the `Value` encoding, whose maps are
// sorted (checked: logs of every shipped scenario on both plants are byte-identical to it).

/// foxglove.Time.
#[derive(Serialize, Clone, Copy)]
struct Time {
    nsec: u64,
    sec: u64,
}

fn stamp(t: f64) -> Time {
    let ns = (t * 1e9).round().max(0.0) as u64;
    Time {
        nsec: ns % 1_000_000_000,
        sec: ns / 1_000_000_000,
    }
}

/// foxglove.Vector3.
#[derive(Serialize, Clone, Copy)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

fn vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// foxglove.Quaternion.
#[derive(Serialize, Clone, Copy)]
struct Quat {
    w: f64,
    x: f64,
    y: f64,
    z: f64,
}

/// The quaternion the log writes for the rotation `r` (what `coopgrasp.run`'s arrays must
/// match bit for bit): the closed-form conversion (Shepperd), as `r` is a rotation to rounding
/// (kinematics, the plants' re-orthonormalised state); `from_matrix` would first
/// re-orthonormalise it by an iteration started at the identity, a sixth of the writer's time.
pub fn log_quaternion(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r))
}

fn quat(r: &Matrix3<f64>) -> Quat {
    let q = log_quaternion(r);
    Quat {
        w: q.w,
        x: q.i,
        y: q.j,
        z: q.k,
    }
}

/// foxglove.Pose.
#[derive(Serialize, Clone, Copy)]
struct Pose {
    orientation: Quat,
    position: Vec3,
}

fn pose(p: &Vector3<f64>, r: &Matrix3<f64>) -> Pose {
    Pose {
        orientation: quat(r),
        position: vec3(p),
    }
}

/// foxglove.Color.
#[derive(Serialize, Clone, Copy)]
struct Color {
    a: f64,
    b: f64,
    g: f64,
    r: f64,
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { a, b, g, r }
}

/// foxglove.FrameTransform.
#[derive(Serialize)]
struct FrameTransform<'a> {
    child_frame_id: &'a str,
    parent_frame_id: &'a str,
    rotation: Quat,
    timestamp: Time,
    translation: Vec3,
}

/// foxglove.CubePrimitive and SpherePrimitive.
#[derive(Serialize)]
struct Solid {
    color: Color,
    pose: Pose,
    size: Vec3,
}

/// foxglove.CylinderPrimitive.
#[derive(Serialize)]
struct Cylinder {
    bottom_scale: f64,
    color: Color,
    pose: Pose,
    size: Vec3,
    top_scale: f64,
}

/// foxglove.ArrowPrimitive.
#[derive(Serialize)]
struct Arrow {
    color: Color,
    head_diameter: f64,
    head_length: f64,
    pose: Pose,
    shaft_diameter: f64,
    shaft_length: f64,
}

/// foxglove.SceneEntity (the kinds of primitives this log draws; the others empty).
#[derive(Serialize)]
struct SceneEntity<'a> {
    arrows: &'a [Arrow],
    cubes: &'a [Solid],
    cylinders: &'a [Cylinder],
    frame_id: &'a str,
    frame_locked: bool,
    id: &'a str,
    lifetime: Time,
    lines: [(); 0],
    metadata: [(); 0],
    models: [(); 0],
    spheres: &'a [Solid],
    texts: [(); 0],
    timestamp: Time,
    triangles: [(); 0],
}

/// foxglove.JointState.
#[derive(Serialize)]
struct JointState<'a> {
    effort: f64,
    name: &'a str,
    position: f64,
    velocity: f64,
}

/// foxglove.PoseInFrame.
#[derive(Serialize)]
struct PoseInFrame<'a> {
    frame_id: &'a str,
    pose: Pose,
    timestamp: Time,
}

/// One contact of coopgrasp.Contacts.
#[derive(Serialize)]
struct PlannedContact<'a> {
    actual: Vec3,
    friction_utilisation: f64,
    normal_force: f64,
    planned: Vec3,
    #[serde(skip_serializing_if = "Option::is_none")]
    planned_friction_limit: Option<f64>,
    planned_moment: Vec3,
    planned_normal_force: f64,
    planned_tangential_force: f64,
    robot: &'a str,
}

/// One contact of coopgrasp.ContactsActual.
#[derive(Serialize)]
struct MeasuredContact<'a> {
    force: Vec3,
    #[serde(skip_serializing_if = "Option::is_none")]
    friction_limit: Option<f64>,
    friction_utilisation: f64,
    in_contact: bool,
    losses: usize,
    moment: Vec3,
    normal_force: f64,
    robot: &'a str,
    slip_distance: f64,
    slip_speed: f64,
    tangential_force: f64,
}

/// The per-sample buffers of the scene and frames (kept between samples: no allocation once
/// they have grown).
#[derive(Default)]
struct Scratch {
    transforms: Vec<(usize, Vec3, Quat)>,
    links: Vec<(Vector3<f64>, Vector3<f64>)>,
    cylinders: Vec<Cylinder>,
    cubes: Vec<Solid>,
    spheres: Vec<Solid>,
    arrows: Vec<Arrow>,
}

/// The first null (a NaN or infinity turned into JSON) in `v`, as a path.
fn find_null(v: &Value, path: &mut String) -> bool {
    match v {
        Value::Null => true,
        Value::Array(a) => a.iter().enumerate().any(|(i, x)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            let hit = find_null(x, path);
            if !hit {
                path.truncate(len);
            }
            hit
        }),
        Value::Object(o) => o.iter().any(|(k, x)| {
            let len = path.len();
            path.push('.');
            path.push_str(k);
            let hit = find_null(x, path);
            if !hit {
                path.truncate(len);
            }
            hit
        }),
        _ => false,
    }
}

impl McapLog {
    /// Creates `path` with every schema and channel for `scenario`, whose arms and object are
    /// `system`.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        system: &SystemDescription,
    ) -> Result<Self, LogError> {
        let file = BufWriter::new(File::create(path)?);
        // Single-threaded compression keeps the output byte-identical between runs.
        // zstd level 1: the writer thread is the bottleneck of a logged run; the default level
        // (3) cost a sixth of its time for files ~10 % smaller.
        let mut writer = mcap::WriteOptions::new()
            .compression_threads(0)
            .compression_level(1)
            .create(file)?;
        let scenario = serde_json::to_string(scenario).expect("scenarios serialise");
        writer.write_metadata(&mcap::records::Metadata {
            name: "coopgrasp.scenario".into(),
            metadata: BTreeMap::from([("json".to_string(), scenario)]),
        })?;
        Self::with_sink(Sink::File(Box::new(writer)), system)
    }

    /// A log that keeps its messages in memory (see [`McapLog::into_messages`]).
    pub fn memory(system: &SystemDescription) -> Result<Self, LogError> {
        Self::with_sink(Sink::Memory(Vec::new()), system)
    }

    /// The messages of a memory log.
    pub fn into_messages(self) -> Vec<LoggedMessage> {
        match self.out.sink {
            Sink::Memory(m) => m,
            Sink::File(_) => Vec::new(),
        }
    }

    fn with_sink(mut sink: Sink, system: &SystemDescription) -> Result<Self, LogError> {
        let mut schema_ids = BTreeMap::new();
        for (name, data) in SCHEMAS {
            let id = match &mut sink {
                Sink::File(writer) => writer.add_schema(name, "jsonschema", data.as_bytes())?,
                Sink::Memory(_) => schema_ids.len() as u16 + 1,
            };
            schema_ids.insert(name, id);
        }
        let mut topics: Vec<(String, &str)> = vec![
            ("/tf".into(), "foxglove.FrameTransforms"),
            ("/scene".into(), "foxglove.SceneUpdate"),
            ("/object/desired".into(), "foxglove.PoseInFrame"),
            ("/object/actual".into(), "foxglove.PoseInFrame"),
            ("/object/error".into(), "coopgrasp.ObjectError"),
            ("/contacts".into(), "coopgrasp.Contacts"),
            ("/solver".into(), "coopgrasp.Solver"),
            ("/contacts/actual".into(), "coopgrasp.ContactsActual"),
        ];
        for j in 0..system.arms.len() {
            topics.push((format!("/robot{j}/joint_states"), "foxglove.JointStates"));
        }
        let mut channels = BTreeMap::new();
        for (topic, schema) in topics {
            let id = match &mut sink {
                Sink::File(writer) => {
                    writer.add_channel(schema_ids[schema], &topic, "json", &BTreeMap::new())?
                }
                Sink::Memory(_) => channels.len() as u16 + 1,
            };
            channels.insert(topic, id);
        }
        let frame_ids = (0..system.arms.len())
            .map(|j| {
                let mut ids: Vec<String> = (0..system.arms[j].model.nq())
                    .map(|i| format!("robot{j}/joint{}", i + 1))
                    .collect();
                ids.push(format!("robot{j}/tool"));
                ids.push(format!("contact{j}"));
                ids
            })
            .collect();
        let joint_topics = (0..system.arms.len())
            .map(|j| format!("/robot{j}/joint_states"))
            .collect();
        Ok(McapLog {
            out: Output {
                sink,
                channels,
                sequence: 0,
                bytes: Vec::new(),
            },
            last_flush: 0.0,
            arms: system.arms.clone(),
            object_size: system.object_size,
            frame_ids,
            joint_topics,
            scratch: Scratch::default(),
        })
    }

    /// Logs one sample.
    pub fn log(&mut self, s: &Sample) -> Result<(), LogError> {
        let t = s.t;
        let object_r = s.rotation;
        let reason = if s.status.is_optimal() {
            String::new()
        } else {
            s.status.to_string()
        };
        let ts = stamp(t);
        let mut sc = std::mem::take(&mut self.scratch);
        let result = self.log_with(s, t, &object_r, &reason, ts, &mut sc);
        self.scratch = sc;
        result
    }

    fn log_with(
        &mut self,
        s: &Sample,
        t: f64,
        object_r: &Matrix3<f64>,
        reason: &str,
        ts: Time,
        sc: &mut Scratch,
    ) -> Result<(), LogError> {
        let object_r = *object_r;
        // Frames.
        sc.transforms.clear();
        sc.links.clear();
        sc.cylinders.clear();
        sc.cubes.clear();
        sc.spheres.clear();
        sc.arrows.clear();
        let link_color = color(0.6, 0.6, 0.7, 1.0);
        // Transform entries: (frame id index (arm j's k-th id as j·1000 + k; the object as
        // usize::MAX), translation, rotation); the parent is the world except for contacts.
        const OBJECT: usize = usize::MAX;
        for (j, arm) in self.arms.iter().enumerate() {
            let (frames, tool) = arm_frames(arm, &s.q[j]);
            let mut previous = arm.model.base.translation.vector;
            for (i, (p, r)) in frames.iter().enumerate() {
                sc.transforms.push((j * 1000 + i, vec3(p), quat(r)));
                if arm.geometry.shapes.is_empty() {
                    sc.links.push((previous, *p));
                }
                previous = *p;
            }
            // The URDF's link geometry, each primitive carried by its joint's frame.
            for shape in &arm.geometry.shapes {
                let (p, r) = match shape.joint {
                    Some(i) => frames[i],
                    None => (
                        arm.model.base.translation.vector,
                        *arm.model.base.rotation.matrix(),
                    ),
                };
                let centre = p + r * shape.joint_from_shape.translation.vector;
                let rotation = r * shape.joint_from_shape.rotation.matrix();
                let at = pose(&centre, &rotation);
                match &shape.primitive {
                    Primitive::Cube { size } => sc.cubes.push(Solid {
                        color: link_color,
                        pose: at,
                        size: vec3(size),
                    }),
                    Primitive::Sphere { diameter: d } => sc.spheres.push(Solid {
                        color: link_color,
                        pose: at,
                        size: Vec3 {
                            x: *d,
                            y: *d,
                            z: *d,
                        },
                    }),
                    Primitive::Cylinder {
                        diameter: d,
                        length,
                    } => sc.cylinders.push(Cylinder {
                        bottom_scale: 1.0,
                        color: link_color,
                        pose: at,
                        size: Vec3 {
                            x: *d,
                            y: *d,
                            z: *length,
                        },
                        top_scale: 1.0,
                    }),
                }
            }
            let nq = arm.model.nq();
            sc.transforms
                .push((j * 1000 + nq, vec3(&tool.0), quat(&tool.1)));
        }
        sc.transforms
            .push((OBJECT, vec3(&s.position), quat(&object_r)));
        for (j, arm) in self.arms.iter().enumerate() {
            let c = &arm.object_from_tool;
            let nq = arm.model.nq();
            sc.transforms.push((
                j * 1000 + nq + 1,
                vec3(&c.translation.vector),
                quat(c.rotation.matrix()),
            ));
        }
        {
            let frame_ids = &self.frame_ids;
            let transforms: Vec<FrameTransform<'_>> = sc
                .transforms
                .iter()
                .map(|&(id, translation, rotation)| {
                    let (child, parent) = if id == OBJECT {
                        ("object", "world")
                    } else {
                        let (j, k) = (id / 1000, id % 1000);
                        let child = frame_ids[j][k].as_str();
                        // The contact frame (the last id) hangs from the object.
                        let parent = if k + 1 == frame_ids[j].len() {
                            "object"
                        } else {
                            "world"
                        };
                        (child, parent)
                    };
                    FrameTransform {
                        child_frame_id: child,
                        parent_frame_id: parent,
                        rotation,
                        timestamp: ts,
                        translation,
                    }
                })
                .collect();
            #[derive(Serialize)]
            struct FrameTransforms<'a> {
                transforms: &'a [FrameTransform<'a>],
            }
            self.out.write(
                "/tf",
                t,
                &FrameTransforms {
                    transforms: &transforms,
                },
            )?;
        }
        // Scene: links, object, force arrows, friction cones.
        for (a, b) in &sc.links {
            let d = b - a;
            let len = d.norm();
            if len < 1e-9 {
                continue;
            }
            let r = nalgebra::Rotation3::rotation_between(&Vector3::z(), &d)
                .map(|r| *r.matrix())
                .unwrap_or_else(Matrix3::identity);
            sc.cylinders.push(Cylinder {
                bottom_scale: 1.0,
                color: link_color,
                pose: pose(&((a + b) * 0.5), &r),
                size: Vec3 {
                    x: 0.06,
                    y: 0.06,
                    z: len,
                },
                top_scale: 1.0,
            });
        }
        for (j, arm) in self.arms.iter().enumerate() {
            let rc = object_r * arm.object_from_tool.rotation.matrix();
            let point = s.position + object_r * arm.object_from_tool.translation.vector;
            let f = s.planned[j].fixed_rows::<3>(0).into_owned();
            let scale = 0.02; // m per N
            let len = (f.norm() * scale).max(1e-6);
            let dir = if f.norm() > 1e-12 {
                f / f.norm()
            } else {
                rc.column(2).into_owned()
            };
            let r = nalgebra::Rotation3::rotation_between(&Vector3::x(), &dir)
                .map(|r| *r.matrix())
                .unwrap_or_else(|| {
                    nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
                        .into_inner()
                });
            // The arrow ends at the contact point: the force pushes the object.
            sc.arrows.push(Arrow {
                color: color(0.9, 0.2, 0.1, 1.0),
                head_diameter: 0.025,
                head_length: len * 0.2,
                pose: pose(&(point - dir * len), &r),
                shaft_diameter: 0.01,
                shaft_length: len * 0.8,
            });
            if arm.contact_model.is_frictional() {
                let mu = arm.mu;
                let h = 0.1;
                let axis = rc.column(2).into_owned();
                sc.cylinders.push(Cylinder {
                    bottom_scale: 1.0,
                    color: color(0.2, 0.7, 0.3, 0.3),
                    pose: pose(&(point - axis * (h / 2.0)), &rc),
                    size: Vec3 {
                        x: 2.0 * mu * h,
                        y: 2.0 * mu * h,
                        z: h,
                    },
                    top_scale: 0.0,
                });
            }
        }
        let size = self.object_size;
        sc.cubes.push(Solid {
            color: color(0.3, 0.5, 0.9, 0.8),
            pose: pose(&s.position, &object_r),
            size: vec3(&size),
        });
        {
            #[derive(Serialize)]
            struct SceneUpdate<'a> {
                deletions: [(); 0],
                entities: [SceneEntity<'a>; 1],
            }
            let entity = SceneEntity {
                arrows: &sc.arrows,
                cubes: &sc.cubes,
                cylinders: &sc.cylinders,
                frame_id: "world",
                frame_locked: false,
                id: "system",
                lifetime: Time { nsec: 0, sec: 0 },
                lines: [],
                metadata: [],
                models: [],
                spheres: &sc.spheres,
                texts: [],
                timestamp: ts,
                triangles: [],
            };
            self.out.write(
                "/scene",
                t,
                &SceneUpdate {
                    deletions: [],
                    entities: [entity],
                },
            )?;
        }
        #[derive(Serialize)]
        struct JointStates<'a> {
            joints: &'a [JointState<'a>],
            timestamp: Time,
        }
        for j in 0..self.arms.len() {
            let joints: Vec<JointState<'_>> = self.arms[j]
                .model
                .joints()
                .iter()
                .enumerate()
                .map(|(i, jt)| JointState {
                    effort: s.torques[j][i],
                    name: jt.name.as_str(),
                    position: s.q[j][i],
                    velocity: s.v[j][i],
                })
                .collect();
            let msg = JointStates {
                joints: &joints,
                timestamp: ts,
            };
            self.out.write(&self.joint_topics[j], t, &msg)?;
        }
        let desired_r = coopgrasp_core::rpy::rotation_from_rpy(s.rpy_desired);
        self.out.write(
            "/object/desired",
            t,
            &PoseInFrame {
                frame_id: "world",
                pose: pose(&s.position_desired, &desired_r),
                timestamp: ts,
            },
        )?;
        self.out.write(
            "/object/actual",
            t,
            &PoseInFrame {
                frame_id: "world",
                pose: pose(&s.position, &object_r),
                timestamp: ts,
            },
        )?;
        let er = log_rotation(&(desired_r * object_r.transpose()));
        let ep = s.position_desired - s.position;
        #[derive(Serialize)]
        struct ObjectError {
            orientation: Vec3,
            orientation_angle: f64,
            position: Vec3,
            position_norm: f64,
            timestamp: Time,
        }
        self.out.write(
            "/object/error",
            t,
            &ObjectError {
                orientation: vec3(&er),
                orientation_angle: er.norm(),
                position: vec3(&ep),
                position_norm: ep.norm(),
                timestamp: ts,
            },
        )?;
        let contacts: Vec<PlannedContact<'_>> = (0..self.arms.len())
            .map(|j| {
                let c = &s.contacts[j];
                let arm = &self.arms[j];
                // The planned force split along the contact normal (world frame), beside the
                // cone's limit μ·f_n, so a plot shows |f_t| against μ·f_n.
                let normal = object_r * arm.object_from_tool.rotation.matrix().column(2);
                let f = s.planned[j].fixed_rows::<3>(0).into_owned();
                let f_n = f.dot(&normal);
                let f_t = (f - normal * f_n).norm();
                PlannedContact {
                    actual: vec3(&c.force.fixed_rows::<3>(0).into_owned()),
                    friction_utilisation: c.friction_utilisation,
                    normal_force: c.normal_force,
                    planned: vec3(&f),
                    planned_friction_limit: arm
                        .contact_model
                        .is_frictional()
                        .then(|| arm.mu * f_n.max(0.0)),
                    planned_moment: vec3(&s.planned[j].fixed_rows::<3>(3).into_owned()),
                    planned_normal_force: f_n,
                    planned_tangential_force: f_t,
                    robot: arm.name.as_str(),
                }
            })
            .collect();
        let sum: Vector3<f64> = s
            .planned
            .iter()
            .map(|f| f.fixed_rows::<3>(0).into_owned())
            .sum();
        #[derive(Serialize)]
        struct Contacts<'a> {
            contacts: &'a [PlannedContact<'a>],
            object_force: Vec3,
            sum_planned: Vec3,
            timestamp: Time,
        }
        self.out.write(
            "/contacts",
            t,
            &Contacts {
                contacts: &contacts,
                object_force: vec3(&s.wrench.fixed_rows::<3>(0).into_owned()),
                sum_planned: vec3(&sum),
                timestamp: ts,
            },
        )?;
        {
            let measured = &s.contacts;
            let contacts: Vec<MeasuredContact<'_>> = measured
                .iter()
                .enumerate()
                .map(|(j, m)| {
                    let arm = &self.arms[j];
                    MeasuredContact {
                        force: vec3(&m.force.fixed_rows::<3>(0).into_owned()),
                        friction_limit: arm
                            .contact_model
                            .is_frictional()
                            .then(|| arm.mu * m.normal_force.max(0.0)),
                        friction_utilisation: m.friction_utilisation,
                        in_contact: m.in_contact,
                        losses: m.losses,
                        moment: vec3(&m.force.fixed_rows::<3>(3).into_owned()),
                        normal_force: m.normal_force,
                        robot: arm.name.as_str(),
                        slip_distance: m.slip_distance,
                        slip_speed: m.slip_speed,
                        tangential_force: m.tangential_force,
                    }
                })
                .collect();
            let sum: Vector3<f64> = measured
                .iter()
                .map(|m| m.force.fixed_rows::<3>(0).into_owned())
                .sum();
            #[derive(Serialize)]
            struct ContactsActual<'a> {
                contacts: &'a [MeasuredContact<'a>],
                sum: Vec3,
                timestamp: Time,
            }
            self.out.write(
                "/contacts/actual",
                t,
                &ContactsActual {
                    contacts: &contacts,
                    sum: vec3(&sum),
                    timestamp: ts,
                },
            )?;
        }
        #[derive(Serialize)]
        struct Solver<'a> {
            iterations: usize,
            objective: f64,
            reason: &'a str,
            solve_time_us: f64,
            status: &'a str,
            timestamp: Time,
            unproducible: &'a [f64],
        }
        self.out.write(
            "/solver",
            t,
            &Solver {
                iterations: s.iterations,
                objective: s.objective,
                reason,
                solve_time_us: s.solve_time * 1e6,
                status: s.status.name(),
                timestamp: ts,
                unproducible: s.unproducible.as_slice(),
            },
        )?;
        if t - self.last_flush >= 1.0 {
            if let Sink::File(writer) = &mut self.out.sink {
                writer.flush()?;
            }
            self.last_flush = t;
        }
        Ok(())
    }

    /// Writes the summary (metadata record `coopgrasp.summary`, JSON) and closes the file.
    pub fn finish(mut self, summary: &Summary) -> Result<(), LogError> {
        if let Sink::File(writer) = &mut self.out.sink {
            let json = serde_json::to_string(summary).expect("summaries serialise");
            writer.write_metadata(&mcap::records::Metadata {
                name: "coopgrasp.summary".into(),
                metadata: BTreeMap::from([("json".to_string(), json)]),
            })?;
            writer.finish()?;
        }
        Ok(())
    }
}

type Frame = (Vector3<f64>, Matrix3<f64>);

/// Placements (position, rotation) of every joint frame of `arm` at `q`, and of its tool
/// (world).
fn arm_frames(arm: &ArmDescription, q: &[f64]) -> (Vec<Frame>, Frame) {
    let mut data = coopgrasp_core::Data::new(&arm.model);
    let _ = coopgrasp_core::forward_kinematics(&arm.model, &mut data, q);
    let tool = (
        data.world_from_tool.translation.vector,
        *data.world_from_tool.rotation.matrix(),
    );
    let frames = (0..arm.model.nq())
        .map(|i| {
            (
                data.world_from_joint[i].translation.vector,
                *data.world_from_joint[i].rotation.matrix(),
            )
        })
        .collect();
    (frames, tool)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-finite number stops the write with the topic and the field's path; a string that
    /// holds the word `null` (which triggers the search) is not one.
    #[test]
    fn a_non_finite_number_is_an_error_naming_its_field() {
        let mut out = Output {
            sink: Sink::Memory(Vec::new()),
            channels: BTreeMap::new(),
            sequence: 0,
            bytes: Vec::new(),
        };
        #[derive(Serialize)]
        struct Message<'a> {
            contacts: [PoseInFrame<'a>; 2],
            robot: &'a str,
        }
        let at = |y: f64| PoseInFrame {
            frame_id: "world",
            pose: pose(&Vector3::new(0.0, y, 0.0), &Matrix3::identity()),
            timestamp: stamp(0.5),
        };
        out.write(
            "/x",
            0.5,
            &Message {
                contacts: [at(1.0), at(2.0)],
                robot: "nullarm",
            },
        )
        .unwrap();
        match out.write(
            "/x",
            0.5,
            &Message {
                contacts: [at(1.0), at(f64::NAN)],
                robot: "a",
            },
        ) {
            Err(LogError::NonFinite { topic, field, t }) => {
                assert_eq!(
                    (topic.as_str(), field.as_str(), t),
                    ("/x", "contacts[1].pose.position.y", 0.5)
                )
            }
            other => panic!("expected a non-finite error, got {other:?}"),
        }
        let Sink::Memory(messages) = &out.sink else {
            unreachable!()
        };
        assert_eq!(messages.len(), 1, "the bad message is not written");
    }
}
