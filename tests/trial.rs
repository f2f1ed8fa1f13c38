//! The gripper and the physical grasp trial.

mod common;
use common::gripper;

use std::path::{Path, PathBuf};

use graspsim::gripper::Gripper;
use graspsim::physics::World;
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::{self, GraspPose, Outcome, Reason};

fn suite(dir: &Path, objects: &str) -> Suite {
    common::one_scene_suite(dir, objects)
}

const CUBE: &str =
    "[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\nmass_kg = 0.1\n";

fn attempt(suite: &Suite, g: &Gripper, x: f32, y: f32, yaw: f32, opening: f32) -> Outcome {
    grasp_after_settling(suite, g, [x, y, yaw, opening], true)
}

/// Builds and settles the first scene (asserting it came to rest when `must_rest`), then runs
/// the world grasp x, y, yaw, opening.
fn grasp_after_settling(suite: &Suite, g: &Gripper, grasp: [f32; 4], must_rest: bool) -> Outcome {
    let [x, y, yaw, opening] = grasp;
    let mut w = World::build(suite, &suite.scenes[0], &MeshCache::default()).unwrap();
    let settled = w.settle(&suite.spec.physics);
    assert!(settled.at_rest || !must_rest, "{settled:?}");
    trial::run(
        &mut w,
        g,
        &GraspPose {
            x_m: x,
            y_m: y,
            yaw_deg: yaw,
            opening_m: opening,
            fingertip_z_m: None,
            frame: None,
        },
        &suite.spec.trial,
    )
}

#[test]
fn the_gripper_has_the_advertised_stroke() {
    let g = gripper();
    assert!((g.max_opening_m - 0.08).abs() < 1e-4, "{}", g.max_opening_m);
    assert!(g.opening_at([g.closed_q(0), g.closed_q(1)]) < 1e-4);
    assert!((g.fingertip_below_tcp_m() - 0.015).abs() < 1e-4);
}

#[test]
fn a_centred_grasp_across_a_cube_holds_and_repeats_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let g = gripper();
    let a = attempt(&s, &g, 0.0, 0.0, 0.0, 0.07);
    assert!(a.success && a.reason == Reason::Held, "{a:?}");
    // Measured: the cube pivots ~24° about the closing axis while lifting and slips ~2.1 mm in
    // the hold; the bound is set just above that so a worse grip fails this test.
    assert!(a.lift_m > 0.15 && a.slip_mm < 3.0, "{a:?}");
    assert!(
        (a.closing_width_m - 0.05).abs() < 0.002,
        "closed at {}",
        a.closing_width_m
    );
    assert!(
        a.peak_grip_force_n > 20.0 && a.peak_grip_force_n < 60.0,
        "{}",
        a.peak_grip_force_n
    );
    let b = attempt(&s, &g, 0.0, 0.0, 0.0, 0.07);
    assert_eq!(
        a.final_poses, b.final_poses,
        "the same trial must give bit-identical poses"
    );
    // Turned 90°, the grasp spans the other pair of faces and still holds.
    assert!(attempt(&s, &g, 0.0, 0.0, 90.0, 0.07).success);
    // A 2 cm, 2 Hz shake during the hold does not shake a 100 g cube loose from a 40 N grip.
    let mut shaken = s.clone();
    shaken.spec.trial.shake_amplitude_m = 0.02;
    let o = attempt(&shaken, &g, 0.0, 0.0, 0.0, 0.07);
    assert!(o.success, "{o:?}");
    assert_ne!(
        o.final_poses, a.final_poses,
        "the shake must have moved the object"
    );
}

#[test]
fn a_grasp_beside_the_object_closes_on_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    // 4 cm off along the jaws: the pads (2 cm wide) pass beside the cube.
    let o = attempt(&s, &gripper(), 0.0, 0.04, 0.0, 0.07);
    assert_eq!(o.reason, Reason::Empty, "{o:?}");
    assert!(!o.success && o.closing_width_m < 0.005);
}

#[test]
fn an_opening_narrower_than_the_object_collides_on_the_way_down() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let o = attempt(&s, &gripper(), 0.0, 0.0, 0.0, 0.03);
    assert_eq!(o.reason, Reason::ApproachCollision, "{o:?}");
}

