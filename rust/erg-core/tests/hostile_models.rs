//! Broken or hostile robot descriptions are refused at load with an error naming the
//! element and attribute; real robots still load.

mod common;

use std::time::{Duration, Instant};

use erg_core::{ErgError, Model};

const LINK: &str = r#"<link name="L"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></collision></link>"#;

/// A two-link arm; `patch` replaces one substring of the document (it must occur).
fn arm(patch: Option<(&str, &str)>) -> String {
    let doc = format!(
        r#"<robot name="r"><link name="base"/>{}{}
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
</robot>"#,
        LINK.replace('L', "a"),
        LINK.replace('L', "b")
    );
    match patch {
        Some((from, to)) => {
            assert!(doc.contains(from), "patch target {from:?} not in the document");
            doc.replacen(from, to, 1)
        }
        None => doc,
    }
}

fn load(xml: &str) -> erg_core::Result<Model> {
    Model::from_urdf_str(xml, None, &[], None, &[])
}

/// The load fails with a URDF error whose message contains every one of `words`.
fn refused(xml: &str, words: &[&str]) {
    match load(xml) {
        Ok(_) => panic!("accepted, expected an error mentioning {words:?}"),
        Err(e) => {
            let m = e.to_string();
            for w in words {
                assert!(m.contains(w), "'{m}' does not mention '{w}'");
            }
        }
    }
}

#[test]
fn the_unpatched_arm_loads() {
    let m = load(&arm(None)).unwrap();
    assert_eq!(m.nq(), 2);
}

#[test]
fn non_finite_and_overflowing_numbers_are_refused_naming_the_element() {
    let cases: &[((&str, &str), &[&str])] = &[
        (("<origin xyz=\"0 0 0.1\" rpy=\"0 0 0\"/><axis", "<origin xyz=\"0 NaN 0.1\" rpy=\"0 0 0\"/><axis"), &["joint 'j1'", "origin xyz", "NaN"]),
        (("<origin xyz=\"0 0 0.3\" rpy=\"0 0 0\"/>", "<origin xyz=\"0 0 0.3\" rpy=\"0 inf 0\"/>"), &["joint 'j2'", "origin rpy"]),
        (("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 1e308\"/>"), &["joint 'j1'", "axis xyz", "magnitude"]),
        (("<mass value=\"1\"/>", "<mass value=\"1e308\"/>"), &["link 'a'", "mass value", "magnitude"]),
        (("<mass value=\"1\"/>", "<mass value=\"nan\"/>"), &["link 'a'", "mass value"]),
        (("ixx=\"0.01\"", "ixx=\"1e400\""), &["link 'a'", "inertia"]),
        (("<inertial><origin xyz=\"0 0 0.1\"/>", "<inertial><origin xyz=\"0 0 NaN\"/>"), &["link 'a'", "inertial", "origin xyz"]),
        (("<collision><origin xyz=\"0 0 0.1\"/>", "<collision><origin xyz=\"NaN 0 0.1\"/>"), &["link 'a'", "collision", "origin xyz"]),
        (("<sphere radius=\"0.05\"/>", "<sphere radius=\"1e300\"/>"), &["link 'a'", "sphere radius"]),
        (("upper=\"2\"", "upper=\"NaN\""), &["joint 'j1'", "limit"]),
        (("effort=\"10\"", "effort=\"1e309\""), &["joint 'j1'", "limit"]),
    ];
    for (patch, words) in cases {
        refused(&arm(Some(*patch)), words);
    }
}

#[test]
fn negative_limits_are_refused_and_zero_means_unspecified() {
    refused(&arm(Some(("effort=\"10\"", "effort=\"-1\""))), &["joint 'j1'", "limit effort", ">= 0"]);
    refused(&arm(Some(("velocity=\"2\"", "velocity=\"-0.5\""))), &["joint 'j1'", "limit velocity"]);
    refused(&arm(Some(("velocity=\"2\"", "velocity=\"NaN\""))), &["joint 'j1'", "limit"]);
    let m = load(&arm(Some(("effort=\"10\"", "effort=\"0\"")))).unwrap();
    assert_eq!(m.joints[0].tau_max, f64::INFINITY);
    assert_eq!(m.joints[1].tau_max, 10.0);
}

