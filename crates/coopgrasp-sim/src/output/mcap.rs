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
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use coopgrasp_core::spatial::log_rotation;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde_json::{json, Value};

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
    sink: Sink,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    last_flush: f64,
    /// What the scene draws: the arms (as the scenario describes them) and the object's size.
    arms: Vec<ArmDescription>,
    object_size: Vector3<f64>,
}

/// Where messages go: an MCAP file, or memory (what `coopgrasp.run` hands to Python: the same
/// messages without `/scene`, which only viewers need).
enum Sink {
    File(Box<mcap::Writer<BufWriter<File>>>),
    Memory(Vec<LoggedMessage>),
}

fn stamp(t: f64) -> Value {
    let ns = (t * 1e9).round().max(0.0) as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}
fn vec3(v: &Vector3<f64>) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}
fn quat(r: &Matrix3<f64>) -> Value {
    let q = UnitQuaternion::from_matrix(r);
    json!({"x": q.i, "y": q.j, "z": q.k, "w": q.w})
}
fn pose(p: &Vector3<f64>, r: &Matrix3<f64>) -> Value {
    json!({"position": vec3(p), "orientation": quat(r)})
}
fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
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
        let mut writer = mcap::WriteOptions::new()
            .compression_threads(0)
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
        match self.sink {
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
        Ok(McapLog {
            sink,
            channels,
            sequence: 0,
            last_flush: 0.0,
            arms: system.arms.clone(),
            object_size: system.object_size,
        })
    }

    fn write(&mut self, topic: &str, t: f64, msg: Value) -> Result<(), LogError> {
        let mut field = String::new();
        if find_null(&msg, &mut field) {
            return Err(LogError::NonFinite {
                topic: topic.into(),
                field: field.trim_start_matches('.').to_string(),
                t,
            });
        }
        let bytes = serde_json::to_vec(&msg).expect("JSON values serialise");
        let ns = (t * 1e9).round().max(0.0) as u64;
        self.sequence += 1;
        match &mut self.sink {
            Sink::File(writer) => {
                let header = mcap::records::MessageHeader {
                    channel_id: self.channels[topic],
                    sequence: self.sequence,
                    log_time: ns,
                    publish_time: ns,
                };
                writer.write_to_known_channel(&header, &bytes)?;
            }
            Sink::Memory(messages) => {
                if topic != "/scene" {
                    messages.push(LoggedMessage {
                        topic: topic.to_string(),
                        log_time: ns,
                        data: String::from_utf8(bytes).expect("JSON is UTF-8"),
                    });
                }
            }
        }
        Ok(())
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
        // Frames.
        let mut transforms = Vec::new();
        let mut links = Vec::new();
        let mut cylinders = Vec::new();
        let mut cubes = Vec::new();
        let mut spheres = Vec::new();
        let link_color = color(0.6, 0.6, 0.7, 1.0);
        for (j, arm) in self.arms.iter().enumerate() {
            let (frames, tool) = arm_frames(arm, &s.q[j]);
            let mut previous = arm.model.base.translation.vector;
            for (i, (p, r)) in frames.iter().enumerate() {
                transforms.push(json!({"timestamp": ts, "parent_frame_id": "world", "child_frame_id": format!("robot{j}/joint{}", i + 1), "translation": vec3(p), "rotation": quat(r)}));
                if arm.geometry.shapes.is_empty() {
                    links.push((previous, *p));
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
                    Primitive::Cube { size } => {
                        cubes.push(json!({"pose": at, "size": vec3(size), "color": link_color}))
                    }
                    Primitive::Sphere { diameter: d } => spheres.push(
                        json!({"pose": at, "size": {"x": d, "y": d, "z": d}, "color": link_color}),
                    ),
                    Primitive::Cylinder { diameter: d, length } => cylinders.push(
                        json!({"pose": at, "size": {"x": d, "y": d, "z": length}, "bottom_scale": 1.0, "top_scale": 1.0, "color": link_color}),
                    ),
                }
            }
            transforms.push(json!({"timestamp": ts, "parent_frame_id": "world", "child_frame_id": format!("robot{j}/tool"), "translation": vec3(&tool.0), "rotation": quat(&tool.1)}));
        }
        transforms.push(json!({"timestamp": ts, "parent_frame_id": "world", "child_frame_id": "object", "translation": vec3(&s.position), "rotation": quat(&object_r)}));
        for (j, arm) in self.arms.iter().enumerate() {
            let c = &arm.object_from_tool;
            transforms.push(json!({"timestamp": ts, "parent_frame_id": "object", "child_frame_id": format!("contact{j}"), "translation": vec3(&c.translation.vector), "rotation": quat(c.rotation.matrix())}));
        }
        self.write("/tf", t, json!({"transforms": transforms}))?;
        // Scene: links, object, force arrows, friction cones.
        for (a, b) in &links {
            let d = b - a;
            let len = d.norm();
            if len < 1e-9 {
                continue;
            }
            let r = nalgebra::Rotation3::rotation_between(&Vector3::z(), &d)
                .map(|r| *r.matrix())
                .unwrap_or_else(Matrix3::identity);
            cylinders.push(json!({"pose": pose(&((a + b) * 0.5), &r), "size": {"x": 0.06, "y": 0.06, "z": len}, "bottom_scale": 1.0, "top_scale": 1.0, "color": link_color}));
        }
        let mut arrows = Vec::new();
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
            arrows.push(json!({"pose": pose(&(point - dir * len), &r), "shaft_length": len * 0.8, "shaft_diameter": 0.01, "head_length": len * 0.2, "head_diameter": 0.025, "color": color(0.9, 0.2, 0.1, 1.0)}));
            if arm.contact_model.is_frictional() {
                let mu = arm.mu;
                let h = 0.1;
                let axis = rc.column(2).into_owned();
                cylinders.push(json!({"pose": pose(&(point - axis * (h / 2.0)), &rc), "size": {"x": 2.0 * mu * h, "y": 2.0 * mu * h, "z": h}, "bottom_scale": 1.0, "top_scale": 0.0, "color": color(0.2, 0.7, 0.3, 0.3)}));
            }
        }
        let size = self.object_size;
        cubes.push(json!({"pose": pose(&s.position, &object_r), "size": vec3(&size), "color": color(0.3, 0.5, 0.9, 0.8)}));
        let entity = json!({
            "timestamp": ts, "frame_id": "world", "id": "system", "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
            "arrows": arrows,
            "cubes": cubes,
            "spheres": spheres, "cylinders": cylinders, "lines": [], "triangles": [], "texts": [], "models": []
        });
        self.write("/scene", t, json!({"deletions": [], "entities": [entity]}))?;
        for j in 0..self.arms.len() {
            let joints: Vec<Value> = self.arms[j]
                .model
                .joints()
                .iter()
                .enumerate()
                .map(|(i, jt)| json!({"name": jt.name.as_str(), "position": s.q[j][i], "velocity": s.v[j][i], "effort": s.torques[j][i]}))
                .collect();
            self.write(
                &format!("/robot{j}/joint_states"),
                t,
                json!({"timestamp": ts, "joints": joints}),
            )?;
        }
        let desired_r = coopgrasp_core::rpy::rotation_from_rpy(s.rpy_desired);
        self.write("/object/desired", t, json!({"timestamp": ts, "frame_id": "world", "pose": pose(&s.position_desired, &desired_r)}))?;
        self.write(
            "/object/actual",
            t,
            json!({"timestamp": ts, "frame_id": "world", "pose": pose(&s.position, &object_r)}),
        )?;
        let er = log_rotation(&(desired_r * object_r.transpose()));
        let ep = s.position_desired - s.position;
        self.write("/object/error", t, json!({"timestamp": ts, "position": vec3(&ep), "orientation": vec3(&er), "position_norm": ep.norm(), "orientation_angle": er.norm()}))?;
        let contacts: Vec<Value> = (0..self.arms.len())
            .map(|j| {
                let c = &s.contacts[j];
                let arm = &self.arms[j];
                // The planned force split along the contact normal (world frame), beside the
                // cone's limit μ·f_n, so a plot shows |f_t| against μ·f_n.
                let normal = object_r * arm.object_from_tool.rotation.matrix().column(2);
                let f = s.planned[j].fixed_rows::<3>(0).into_owned();
                let f_n = f.dot(&normal);
                let f_t = (f - normal * f_n).norm();
                let mut entry = json!({
                    "robot": arm.name, "planned": vec3(&f), "actual": vec3(&c.force.fixed_rows::<3>(0).into_owned()),
                    "planned_moment": vec3(&s.planned[j].fixed_rows::<3>(3).into_owned()), "normal_force": c.normal_force, "friction_utilisation": c.friction_utilisation,
                    "planned_normal_force": f_n, "planned_tangential_force": f_t
                });
                if arm.contact_model.is_frictional() {
                    entry["planned_friction_limit"] = json!(arm.mu * f_n.max(0.0));
                }
                entry
            })
            .collect();
        let sum: Vector3<f64> = s
            .planned
            .iter()
            .map(|f| f.fixed_rows::<3>(0).into_owned())
            .sum();
        self.write("/contacts", t, json!({"timestamp": ts, "contacts": contacts, "sum_planned": vec3(&sum), "object_force": vec3(&s.wrench.fixed_rows::<3>(0).into_owned())}))?;
        {
            let measured = &s.contacts;
            let contacts: Vec<Value> = measured
                .iter()
                .enumerate()
                .map(|(j, m)| {
                    let arm = &self.arms[j];
                    let mut entry = json!({
                        "robot": arm.name,
                        "force": vec3(&m.force.fixed_rows::<3>(0).into_owned()),
                        "moment": vec3(&m.force.fixed_rows::<3>(3).into_owned()),
                        "normal_force": m.normal_force, "tangential_force": m.tangential_force,
                        "friction_utilisation": m.friction_utilisation, "in_contact": m.in_contact,
                        "slip_speed": m.slip_speed, "slip_distance": m.slip_distance, "losses": m.losses
                    });
                    if arm.contact_model.is_frictional() {
                        entry["friction_limit"] = json!(arm.mu * m.normal_force.max(0.0));
                    }
                    entry
                })
                .collect();
            let sum: Vector3<f64> = measured
                .iter()
                .map(|m| m.force.fixed_rows::<3>(0).into_owned())
                .sum();
            self.write(
                "/contacts/actual",
                t,
                json!({"timestamp": ts, "contacts": contacts, "sum": vec3(&sum)}),
            )?;
        }
        self.write("/solver", t, json!({"timestamp": ts, "status": s.status.name(), "reason": reason, "iterations": s.iterations, "objective": s.objective, "solve_time_us": s.solve_time * 1e6, "unproducible": s.unproducible.as_slice()}))?;
        if t - self.last_flush >= 1.0 {
            if let Sink::File(writer) = &mut self.sink {
                writer.flush()?;
            }
            self.last_flush = t;
        }
        Ok(())
    }

    /// Writes the summary (metadata record `coopgrasp.summary`, JSON) and closes the file.
    pub fn finish(mut self, summary: &Summary) -> Result<(), LogError> {
        if let Sink::File(writer) = &mut self.sink {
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