#[test]
fn a_grasp_along_a_lying_cylinder_fails_and_across_it_holds() {
    let dir = tempfile::tempdir().unwrap();
    // A lying cylinder 12 cm long along x after roll 90° (its axis is then along −y; yaw 90° turns it to x).
    let s = suite(
        dir.path(),
        "[[scenes.objects]]\nshape = \"cylinder\"\nradius_m = 0.02\nheight_m = 0.12\nroll_deg = 90\nyaw_deg = 90\nmass_kg = 0.1\n",
    );
    let g = gripper();
    let along = attempt(&s, &g, 0.0, 0.0, 0.0, 0.08);
    assert!(!along.success, "{along:?}");
    assert_eq!(along.reason, Reason::ApproachCollision);
    let across = attempt(&s, &g, 0.0, 0.0, 90.0, 0.07);
    assert!(across.success, "{across:?}");
}

const ARM: &str = r#"<?xml version="1.0"?>
<robot name="test_arm">
  <link name="world_base"><collision><geometry><box size="0.2 0.2 0.05"/></geometry></collision></link>
  <link name="upper_arm"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.04" length="0.4"/></geometry></collision></link>
  <link name="hand">
    <inertial><mass value="0.6"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.1 0.05 0.02"/></geometry></collision>
  </link>
  <link name="camera_mount"><collision><origin xyz="0 0.03 0.01"/><geometry><box size="0.02 0.01 0.02"/></geometry></collision></link>
  <link name="finger_a">
    <inertial><mass value="0.04"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.02"/><geometry><box size="0.012 0.02 0.04"/></geometry></collision>
  </link>
  <link name="finger_b">
    <inertial><mass value="0.04"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.02"/><geometry><box size="0.012 0.02 0.04"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute"><parent link="world_base"/><child link="upper_arm"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="80" velocity="1"/></joint>
  <joint name="wrist" type="fixed"><parent link="upper_arm"/><child link="hand"/><origin xyz="0 0 0.45" rpy="3.14159265 0 0"/></joint>
  <joint name="mount" type="fixed"><parent link="hand"/><child link="camera_mount"/></joint>
  <joint name="finger_joint_a" type="prismatic"><parent link="hand"/><child link="finger_a"/><origin xyz="0.046 0 -0.01"/><axis xyz="-1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
  <joint name="finger_joint_b" type="prismatic"><parent link="hand"/><child link="finger_b"/><origin xyz="-0.046 0 -0.01"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
</robot>"#;

fn write_arm(dir: &Path, config: &str) -> PathBuf {
    std::fs::write(dir.join("arm.urdf"), ARM).unwrap();
    let p = dir.join("arm.toml");
    std::fs::write(&p, config).unwrap();
    p
}

const ARM_CONFIG: &str = "urdf = \"arm.urdf\"\npalm_link = \"hand\"\nfinger_joints = [\"finger_joint_a\", \"finger_joint_b\"]\ntcp_m = [0.0, 0.0, -0.04]\n";

#[test]
fn an_arm_urdf_works_as_a_gripper_from_its_hand_link() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_arm(dir.path(), ARM_CONFIG);
    let g = Gripper::load(&cfg, &[], &MeshCache::default()).unwrap_or_else(|e| panic!("{e}"));
    // Links above the hand are ignored; the fixed camera mount rides on the palm.
    assert_eq!(g.palm_shapes.len(), 2);
    assert!((g.max_opening_m - 0.08).abs() < 1e-4, "{}", g.max_opening_m);
    let s = suite(dir.path(), CUBE);
    let o = attempt(&s, &g, 0.0, 0.0, 30.0, 0.075);
    assert!(o.success, "{o:?}");
}

