use graspsim::scene::{MeshCache, Suite, World};
fn main() {
    let suite = Suite::load(std::path::Path::new(&std::env::args().nth(1).unwrap())).unwrap();
    let mut w = World::build(&suite, &suite.scenes[2], &MeshCache::default()).unwrap();
    let r = w.settle(&suite.spec.physics);
    println!("{r:?}");
    for k in 0..240 {
        let before: Vec<_> = (0..w.objects.len()).map(|i| w.object_pose(i)).collect();
        w.step();
        if k % 24 == 0 {
            for i in 0..w.objects.len() {
                let p = w.object_pose(i);
                println!(
                    "k={k} obj{i} z={:.5} dv={:.6} ang={:.4}",
                    p.translation.z,
                    (p.translation - before[i].translation).length() * 240.0,
                    w.physics.bodies[w.objects[i].body].angvel().length()
                );
            }
        }
    }
}
