//! Success as a probability: a grasp tried under the uncertainty a real robot has (`try
//! --samples N`), each sample in a fresh copy of the settled scene with its own draw.

mod common;

use std::path::Path;

use common::{gripper, on_threads};
use graspsim::grasp::GraspPose;
use graspsim::run::sampled::{try_samples, Sampled};
use graspsim::run::{try_grasp, GivenGrasp};
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::uncertainty::{preset, Draw};

/// A standing 5 cm cylinder and a 5 cm cube.
fn suite(dir: &Path) -> Suite {
    let path = dir.join("u.toml");
    std::fs::write(
        &path,
        "name = \"u\"\n\
         [[scenes]]\nname = \"cylinder\"\n[[scenes.objects]]\nshape = \"cylinder\"\nradius_m = 0.025\nheight_m = 0.08\nmass_kg = 0.2\n\
         [[scenes]]\nname = \"cube\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\nmass_kg = 0.1\n",
    )
    .unwrap();
    Suite::load(&path).unwrap()
}

fn world(opening_m: f32) -> GivenGrasp {
    GivenGrasp::World(GraspPose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_deg: 0.0,
        opening_m,
        fingertip_z_m: None,
    })
}

fn sampled(s: &Suite, scene: &str, opening_m: f32, uncertainty: &str, n: usize) -> Sampled {
    let u = preset(uncertainty).unwrap();
    let scene = s.scene(scene).unwrap();
    try_samples(
        s,
        scene,
        &gripper(),
        &MeshCache::default(),
        world(opening_m),
        &u,
        n,
    )
    .unwrap()
}

#[test]
fn a_centred_cube_is_robust_and_a_grasp_clearing_a_cylinder_by_a_millimetre_is_not() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path());
    let cube = on_threads(2, || sampled(&s, "cube", 0.07, "typical", 20));
    assert!(cube.p_success >= 0.95, "{cube:?}");
    // The jaws open 1 mm wider than the cylinder on each side: a few millimetres of error put a
    // finger on it.
    let tight = |u: &str| on_threads(2, || sampled(&s, "cylinder", 0.052, u, 20));
    let typical = tight("typical");
    assert!(
        typical.p_success > 0.05 && typical.p_success < 0.95,
        "{typical:?}"
    );
    assert!(typical.failures.contains_key("approach_collision"));
    let (lo, hi) = typical.p_success_ci95;
    assert!(lo < typical.p_success && typical.p_success < hi);
    // p falls as σ grows.
    let (calibrated, harsh) = (tight("calibrated"), tight("harsh"));
    assert!(
        calibrated.p_success > typical.p_success && typical.p_success > harsh.p_success,
        "{} {} {}",
        calibrated.p_success,
        typical.p_success,
        harsh.p_success
    );
}

#[test]
fn samples_do_not_depend_on_the_threads_and_the_first_is_the_nominal_trial() {
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path());
    let one = on_threads(1, || sampled(&s, "cylinder", 0.052, "typical", 8));
    let two = on_threads(2, || sampled(&s, "cylinder", 0.052, "typical", 8));
    let outcomes = |x: &Sampled| {
        x.trials
            .iter()
            .map(|t| (t.sample, t.draw, t.success, t.reason))
            .collect::<Vec<_>>()
    };
    assert_eq!(outcomes(&one), outcomes(&two));
    assert_eq!(one.trials[0].draw, Draw::NOMINAL);
    // Sample 0 is `try` without samples.
    let nominal = try_grasp(
        &s,
        s.scene("cylinder").unwrap(),
        &gripper(),
        &MeshCache::default(),
        world(0.052),
        None,
    )
    .unwrap();
    assert_eq!(
        (one.trials[0].success, one.trials[0].reason),
        (nominal.outcome.success, nominal.outcome.reason)
    );
    let single = sampled(&s, "cylinder", 0.052, "typical", 1);
    assert_eq!(single.trials.len(), 1);
    assert_eq!(single.trials[0].reason, nominal.outcome.reason);
}