#[test]
fn bad_gripper_configs_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let load = |cfg: &str| {
        Gripper::load(&write_arm(d, cfg), &[], &MeshCache::default())
            .unwrap_err()
            .to_string()
    };
    let e = load(&ARM_CONFIG.replace("\"hand\"", "\"paw\""));
    assert!(e.contains("palm_link \"paw\"") && e.contains("hand"), "{e}");
    let e = load(&ARM_CONFIG.replace("finger_joint_b", "finger_joint_c"));
    assert!(e.contains("finger joint \"finger_joint_c\""), "{e}");
    let e = load(&ARM_CONFIG.replace("\"finger_joint_b\"", "\"shoulder\""));
    assert!(
        e.contains("\"shoulder\"") && e.contains("not below palm link"),
        "{e}"
    );
    let e = load(&ARM_CONFIG.replace(", \"finger_joint_b\"", ""));
    assert!(e.contains("no joint mimics it"), "{e}");
    // A variant of the arm's URDF, loaded through a config that names it.
    let load_urdf = |name: &str, urdf: &str| {
        std::fs::write(d.join(format!("{name}.urdf")), urdf).unwrap();
        let cfg = d.join(format!("{name}.toml"));
        std::fs::write(
            &cfg,
            ARM_CONFIG.replace("arm.urdf", &format!("{name}.urdf")),
        )
        .unwrap();
        Gripper::load(&cfg, &[], &MeshCache::default())
            .unwrap_err()
            .to_string()
    };
    let e = load_urdf(
        "zero",
        &ARM.replace(
            "lower=\"0\" upper=\"0.04\" effort=\"20\"",
            "lower=\"0\" upper=\"0\" effort=\"20\"",
        ),
    );
    assert!(e.contains("zero stroke"), "{e}");
    let e = load_urdf("broken", "<robot name=\"x\"><link name=\"hand\">");
    assert!(
        e.contains("broken.urdf") && e.contains("malformed URDF"),
        "{e}"
    );
    let e = load_urdf(
        "mesh",
        &ARM.replace(
            "<box size=\"0.1 0.05 0.02\"/>",
            "<mesh filename=\"package://arm/meshes/hand.stl\"/>",
        ),
    );
    assert!(e.contains("hand.stl") && e.contains("not found"), "{e}");
    let e = load(&format!("{ARM_CONFIG}max_force_n = 0\n"));
    assert!(e.contains("max_force_n"), "{e}");
}

#[test]
fn a_world_rebuilt_at_settled_poses_without_stepping_still_grasps() {
    // Rebuilding a scene at recorded settled poses (as multigrasp and replay will) runs the
    // trial on a world that was never stepped; rapier's collision pipeline used to leave its
    // object out of the simulation, so the grip could never lift it.
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let mut settled = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    settled.settle(&s.spec.physics);
    let mut w = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    w.set_object_poses(&settled.object_poses());
    let grasp = GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m: 0.07,
        fingertip_z_m: None,
        frame: None,
    };
    let o = trial::run(&mut w, &gripper(), &grasp, &s.spec.trial);
    assert!(o.success && o.lift_m > 0.15, "{o:?}");
}

#[test]
fn a_tall_thin_cylinder_is_held_below_its_top_without_the_palm_touching_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(
        dir.path(),
        "[[scenes.objects]]\nshape = \"cylinder\"\nradius_m = 0.016\nheight_m = 0.12\n",
    );
    let g = gripper();
    // Half height would put the palm 1 cm into the top; the reach limit keeps it clear.
    assert!(g.reach_m() < 0.06 && g.reach_m() > 0.03, "{}", g.reach_m());
    let o = attempt(&s, &g, 0.0, 0.0, 0.0, 0.05);
    assert_eq!(o.reason, Reason::Held, "{o:?}");
    let tip = o.grasp_height_m - g.fingertip_below_tcp_m();
    assert!(tip > 0.12 - g.reach_m() && tip < 0.1, "fingertips at {tip}");
}

