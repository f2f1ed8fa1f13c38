//! Success as a probability: a grasp tried under the uncertainty a real robot has (`try
//! --samples N`), each sample in a fresh copy of the settled scene with its own draw.

mod common;

use std::path::Path;

use common::{gripper, on_threads};
use graspsim::grasp::GraspPose;
use graspsim::run::sampled::{try_samples, Sampled};
use graspsim::run::{try_grasp, GivenGrasp};
use graspsim::scene::{MeshCache, Suite};
use graspsim::trial::uncertainty::{preset, Draw, Sampling, ROBUST_THRESHOLD};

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
        frame: None,
    })
}

fn sampled(s: &Suite, scene: &str, opening_m: f32, uncertainty: &str, n: usize) -> Sampled {
    let sampling = Sampling::new(preset(uncertainty).unwrap(), n, ROBUST_THRESHOLD);
    let scene = s.scene(scene).unwrap();
    try_samples(
        s,
        scene,
        &gripper(),
        &MeshCache::default(),
        world(opening_m),
        &sampling,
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
            .map(|t| (t.sample, t.draw.clone(), t.success, t.reason))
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

/// `run` of `scenes/unseen.toml` (one shard of eight, to stay quick) with the given extra flags;
/// the report.
fn unseen_run(dir: &Path, out: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let (suite, model) = (
        common::repo("scenes/unseen.toml"),
        common::repo("models/graspingnet.safetensors"),
    );
    let args = [
        &[
            "run",
            suite.to_str().unwrap(),
            "--shard",
            "1/8",
            "--no-record",
        ][..],
        &["--model", model.to_str().unwrap()],
        &["--out", out, "--jobs", "2"],
        extra,
    ]
    .concat();
    let o = common::graspsim(&args, dir);
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let path = dir.join(out).join("shard-001-of-008/report.json");
    let text = std::fs::read_to_string(path).unwrap();
    (serde_json::from_str(&text).unwrap(), stdout)
}

/// A report's scenes without what differs between any two runs (wall times).
fn scenes_without_timings(r: &serde_json::Value) -> Vec<serde_json::Value> {
    let mut scenes = r["scenes"].as_array().unwrap().clone();
    for s in &mut scenes {
        let s = s.as_object_mut().unwrap();
        s.remove("detect_ms");
        s.remove("trial_ms");
        for e in s["executed"].as_array_mut().unwrap() {
            let e = e.as_object_mut().unwrap();
            e["outcome"].as_object_mut().unwrap().remove("wall_ms");
            e.remove("robustness");
        }
        s.remove("p_success");
        s.remove("p_success_ci95");
    }
    scenes
}

#[test]
fn run_with_samples_reports_nominal_mean_p_and_robust_success_and_its_nominal_is_run() {
    let dir = tempfile::tempdir().unwrap();
    let (plain, _) = unseen_run(dir.path(), "plain", &[]);
    let (one, _) = unseen_run(dir.path(), "one", &["--samples", "1"]);
    let (sampled, table) = unseen_run(
        dir.path(),
        "sampled",
        &["--samples", "16", "--uncertainty", "typical"],
    );
    // `--samples 1` is the run without samples; the nominal trials of 16 are too, scene by scene.
    assert_eq!(scenes_without_timings(&plain), scenes_without_timings(&one));
    assert!(one.get("sampling").is_none() && one["scenes"][0].get("p_success").is_none());
    assert_eq!(
        scenes_without_timings(&plain),
        scenes_without_timings(&sampled)
    );
    let scenes = sampled["scenes"].as_array().unwrap();
    assert!(scenes.len() >= 3, "{}", scenes.len());
    for s in scenes {
        let p = s["p_success"].as_f64().unwrap();
        let ci = s["p_success_ci95"].as_array().unwrap();
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(lo <= p && p <= hi && (0.0..=1.0).contains(&p), "{s}");
        let r = &s["executed"][0]["robustness"];
        assert_eq!(r["samples"], 16);
        let failed: u64 = r["failures"]
            .as_object()
            .map_or(0, |f| f.values().map(|v| v.as_u64().unwrap()).sum());
        assert_eq!(failed + r["held"].as_u64().unwrap(), 16, "{r}");
        // A nominal failure is one of the failed samples.
        if !s["success"].as_bool().unwrap() {
            assert!(p < 1.0, "{s}");
        }
    }
    let mean = scenes
        .iter()
        .map(|s| s["p_success"].as_f64().unwrap())
        .sum::<f64>()
        / scenes.len() as f64;
    let robust = scenes
        .iter()
        .filter(|s| s["p_success"].as_f64().unwrap() >= 0.9)
        .count() as f64
        / scenes.len() as f64;
    for row in sampled["rows"].as_array().unwrap() {
        assert!(row["p_success_mean_pct"].is_number(), "{row}");
        assert!(row["robust_success_pct"].is_number(), "{row}");
    }
    let all = sampled["rows"].as_array().unwrap().last().unwrap();
    assert!((all["p_success_mean_pct"].as_f64().unwrap() - 100.0 * mean).abs() < 1e-3);
    assert!((all["robust_success_pct"].as_f64().unwrap() - 100.0 * robust).abs() < 1e-3);
    assert_eq!(
        all["physical_success_pct"],
        plain["rows"].as_array().unwrap().last().unwrap()["physical_success_pct"]
    );
    // The regression check compares mean p with its interval: a point lower is noise, a
    // third lower is a regression.
    let base: graspsim::run::Report = serde_json::from_value(sampled.clone()).unwrap();
    let lowered = |by: f32| {
        let mut r = base.clone();
        for s in &mut r.scenes {
            s.p_success = s.p_success.map(|p| (p - by).max(0.0));
        }
        r.rows = graspsim::run::report::rows_at(&r.scenes, 0.9);
        r
    };
    let noise = graspsim::run::report::compare(&base, &lowered(0.01), 0.5);
    let (d, half) = noise.p_mean_drop.unwrap();
    assert!(d > 0.5 && d < half && !noise.regressed, "{noise:?}");
    let real = graspsim::run::report::compare(&base, &lowered(0.35), 0.5);
    assert!(real.regressed, "{real:?}");
    assert!(real.summary().contains("mean p"), "{}", real.summary());
    assert!(
        table.contains("under uncertainty `typical` (16 samples")
            && table.contains("mean p%")
            && table.contains("robust%"),
        "{table}"
    );
}

#[test]
fn a_suite_names_its_uncertainty_and_bad_figures_are_refused_by_name() {
    use graspsim::trial::uncertainty::{Sampling, ROBUST_THRESHOLD};
    let dir = tempfile::tempdir().unwrap();
    let write = |extra: &str| {
        let p = dir.path().join("s.toml");
        std::fs::write(
            &p,
            format!(
                "name = \"s\"\n{extra}\n[[scenes]]\nname = \"c\"\n[[scenes.objects]]\nshape = \"box\"\nsize_m = [0.05, 0.05, 0.05]\n"
            ),
        )
        .unwrap();
        Suite::load(&p)
    };
    let s = write("[uncertainty]\npreset = \"typical\"\nsamples = 8\ngrasp_yaw_deg = 5.0").unwrap();
    let chosen = Sampling::choose(s.spec.uncertainty.as_ref(), None, None, None)
        .unwrap()
        .unwrap();
    assert_eq!(chosen.samples, 8);
    assert_eq!(chosen.uncertainty.grasp_yaw_deg, 5.0);
    assert_eq!(
        chosen.uncertainty.grasp_xy_mm,
        preset("typical").unwrap().grasp_xy_mm
    );
    assert_eq!(chosen.name(), "custom");
    assert_eq!(chosen.robust_threshold, ROBUST_THRESHOLD);
    // The command line overrides it; one sample is no sampling.
    let cli = Sampling::choose(
        s.spec.uncertainty.as_ref(),
        Some(4),
        Some("harsh"),
        Some(0.8),
    )
    .unwrap()
    .unwrap();
    assert_eq!(
        (cli.samples, cli.name(), cli.robust_threshold),
        (4, "harsh", 0.8)
    );
    assert!(
        Sampling::choose(s.spec.uncertainty.as_ref(), Some(1), None, None)
            .unwrap()
            .is_none()
    );
    // A preset's name is checked where the presets are, when a command samples.
    let wild = write("[uncertainty]\npreset = \"wild\"").unwrap();
    let e = Sampling::choose(wild.spec.uncertainty.as_ref(), Some(4), None, None).unwrap_err();
    assert!(e.contains("wild") && e.contains("calibrated"), "{e}");
    for (bad, field) in [
        ("[uncertainty]\ngrasp_xy_mm = -1.0", "grasp_xy_mm"),
        ("[uncertainty]\nrobust_threshold = 2.0", "robust_threshold"),
        ("[uncertainty]\nsigma = 2.0", "sigma"),
    ] {
        let e = write(bad).err().unwrap().to_string();
        assert!(e.contains(field), "{bad}: {e}");
    }
}

#[test]
fn a_batch_line_asks_for_samples_and_its_grasps_get_p_success() {
    use graspsim::trial::batch::{run_batch, Batch};
    let text = r#"{"id": "cube", "object": {"shape": "box", "size_m": [0.05, 0.05, 0.05], "mass_kg": 0.1}, "samples": 6, "uncertainty": "calibrated", "grasps": [{"x_m": 0.0, "y_m": 0.0, "yaw_deg": 0.0, "opening_m": 0.07}]}
{"id": "plain", "object": {"shape": "box", "size_m": [0.05, 0.05, 0.05]}, "grasps": [{"x_m": 0.0, "y_m": 0.0, "yaw_deg": 0.0, "opening_m": 0.07}]}"#;
    let batch = Batch::parse(text, Path::new("t.jsonl")).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let run = |b: &Batch| {
        run_batch(
            b,
            &Default::default(),
            &gripper(),
            &MeshCache::default(),
            &pool,
            None,
            &|| {},
        )
        .unwrap()
    };
    let results = run(&batch);
    let r = results[0].robustness.as_ref().unwrap();
    assert_eq!(r.samples, 6);
    assert!(r.p_success >= 5.0 / 6.0, "{r:?}");
    assert!(
        results[1].robustness.is_none(),
        "the line without samples: the nominal trial"
    );
    // The command line's sampling reaches lines that do not set their own.
    let mut all = Batch::parse(text, Path::new("t.jsonl")).unwrap();
    all.sampling = Some(Sampling::new(
        preset("typical").unwrap(),
        3,
        ROBUST_THRESHOLD,
    ));
    let results = run(&all);
    assert_eq!(results[0].robustness.as_ref().unwrap().samples, 6);
    assert_eq!(results[1].robustness.as_ref().unwrap().samples, 3);
    let bad = text.replace("calibrated", "wild");
    let e = Batch::parse(&bad, Path::new("t.jsonl"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("t.jsonl:1") && e.contains("wild"), "{e}");
}

#[test]
fn robust_labels_keep_only_the_candidates_whose_p_clears_the_threshold() {
    use graspsim::label::{label_suite, LabelSettings};
    let dir = tempfile::tempdir().unwrap();
    let s = suite(dir.path());
    let label = |sampling: Option<Sampling>, out: &str| {
        let mut settings = LabelSettings::new(24, 5);
        settings.sampling = sampling;
        on_threads(2, || {
            label_suite(
                &s,
                &gripper(),
                &MeshCache::default(),
                &dir.path().join(out),
                &settings,
                &graspsim::util::Silent,
            )
            .unwrap()
        })
    };
    let plain = label(None, "plain");
    let sampling = Sampling::new(preset("harsh").unwrap(), 6, 0.8);
    let robust = label(Some(sampling), "robust");
    assert!(robust.stats.robust_rejected > 0, "{:?}", robust.stats);
    assert_eq!(
        plain.stats.successes, robust.stats.successes,
        "the same nominal trials"
    );
    for (p, r) in plain.records.iter().zip(&robust.records) {
        for (a, b) in p.candidates.iter().zip(&r.candidates) {
            assert_eq!(a.outcome.reason, b.outcome.reason);
            // Only a candidate that held is sampled; a positive is one whose p reached 0.8.
            assert_eq!(b.p_success.is_some(), b.outcome.success);
            assert_eq!(
                b.positive(&r.settings),
                b.outcome.success && b.p_success.unwrap() >= 0.8
            );
        }
        assert!(r.positives.len() <= p.positives.len());
        for g in &r.positives {
            let c = r.candidates.iter().find(|c| c.grasp == *g).unwrap();
            assert!(c.p_success.unwrap() >= 0.8, "{c:?}");
        }
    }
    // A folder labelled without samples is not resumed with them.
    let mut settings = LabelSettings::new(24, 5);
    settings.sampling = Some(Sampling::new(preset("harsh").unwrap(), 6, 0.8));
    let e = label_suite(
        &s,
        &gripper(),
        &MeshCache::default(),
        &dir.path().join("plain"),
        &settings,
        &graspsim::util::Silent,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("samples"), "{e}");
}