#[test]
fn non_physical_inertias_are_refused() {
    refused(&arm(Some(("<mass value=\"1\"/>", "<mass value=\"-1\"/>"))), &["link 'a'", "mass value", ">= 0"]);
    refused(&arm(Some(("ixx=\"0.01\"", "ixx=\"-0.01\""))), &["link 'a'", "positive semi-definite"]);
    // Principal moments 0.01, 0.01, 0.03: 0.03 > 0.01 + 0.01.
    refused(&arm(Some(("izz=\"0.01\"", "izz=\"0.03\""))), &["link 'a'", "triangle inequality"]);
    // An off-diagonal term large enough to make the tensor indefinite.
    refused(&arm(Some(("ixy=\"0\"", "ixy=\"0.02\""))), &["link 'a'", "positive semi-definite"]);
    // On the boundary (a thin rod: 0.01 + 0.01 = 0.02) and within the tolerance that
    // published URDFs need (0.024: 9 % of the trace over): accepted.
    load(&arm(Some(("izz=\"0.01\"", "izz=\"0.02\"")))).unwrap();
    load(&arm(Some(("izz=\"0.01\"", "izz=\"0.024\"")))).unwrap();
    // A fixed-base link's inertia never enters the dynamics: placeholder values pass.
    let xml = arm(Some(("<link name=\"base\"/>", r#"<link name="base"><inertial><mass value="1e-6"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="3e-6"/></inertial></link>"#)));
    load(&xml).unwrap();
}

#[test]
fn duplicate_names_are_refused() {
    refused(&arm(Some(("name=\"j2\"", "name=\"j1\""))), &["two joints", "'j1'"]);
    let dup_link = arm(Some(("</robot>", r#"<link name="a"/></robot>"#)));
    refused(&dup_link, &["two links", "'a'"]);
}

#[test]
fn locking_a_fixed_or_unknown_joint_is_refused() {
    let xml = arm(Some(("</robot>", r#"<link name="tip"/><joint name="fix" type="fixed"><parent link="b"/><child link="tip"/></joint></robot>"#)));
    let err = Model::from_urdf_str(&xml, None, &[("fix".into(), 0.0)], None, &[]).unwrap_err();
    assert!(err.to_string().contains("'fix' is a fixed joint"), "{err}");
    let err = Model::from_urdf_str(&xml, None, &[("nope".into(), 0.0)], None, &[]).unwrap_err();
    assert!(matches!(err, ErgError::UnknownName { kind: "joint", .. }), "{err}");
    let m = Model::from_urdf_str(&xml, None, &[("j2".into(), 0.3)], None, &[]).unwrap();
    assert_eq!(m.nq(), 1);
}

fn nested(depth: usize) -> String {
    let mut s = String::with_capacity(depth * 8 + 200);
    s.push_str(r#"<robot name="r"><link name="base"/><link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual></link>"#);
    s.push_str(r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint><gazebo>"#);
    for _ in 0..depth {
        s.push_str("<a>");
    }
    for _ in 0..depth {
        s.push_str("</a>");
    }
    s.push_str("</gazebo></robot>");
    s
}

#[test]
fn deep_xml_nesting_is_refused_quickly() {
    for depth in [65, 16_000, 100_000, 10_000_000] {
        let start = Instant::now();
        let err = load(&nested(depth)).unwrap_err();
        assert!(err.to_string().contains("nested deeper than"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(1), "{depth} levels took {:?}", start.elapsed());
    }
    // Shallow extensions (a Gazebo block a few levels deep) are fine, and so are
    // markup-like characters in comments and attribute values.
    load(&nested(10)).unwrap();
    let opens = "<a>".repeat(100);
    let tricky = arm(Some(("<robot name=\"r\">", &format!("<?xml version=\"1.0\"?><!-- {opens} --><robot name=\"r/>\">"))));
    assert_eq!(load(&tricky).unwrap().name, "r/>");
}

fn chain(n: usize, kind: &str) -> String {
    let mut s = String::from(r#"<robot name="chain"><link name="l0"/>"#);
    for i in 1..=n {
        s.push_str(&format!(
            r#"<link name="l{i}"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link><joint name="j{i}" type="{kind}"><parent link="l{}"/><child link="l{i}"/><origin xyz="0 0 0.01"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
            i - 1
        ));
    }
    s.push_str("</robot>");
    s
}

#[test]
fn long_chains_are_refused_or_loaded_quickly() {
    for kind in ["revolute", "fixed"] {
        let start = Instant::now();
        let err = load(&chain(10_000, kind)).unwrap_err();
        assert!(err.to_string().contains("more than 4096 links or joints"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(1), "took {:?}", start.elapsed());
    }
    let start = Instant::now();
    let err = load(&chain(1000, "revolute")).unwrap_err();
    assert!(err.to_string().contains("at most 256"), "{err}");
    eprintln!("1000 revolute joints refused in {:?}", start.elapsed());
    assert!(start.elapsed() < Duration::from_secs(5), "took {:?}", start.elapsed());
    // The largest chain of fixed joints has one degree of freedom: it loads.
    let start = Instant::now();
    let m = load(&chain(4095, "fixed").replacen("type=\"fixed\"", "type=\"revolute\"", 1)).unwrap();
    assert_eq!((m.nq(), m.frames.len()), (1, 4096));
    eprintln!("4095 joints loaded in {:?}", start.elapsed());
    assert!(start.elapsed() < Duration::from_secs(5), "took {:?}", start.elapsed());
    let m = load(&chain(256, "revolute")).unwrap();
    assert_eq!(m.nq(), 256);
}

#[test]
fn example_robot_data_arms_load() {
    let dir = common::robots_dir();
    let arms: &[(&str, &[(&str, f64)])] = &[
        ("panda_description/urdf/panda_collision.urdf", &[("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0)]),
        ("panda_description/urdf/panda.urdf", &[]),
        ("ur_description/urdf/ur5_robot.urdf", &[]),
        ("kinova_description/robots/kinova.urdf", &[]),
        ("xarm_description/urdf/xarm7.urdf", &[]),
        ("z1_description/urdf/z1.urdf", &[("jointGripper", -0.5)]),
    ];
    for (path, locked) in arms {
        let locked: Vec<(String, f64)> = locked.iter().map(|(n, v)| (n.to_string(), *v)).collect();
        Model::from_urdf_file(&dir.join(path), &locked, None, &[]).unwrap_or_else(|e| panic!("{path}: {e}"));
    }
}

#[test]
fn files_that_are_not_utf8_are_refused_as_malformed() {
    let dir = std::env::temp_dir().join(format!("erg-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("latin1.urdf");
    let mut bytes = arm(None).into_bytes();
    bytes.splice(13..13, [0xE9u8, 0xFF]);
    std::fs::write(&path, bytes).unwrap();
    let err = Model::from_urdf_file(&path, &[], None, &[]).unwrap_err();
    std::fs::remove_dir_all(&dir).ok();
    assert!(matches!(err, ErgError::Urdf(_)), "{err:?}");
    assert!(err.to_string().contains("not UTF-8"), "{err}");
}
