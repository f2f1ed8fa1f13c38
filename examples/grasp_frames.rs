//! Draws each grasp-frame convention's frame on the hand it is defined for, beside graspsim's own
//! (docs/grasp-frames.md): `cargo run --release --example grasp_frames -- docs/img`.

use std::path::PathBuf;

use graspsim::grasp::convention::Convention;
use graspsim::gripper::Gripper;
use graspsim::scene::MeshCache;
use rapier3d::math::Pose;

fn main() -> anyhow::Result<()> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/img".into()));
    std::fs::create_dir_all(&out)?;
    let cache = MeshCache::default();
    for (convention, hand) in [
        (Convention::Acronym, "robots/panda_hand.toml"),
        (
            Convention::GraspgenRobotiq2f140,
            "robots/robotiq_2f140_ros.toml",
        ),
        (Convention::Graspnet, "robots/parallel_jaw.toml"),
    ] {
        let g = Gripper::load(hand.as_ref(), &[], &cache)?;
        // The convention's frame in the palm frame: the TCP's frame is the canonical one there.
        let tcp = Pose::from_translation(g.tcp);
        let theirs = tcp * convention.canonical_in_convention().inverse();
        let img = g.frames_picture(&[("graspsim", tcp), (convention.name(), theirs)]);
        let path = out.join(format!("grasp-frame-{}.png", convention.name()));
        graspsim::image_io::write_png(&path, &img)?;
        println!("wrote {} ({hand})", path.display());
    }
    Ok(())
}