#[test]
fn faults_are_detected_and_never_success() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let g = gripper();
    let mut settled = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    assert!(settled.settle(&s.spec.physics).at_rest);
    let above = rapier3d::math::Pose::from_translation(rapier3d::math::Vector::new(0.0, 0.0, 0.3));
    let h = g.spawn(&mut settled, above);
    // One step registers the new bodies with rapier's islands before the world is copied.
    settled.step();
    settled.steps = 0;
    assert_eq!(trial::fault(&settled, &h), None);
    let body = settled.objects[0].body;
    let with = |f: &dyn Fn(&mut World)| {
        let mut w = settled.clone();
        f(&mut w);
        trial::fault(&w, &h)
    };
    let moved_to = |x: f32, y: f32, z: f32| {
        move |w: &mut World| {
            w.physics.bodies[body].set_translation(rapier3d::math::Vector::new(x, y, z), true)
        }
    };
    assert_eq!(with(&moved_to(0.0, 0.0, -0.05)), Some(Reason::Tunnelled));
    assert_eq!(with(&moved_to(5.0, 0.0, 0.1)), Some(Reason::LeftWorkspace));
    assert_eq!(with(&moved_to(f32::NAN, 0.0, 0.1)), Some(Reason::Unstable));
    let fast = |w: &mut World| {
        w.physics.bodies[body].set_linvel(rapier3d::math::Vector::new(50.0, 0.0, 0.0), true)
    };
    assert_eq!(with(&fast), Some(Reason::Unstable));
    // Half sunk into the table: the narrow phase reports the overlap as a deep contact.
    let sunk = |w: &mut World| {
        moved_to(0.0, 0.0, 0.005)(w);
        w.physics.bodies[body].set_linvel(rapier3d::math::Vector::ZERO, true);
        w.step();
        w.steps = 0;
        w.physics.bodies[body].set_linvel(rapier3d::math::Vector::ZERO, true);
        w.physics.bodies[body].set_angvel(rapier3d::math::Vector::ZERO, true);
    };
    assert_eq!(with(&sunk), Some(Reason::Penetration));
    for r in [
        Reason::Unstable,
        Reason::Tunnelled,
        Reason::LeftWorkspace,
        Reason::Penetration,
    ] {
        assert!(r.is_fault());
    }
    assert!(!Reason::Held.is_fault() && !Reason::Slipped.is_fault());
}

#[test]
fn an_object_sunk_into_the_table_is_a_fault_never_a_success() {
    // A cube placed 3 cm deep in the table, barely settled: penetration is pushed out at most
    // 0.2 m/s, so the trial starts with the object far inside the table, which it must report
    // as the simulation's fault, not as a grasp.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(
        &path,
        "name = \"t\"\n[physics]\nsettle_max_s = 0.01\n[[scenes]]\nname = \"s\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\nmass_kg = 0.1\nz_m = -0.005\n",
    )
    .unwrap();
    let s = Suite::load(&path).unwrap();
    let o = grasp_after_settling(&s, &gripper(), [0.0, 0.0, 0.0, 0.07], false);
    assert!(o.reason.is_fault() && !o.success, "{o:?}");
}

/// The lowest point of object 0's colliders.
fn lowest_z(w: &World) -> f32 {
    let body = &w.physics.bodies[w.objects[0].body];
    body.colliders()
        .iter()
        .map(|&c| &w.physics.colliders[c])
        .filter(|c| !c.is_sensor())
        .map(|c| c.compute_aabb().mins.z)
        .fold(f32::MAX, f32::min)
}

#[test]
fn a_cube_squeezed_at_the_force_limit_stays_on_the_table_and_the_fingers_keep_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let g = gripper();
    assert_eq!(g.max_force_n, 40.0);
    let mut w = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    assert!(w.settle(&s.spec.physics).at_rest);
    let rest = lowest_z(&w);
    assert!(rest.abs() < 0.001, "resting {rest}");
    // Deepest sink while the object is still on the table (before the lift raises it).
    let mut deepest = 0.0f32;
    let grasp = GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m: 0.07,
        fingertip_z_m: None,
        frame: None,
    };
    let o = trial::run_observed(&mut w, &g, &grasp, &s.spec.trial, &mut |w, _| {
        let z = lowest_z(w);
        if z < 0.005 {
            deepest = deepest.min(z);
        }
    });
    assert_eq!(o.reason, Reason::Held, "{o:?}");
    assert!(deepest > -0.001, "sank {deepest} m into the table");
    assert!(
        o.peak_grip_force_n <= 1.5 * g.max_force_n,
        "peak finger force {} N",
        o.peak_grip_force_n
    );
}

