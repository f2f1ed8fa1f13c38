//! Training on a toy task the network must learn: rectangles on a bright bar (positive) against
//! rectangles on noise (negative), written as a Cornell-format dataset.

use graspsim::cornell::{write_sample, SampleData};
use graspsim::grasp::Grasp;
use graspsim::model::{Arch, Model};
use graspsim::train::{train, TrainConfig};
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn toy_dataset(dir: &std::path::Path, images: u32) {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for n in 0..images {
        let theta: f32 = rng.random_range(-90.0..90.0);
        let bar = Grasp::new(40.0, 40.0, theta, 8.0, 36.0);
        let [ax, ay] = bar.opening_axis();
        let img = RgbImage::from_fn(80, 80, |u, v| {
            let (dx, dy) = (u as f32 - 40.0, v as f32 - 40.0);
            let (s, t) = (dx * ax + dy * ay, -dx * ay + dy * ax);
            let noise = rng.random_range(60..140u8);
            if s.abs() < 6.0 && t.abs() < 18.0 {
                Rgb([230, 220, 200])
            } else {
                Rgb([noise, noise, noise])
            }
        });
        // Positives straddle the bar (opening across it); negatives sit in the noise.
        let positives: Vec<Grasp> = (0..6)
            .map(|k| {
                let along = (k as f32 - 2.5) * 4.0;
                Grasp::new(40.0 - ay * along, 40.0 + ax * along, theta, 10.0, 24.0)
            })
            .collect();
        let negatives: Vec<Grasp> = (0..6)
            .map(|k| {
                let (x, y) = [
                    (14.0, 14.0),
                    (66.0, 14.0),
                    (14.0, 66.0),
                    (66.0, 66.0),
                    (14.0, 40.0),
                    (66.0, 40.0),
                ][k];
                Grasp::new(x, y, rng.random_range(-90.0..90.0), 10.0, 24.0)
            })
            .collect();
        let json = format!("{{\"group\": \"g{n}\"}}");
        write_sample(
            dir,
            n,
            &SampleData {
                rgb: &img,
                depth_m: None,
                positives: &positives,
                negatives: &negatives,
                scene_json: Some(&json),
            },
        )
        .unwrap();
    }
}

#[test]
fn the_final_net_learns_a_toy_task_and_training_repeats_exactly() {
    let dir = tempfile::tempdir().unwrap();
    toy_dataset(dir.path(), 15);
    let cfg = TrainConfig {
        arch: Arch::Graspingnet,
        epochs: 6,
        batch_size: 16,
        learning_rate: 0.02,
        decay_every: 100,
        ..Default::default()
    };
    let bar = graspsim::util::Silent;
    let run = || train(dir.path(), &cfg, None, &bar, &mut |_, _| Ok(())).unwrap();
    let a = run();
    let first = &a.history[0];
    let last = a.history.last().unwrap();
    assert!(last.train_loss < 0.5 * first.train_loss, "{:?}", a.history);
    let best = &a.history[a.best_epoch - 1];
    assert!(best.val_accuracy > 0.9, "{:?}", a.history);
    // Validation scenes are not training scenes: 3 of 15 images held out.
    assert_eq!((a.train_set.0, a.val_set.0), (12, 3));

    // Same seed, same weights (hence the same figures).
    let b = run();
    let strip = |h: &[graspsim::train::EpochStats]| {
        h.iter()
            .map(|e| (e.train_loss, e.val_loss, e.val_accuracy))
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&a.history), strip(&b.history));

    // Stopped after epoch 3 of 6 and resumed from the checkpoint: the same training, bit for bit.
    let prefix = dir.path().join("toy.checkpoint");
    let stop = train(dir.path(), &cfg, Some(&prefix), &bar, &mut |h, _| {
        if h.len() == 3 {
            Err(graspsim::train::TrainError::Data("stopped".into()))
        } else {
            Ok(())
        }
    });
    assert!(stop.is_err());
    assert!(dir.path().join("toy.checkpoint.json").is_file());
    assert!(dir
        .path()
        .join("toy.checkpoint.epoch-0003.safetensors")
        .is_file());
    assert!(!dir
        .path()
        .join("toy.checkpoint.epoch-0002.safetensors")
        .exists());
    let mut seen = Vec::new();
    let resumed = train(dir.path(), &cfg, Some(&prefix), &bar, &mut |h, _| {
        seen.push(h.len());
        Ok(())
    })
    .unwrap();
    assert_eq!(seen, vec![4, 5, 6]);
    assert_eq!(strip(&a.history), strip(&resumed.history));
    assert_eq!(a.best_epoch, resumed.best_epoch);
    let probe: Vec<f32> = (0..4 * 3 * 24 * 24)
        .map(|i| ((i * 37 % 101) as f32 / 101.0) - 0.5)
        .collect();
    assert_eq!(
        a.model.probabilities(&probe, 4).unwrap(),
        resumed.model.probabilities(&probe, 4).unwrap()
    );
    // A checkpoint of other settings is refused, not silently resumed.
    let other = TrainConfig {
        learning_rate: 0.01,
        ..cfg.clone()
    };
    let e = train(dir.path(), &other, Some(&prefix), &bar, &mut |_, _| Ok(()))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("another training"), "{e}");
    graspsim::train::remove_checkpoint(&prefix);
    assert!(!dir.path().join("toy.checkpoint.json").exists());
    assert!(!dir
        .path()
        .join("toy.checkpoint.epoch-0006.safetensors")
        .exists());

    // The saved model scores a patch as the trained one does.
    let path = dir.path().join("toy.safetensors");
    let card = graspsim::model::ModelCard {
        arch: a.model.arch,
        channels: a.model.channels,
        parameters: a.model.parameter_count(),
        training: Default::default(),
    };
    a.model.save(&path, &card).unwrap();
    let loaded = Model::load(&path).unwrap();
    let p = vec![0.1f32; 3 * 24 * 24];
    assert_eq!(
        a.model.probabilities(&p, 1).unwrap(),
        loaded.probabilities(&p, 1).unwrap()
    );
}
