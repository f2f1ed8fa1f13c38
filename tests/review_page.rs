//! The review page `run` writes, opened in a real browser (headless Chromium driven through
//! WebDriver by `tests/browser/review_page.py`): every scene a card, a filter down to the
//! failures, the baseline view listing a regression planted in the baseline, a screenshot.

mod common;

use std::path::{Path, PathBuf};

use common::{graspsim, repo};

/// Python with selenium, Chromium and its driver; `None` (the browser part skipped) outside CI
/// when one is missing. `.ci/run` installs all three.
fn browser() -> Option<(String, PathBuf, PathBuf)> {
    let in_ci = std::env::var_os("CI").is_some();
    let found = |var: &str, default: &str| {
        let p = PathBuf::from(std::env::var(var).unwrap_or_else(|_| default.into()));
        p.exists().then_some(p)
    };
    let python = std::env::var("GRASPSIM_PYTHON").ok().filter(|p| {
        std::process::Command::new(p)
            .args(["-c", "import selenium"])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    let chromium = found("GRASPSIM_CHROMIUM", "/usr/bin/chromium");
    let driver = found("GRASPSIM_CHROMEDRIVER", "/usr/bin/chromedriver");
    match (python, chromium, driver) {
        (Some(p), Some(c), Some(d)) => Some((p, c, d)),
        missing => {
            assert!(
                !in_ci,
                "CI lacks Python with selenium, chromium or chromedriver ({missing:?}): .ci/run \
                 installs them"
            );
            common::skipped(
                "no selenium/chromium/chromedriver here: the browser check is left to CI",
            );
            None
        }
    }
}

fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

fn run_default(dir: &Path, out: &str, extra: &[&str]) {
    let suite = repo("scenes/default.toml");
    let mut args = vec![
        "run",
        suite.to_str().unwrap(),
        "--detector",
        "antipodal",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let o = graspsim(&args, dir);
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(4),
        "run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn the_review_page_shows_every_scene_filters_them_and_lists_a_planted_regression() {
    let dir = tempfile::tempdir().unwrap();
    run_default(dir.path(), "first", &[]);
    let first = report(&dir.path().join("first"));
    let scenes = first["scenes"].as_array().unwrap();
    assert_eq!(scenes.len(), 64);
    let failed: Vec<String> = scenes
        .iter()
        .filter(|s| !s["success"].as_bool().unwrap())
        .map(|s| s["scene"].as_str().unwrap().to_string())
        .collect();
    assert!(
        !failed.is_empty() && failed.len() < 64,
        "the check needs both outcomes on default with antipodal, got {} failures",
        failed.len()
    );

    // The planted regression: the baseline says the first failing scene held.
    let mut planted = first.clone();
    for s in planted["scenes"].as_array_mut().unwrap() {
        if s["scene"] == failed[0].as_str() {
            s["success"] = true.into();
        }
    }
    let rows = planted["rows"].as_array_mut().unwrap();
    let all = rows.last_mut().unwrap();
    let before = all["physical_success_pct"].as_f64().unwrap();
    all["physical_success_pct"] = (before + 100.0 / 64.0).into();
    let baseline = dir.path().join("baseline.json");
    std::fs::write(&baseline, serde_json::to_string(&planted).unwrap()).unwrap();
    run_default(
        dir.path(),
        "second",
        &["--baseline", baseline.to_str().unwrap()],
    );

    // Without a browser: the page is there, whole, a card per scene, its pictures beside it.
    let out = dir.path().join("second");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!doctype html>") && html.trim_end().ends_with("</html>"));
    assert_eq!(html.matches("<article class=\"card").count(), 64);
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no network"
    );
    let strips = std::fs::read_dir(out.join("review"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".trial.png")
        })
        .count();
    assert_eq!(strips, 64, "every scene's trial has its key moments");

    let Some((python, chromium, driver)) = browser() else {
        return;
    };
    let shot = dir.path().join("review.png");
    let o = std::process::Command::new(&python)
        .arg(repo("tests/browser/review_page.py"))
        .arg(out.join("report.html"))
        .arg(&shot)
        .arg(&chromium)
        .arg(&driver)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "the browser check failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let seen: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(seen["cards"], 64, "{seen}");
    assert_eq!(seen["visible"], 64, "{seen}");
    let mut not_held: Vec<String> = seen["not_held"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    not_held.sort();
    let mut expected = failed.clone();
    expected.sort();
    assert_eq!(not_held, expected, "the filter shows exactly the failures");
    assert_eq!(
        seen["shown_text"],
        format!("{} of 64 shown", failed.len()),
        "{seen}"
    );
    assert_eq!(seen["visible_after_reset"], 64);
    assert_ne!(seen["first_after_sort"], "held", "failures first: {seen}");
    assert!(seen["gt_polygons"].as_u64().unwrap() > 0, "{seen}");
    assert_eq!(seen["gt_shown"], true);
    assert_eq!(seen["gt_shown_after_toggle"], false);
    assert_eq!(
        seen["regressions"],
        serde_json::json!([failed[0]]),
        "{seen}"
    );
    assert!(seen["change"].as_f64().unwrap() < 0.0, "{seen}");
    assert!(seen["strips_loaded"].as_u64().unwrap() >= 64, "{seen}");
    // From the address: `#outcome=not-held` filters as the menu does, with no notice; an unknown
    // choice and an unknown filter are named in a notice, and nothing is filtered by them.
    assert_eq!(seen["linked"]["visible"], failed.len(), "{seen}");
    assert!(seen["linked"]["notice"].is_null(), "{seen}");
    assert_eq!(seen["bogus"]["visible"], 64, "{seen}");
    let notice = seen["bogus"]["notice"].as_str().unwrap_or_default();
    assert!(
        notice.contains("outcome=bogus") && notice.contains("colour=red"),
        "{seen}"
    );

    let img = image::open(&shot).unwrap().to_rgb8();
    assert!(
        img.width() >= 1000 && img.height() >= 600,
        "{:?}",
        img.dimensions()
    );
    // Not blank: the table, the chart and text make many colours and a real spread.
    let lum: Vec<f32> = img
        .pixels()
        .map(|p| (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0)
        .collect();
    let mean = lum.iter().sum::<f32>() / lum.len() as f32;
    let sd = (lum.iter().map(|l| (l - mean).powi(2)).sum::<f32>() / lum.len() as f32).sqrt();
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    assert!(
        sd > 10.0 && colours.len() > 50,
        "blank screenshot? sd {sd}, {} colours",
        colours.len()
    );
}