#[test]
fn fingers_gripping_off_centre_only_slide_along_their_axis() {
    // A grasp 15 mm off the cube's centre along the jaws twists the fingers; a prismatic joint
    // must let them move along their axis only, as a slider in reduced coordinates does.
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let g = gripper();
    let mut w = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    assert!(w.settle(&s.spec.physics).at_rest);
    let grasp = GraspPose {
        x_m: 0.0,
        y_m: 0.015,
        yaw_deg: 0.0,
        opening_m: 0.07,
        fingertip_z_m: None,
        frame: None,
    };
    let (mut turn, mut sideways) = (0.0f32, 0.0f32);
    let o = trial::run_observed(&mut w, &g, &grasp, &s.spec.trial, &mut |w, h| {
        let palm = w.physics.bodies[h.palm].position();
        for (i, f) in h.fingers.iter().enumerate() {
            let rel = palm.inv_mul(w.physics.bodies[*f].position());
            let frame = g.fingers[i].frame;
            turn = turn.max(frame.rotation.angle_between(rel.rotation).to_degrees());
            let d = frame.rotation.inverse() * (rel.translation - frame.translation);
            sideways = sideways.max(d.y.hypot(d.z));
        }
    });
    assert_eq!(o.reason, Reason::Held, "{o:?}");
    assert!(turn < 0.01, "a finger turned {turn}° on its slider");
    assert!(sideways < 0.0005, "a finger left its axis by {sideways} m");
}

#[test]
fn a_descent_with_2_mm_of_clearance_per_side_is_not_an_approach_collision() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(
        dir.path(),
        "[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.03, 0.05, 0.06]\nmass_kg = 0.1\n",
    );
    let o = attempt(&s, &gripper(), 0.0, 0.0, 0.0, 0.034);
    assert_ne!(o.reason, Reason::ApproachCollision, "{o:?}");
    assert_eq!(o.reason, Reason::Held, "{o:?}");
    // 2 mm narrower than the box: the fingers land on it.
    let o = attempt(&s, &gripper(), 0.0, 0.0, 0.0, 0.026);
    assert_eq!(o.reason, Reason::ApproachCollision, "{o:?}");
}

#[test]
fn a_given_fingertip_height_is_the_one_used() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), CUBE);
    let g = gripper();
    let mut w = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    w.settle(&s.spec.physics);
    let grasp = GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m: 0.07,
        fingertip_z_m: Some(0.012),
        frame: None,
    };
    let o = trial::run(&mut w, &g, &grasp, &s.spec.trial);
    let tip = o.grasp_height_m - g.fingertip_below_tcp_m();
    assert!((tip - 0.012).abs() < 1e-5, "fingertips at {tip}");
    assert_eq!(o.reason, Reason::Held, "{o:?}");
}

#[test]
fn the_palm_is_kept_clear_of_a_tall_part_beside_the_jaws() {
    // An L: a low slab under the jaws and, 4 cm away under the palm, a tall post. The jaw band
    // alone would put the fingertips 2 cm below the slab's top and the palm into the post.
    let dir = tempfile::tempdir().unwrap();
    let s = suite(
        dir.path(),
        "[[scenes.objects]]\nshape = \"compound\"\nmass_kg = 0.2\nparts = [\n  { size_m = [0.03, 0.03, 0.03], offset_m = [0.0, 0.0, 0.015] },\n  { size_m = [0.02, 0.03, 0.09], offset_m = [0.0, 0.045, 0.045] },\n]\n",
    );
    let g = gripper();
    let mut w = World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    w.settle(&s.spec.physics);
    let at = w.object_pose(0).translation;
    // Closing across the slab along x; the palm (12 cm along x, 4 cm along y) reaches y = ±2 cm,
    // so turn the grasp so that the palm's length runs along y over the post.
    let o = trial::run(
        &mut w,
        &g,
        &GraspPose {
            x_m: at.x,
            y_m: at.y,
            yaw_deg: 90.0,
            opening_m: 0.05,
            fingertip_z_m: None,
            frame: None,
        },
        &s.spec.trial,
    );
    let tip = o.grasp_height_m - g.fingertip_below_tcp_m();
    let palm_bottom = tip + g.reach_m();
    assert!(
        palm_bottom > 0.09,
        "palm bottom at {palm_bottom}, post top at 0.09: {o:?}"
    );
}

