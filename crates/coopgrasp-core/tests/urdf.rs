//! URDF loading: the chain, the reduced model, and every error case with its message.
mod common;
use coopgrasp_core::{
    self as cg,
    urdf::{from_urdf, from_urdf_str, UrdfError},
    Data,
};
use std::path::Path;

const ARM: &str = r#"<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0 0" rpy="0.1 0.2 0.3"/><mass value="2"/><inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>
  <link name="tip"/>
  <link name="side"><inertial><origin xyz="0 0.1 0" rpy="0 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="j2" type="JTYPE"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3" rpy="0.2 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="fixed_tip" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0" rpy="0 0 0"/></joint>
  <joint name="side_joint" type="prismatic"><parent link="l2"/><child link="side"/><origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.1" effort="10" velocity="1"/></joint>
</robot>"#;

fn arm(joint_type: &str) -> String {
    ARM.replace("JTYPE", joint_type)
}

fn load(text: &str, base: &str, tip: &str) -> Result<cg::Model, UrdfError> {
    from_urdf_str(text, Path::new("arm.urdf"), base, tip)
}

#[test]
fn chain_folds_fixed_joints_and_locks_side_branches() {
    let model = load(&arm("revolute"), "base", "tip").unwrap();
    assert_eq!(model.nq(), 2);
    assert_eq!(model.joints()[1].name.as_str(), "j2");
    // The locked prismatic side branch's mass is merged into l2's body.
    assert!((model.total_mass() - 3.5).abs() < 1e-15);
    // Tool at q = 0: 0.2 + 0.3 up, then 0.2 along x.
    let mut data = Data::new(&model);
    let t = cg::forward_kinematics(&model, &mut data, &[0.0, 0.0]).unwrap();
    assert!((t.translation.vector - nalgebra::Vector3::new(0.2, 0.0, 0.5)).norm() < 1e-15);
    // A continuous joint is an unlimited revolute joint.
    let model = load(&arm("continuous"), "base", "tip").unwrap();
    assert_eq!(model.joints()[1].limits.upper, f64::INFINITY);
    // A sub-chain: base l1 → tip l2 holds one joint.
    let model = load(&arm("revolute"), "l1", "l2").unwrap();
    assert_eq!(model.nq(), 1);
}

#[test]
fn missing_file() {
    let err = from_urdf("/nonexistent/robot.urdf", "base", "tip").unwrap_err();
    assert!(matches!(err, UrdfError::Io { .. }), "{err:?}");
    assert!(
        err.to_string()
            .starts_with("/nonexistent/robot.urdf: cannot read URDF file"),
        "{err}"
    );
}

