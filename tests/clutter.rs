//! Clutter: pile and packed arrangements, and the clearing loop (VGN's protocol): a removed
//! object is gone from the next image, a failed attempt leaves the world as the physics left it, a
//! round ends on K failures in a row, and a recorded round re-runs bit for bit.

mod common;
use common::gripper;

use graspsim::pipeline::clear::{self, RoundEnd};
use graspsim::run::{self, Clearing, RunConfig, SceneResult};
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::{Outcome, Reason};

const PACKED: &str = r#"name = "packed-small"
seed = 21
ground_truth = "gt.json"
[camera]
width_px = 256
height_px = 256
m_per_px = 0.001
center_m = [0.0, 0.0]
height_m = 1.0
[[scenes]]
name = "packed"
repeat = 2
[[scenes.generate]]
arrangement = "packed"
count = 3
families = ["boxes", "cylinders"]
region_m = 0.2
"#;

const PILE: &str = r#"name = "pile-small"
seed = 5
[camera]
width_px = 256
height_px = 256
m_per_px = 0.001
center_m = [0.0, 0.0]
height_m = 1.0
[[scenes]]
name = "pile"
[[scenes.generate]]
arrangement = "pile"
count = 4
families = ["boxes", "prisms"]
region_m = 0.2
"#;

fn suite(dir: &std::path::Path, text: &str) -> Suite {
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    Suite::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_pile_is_dropped_into_its_region_and_the_box_is_gone_before_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PILE);
    let p = graspsim::pipeline::prepare(&s, &s.scenes[0], &MeshCache::default(), None).unwrap();
    let w = &p.world;
    assert!(p.settle.at_rest, "{:?}", p.settle);
    assert_eq!(w.objects.len() + w.left_out.len(), 4);
    assert!(w.objects.len() >= 3, "left out: {:?}", w.left_out);
    // Table and objects only: the walls were taken away.
    assert_eq!(w.physics.bodies.len(), 1 + w.objects.len());
    let tops: Vec<f32> = (0..w.objects.len())
        .map(|i| {
            let c = w.physics.bodies[w.objects[i].body].center_of_mass();
            assert!(
                c.x.abs() <= 0.1 && c.y.abs() <= 0.1,
                "{c:?} outside the region"
            );
            c.z
        })
        .collect();
    // Dropped one by one from above, they rest on the table or on each other, none in the air.
    assert!(tops.iter().all(|&z| z > 0.0 && z < 0.15), "{tops:?}");
    // Every object is in view.
    for o in &w.objects {
        assert!(
            p.frame.mask.contains(&o.mask_id),
            "{} is not in the image",
            o.name
        );
    }
    // The same scene builds the same pile.
    let again = graspsim::pipeline::prepare(&s, &s.scenes[0], &MeshCache::default(), None).unwrap();
    assert_eq!(again.world.object_poses(), w.object_poses());
}

#[test]
fn packed_objects_stand_upright_apart_and_a_removed_one_is_gone_from_the_next_image() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PACKED);
    let p = graspsim::pipeline::prepare(&s, &s.scenes[0], &MeshCache::default(), None).unwrap();
    let mut world = p.world.clone();
    assert_eq!(world.objects.len(), 3, "left out: {:?}", world.left_out);
    // No two objects touch.
    let pairs = world
        .physics
        .contact_pairs()
        .filter(|c| {
            c.manifolds()
                .iter()
                .flat_map(|m| m.points.iter())
                .any(|p| p.dist < 0.0)
        })
        .filter(|c| {
            let b = |h: rapier3d::prelude::ColliderHandle| world.physics.colliders[h].parent();
            b(c.collider1) != Some(world.table) && b(c.collider2) != Some(world.table)
        })
        .count();
    assert_eq!(pairs, 0, "packed objects touch");
    let before = clear::look(&world, &s, p.render_seed);
    let gone = world.objects[1].clone();
    let kept: Vec<u32> = [0, 2].map(|i| world.objects[i].mask_id).to_vec();
    let pixels = |f: &graspsim::render::Frame, id: u32| f.mask.iter().filter(|&&m| m == id).count();
    assert!(pixels(&before, gone.mask_id) > 100);
    // Held and lifted away.
    let mut held = Outcome::ended(Reason::Held);
    held.object = Some(gone.name.clone());
    let after = clear::after_attempt(&mut world, &held, &s);
    assert_eq!(after.removed.as_deref(), Some(gone.name.as_str()));
    assert_eq!(world.objects.len(), 2);
    let next = clear::look(&world, &s, p.render_seed);
    assert_eq!(
        pixels(&next, gone.mask_id),
        0,
        "the removed object is still seen"
    );
    for id in kept {
        assert_eq!(
            pixels(&next, id),
            pixels(&before, id),
            "object {id} changed in the image"
        );
    }
}