#[test]
fn the_grip_force_read_on_a_many_sided_hull_is_the_motor_limit() {
    // A standing 32-sided cylinder from the cross-check, gripped across its middle: the fingers
    // push at their 40 N limit. rapier's manifold holds more points than the solver uses, and the
    // ones left out keep an old impulse; summing them read 60 N here.
    let line = r#"{"id": "cylinders-6", "family": "cylinders", "seed": 9006, "friction": 1.0,
        "pose": {"position_m": [0.0, 0.0, 0.05396], "orientation": [0.0, 0.0, 0.50666, 0.86215]},
        "settle": "in_place",
        "grasps": [{"x_m": 0.0, "y_m": 0.0, "yaw_deg": -48.06, "opening_m": 0.08}]}"#;
    let line = line.replace('\n', " ");
    let batch = graspsim::trial::batch::Batch::parse(&line, Path::new("t.jsonl")).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let g = gripper();
    let results = graspsim::trial::batch::run_batch(
        &batch,
        &Default::default(),
        &g,
        &MeshCache::default(),
        &pool,
        None,
        &|| {},
    )
    .unwrap();
    let o = &results[0].outcome;
    assert_eq!(o.reason, Reason::Held, "{o:?}");
    assert!(
        (o.peak_grip_force_n - g.max_force_n).abs() <= 0.1 * g.max_force_n,
        "peak finger force {} N under a {} N limit",
        o.peak_grip_force_n,
        g.max_force_n
    );
    // On one hull the push along the closing axis is the squeeze itself, less the share of the
    // contact normals that points elsewhere (a 32-gon's facets meet the pad a few degrees off).
    assert!(
        o.peak_squeeze_force_n <= o.peak_grip_force_n + 1e-3
            && o.peak_squeeze_force_n >= 0.9 * g.max_force_n,
        "squeeze {} N against a grip of {} N under a {} N limit",
        o.peak_squeeze_force_n,
        o.peak_grip_force_n,
        g.max_force_n
    );
}

/// The bar's tilt from level after the trial, degrees.
fn tilt_deg(o: &Outcome) -> f32 {
    let q = o.final_poses[0].orientation;
    2.0 * q[0].hypot(q[1]).min(1.0).asin().to_degrees()
}

