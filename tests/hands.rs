//! Any parallel-jaw hand from its own URDF: the bundled hand, a Panda-style one (q = 0 closed,
//! fingers along ±y, +z approach, mesh collision, arm links above) and a Robotiq-2F-85-style one
//! (85 mm stroke, force and speed from the URDF) hold a 5 cm cube at 5 cm, cannot hold a 12 cm
//! one, replay bit for bit, and the Panda-style file in other conventions does the same.

mod common;
use common::repo;

use std::path::{Path, PathBuf};

use graspsim::grasp::GraspPose;
use graspsim::gripper::Gripper;
use graspsim::record::read::Recording;
use graspsim::run::{try_grasp, GivenGrasp, Tried};
use graspsim::scene::{MeshCache, Suite};

const CUBES: &str = r#"name = "cubes"
seed = 1
[[scenes]]
name = "cube-5cm"
[[scenes.objects]]
shape = "box"
size_m = [0.05, 0.05, 0.05]
mass_kg = 0.1
[[scenes]]
name = "cube-12cm"
[[scenes.objects]]
shape = "box"
size_m = [0.12, 0.12, 0.12]
mass_kg = 0.3
"#;

fn suite(d: &Path) -> Suite {
    std::fs::write(d.join("cubes.toml"), CUBES).unwrap();
    Suite::load(&d.join("cubes.toml")).unwrap()
}

/// The cubes with a `ground_truth` file named (not yet written) in `d`.
fn suite_with_ground_truth(d: &Path) -> Suite {
    let with_gt = CUBES.replace("seed = 1\n", "seed = 1\nground_truth = \"gt.json\"\n");
    std::fs::write(d.join("cubes.toml"), with_gt).unwrap();
    Suite::load(&d.join("cubes.toml")).unwrap()
}

