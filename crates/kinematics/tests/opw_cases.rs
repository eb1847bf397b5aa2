//! The 2048 published forward/inverse cases of `../shared/data/opw_cases.yaml`, read from its copy
//! in `tests/data/` (ABB IRB2400-10, KUKA KR6 R700 sixx; rs-opw-kinematics, BSD-3-Clause, see
//! `tests/data/NOTICE.md`).
//!
//! For every case: FK of the joints reproduces the published pose, and our IK branch set equals
//! the published one (as sets, angles compared on the circle).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector6};
use nmpc_kinematics::{JointLimits, OpwParameters, Robot, angle_distance};
use serde::Deserialize;
use std::f64::consts::PI;

#[derive(Deserialize)]
struct File {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    id: usize,
    parameters: String,
    joints: [f64; 6],
    pose: Pose,
    solutions: Vec<[f64; 6]>,
}

#[derive(Deserialize)]
struct Pose {
    translation: [f64; 3],
    quaternion: [f64; 4],
}

fn robot(name: &str) -> Robot {
    let deg = PI / 180.0;
    let params = match name {
        "Irb2400_10" => OpwParameters {
            a1: 0.100,
            a2: -0.135,
            b: 0.0,
            c1: 0.615,
            c2: 0.705,
            c3: 0.755,
            c4: 0.085,
            offsets: [0.0, 0.0, -90.0 * deg, 0.0, 0.0, 0.0],
            sign_corrections: [1.0; 6],
        },
        "KukaKR6_R700_sixx" => OpwParameters {
            a1: 0.025,
            a2: -0.035,
            b: 0.0,
            c1: 0.400,
            c2: 0.315,
            c3: 0.365,
            c4: 0.080,
            offsets: [0.0, -90.0 * deg, 0.0, 0.0, 0.0, 0.0],
            sign_corrections: [-1.0, 1.0, 1.0, -1.0, 1.0, -1.0],
        },
        other => panic!("unknown robot {other}"),
    };
    // The published cases are in the OPW base frame, to the flange, without limits.
    let wide = JointLimits::with_default_dynamics(
        Vector6::repeat(-2.0 * PI),
        Vector6::repeat(2.0 * PI),
        Vector6::repeat(1.0),
    );
    params
        .robot(name, wide, Isometry3::identity(), Isometry3::identity())
        .expect("valid OPW robot")
}

/// The repository's copy of the shared data (`tests/data/NOTICE.md`).
const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/opw_cases.yaml");
/// The shared data folder next to the repository, where it exists.
const SHARED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/opw_cases.yaml");

fn data() -> File {
    let text = std::fs::read_to_string(DATA).unwrap_or_else(|e| panic!("{DATA}: {e}"));
    serde_saphyr::from_str(&text).expect("opw_cases.yaml parses")
}

#[test]
fn the_copy_is_the_shared_data() {
    // A fresh clone has only the copy; where the shared folder exists, the copy must equal it.
    match std::fs::read(SHARED) {
        Ok(shared) => assert!(std::fs::read(DATA).unwrap() == shared, "{DATA} differs from {SHARED}"),
        Err(e) => println!("{SHARED} not found ({e}): checked the copy only"),
    }
}

fn same_joints(a: &Vector6<f64>, b: &Vector6<f64>, tol: f64) -> bool {
    (0..6).all(|i| angle_distance(a[i], b[i]) < tol)
}

#[test]
fn published_cases_match_forward_and_inverse() {
    let file = data();
    assert_eq!(file.cases.len(), 2048);
    let robots = [robot("Irb2400_10"), robot("KukaKR6_R700_sixx")];
    let (mut fk_worst, mut checked_sets, mut singular) = (0.0f64, 0, 0);
    for case in &file.cases {
        let r = robots
            .iter()
            .find(|r| r.name() == case.parameters)
            .expect("known robot");
        let q = Vector6::from(case.joints.map(f64::to_radians));
        let [x, y, z, w] = case.pose.quaternion;
        let pose = Isometry3::from_parts(
            Translation3::from(case.pose.translation),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        );
        let fk = r.forward(&q);
        let dp = (fk.translation.vector - pose.translation.vector).norm();
        let dr = fk.rotation.angle_to(&pose.rotation);
        fk_worst = fk_worst.max(dp).max(dr);
        assert!(
            dp < 1e-9 && dr < 1e-8,
            "case {}: FK off by {dp:e} m, {dr:e} rad",
            case.id
        );

        let ours = r.inverse(&pose).unwrap_or_else(|e| panic!("case {}: {e}", case.id));
        let published: Vec<Vector6<f64>> = case
            .solutions
            .iter()
            .map(|s| Vector6::from(s.map(f64::to_radians)))
            .collect();
        // A singular wrist has a one-parameter family of solutions: both sides then agree on the
        // arm and on q5, and each of our solutions must still reproduce the pose.
        if ours.iter().any(|s| s.wrist_singular) {
            for s in &ours {
                let fk = r.forward(&s.q);
                assert!(
                    (fk.translation.vector - pose.translation.vector).norm() < 1e-9,
                    "case {}",
                    case.id
                );
                assert!(fk.rotation.angle_to(&pose.rotation) < 1e-8, "case {}", case.id);
            }
            for p in &published {
                let arm_and_q5 = |s: &Vector6<f64>| [0, 1, 2, 4].iter().all(|&i| angle_distance(s[i], p[i]) < 1e-6);
                assert!(
                    ours.iter().any(|s| arm_and_q5(&s.q)),
                    "case {}: published {p} has no arm twin",
                    case.id
                );
            }
            singular += 1;
            continue;
        }
        assert_eq!(
            ours.len(),
            published.len(),
            "case {}: {} vs {} branches",
            case.id,
            ours.len(),
            published.len()
        );
        for p in &published {
            assert!(
                ours.iter().any(|s| same_joints(&s.q, p, 1e-7)),
                "case {}: published branch {p} missing from ours {:?}",
                case.id,
                ours.iter().map(|s| s.q).collect::<Vec<_>>()
            );
        }
        checked_sets += 1;
    }
    assert!(checked_sets > 2000, "only {checked_sets} non-singular cases compared");
    println!("FK worst deviation {fk_worst:e}; {checked_sets} branch sets compared, {singular} singular");
}