#[test]
fn a_centre_of_mass_off_the_middle_tips_a_bar_gripped_away_from_it() {
    // A 2 kg bar, 16 cm long, at friction 0.3 (0.65 against the pads): gripped 3 cm from its
    // middle, whichever side, it swings down some way in the hold; with its centre of mass 3 cm
    // towards +x, gripped there it hangs level, and gripped 3 cm on the other side (6 cm from
    // it) it swings much further. PyBullet 3.2 on the same bar (the cross-check's protocol and
    // friction pairs, graspsim's exported geometry and centre of mass) agrees on the first two:
    // 0.2° at the centre of mass, 67° from 6 cm (graspsim ~54°). Without the offset it swings
    // the bar 60° from ±3 cm where graspsim swings it ~16°: graspsim's pads resist turning
    // about the grasp axis more than PyBullet's (a uniform-pressure 2 cm patch would allow about
    // 47°). Not yet resolved; the assertion below guards graspsim's own behaviour.
    let bar = |offset: f32| {
        format!(
            "[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.16, 0.03, 0.04]\nmass_kg = 2.0\nfriction = 0.3\ncom_offset_m = [{offset}, 0, 0]\n"
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let g = gripper();
    let tilts = |offset: f32| {
        let s = suite(dir.path(), &bar(offset));
        [-0.03, 0.03].map(|x| {
            let o = attempt(&s, &g, x, 0.0, 90.0, 0.06);
            assert_eq!(o.reason, Reason::Held, "offset {offset}, x {x}: {o:?}");
            tilt_deg(&o)
        })
    };
    let [far, at] = tilts(0.03);
    let [left, right] = tilts(0.0);
    assert!(at < 2.0, "gripped at its centre of mass, it tilted {at}°");
    assert!(
        far > 30.0,
        "gripped 6 cm from its centre of mass, it tilted only {far}°"
    );
    assert!(
        (left - right).abs() < 3.0 && (5.0..far - 15.0).contains(&left),
        "without the offset, ±3 cm tilt alike and less: {left}°, {right}°"
    );
}

#[test]
fn the_friction_combine_rule_and_the_pads_friction_decide_a_heavy_grasp() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The bundled hand with slick pads (μ 0.1).
    let slick = d.join("slick.toml");
    let config = std::fs::read_to_string(common::repo("robots/parallel_jaw.toml")).unwrap();
    let urdf = common::repo("robots/parallel_jaw.urdf");
    std::fs::write(
        &slick,
        config.replace(
            "urdf = \"parallel_jaw.urdf\"",
            &format!(
                "urdf = {:?}\npad_friction = 0.1",
                urdf.display().to_string()
            ),
        ),
    )
    .unwrap();
    let slick = Gripper::load(&slick, &[], &MeshCache::default()).unwrap();
    assert_eq!(slick.friction, 0.1);
    let outcome = |combine: &str, g: &Gripper| {
        let path = d.join("f.toml");
        std::fs::write(
            &path,
            format!("name = \"f\"\n[physics]\nfriction_combine = \"{combine}\"\n[[scenes]]\nname = \"s\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.04, 0.05]\nmass_kg = 1.0\nfriction = 1.0\n"),
        )
        .unwrap();
        let s = Suite::load(&path).unwrap();
        attempt(&s, g, 0.0, 0.0, 90.0, 0.07).reason
    };
    // A 1 kg block needs μ ≥ 9.81 / (2 × 40 N) ≈ 0.12 at the pads: averaged, slick pads meet it
    // at 0.55 and hold; by the minimum at 0.1 and slip; rubber pads by the minimum at 1.0 hold.
    assert_eq!(outcome("average", &slick), Reason::Held);
    assert_eq!(outcome("min", &slick), Reason::Slipped);
    assert_eq!(outcome("min", &gripper()), Reason::Held);
}

#[test]
fn thin_parts_on_the_table_are_simulated_not_faulted() {
    // A coin and a card lying flat. The fingertips stop `table_clearance_m` (3 mm) above the
    // table, over both: the jaws close on nothing. With the clearance at 0.3 mm the pads reach
    // the coin's 1.75 mm edge and the card's 0.8 mm one; whether they pinch it off the table is
    // the physics' answer, but it must be a physical one, never a fault.
    let g = common::gripper();
    let dir = tempfile::tempdir().unwrap();
    for (part, opening) in [
        (
            "shape = \"cylinder\"\nradius_m = 0.0121\nheight_m = 0.00175\nmass_kg = 0.0057",
            0.04,
        ),
        ("shape = \"box\"\nsize_m = [0.0856, 0.054, 0.0008]", 0.075),
    ] {
        for (clearance, default) in [("", true), ("[trial]\ntable_clearance_m = 0.0003\n", false)] {
            let s = suite(dir.path(), &format!("[[scenes.objects]]\n{part}\n"));
            let s = if default {
                s
            } else {
                let text = std::fs::read_to_string(&s.path).unwrap();
                std::fs::write(&s.path, format!("{text}\n{clearance}")).unwrap();
                Suite::load(&s.path).unwrap()
            };
            for yaw in [0.0, 90.0] {
                let o = attempt(&s, &g, 0.0, 0.0, yaw, opening);
                assert!(!o.reason.is_fault(), "{part} at {yaw}°: {:?}", o.reason);
                if default {
                    assert_eq!(o.reason, Reason::Empty, "{part} at {yaw}°");
                } else {
                    // The pads came down beside the part and closed on it.
                    assert!(o.grasp_height_m < 0.0003 + g.fingertip_below_tcp_m() + 1e-4);
                }
            }
        }
    }
}