fn hand(config: &Path) -> Gripper {
    Gripper::load(config, &[repo("robots")], &MeshCache::default())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn grasp(s: &Suite, g: &Gripper, scene: &str, opening_m: f32, record: Option<&Path>) -> Tried {
    let pose = GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m: opening_m.min(g.max_opening_m),
        fingertip_z_m: None,
        frame: None,
    };
    let scene = s.scene(scene).unwrap();
    let rec = record.map(|p| (p, "test"));
    try_grasp(
        s,
        scene,
        g,
        &MeshCache::default(),
        GivenGrasp::World(pose),
        rec,
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// The cube tests every hand must pass; returns the closing width on the 5 cm cube.
fn holds_the_small_cube_not_the_large(g: &Gripper, d: &Path) -> f32 {
    holds_the_small_cube_not(g, &suite(d), "cube-12cm", d)
}

/// The 5 cm cube held (closing width, pad force, replay) and the cube `large` not.
fn holds_the_small_cube_not(g: &Gripper, s: &Suite, large: &str, d: &Path) -> f32 {
    let s = s.clone();
    let name = g.config_path.display().to_string();
    let path = d.join("small.mcap");
    let small = grasp(&s, g, "cube-5cm", 0.075, Some(&path));
    assert!(small.outcome.success, "{name}: {:?}", small.outcome);
    let w = small.outcome.closing_width_m;
    assert!(
        (w - 0.05).abs() <= 0.002,
        "{name}: closed at {w} m on a 5 cm cube"
    );
    // What the motor limit gives at the pads there (a hinge's N·m at its arm's length).
    let limit = g.pad_force_n(g.closure_at(0.05));
    let peak = small.outcome.peak_grip_force_n;
    assert!(
        peak <= 1.5 * limit,
        "{name}: a finger pushed {peak} N against a {limit} N limit"
    );
    let large = grasp(&s, g, large, g.max_opening_m, None);
    assert!(
        !large.outcome.success,
        "{name}: held a 12 cm cube: {:?}",
        large.outcome
    );
    // The recorded trial re-runs bit for bit.
    let rec = Recording::open(&path).unwrap();
    let inputs = graspsim::replay::VerifyInputs {
        package_path: vec![repo("robots")],
    };
    let v = graspsim::replay::verify(&rec, &inputs, &graspsim::util::Silent).unwrap();
    assert_eq!(v.trials, 1);
    assert!(v.mismatches.is_empty(), "{name}: {:?}", v.mismatches);
    w
}

#[test]
fn the_bundled_panda_style_and_robotiq_style_hands_hold_a_5_cm_cube_and_not_a_12_cm_one() {
    for config in [
        "parallel_jaw",
        "panda_hand",
        "robotiq_2f85",
        "robotiq_2f85_ros",
        "pivot_jaw",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let g = hand(&repo(&format!("robots/{config}.toml")));
        holds_the_small_cube_not_the_large(&g, dir.path());
    }
}

#[test]
fn a_pr2_style_hand_reads_its_pads_on_the_fingertip_links_and_holds_a_5_cm_cube() {
    // Revolute jaws whose fingertips are links fixed to them (tests/fixtures/pr2_style_jaw.urdf):
    // the arms' hinge ends, 16 mm apart, were read as the pads, so the hand looked 16 mm wide
    // and a 5 cm cube was an approach collision.
    let g = hand(&repo("tests/fixtures/pr2_style_jaw.toml"));
    for f in &g.fingers {
        assert!(f.pad_link.ends_with("_tip"), "pads on {:?}", f.pad_link);
        assert_eq!(f.pad_shapes.len(), 2);
    }
    // The tip boxes' inner faces, by hand: 101 mm splayed at q = -0.1, about 5 mm closed.
    let closed = g.opening_at([g.closed_q(0), g.closed_q(1)]);
    assert!(
        (g.max_opening_m - 0.101).abs() < 0.003 && closed < 0.01,
        "{} .. {closed}",
        g.max_opening_m
    );
    // The pads close on an arc about 11 cm from the hinge, and by virtual
    // work press about the lever's 3 N·m / 0.11 m on a 5 cm object.
    let (rise, _) = g.pad_rise_and_turn();
    // (The point that touches moves 7 mm along the arc and 19 mm more as the 2 cm tip box turns
    // from meeting with its top corner, splayed, to its bottom one, closed.)
    assert!(rise.abs() < 0.03, "pads move {rise} m along the approach");
    let f50 = g.pad_force_n(g.closure_at(0.05));
    assert!(f50 > 20.0 && f50 < 40.0, "{f50} N at 50 mm");
    let text = g.describe();
    assert!(
        text.contains("pads: 2 shape(s) on link \"left_tip\""),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    holds_the_small_cube_not_the_large(&g, dir.path());
}

#[test]
fn a_hand_whose_mesh_names_a_missing_material_library_loads() {
    // PyBullet's Franka hand names `hand.obj.mtl`, which nobody ships: our Panda-style hand with
    // the same stale line loads, holds the cube, and says what it could not read.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let meshes = d.join("meshes/collision");
    std::fs::create_dir_all(&meshes).unwrap();
    for f in ["hand.obj", "finger.obj"] {
        let obj = std::fs::read_to_string(repo(&format!("robots/meshes/collision/{f}"))).unwrap();
        std::fs::write(
            meshes.join(f),
            format!("mtllib {f}.mtl\nusemtl steel\n{obj}"),
        )
        .unwrap();
    }
    for f in ["panda_hand.toml", "panda_hand.urdf"] {
        std::fs::copy(repo(&format!("robots/{f}")), d.join(f)).unwrap();
    }
    let g = hand(&d.join("panda_hand.toml"));
    assert_eq!(g.warnings.len(), 2, "{:?}", g.warnings);
    assert!(
        g.warnings
            .iter()
            .any(|w| w.contains("hand.obj") && w.contains("mtllib")),
        "{:?}",
        g.warnings
    );
    assert!(g.describe().contains("warning: mesh"), "{}", g.describe());
    holds_the_small_cube_not_the_large(&g, d);
}

#[test]
fn a_pad_force_past_ten_times_the_lever_is_no_figure() {
    // Jaws that splay until they stand square to the closing axis: there the pads stop closing
    // as the hinge turns, and virtual work divides by nearly nothing.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let urdf = std::fs::read_to_string(repo("tests/fixtures/pr2_style_jaw.urdf"))
        .unwrap()
        .replace("lower=\"-0.1\"", "lower=\"-1.2\"");
    std::fs::write(d.join("pr2_style_jaw.urdf"), urdf).unwrap();
    std::fs::copy(
        repo("tests/fixtures/pr2_style_jaw.toml"),
        d.join("splayed.toml"),
    )
    .unwrap();
    let g = hand(&d.join("splayed.toml"));
    let text = g.describe();
    let line = text
        .lines()
        .find(|l| l.starts_with("pad force"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("near a singular pose"), "{line}");
    assert!(g.pad_force_n(0.0) > 10.0 * g.pad_force_rating_n(), "{line}");
    // Hands away from such a pose keep their figures: the hinge, the linkages (the 2F-85's lever
    // from knuckle to pad: 35 N for its 2.5 N·m, against 47 N by virtual work at 50 mm).
    for config in ["pivot_jaw", "robotiq_2f85_ros", "robotiq_2f140_ros"] {
        let g = hand(&repo(&format!("robots/{config}.toml")));
        let text = g.describe();
        assert!(!text.contains("singular"), "{config}: {text}");
        let (f, lever) = (g.pad_force_n(g.closure_at(0.05)), g.pad_force_rating_n());
        assert!(
            f > 0.5 * lever && f < 2.0 * lever,
            "{config}: {f} N against {lever} N"
        );
    }
}

#[test]
fn the_real_robotiq_2f85_opens_85_mm_and_its_linkage_keeps_the_pads_parallel() {
    opens_and_keeps_the_pads_parallel(&hand(&repo("robots/robotiq_2f85_ros.toml")), 0.085);
}

/// The 2F-140 from the same package: its description's pads open 128.5 mm (the boxes it puts on
/// the inner fingers), it holds 5 and 10 cm cubes and fails a 14 cm one, and replays.
#[test]
fn the_real_robotiq_2f140_opens_its_pads_128_mm_holds_a_10_cm_cube_and_not_a_14_cm_one() {
    let g = hand(&repo("robots/robotiq_2f140_ros.toml"));
    opens_and_keeps_the_pads_parallel(&g, 0.1285);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // CUBES with two more, as its scenes are written.
    let more = |name: &str, side: f32| {
        format!(
            "[[scenes]]\nname = \"{name}\"\n[[scenes.objects]]\nshape = \"box\"\n\
             size_m = [{side}, {side}, {side}]\nmass_kg = 0.3\n"
        )
    };
    let text = format!(
        "{CUBES}{}{}",
        more("cube-10cm", 0.10),
        more("cube-14cm", 0.14)
    );
    std::fs::write(d.join("cubes.toml"), text).unwrap();
    let s = Suite::load(&d.join("cubes.toml")).unwrap();
    holds_the_small_cube_not(&g, &s, "cube-14cm", d);
    let o = grasp(&s, &g, "cube-10cm", 0.125, None).outcome;
    assert!(
        o.success && (o.closing_width_m - 0.10).abs() <= 0.002,
        "{o:?}"
    );
}

/// Read from the manufacturer's description: the stroke, the mimics, the four-bar loops; in the
/// world the pads stay parallel over the stroke and follow the kinematics.
fn opens_and_keeps_the_pads_parallel(g: &Gripper, opening_m: f32) {
    assert!(
        (g.max_opening_m - opening_m).abs() <= 0.001,
        "{}",
        g.max_opening_m
    );
    for f in &g.fingers {
        assert_eq!(f.links.len(), 2, "{:?}", f.joint);
        assert_eq!(f.loops.len(), 1, "{:?}", f.joint);
    }
    let (_, turn) = g.pad_rise_and_turn();
    assert!(
        turn.to_degrees() < 2.0,
        "the kinematics turn the pads {turn} rad"
    );
    // In the world: close the hand step by step in the air; the pads stay parallel and follow
    // the kinematics.
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path());
    let mut w = graspsim::physics::World::build(&s, &s.scenes[0], &MeshCache::default()).unwrap();
    let tcp = rapier3d::math::Pose::from_translation(rapier3d::math::Vector::new(0.3, 0.3, 0.4));
    if let Some(n) = g.config.solver_iterations {
        w.physics.integration_parameters.num_solver_iterations = n;
    }
    let h = g.spawn(&mut w, tcp);
    let pad = |w: &graspsim::physics::World, i: usize| {
        w.physics.bodies[h.palm]
            .position()
            .inv_mul(w.physics.bodies[h.pads[i]].position())
            .rotation
    };
    let start = [pad(&w, 0), pad(&w, 1)];
    for k in 1..=60 {
        g.set_closure(&mut w, &h, k as f32 / 60.0 * 0.9);
        for _ in 0..4 {
            w.step();
        }
        for (i, s0) in start.iter().enumerate() {
            let turned = (pad(&w, i) * s0.inverse()).to_axis_angle().1.to_degrees();
            assert!(turned < 2.0, "pad {i} turned {turned}° at step {k}");
        }
    }
    let measured = g.measured_opening(&w, &h);
    let kinematic = g.opening_at(g.closure_q(0.9));
    assert!(
        (measured - kinematic).abs() < 0.002,
        "{measured} {kinematic}"
    );
}

/// A low box (22 mm) under a 2F-85 opened only a little wider than it: a hinge's fingertips hang
/// lower part closed than open, and the height rule must count from where they are (measured:
/// counted from the open hand, the pads started at the table and jammed there, "empty", at every
/// opening but the widest).
#[test]
fn the_real_2f85_opened_for_a_low_box_starts_above_the_table_and_holds_it() {
    let g = hand(&repo("robots/robotiq_2f85_ros.toml"));
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("low.toml"),
        CUBES.replace("[0.05, 0.05, 0.05]", "[0.02, 0.05, 0.022]"),
    )
    .unwrap();
    let s = Suite::load(&dir.path().join("low.toml")).unwrap();
    for opening in [0.03, 0.05, 0.07] {
        let closure = g.closure_for(opening);
        // Part closed, the fingertips hang lower than open, and lower still as they close on.
        assert!(g.fingertip_below_tcp_at(closure) > g.fingertip_below_tcp_m());
        let t = grasp(&s, &g, "cube-5cm", opening, None);
        assert!(t.outcome.success, "opened {opening} m: {:?}", t.outcome);
        // It closed on the box (the gap is read off the pads' innermost points, which on a
        // 2F-85 fingertip lie above the part that grips a low object).
        assert!(
            t.outcome.closing_width_m < 0.021,
            "opened {opening} m: closed at {}",
            t.outcome.closing_width_m
        );
    }
}

#[test]
fn a_pivoting_jaw_hand_closes_on_an_arc_holds_a_cylinder_across_its_axis_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let g = hand(&repo("robots/pivot_jaw.toml"));
    assert_eq!(
        g.fingers[0].motion,
        graspsim::gripper::FingerMotion::Revolute
    );
    // Read from the file: the stroke, the exact mimic, and the pads' arc (they rise as they close).
    assert!(
        (g.max_opening_m - 0.0742).abs() < 0.001,
        "{}",
        g.max_opening_m
    );
    assert_eq!(g.fingers[1].mimic, Some((1.0, 0.0)));
    let q = g.closure_q(0.4);
    assert!((q[0] - 0.3).abs() < 1e-6 && q[1] == q[0], "{q:?}");
    let (rise, turn) = g.pad_rise_and_turn();
    assert!(rise > 0.015 && (turn - 0.5).abs() < 1e-6, "{rise} {turn}");
    // The motor limit is the hinge's effort (N·m): about 30 N at the pad, 8.5 cm from it.
    assert_eq!(g.max_force_n, 2.5);
    let text = r#"name = "cylinders"
seed = 3
[[scenes]]
name = "lying"
[[scenes.objects]]
shape = "cylinder"
radius_m = 0.02
height_m = 0.10
roll_deg = 90
mass_kg = 0.1
[[scenes]]
name = "cube-12cm"
[[scenes.objects]]
shape = "box"
size_m = [0.12, 0.12, 0.12]
mass_kg = 0.3
"#;
    std::fs::write(d.join("cylinders.toml"), text).unwrap();
    let s = Suite::load(&d.join("cylinders.toml")).unwrap();
    let path = d.join("lying.mcap");
    let lying = grasp(&s, &g, "lying", 0.07, Some(&path));
    let o = &lying.outcome;
    assert!(o.success && o.lift_m > 0.15, "{o:?}");
    assert!(
        o.peak_grip_force_n > 15.0 && o.peak_grip_force_n < 1.5 * 2.5 / 0.085,
        "{o:?}"
    );
    assert!(!grasp(&s, &g, "cube-12cm", 0.074, None).outcome.success);
    let rec = Recording::open(&path).unwrap();
    let inputs = graspsim::replay::VerifyInputs {
        package_path: vec![repo("robots")],
    };
    let v = graspsim::replay::verify(&rec, &inputs, &graspsim::util::Silent).unwrap();
    assert_eq!(v.trials, 1);
    assert!(v.mismatches.is_empty(), "{:?}", v.mismatches);
}

#[test]
fn conventions_are_read_from_the_files() {
    let panda = hand(&repo("robots/panda_hand.toml"));
    // q = 0 is closed: the open limit is the upper one.
    assert_eq!((panda.open_q(0), panda.closed_q(0)), (0.04, 0.0));
    assert!((panda.approach_axis_link - rapier3d::math::Vector::Z).length() < 1e-6);
    assert!((panda.closing_axis_link.y.abs() - 1.0).abs() < 1e-6);
    assert!((panda.max_opening_m - 0.08).abs() < 1e-4);
    assert_eq!(panda.closing_speed_mps, 0.2, "the URDF's velocity");
    let robotiq = hand(&repo("robots/robotiq_2f85.toml"));
    assert!((robotiq.max_opening_m - 0.085).abs() < 1e-4);
    assert_eq!(robotiq.max_force_n, 60.0, "the URDF's effort");
    // The bundled hand is already canonical: nothing is turned.
    let own = hand(&repo("robots/parallel_jaw.toml"));
    assert_eq!(own.to_canonical, rapier3d::math::Rotation::IDENTITY);
}

/// The Panda-style file with its finger joints reversed (q = 0 open) and the hand hung from a
/// flange turned 90° about x (approach along the flange's −y, closing along its z).
fn other_conventions(d: &Path) -> PathBuf {
    let urdf = std::fs::read_to_string(repo("robots/panda_hand.urdf")).unwrap();
    let reversed = urdf
        .replace(
            r#"<origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>"#,
            r#"<origin xyz="0 0.04 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>"#,
        )
        .replace(
            r#"<origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/>"#,
            r#"<origin xyz="0 -0.04 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/>"#,
        )
        .replace(
            r#"<parent link="panda_link8"/><child link="panda_hand"/><origin xyz="0 0 0" rpy="0 0 -0.7853982"/>"#,
            r#"<parent link="flange"/><child link="panda_hand"/><origin xyz="0 0 0" rpy="1.5707963 0 0"/>"#,
        )
        .replace(
            r#"<link name="panda_link8"/>"#,
            r#"<link name="panda_link8"/>
  <link name="flange"/>
  <joint name="flange_joint" type="fixed"><parent link="panda_link8"/><child link="flange"/></joint>"#,
        );
    assert_ne!(reversed, urdf);
    assert_eq!(
        reversed.matches("0.04 0.0584\"").count(),
        2,
        "both joints reversed"
    );
    std::fs::write(d.join("panda_turned.urdf"), reversed).unwrap();
    let toml = "urdf = \"panda_turned.urdf\"\npalm_link = \"flange\"\n\
                finger_joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\n\
                max_force_n = 20.0\ntcp_m = [0.0, -0.105, 0.0]\n";
    std::fs::write(d.join("panda_turned.toml"), toml).unwrap();
    d.join("panda_turned.toml")
}

#[test]
fn the_panda_style_hand_in_other_conventions_gives_the_same_outcome() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let turned = hand(&other_conventions(d));
    assert_eq!((turned.open_q(0), turned.closed_q(0)), (0.0, 0.04));
    assert!((turned.approach_axis_link + rapier3d::math::Vector::Y).length() < 1e-5);
    let w_turned = holds_the_small_cube_not_the_large(&turned, d);
    let w_panda = holds_the_small_cube_not_the_large(&hand(&repo("robots/panda_hand.toml")), d);
    assert!(
        (w_turned - w_panda).abs() < 0.001,
        "closing width {w_turned} against {w_panda}"
    );
}