#[test]
fn a_failed_attempt_leaves_the_world_as_the_physics_left_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PACKED);
    let g = gripper();
    let p = graspsim::pipeline::prepare(&s, &s.scenes[0], &MeshCache::default(), None).unwrap();
    let mut world = p.world.clone();
    let start = world.object_poses();
    // Straight down onto the middle of an object with the jaws nearly shut: the fingers land on
    // its top, which the approach check calls a collision after pushing it.
    let c = world.physics.bodies[world.objects[0].body].center_of_mass();
    let pose = graspsim::grasp::GraspPose {
        x_m: c.x,
        y_m: c.y,
        yaw_deg: 0.0,
        opening_m: 0.004,
        fingertip_z_m: Some(0.0),
        frame: None,
    };
    let outcome = graspsim::trial::run(&mut world, &g, &pose, &s.spec.trial);
    assert!(!outcome.success, "{outcome:?}");
    let in_trial = world.object_poses();
    assert_ne!(in_trial, start, "the trial moved nothing");
    let after = clear::after_attempt(&mut world, &outcome, &s);
    assert_eq!(after.removed, None);
    assert_eq!(world.objects.len(), 3, "a failed attempt took an object");
    // No gripper is left, and nothing went back to where it stood before the attempt.
    assert_eq!(world.physics.bodies.len(), 1 + world.objects.len());
    assert_ne!(world.object_poses(), start, "the world was reset");
}

fn run_clearing(s: &Suite, threads: usize, detector: &str, k: usize) -> Vec<SceneResult> {
    let cfg = RunConfig {
        detector: detector.into(),
        top_k: 1,
        seed: 3,
        clearing: Clearing {
            every_scene: false,
            settings: clear::ClearSettings { max_failures: k },
        },
        ..RunConfig::default()
    };
    let results = common::run_untimed(s, &gripper(), &cfg, threads);
    assert!(
        results.iter().all(|r| r.round.is_some()),
        "a packed scene is cleared"
    );
    results
}

#[test]
fn a_round_ends_on_k_failures_in_a_row_and_repeats_over_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path(), PACKED);
    let g = gripper();
    common::label_ground_truth(&s, &g, dir.path(), 8);
    let mut ended_on_failures = 0;
    for k in [1, 2] {
        let results = run_clearing(&s, 2, "random", k);
        for r in &results {
            let round = r.round.as_ref().unwrap();
            let failed: Vec<bool> = round
                .attempts
                .iter()
                .map(|a| clear::failed(&a.outcome))
                .collect();
            // Never K failures in a row before the end.
            let mut run_len = 0;
            for (i, &f) in failed.iter().enumerate() {
                run_len = if f { run_len + 1 } else { 0 };
                if i + 1 < failed.len() {
                    assert!(run_len < k, "{} went on after {k} failures", r.scene);
                }
            }
            match round.end {
                RoundEnd::Failures => {
                    ended_on_failures += 1;
                    assert_eq!(run_len, k, "{}: {failed:?}", r.scene);
                }
                RoundEnd::Cleared => assert_eq!(round.cleared, round.placed),
                _ => {}
            }
            assert_eq!(
                round.cleared,
                round
                    .attempts
                    .iter()
                    .filter(|a| a.removed.is_some())
                    .count()
            );
            // Objects on the table fall by one with each held attempt.
            for w in round.attempts.windows(2) {
                let gone = w[0].removed.iter().count() + w[0].knocked_off.len();
                assert_eq!(w[1].objects_before, w[0].objects_before - gone);
            }
        }
        if k == 2 {
            assert_eq!(results, run_clearing(&s, 1, "random", k));
        }
    }
    assert!(ended_on_failures > 0, "no round ended on failures");
}

