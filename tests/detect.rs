//! Detectors on a synthetic image: the baselines, and the external-process protocol with scripts
//! that answer well, answer garbage, die, and hang.

use std::time::{Duration, Instant};

use graspsim::detect::{self, external::External, DetectInput, Detector, DetectorSettings};
use image::{Rgb, RgbImage};

/// A red 60×24 bar, long along u, centred at (112, 112) on a light table.
fn image() -> RgbImage {
    RgbImage::from_fn(224, 224, |u, v| {
        if (82..142).contains(&u) && (100..124).contains(&v) {
            Rgb([200, 40, 40])
        } else {
            Rgb([225, 222, 215])
        }
    })
}

fn input(img: &RgbImage) -> DetectInput<'_> {
    DetectInput {
        id: "bar".into(),
        rgb: img,
        depth: None,
        camera: None,
        rgb_path: None,
        depth_path: None,
    }
}

#[test]
fn antipodal_grasps_across_the_bar_and_random_stays_on_it() {
    let img = image();
    let s = DetectorSettings::new(80.0);
    let mut a = detect::by_name("antipodal", None, &s).unwrap();
    let d = a.detect(&input(&img), 3, 0).unwrap();
    let best = d.grasps[0];
    // Across the short side (θ = ±90°), centred, opened wider than the 24 px bar.
    assert!(
        graspsim::grasp::angle_diff_deg(best.theta_deg, 90.0) < 1.0,
        "{best:?}"
    );
    assert!(
        (best.x - 111.5).abs() < 1.0 && (best.y - 111.5).abs() < 1.0,
        "{best:?}"
    );
    assert!(best.w > 24.0 && best.w < 50.0, "{best:?}");
    let mut r = detect::by_name("random", None, &s).unwrap();
    let d = r.detect(&input(&img), 20, 7).unwrap();
    assert_eq!(d.grasps.len(), 20);
    assert!(d
        .grasps
        .iter()
        .all(|g| (82.0..142.0).contains(&g.x) && (100.0..124.0).contains(&g.y)));
    assert_eq!(d.grasps, r.detect(&input(&img), 20, 7).unwrap().grasps);
    assert!(detect::by_name("nonsense", None, &s).is_err());
    assert!(
        detect::by_name("pso-cnn", None, &s).is_err(),
        "needs a model"
    );
}

fn script(dir: &std::path::Path, name: &str, body: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    format!("sh {}", p.display())
}

#[test]
fn the_external_protocol_answers_fails_clearly_and_never_hangs() {
    let dir = tempfile::tempdir().unwrap();
    let img = image();
    // Answers every request with one rectangle at the centre, echoing what it was sent.
    let good = script(
        dir.path(),
        "good.sh",
        "while read -r line; do\n  case \"$line\" in *'\"rgb\":\"'*'.png\"'*) ;; *) echo 'no rgb path' >&2; exit 3;; esac\n  echo '{\"grasps\": [{\"x\": 111.5, \"y\": 111.5, \"theta_deg\": 90, \"h\": 20, \"w\": 40, \"score\": 0.8}]}'\ndone\n",
    );
    let mut d = External::new(&good, Duration::from_secs(10));
    for _ in 0..2 {
        let got = d.detect(&input(&img), 5, 0).unwrap();
        assert_eq!(got.grasps.len(), 1);
        assert_eq!(got.grasps[0].score, Some(0.8));
    }

    let garbage = script(
        dir.path(),
        "garbage.sh",
        "read -r line; echo 'hello there'\nsleep 5\n",
    );
    let e = External::new(&garbage, Duration::from_secs(10))
        .detect(&input(&img), 5, 0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("not {\"grasps\"") && e.contains("hello there"),
        "{e}"
    );

    // Python's json.dumps writes float('nan') as NaN, which JSON has no number for: said so.
    let nan = script(
        dir.path(),
        "nan.sh",
        "read -r line; echo '{\"grasps\": [{\"x\": NaN, \"y\": 1, \"theta_deg\": 0, \"h\": 20, \"w\": 40}]}'\nsleep 5\n",
    );
    let e = External::new(&nan, Duration::from_secs(10))
        .detect(&input(&img), 5, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("NaN or Infinity"), "{e}");

    let dies = script(dir.path(), "dies.sh", "read -r line; exit 4\n");
    let e = External::new(&dies, Duration::from_secs(10))
        .detect(&input(&img), 5, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("without answering"), "{e}");

    let hangs = script(dir.path(), "hangs.sh", "read -r line; sleep 60\n");
    let started = Instant::now();
    let e = External::new(&hangs, Duration::from_millis(500))
        .detect(&input(&img), 5, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no answer within 0.5 s"), "{e}");
    assert!(started.elapsed() < Duration::from_secs(5));

    let bad_rect = script(
        dir.path(),
        "bad.sh",
        "read -r line; echo '{\"grasps\": [{\"x\": 1, \"y\": 1, \"theta_deg\": 0, \"h\": 0, \"w\": 10}]}'\n",
    );
    let e = External::new(&bad_rect, Duration::from_secs(10))
        .detect(&input(&img), 5, 0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rectangle 1 with h = 0") && e.contains("must be above 0"),
        "{e}"
    );
}

#[test]
fn a_cornell_sized_image_is_cropped_resized_and_mapped_back() {
    use graspsim::detect::batch::{load, Preprocess};
    let dir = tempfile::tempdir().unwrap();
    // 640×480 with a 60×24 bar centred at (330, 250), 10 px right of and 10 below the centre.
    let img = RgbImage::from_fn(640, 480, |u, v| {
        if (300..360).contains(&u) && (238..262).contains(&v) {
            Rgb([200, 40, 40])
        } else {
            Rgb([225, 222, 215])
        }
    });
    let path = dir.path().join("pcd0100r.png");
    img.save(&path).unwrap();
    let pre = Preprocess {
        crop: Some(300),
        resize: 224,
    };
    let loaded = load(&path, None, None, pre).unwrap();
    assert_eq!(loaded.rgb.dimensions(), (224, 224));
    assert_eq!(loaded.origin, (170.0, 90.0));
    let mut a = detect::by_name("antipodal", None, &DetectorSettings::new(80.0)).unwrap();
    let input = loaded.input("pcd0100r".into(), None, &path, None);
    let g = loaded.to_file_pixels(&a.detect(&input, 1, 0).unwrap().grasps[0]);
    assert!(
        (g.x - 329.5).abs() < 2.0 && (g.y - 249.5).abs() < 2.0,
        "{g:?}"
    );
    assert!(g.w > 24.0 && g.w < 60.0, "{g:?}");
}
