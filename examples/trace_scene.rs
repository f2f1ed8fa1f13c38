//! Settles one scene as `run` prepares it and prints its objects' poses and which of them touch
//! (to compare two physics revisions' piles object for object); given a world grasp, carries it
//! out with the suite's gripper and prints, step by step, what the hand touches and how far each
//! object has moved, as the trial's approach check reads them: which object ends a descent as an
//! approach collision, and why.
//!
//! `cargo run --release --example trace_scene -- SUITE SCENE [x_m,y_m,yaw_deg,opening_m]`
//! (docs/run.md's trace of the pile figures).
use anyhow::{bail, Context};
use graspsim::grasp::GraspPose;
use graspsim::gripper::Gripper;
use graspsim::physics::World;
use graspsim::scene::{MeshCache, Suite};
use rapier3d::prelude::{ColliderHandle, RigidBodyHandle};
use std::collections::BTreeSet;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (suite_path, scene_name) = match &args[..] {
        [s, n] | [s, n, _] => (s, n),
        _ => bail!("usage: trace_scene SUITE SCENE [x_m,y_m,yaw_deg,opening_m]"),
    };
    let suite = Suite::load(Path::new(suite_path))?;
    let scene = suite.scene(scene_name)?;
    let cache = MeshCache::from_env();
    let prepared = graspsim::pipeline::prepare(&suite, scene, &cache, None)?;
    let mut world = prepared.world.clone();
    for (i, o) in world.objects.iter().enumerate() {
        let p = world.object_pose(i).translation;
        println!("obj {i} {} at ({:.4},{:.4},{:.4})", o.name, p.x, p.y, p.z);
    }
    let (pairs, on_table) = touching(&world);
    println!(
        "touching pairs {} on table {} of {}; settled at rest {} in {:.2} s",
        pairs,
        on_table,
        world.objects.len(),
        prepared.settle.at_rest,
        prepared.settle.time_s
    );
    let Some(grasp) = args.get(2) else {
        return Ok(());
    };
    let v: Vec<f32> = grasp
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("the grasp {grasp:?} is not x_m,y_m,yaw_deg,opening_m"))?;
    let [x_m, y_m, yaw_deg, opening_m] = v[..] else {
        bail!("the grasp {grasp:?} is not four numbers x_m,y_m,yaw_deg,opening_m");
    };
    let grasp = GraspPose {
        x_m,
        y_m,
        yaw_deg,
        opening_m,
        fingertip_z_m: None,
        frame: None,
    };
    let gripper = Gripper::load(&suite.gripper_path(), &[], &cache)?;
    let initial: Vec<_> = (0..world.objects.len())
        .map(|i| world.object_pose(i).translation)
        .collect();
    let (mut step, mut last) = (0, String::new());
    let outcome = graspsim::trial::run_observed(
        &mut world,
        &gripper,
        &grasp,
        &suite.spec.trial,
        &mut |w, h| {
            step += 1;
            let touch = graspsim::trial::robot_touch_forces(w, h);
            let mut line = String::new();
            for (i, o) in w.objects.iter().enumerate() {
                let moved = (w.object_pose(i).translation - initial[i]).length();
                let force = touch
                    .iter()
                    .find(|&&(j, _)| j == i)
                    .map_or(0.0, |&(_, f)| f);
                if moved > 0.0005 || force > 0.0 {
                    line += &format!(
                        " {}: moved {:.1} mm, touch {force:.2} N",
                        o.name,
                        moved * 1e3
                    );
                }
            }
            if line != last {
                let palm_z = w.physics.bodies[h.palm].translation().z;
                println!("step {step} palm z {palm_z:.4}{line}");
                last = line;
            }
        },
    );
    println!(
        "outcome {:?}, fingertips at {:.4} m",
        outcome.reason, outcome.grasp_height_m
    );
    Ok(())
}

/// Pairs of objects in contact, and how many objects touch the table.
fn touching(world: &World) -> (usize, usize) {
    let pw = &world.physics;
    let object = |c: ColliderHandle| {
        let body: Option<RigidBodyHandle> = pw.colliders[c].parent();
        world.objects.iter().position(|o| Some(o.body) == body)
    };
    let (mut pairs, mut on_table) = (BTreeSet::new(), BTreeSet::new());
    for p in pw.narrow_phase.contact_pairs() {
        if !p.has_any_active_contact() {
            continue;
        }
        match (object(p.collider1), object(p.collider2)) {
            (Some(i), Some(j)) if i != j => {
                pairs.insert((i.min(j), i.max(j)));
            }
            (Some(i), None) | (None, Some(i)) => {
                on_table.insert(i);
            }
            _ => {}
        }
    }
    (pairs.len(), on_table.len())
}