#[test]
fn a_recorded_round_verifies_bit_for_bit_and_the_report_has_the_clearing_figures() {
    let dir = tempfile::tempdir().unwrap();
    suite(dir.path(), PACKED);
    let s = Suite::load(&dir.path().join("s.toml")).unwrap();
    common::label_ground_truth(&s, &gripper(), dir.path(), 8);
    let out = common::graspsim(
        &[
            "run",
            "s.toml",
            "--detector",
            "antipodal",
            "--out",
            "out",
            "--gripper",
            common::repo("robots/parallel_jaw.toml").to_str().unwrap(),
        ],
        dir.path(),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("grasp success") && stdout.contains("cleared"),
        "{stdout}"
    );
    let report: run::Report =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/report.json")).unwrap())
            .unwrap();
    let all = report.rows.last().unwrap();
    let attempts: usize = report
        .scenes
        .iter()
        .map(|r| r.round.as_ref().unwrap().attempts.len())
        .sum();
    assert_eq!(all.attempts, attempts);
    assert!(all.grasp_success_pct.is_some() && all.cleared_pct.is_some());
    for r in &report.scenes {
        assert!(dir
            .path()
            .join(format!("out/rounds/{}.png", r.scene))
            .exists());
    }
    let rec = graspsim::record::read::Recording::open(&dir.path().join("out/run.mcap")).unwrap();
    let trials = rec.trials().unwrap();
    assert_eq!(trials.len(), attempts);
    assert!(trials.iter().all(|t| t.attempt.is_some()));
    // Foxglove is told to forget what a later /world no longer holds: every update replaces the
    // whole world, and after a held attempt its object is in no later update of the round.
    use foxglove::Decode;
    let worlds: Vec<(u64, foxglove::messages::SceneUpdate)> = rec
        .on(graspsim::record::Topic::World.name())
        .map(|m| {
            let u = foxglove::messages::SceneUpdate::decode(m.data.as_slice()).unwrap();
            (m.log_time_ns, u)
        })
        .collect();
    assert!(worlds.iter().all(|(_, u)| u.deletions.len() == 1));
    let trial_ends: Vec<u64> = rec
        .on(graspsim::record::Topic::Trial.name())
        .map(|m| m.log_time_ns)
        .collect();
    let mut checked = 0;
    for (k, t) in trials.iter().enumerate() {
        let (true, Some(name)) = (t.outcome.success, t.outcome.object.as_ref()) else {
            continue;
        };
        let later_in_round = trials[k + 1..]
            .iter()
            .zip(&trial_ends[k + 1..])
            .take_while(|(u, _)| u.scene == t.scene)
            .last();
        if let Some((_, &until)) = later_in_round {
            let id = format!("object/{name}");
            for (_, u) in worlds
                .iter()
                .filter(|(at, _)| *at > trial_ends[k] && *at <= until)
            {
                assert!(u.entities.iter().all(|e| e.id != id), "{id} still shown");
                checked += 1;
            }
        }
    }
    assert!(checked > 0, "no held attempt was followed by another");
    let v = graspsim::replay::verify(
        &rec,
        &graspsim::replay::VerifyInputs {
            package_path: Vec::new(),
        },
        &graspsim::util::Silent,
    )
    .unwrap();
    assert_eq!(v.trials, attempts);
    assert!(v.mismatches.is_empty(), "{}", v.summary());
}