#[test]
fn hand_files_that_disagree_with_their_config_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let urdf = std::fs::read_to_string(repo("robots/panda_hand.urdf")).unwrap();
    let base = "urdf = \"h.urdf\"\npalm_link = \"panda_hand\"\n\
                finger_joints = [\"panda_finger_joint1\", \"panda_finger_joint2\"]\n\
                tcp_m = [0.0, 0.0, 0.105]\n";
    let cases: Vec<(&str, String, String, &str)> = vec![
        (
            "no such palm link",
            urdf.clone(),
            base.replace("palm_link = \"panda_hand\"", "palm_link = \"hand\""),
            "is not a link",
        ),
        (
            "no such joint",
            urdf.clone(),
            base.replace("panda_finger_joint2\"]", "finger_joint2\"]"),
            "is not a joint",
        ),
        (
            "one finger revolute, the other prismatic",
            urdf.replacen(
                r#"name="panda_finger_joint1" type="prismatic""#,
                r#"name="panda_finger_joint1" type="revolute""#,
                1,
            ),
            base.to_string(),
            "both must slide or both turn",
        ),
        (
            "no solver iterations",
            urdf.clone(),
            format!("{base}solver_iterations = 0\n"),
            "solver_iterations must be ≥ 1",
        ),
        (
            "a continuous finger joint",
            urdf.replace(r#"type="prismatic""#, r#"type="continuous""#),
            base.to_string(),
            "must be prismatic or revolute",
        ),
        (
            "zero stroke",
            urdf.replace(r#"upper="0.04""#, r#"upper="0.0""#),
            base.to_string(),
            "zero stroke",
        ),
        (
            "fingers moving along the approach",
            urdf.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 1"/>"#),
            base.to_string(),
            "different lines",
        ),
        (
            "fingers on one side",
            urdf.replace(r#"<axis xyz="0 -1 0"/>"#, r#"<axis xyz="0 1 0"/>"#),
            base.to_string(),
            "do not face each other",
        ),
        (
            "an open_q that is no limit",
            urdf.clone(),
            format!("{base}open_q = [0.02, 0.04]\n"),
            "neither limit",
        ),
        (
            "open_q the wrong way round",
            urdf.clone(),
            format!("{base}open_q = [0.0, 0.0]\n"),
            "does not shrink",
        ),
        (
            "a zero approach axis",
            urdf.clone(),
            format!("{base}approach_axis = [0.0, 0.0, 0.0]\n"),
            "non-zero vector",
        ),
    ];
    // The pivoting-jaw hand's files, broken.
    let pivot = std::fs::read_to_string(repo("robots/pivot_jaw.urdf")).unwrap();
    let pivot_cfg = std::fs::read_to_string(repo("robots/pivot_jaw.toml"))
        .unwrap()
        .replace("pivot_jaw.urdf", "h.urdf");
    let mut cases = cases;
    cases.extend([
        (
            "a mimic of a missing joint",
            pivot.replace(
                r#"<mimic joint="left_jaw_joint""#,
                r#"<mimic joint="elbow""#,
            ),
            pivot_cfg.clone(),
            "mimics \"elbow\", which is not a joint",
        ),
        (
            "a mimic with multiplier 0",
            pivot.replace(r#"multiplier="1""#, r#"multiplier="0""#),
            pivot_cfg.clone(),
            "non-zero multiplier",
        ),
        (
            "revolute limits that never open",
            pivot.replace(r#"lower="0.1" upper="0.6""#, r#"lower="0.6" upper="0.6""#),
            pivot_cfg.clone(),
            "zero stroke",
        ),
        (
            "effort 0 on a revolute finger",
            pivot.replace(r#"effort="2.5""#, r#"effort="0""#),
            pivot_cfg.clone(),
            "effort 0",
        ),
        (
            "cyclic mimics",
            pivot.replace(
                r#"<limit lower="0.1" upper="0.6" effort="2.5" velocity="1.0"/>
  </joint>
  <joint name="right_jaw_joint""#,
                r#"<limit lower="0.1" upper="0.6" effort="2.5" velocity="1.0"/>
    <mimic joint="right_jaw_joint"/>
  </joint>
  <joint name="right_jaw_joint""#,
            ),
            pivot_cfg.clone(),
            "go round in a circle (left_jaw_joint → right_jaw_joint → left_jaw_joint)",
        ),
    ]);
    for (what, u, t, needle) in cases {
        std::fs::write(d.join("h.urdf"), &u).unwrap();
        std::fs::write(d.join("h.toml"), &t).unwrap();
        let r = Gripper::load(&d.join("h.toml"), &[repo("robots")], &MeshCache::default());
        let e = match r {
            Ok(_) => panic!("{what}: loaded"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(needle), "{what}: {e}");
        assert!(
            e.contains("h.toml") || e.contains("h.urdf"),
            "{what}: names no file: {e}"
        );
    }
}

#[test]
fn ground_truth_labelled_with_one_hand_is_refused_for_another() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = suite_with_ground_truth(d);
    let own = hand(&repo("robots/parallel_jaw.toml"));
    common::label_ground_truth(&s, &own, d, 2);
    let gt = graspsim::label::truth::GroundTruth::load;
    assert!(gt(&s, &own).is_ok());
    let e = gt(&s, &hand(&repo("robots/panda_hand.toml")))
        .unwrap_err()
        .to_string();
    assert!(e.contains("another gripper"), "{e}");
}

#[test]
fn a_suite_labelled_for_the_real_2f85_runs_with_it_and_not_with_another_hand() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = suite_with_ground_truth(d);
    let robotiq = hand(&repo("robots/robotiq_2f85_ros.toml"));
    common::label_ground_truth(&s, &robotiq, d, 4);
    let truth = graspsim::label::truth::GroundTruth::load(&s, &robotiq).unwrap();
    assert!(!truth.scene("cube-5cm").unwrap().positives.is_empty());
    let cfg = graspsim::run::RunConfig {
        detector: "antipodal".into(),
        top_k: 1,
        ..Default::default()
    };
    let out = graspsim::run::run_suite(
        &s,
        &robotiq,
        None,
        &cfg,
        &MeshCache::default(),
        &graspsim::util::Silent,
        None,
    )
    .unwrap();
    let small = &out.results[0].0;
    assert!(small.success && small.rectangle.is_some(), "{small:?}");
    assert!(!out.results[1].0.success);
    let own = hand(&repo("robots/parallel_jaw.toml"));
    let e = graspsim::label::truth::GroundTruth::load(&s, &own)
        .unwrap_err()
        .to_string();
    assert!(e.contains("another gripper"), "{e}");
}

#[test]
fn the_gripper_command_prints_what_it_read_and_draws_the_hand() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let config = repo("robots/panda_hand.toml");
    let out = common::graspsim(
        &["gripper", config.to_str().unwrap(), "--picture", "hand.png"],
        d,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for needle in [
        "palm link \"panda_hand\"",
        "open at q = 0.04, closed at q = 0",
        "approach axis (palm link frame): (+0.000, +0.000, +1.000) (from the finger geometry)",
        "from 80.0 mm (open) to 0.0 mm (closed)",
        "closing speed 0.200 m/s (the URDF's velocity)",
    ] {
        assert!(text.contains(needle), "lacks {needle:?}:\n{text}");
    }
    let img = image::open(d.join("hand.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (640, 640));
    // Something is drawn in each of the four panels.
    for (px, py) in [(0, 0), (320, 0), (0, 320), (320, 320)] {
        let inked = (px..px + 320)
            .flat_map(|x| (py + 20..py + 300).map(move |y| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0 != [255, 255, 255])
            .count();
        assert!(inked > 100, "panel at ({px}, {py}) is empty");
    }
}