#[test]
fn malformed_xml_and_numbers() {
    let err = load("<robot name='x'><link name='a'>", "a", "a").unwrap_err();
    assert!(matches!(err, UrdfError::Parse { .. }), "{err:?}");
    assert!(
        err.to_string().starts_with("arm.urdf: malformed URDF"),
        "{err}"
    );
    let err = load(
        &arm("revolute").replace(r#"<mass value="2"/>"#, r#"<mass value="two"/>"#),
        "base",
        "tip",
    )
    .unwrap_err();
    assert!(matches!(err, UrdfError::Parse { .. }), "{err:?}");
    let err = load(
        &arm("revolute").replace(r#"<mass value="2"/>"#, r#"<mass value="NaN"/>"#),
        "base",
        "tip",
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "arm.urdf: link 'l2' inertial: mass, inertia and origin must be finite"
    );
    let err = load(
        &arm("revolute").replace(r#"<mass value="2"/>"#, r#"<mass value="-2"/>"#),
        "base",
        "tip",
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "arm.urdf: link 'l2' inertial: mass must be non-negative"
    );
    let err = load(
        &arm("revolute").replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#),
        "base",
        "tip",
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "arm.urdf: joint 'j2': axis must be a finite non-zero vector"
    );
    let err = load(
        &arm("revolute").replace(
            r#"lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="fixed_tip""#,
            r#"lower="1" upper="-1" effort="10" velocity="1"/></joint>
  <joint name="fixed_tip""#,
        ),
        "base",
        "tip",
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "arm.urdf: joint 'j2': limit lower 1 exceeds upper -1"
    );
}

#[test]
fn unknown_links() {
    let err = load(&arm("revolute"), "bsae", "tip").unwrap_err();
    assert!(
        matches!(&err, UrdfError::UnknownLink { link, role: "base", .. } if link == "bsae"),
        "{err:?}"
    );
    assert_eq!(err.to_string(), "arm.urdf: no link named 'bsae' (the requested base link); links are: base, l1, l2, tip, side");
    let err = load(&arm("revolute"), "base", "tpi").unwrap_err();
    assert!(
        matches!(&err, UrdfError::UnknownLink { role: "tip", .. }),
        "{err:?}"
    );
}

#[test]
fn tip_not_below_base() {
    let err = load(&arm("revolute"), "tip", "base").unwrap_err();
    assert_eq!(
        err.to_string(),
        "arm.urdf: tip link 'base' is not below base link 'tip'"
    );
    let err = load(&arm("revolute"), "side", "tip").unwrap_err();
    assert!(matches!(err, UrdfError::TipNotBelowBase { .. }));
}

#[test]
fn floating_and_planar_joints_on_the_chain() {
    for kind in ["floating", "planar"] {
        let err = load(&arm(kind), "base", "tip").unwrap_err();
        assert!(
            matches!(&err, UrdfError::UnsupportedJoint { joint, .. } if joint == "j2"),
            "{err:?}"
        );
        assert_eq!(
            err.to_string(),
            format!("arm.urdf: joint 'j2' on the chain is {kind}; only revolute, continuous, prismatic and fixed joints are supported")
        );
    }
}

#[test]
fn real_urdfs_load() {
    let ur5 = common::ur5();
    assert_eq!(ur5.nq(), 6);
    let panda = common::panda();
    assert_eq!(panda.nq(), 7);
    // The hand and both fingers are merged into the last body.
    assert!(
        panda.joints()[6].inertia.mass > 0.8,
        "{}",
        panda.joints()[6].inertia.mass
    );
}

/// `urdf::to_string` and back: the paper arm (with a base placement, an unbounded prismatic
/// joint), the UR5 and the Panda load back with the same kinematics and dynamics to 1e-12 at
/// random states (rotations travel as roll-pitch-yaw: equal to rounding, not bit for bit), with
/// the same names, kinds, damping and limits (Pinocchio loads the text too:
/// `tests/python/test_urdf_export.py`).
#[test]
fn written_urdf_loads_back_as_the_same_model() {
    let base = cg::Pose::from_parts(
        nalgebra::Translation3::new(0.3, -0.2, 0.5),
        nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.4),
    );
    let mut rng = common::Rng::new(44);
    for model in [cg::paper_arm_at(base), common::ur5(), common::panda()] {
        let text = cg::urdf::to_string(&model);
        let tool = cg::urdf::tool_link_name(&model);
        let back = load(&text, cg::urdf::ROOT_LINK, &tool).unwrap();
        let (mut d1, mut d2) = (Data::new(&model), Data::new(&back));
        for _ in 0..20 {
            let q = rng.configuration(&model);
            let v = rng.vector(model.nq(), -2.0, 2.0);
            let a = rng.vector(model.nq(), -2.0, 2.0);
            let (t1, t2) = (
                cg::forward_kinematics(&model, &mut d1, &q).unwrap(),
                cg::forward_kinematics(&back, &mut d2, &q).unwrap(),
            );
            assert!((t1.to_homogeneous() - t2.to_homogeneous()).abs().max() < 1e-12);
            let (r1, r2) = (
                cg::rnea(&model, &mut d1, &q, &v, &a).unwrap().to_vec(),
                cg::rnea(&back, &mut d2, &q, &v, &a).unwrap().to_vec(),
            );
            for (x, y) in r1.iter().zip(&r2) {
                assert!(
                    (x - y).abs() < 1e-12 * (1.0 + x.abs()),
                    "{}: rnea {x} vs {y}",
                    model.name
                );
            }
            cg::crba(&model, &mut d1, &q).unwrap();
            cg::crba(&back, &mut d2, &q).unwrap();
            assert!(
                (d1.mass_matrix - d2.mass_matrix).abs().max() < 1e-12,
                "{}",
                model.name
            );
        }
        for (j1, j2) in model.joints().iter().zip(back.joints()) {
            assert_eq!(
                (j1.name, j1.kind, j1.damping),
                (j2.name, j2.kind, j2.damping)
            );
            if j1.limits.lower.is_finite() {
                assert_eq!(
                    (j1.limits.lower, j1.limits.upper),
                    (j2.limits.lower, j2.limits.upper)
                );
            }
        }
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    // 20,000 nested elements overflowed the XML parser's stack (a segfault); 200,000 hung it.
    for n in [20_000, 200_000] {
        let text = format!(
            "<robot name=\"r\">{}{}</robot>",
            "<a>".repeat(n),
            "</a>".repeat(n)
        );
        let start = std::time::Instant::now();
        let e = load(&text, "base", "tip").unwrap_err().to_string();
        assert!(
            e.contains("arm.urdf") && e.contains("line 1: elements nested deeper than 64 levels"),
            "{e}"
        );
        assert!(start.elapsed().as_secs_f64() < 1.0);
    }
    // What the scan skips: `>` and `<` in quoted values, comments, CDATA, declarations.
    let tricky = arm("revolute").replacen(
        "<robot name=\"arm\">",
        "<?xml version=\"1.0\"?>\n<!DOCTYPE robot>\n<robot name=\"arm\">\n<!-- <a><a><a> -->\n<tag text=\"<<<>>>\" other='<a>'><![CDATA[<a><a>]]></tag>",
        1,
    );
    assert!(tricky.contains("<!--"));
    let model = load(&tricky, "base", "tip").unwrap();
    assert_eq!(model.nq(), 2);
}

#[test]
fn duplicate_names_are_errors() {
    let two_joints = arm("revolute").replace("name=\"fixed_tip\"", "name=\"j1\"");
    let e = load(&two_joints, "base", "tip").unwrap_err().to_string();
    assert_eq!(e, "arm.urdf: joint 'j1': two joints have this name");
    let two_links = arm("revolute").replace("<link name=\"side\">", "<link name=\"l1\">");
    let e = load(&two_links, "base", "tip").unwrap_err().to_string();
    assert_eq!(e, "arm.urdf: link 'l1': two links have this name");
}

#[test]
fn joint_cycles_are_errors_not_hangs() {
    // Found by the fuzzer: a joint whose parent is its own child made the walk from the tip
    // loop forever.
    let looped = arm("revolute").replace(
        "<joint name=\"j2\" type=\"revolute\"><parent link=\"l1\"/><child link=\"l2\"/>",
        "<joint name=\"j2\" type=\"revolute\"><parent link=\"l2\"/><child link=\"l2\"/>",
    );
    assert!(looped.contains("<parent link=\"l2\"/><child link=\"l2\"/>"));
    let e = load(&looped, "base", "tip").unwrap_err().to_string();
    assert!(e.contains("cycle"), "{e}");
    // The base inside a cycle: base → l1 → base.
    let based = arm("revolute").replace(
        "</robot>",
        "<joint name=\"back\" type=\"fixed\"><parent link=\"l1\"/><child link=\"base\"/></joint></robot>",
    );
    let e = load(&based, "base", "tip").unwrap_err().to_string();
    assert!(e.contains("cycle"), "{e}");
}

#[test]
fn undeclared_namespace_prefixes_are_errors_not_panics() {
    // Found by the fuzzer: the XML parser panicked ("No namespace prefix bound").
    for (bad, why) in [
        (
            "<robot name=\"arm\" xmlns:xmlns=\"x\">",
            "the namespace prefix 'xmlns' is reserved",
        ),
        (
            "<robot name=\"arm\" xacro:foo=\"1\">",
            "namespace prefix 'xacro' is not declared",
        ),
        (
            "<robot name=\"arm\"><xacro:property name=\"a\" value=\"1\"/>",
            "namespace prefix 'xacro' is not declared",
        ),
    ] {
        let text = arm("revolute").replacen("<robot name=\"arm\">", bad, 1);
        let e = load(&text, "base", "tip").unwrap_err().to_string();
        assert!(e.contains("line 1: ") && e.contains(why), "{e}");
    }
    // Declared on the element or an ancestor: fine (the Panda's xmlns:xacro).
    let declared = arm("revolute").replacen(
        "<robot name=\"arm\">",
        "<robot name=\"arm\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:property name=\"a\" value=\"1\"/>",
        1,
    );
    assert_eq!(load(&declared, "base", "tip").unwrap().nq(), 2);
}
