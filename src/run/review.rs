//! The review page, `report.html`: the run's figures with a bar chart, a card for every scene
//! (its image with the executed and ground-truth rectangles, what happened, the trial's key
//! moments), filters and sorting, the scenes a baseline held and this run lost, and the run's
//! identity. One file that opens from disk with no network: styles and script inline, pictures
//! beside it in `review/`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use html_escape::{encode_double_quoted_attribute as attr, encode_text as text};
use image::RgbImage;

use super::report::{Report, Row};
use super::{RunError, SceneResult};
use crate::grasp::Grasp;

/// What the page shows of one scene beyond its result.
#[derive(Default)]
pub struct ScenePage<'a> {
    /// The camera image the detector saw.
    pub image: Option<&'a RgbImage>,
    /// The trial's key moments side by side (from the recording).
    pub strip: Option<&'a RgbImage>,
    /// The ground truth's positive rectangles.
    pub positives: &'a [Grasp],
}

/// The page's file name in a run's folder.
pub const FILE: &str = "report.html";
/// The width of one key moment of a trial, pixels.
pub const STRIP_PX: u32 = 160;
/// Where its pictures go, beside it.
const PICTURES: &str = "review";

/// Writes `dir/report.html` and its pictures; `pages` is in the order of `report.scenes`.
pub fn write(
    dir: &Path,
    report: &Report,
    pages: &[ScenePage],
    baseline: Option<&Report>,
) -> Result<PathBuf, RunError> {
    let pictures = dir.join(PICTURES);
    // A previous run's pictures in the same folder would linger beside this run's.
    if pictures.is_dir() {
        std::fs::remove_dir_all(&pictures).map_err(|source| RunError::Write {
            path: pictures.clone(),
            source,
        })?;
    }
    std::fs::create_dir_all(&pictures).map_err(|source| RunError::Write {
        path: pictures.clone(),
        source,
    })?;
    let mut files: Vec<(Option<String>, Option<String>)> = Vec::with_capacity(pages.len());
    let empty = ScenePage::default();
    for (i, s) in report.scenes.iter().enumerate() {
        let p = pages.get(i).unwrap_or(&empty);
        let stem = file_stem(s.index, &s.scene);
        let save = |img: Option<&RgbImage>, suffix: &str| -> Result<Option<String>, RunError> {
            let Some(img) = img else { return Ok(None) };
            let name = format!("{stem}{suffix}.png");
            crate::image_io::write_png(&pictures.join(&name), img)?;
            Ok(Some(format!("{PICTURES}/{name}")))
        };
        files.push((save(p.image, "")?, save(p.strip, ".trial")?));
    }
    let html = page(report, pages, &files, baseline);
    let path = dir.join(FILE);
    crate::util::write_atomic(&path, html.as_bytes()).map_err(|source| RunError::Write {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// A file name for the scene's pictures: its place in the suite keeps names unique, and
/// anything but letters, digits, `-` and `_` becomes `_`.
fn file_stem(index: usize, scene: &str) -> String {
    let name: String = scene
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{index:04}-{name}")
}

/// The scene's outcome as the filters name it: `held`, `failed`, `fault` (the simulation could
/// not be trusted) or `none` (nothing was executed).
pub fn outcome_name(s: &SceneResult) -> &'static str {
    if s.fault.is_some() {
        "fault"
    } else if s.success {
        "held"
    } else if s.executed.is_empty() {
        "none"
    } else if s.executed.iter().all(|e| e.outcome.reason.is_fault()) {
        "fault"
    } else {
        "failed"
    }
}

/// Why the scene came out as it did: the best executed grasp's reason (the first that held, or
/// the first tried), the fault, or `no_detection`.
fn reason_name(s: &SceneResult) -> String {
    if let Some(f) = &s.fault {
        return format!("fault: {f}");
    }
    let best = s
        .executed
        .iter()
        .find(|e| e.outcome.success)
        .or(s.executed.first());
    match best {
        Some(e) => super::report::snake(&e.outcome.reason),
        None => "no_detection".into(),
    }
}

/// Where physics and the rectangle metric stand on the scene, as the report's columns count it.
fn agreement(s: &SceneResult) -> &'static str {
    match s.rectangle {
        None => "unjudged",
        Some(r) => match (s.success, r.pass) {
            (true, true) => "both-pass",
            (false, false) => "both-fail",
            (false, true) => "rect-only",
            (true, false) => "phys-only",
        },
    }
}

/// `v` as printed to a tenth, without a "-0.0" for what rounds to nothing.
fn tenths(v: f32) -> f32 {
    if v.abs() < 0.05 {
        0.0
    } else {
        v
    }
}

fn pct(v: Option<f32>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.1} %"),
        _ => "–".into(),
    }
}

fn page(
    report: &Report,
    pages: &[ScenePage],
    files: &[(Option<String>, Option<String>)],
    baseline: Option<&Report>,
) -> String {
    let overall = report.overall();
    let mut h = String::with_capacity(64 * 1024);
    let title = format!("graspsim: {} on {}", report.detector, report.suite);
    let _ = write!(
        h,
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        text(&title)
    );
    let _ = writeln!(
        h,
        "<header><h1>{}</h1><p class=\"headline\">{} scene(s), top-{}: physical success \
         <b id=\"overall-physical\">{}</b>, of graspable scenes {}, rectangle metric {}{}</p></header>",
        text(&title),
        overall.scenes,
        report.top_k,
        pct(Some(overall.physical_success_pct)),
        pct(overall.graspable_success_pct),
        pct(overall.rectangle_accuracy_pct),
        if report.interrupted {
            " — <b>interrupted</b>: only the scenes finished before are here"
        } else {
            ""
        }
    );
    if let Some(b) = baseline {
        baseline_section(&mut h, report, b, pages, files);
    }
    summary_section(&mut h, report);
    scenes_section(&mut h, report, pages, files, baseline);
    footer(&mut h, report);
    let _ = write!(h, "<script>{SCRIPT}</script>\n</body>\n</html>\n");
    h
}

fn summary_section(h: &mut String, report: &Report) {
    h.push_str("<section id=\"summary\"><h2>Summary</h2>\n");
    let rows: Vec<&Row> = report.rows.iter().chain(&report.by_property).collect();
    let clearing = report.rows.iter().any(|r| r.rounds > 0);
    h.push_str(
        "<table class=\"rows\"><thead><tr><th>family</th><th>scenes</th><th>physical</th>\
         <th>of graspable</th><th>rectangle</th><th>rect-only</th><th>phys-only</th>\
         <th title=\"scenes whose simulation faulted\">faults</th>\
         <th title=\"executed grasps that ended in a simulation fault\">faulted grasps</th>",
    );
    if clearing {
        h.push_str("<th>cleared</th><th>grasp success</th>");
    }
    let sampled = report.sampling.as_ref();
    if let Some(sa) = sampled {
        let _ = write!(
            h,
            "<th title=\"{} samples per grasp under `{}`\">mean p</th><th>robust (p ≥ {:.2})</th>",
            sa.samples,
            attr(sa.name()),
            sa.robust_threshold
        );
    }
    h.push_str("<th>detect ms</th><th>trial ms</th></tr></thead><tbody>\n");
    let judged = |n: usize| report.judged(n).map_or("–".to_string(), |n| n.to_string());
    for r in &rows {
        let _ = write!(
            h,
            "<tr data-family=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
            attr(&r.family),
            text(&r.family),
            r.scenes,
            pct(Some(r.physical_success_pct)),
            pct(r.graspable_success_pct),
            pct(r.rectangle_accuracy_pct),
            judged(r.rectangle_only),
            judged(r.physics_only),
            r.faults,
            r.faulted_grasps,
        );
        if clearing {
            let _ = write!(
                h,
                "<td>{}</td><td>{}</td>",
                pct(r.cleared_pct),
                pct(r.grasp_success_pct)
            );
        }
        if sampled.is_some() {
            let _ = write!(
                h,
                "<td>{}</td><td>{}</td>",
                pct(r.p_success_mean_pct),
                pct(r.robust_success_pct)
            );
        }
        let _ = writeln!(
            h,
            "<td>{:.1}</td><td>{:.0}</td></tr>",
            r.mean_detect_ms, r.mean_trial_ms
        );
    }
    h.push_str("</tbody></table>\n");
    bar_chart(h, &report.rows);
    h.push_str("</section>\n");
}

/// Physical success and the rectangle metric per family as horizontal bars (SVG).
fn bar_chart(h: &mut String, rows: &[Row]) {
    let (label_w, bar_w, bar_h, gap) = (150.0, 420.0, 9.0, 8.0);
    let row_h = 2.0 * bar_h + gap;
    let height = rows.len() as f32 * row_h + 30.0;
    let _ = write!(
        h,
        "<svg class=\"bars\" role=\"img\" aria-label=\"success per family\" width=\"{w}\" \
         height=\"{height}\" viewBox=\"0 0 {w} {height}\">",
        w = label_w + bar_w + 60.0
    );
    for (i, r) in rows.iter().enumerate() {
        let y = 4.0 + i as f32 * row_h;
        let _ = write!(
            h,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
            label_w - 6.0,
            y + bar_h + 3.0,
            text(&r.family)
        );
        let bars = [
            ("physical", Some(r.physical_success_pct)),
            ("rectangle", r.rectangle_accuracy_pct),
        ];
        for (k, (class, v)) in bars.iter().enumerate() {
            let Some(v) = v.filter(|v| v.is_finite()) else {
                continue;
            };
            let by = y + k as f32 * bar_h;
            let _ = write!(
                h,
                "<rect class=\"{class}\" x=\"{label_w}\" y=\"{by}\" width=\"{:.1}\" \
                 height=\"{}\"><title>{class} {v:.1} %</title></rect>\
                 <text class=\"value\" x=\"{:.1}\" y=\"{:.1}\">{v:.0}</text>",
                bar_w * v / 100.0,
                bar_h - 1.0,
                label_w + bar_w * v / 100.0 + 3.0,
                by + bar_h - 1.5
            );
        }
    }
    let ly = rows.len() as f32 * row_h + 18.0;
    let _ = writeln!(
        h,
        "<rect class=\"physical\" x=\"{label_w}\" y=\"{}\" width=\"10\" height=\"8\"/>\
         <text x=\"{}\" y=\"{ly}\">physical success %</text>\
         <rect class=\"rectangle\" x=\"{}\" y=\"{}\" width=\"10\" height=\"8\"/>\
         <text x=\"{}\" y=\"{ly}\">rectangle metric %</text></svg>",
        ly - 8.0,
        label_w + 14.0,
        label_w + 160.0,
        ly - 8.0,
        label_w + 174.0,
    );
}

fn baseline_section(
    h: &mut String,
    report: &Report,
    baseline: &Report,
    pages: &[ScenePage],
    files: &[(Option<String>, Option<String>)],
) {
    let (before, now) = (
        baseline.overall().physical_success_pct,
        report.overall().physical_success_pct,
    );
    let change = now - before;
    let _ = write!(
        h,
        "<section id=\"baseline\"><h2>Against the baseline</h2>\n<p>physical success \
         <b class=\"change\" data-change=\"{change:.1}\">{change:+.1} points</b> ({} → {}), \
         baseline: {} on {} (commit {})</p>\n",
        pct(Some(before)),
        pct(Some(now)),
        text(&baseline.detector),
        text(&baseline.suite),
        text(baseline.git_commit.as_deref().unwrap_or("unknown"))
    );
    let r = super::report::compare(baseline, report, 0.0);
    if let Some((drop, half)) = r.p_mean_drop {
        let _ = writeln!(
            h,
            "<p>mean p <b class=\"p-change\" data-change=\"{:.1}\">{:+.1} ± {half:.1} points</b> \
             (95 %{})</p>",
            0.0 - drop + 0.0,
            0.0 - drop + 0.0,
            if drop.abs() <= half {
                ": within the samples' noise"
            } else {
                ""
            }
        );
    }
    let by_name: BTreeMap<&str, &SceneResult> = baseline
        .scenes
        .iter()
        .map(|s| (s.scene.as_str(), s))
        .collect();
    let lost: Vec<(usize, &SceneResult, &SceneResult)> = report
        .scenes
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.success)
        .filter_map(|(i, s)| {
            by_name
                .get(s.scene.as_str())
                .filter(|b| b.success)
                .map(|b| (i, s, *b))
        })
        .collect();
    let gained = report
        .scenes
        .iter()
        .filter(|s| s.success && by_name.get(s.scene.as_str()).is_some_and(|b| !b.success))
        .count();
    let _ = writeln!(
        h,
        "<p>{} scene(s) held in the baseline and fail now; {gained} failed there and hold now.</p>",
        lost.len()
    );
    h.push_str("<div class=\"regressions\">\n");
    for (i, s, b) in lost {
        let _ = write!(
            h,
            "<div class=\"regression\" data-scene=\"{}\"><a href=\"#scene-{}\">",
            attr(&s.scene),
            s.index
        );
        if let (Some(img), Some(p)) = (&files[i].0, pages.get(i)) {
            thumbnail(h, img, p, s, 160);
        }
        let _ = writeln!(
            h,
            "</a><div><b>{}</b><br>now: <span class=\"t-failed\">{} ({})</span><br>\
             baseline: <span class=\"t-held\">{} ({})</span></div></div>",
            text(&s.scene),
            outcome_name(s),
            text(&reason_name(s)),
            outcome_name(b),
            text(&reason_name(b))
        );
    }
    h.push_str("</div></section>\n");
}

/// The scene's image with its rectangles drawn over it in SVG, `width` pixels wide.
fn thumbnail(h: &mut String, img: &str, p: &ScenePage, s: &SceneResult, width: u32) {
    let (w, ht) = p
        .image
        .map_or((1, 1), |i| (i.width().max(1), i.height().max(1)));
    let _ = write!(
        h,
        "<div class=\"shot\" style=\"width:{width}px\"><img src=\"{}\" alt=\"{}\" width=\"{width}\">\
         <svg viewBox=\"0 0 {w} {ht}\" preserveAspectRatio=\"none\">",
        attr(img),
        attr(&s.scene)
    );
    for g in p.positives {
        polygon(h, g, "gt");
    }
    for e in &s.executed {
        polygon(
            h,
            &e.grasp,
            if e.outcome.success {
                "exec held"
            } else {
                "exec failed"
            },
        );
    }
    h.push_str("</svg></div>");
}

fn polygon(h: &mut String, g: &Grasp, class: &str) {
    let pts: Vec<String> = g
        .corners()
        .iter()
        .map(|c| format!("{:.1},{:.1}", c[0], c[1]))
        .collect();
    let _ = write!(
        h,
        "<polygon class=\"{class}\" points=\"{}\"/>",
        pts.join(" ")
    );
}

fn scenes_section(
    h: &mut String,
    report: &Report,
    pages: &[ScenePage],
    files: &[(Option<String>, Option<String>)],
    baseline: Option<&Report>,
) {
    let options = |values: Vec<String>| -> String {
        let mut v = values;
        v.sort();
        v.dedup();
        v.iter()
            .map(|x| format!("<option value=\"{}\">{}</option>", attr(x), text(x)))
            .collect()
    };
    let families = options(report.scenes.iter().map(|s| s.family.clone()).collect());
    let outcomes = options(
        report
            .scenes
            .iter()
            .map(|s| outcome_name(s).to_string())
            .collect(),
    );
    let reasons = options(report.scenes.iter().map(reason_name).collect());
    let _ = write!(
        h,
        "<section id=\"scenes\"><h2>Scenes</h2>\n<form id=\"filters\" onsubmit=\"return false\">\
         <label>family <select id=\"f-family\"><option value=\"\">all</option>{families}</select></label>\
         <label>outcome <select id=\"f-outcome\"><option value=\"\">all</option>\
         <option value=\"not-held\">not held</option>{outcomes}</select></label>\
         <label>reason <select id=\"f-reason\"><option value=\"\">all</option>{reasons}</select></label>\
         <label>physics vs rectangle <select id=\"f-agreement\"><option value=\"\">all</option>\
         <option value=\"rect-only\">rect-only (rectangle right, physics failed)</option>\
         <option value=\"phys-only\">phys-only (physics held, rectangle wrong)</option>\
         <option value=\"both-pass\">both pass</option><option value=\"both-fail\">both fail</option>\
         <option value=\"unjudged\">no ground truth</option></select></label>\
         <label>sort <select id=\"f-sort\"><option value=\"index\">suite order</option>\
         <option value=\"outcome\">failures first</option><option value=\"scene\">name</option>\
         <option value=\"force\">grip force</option><option value=\"iou\">IoU</option>\
         <option value=\"trial\">trial time</option><option value=\"p\">p success, lowest first</option></select></label>\
         <label><input type=\"checkbox\" id=\"f-gt\" checked> ground truth</label>\
         <span id=\"shown\">{n} of {n} shown</span></form>\n\
         <p id=\"notice\" class=\"notice\" hidden></p>\n<div id=\"cards\">\n",
        n = report.scenes.len()
    );
    let before: BTreeMap<&str, &SceneResult> = baseline
        .map(|b| b.scenes.iter().map(|s| (s.scene.as_str(), s)).collect())
        .unwrap_or_default();
    let empty = ScenePage::default();
    for (i, s) in report.scenes.iter().enumerate() {
        let p = pages.get(i).unwrap_or(&empty);
        card(h, s, p, &files[i], before.get(s.scene.as_str()).copied());
    }
    h.push_str("</div></section>\n");
}

fn card(
    h: &mut String,
    s: &SceneResult,
    p: &ScenePage,
    files: &(Option<String>, Option<String>),
    baseline: Option<&SceneResult>,
) {
    let first = s.executed.first();
    let force = first.map_or(0.0, |e| e.outcome.peak_grip_force_n);
    let iou = s.rectangle.map_or(-1.0, |r| r.max_iou);
    let outcome = outcome_name(s);
    let reason = reason_name(s);
    let _ = write!(
        h,
        "<article class=\"card {outcome}\" id=\"scene-{}\" data-scene=\"{}\" data-index=\"{}\" \
         data-family=\"{}\" data-outcome=\"{outcome}\" data-reason=\"{}\" data-agreement=\"{}\" \
         data-force=\"{force:.3}\" data-iou=\"{iou:.3}\" data-trial=\"{:.1}\" data-p=\"{:.4}\"{}>\n\
         <h3>{} <span class=\"badge {outcome}\">{outcome}</span></h3>\n",
        s.index,
        attr(&s.scene),
        s.index,
        attr(&s.family),
        attr(&reason),
        agreement(s),
        s.trial_ms,
        s.p_success.unwrap_or(-1.0),
        match baseline {
            Some(b) => format!(" data-baseline=\"{}\"", outcome_name(b)),
            None => String::new(),
        },
        text(&s.scene),
    );
    match &files.0 {
        Some(img) => thumbnail(h, img, p, s, 256),
        None => h.push_str("<p class=\"missing\">no image (the run was not recorded)</p>"),
    }
    let _ = write!(
        h,
        "\n<dl><dt>family</dt><dd>{}</dd><dt>reason</dt><dd>{}</dd>",
        text(&s.family),
        text(&reason)
    );
    if let Some(e) = first {
        let o = &e.outcome;
        let _ = write!(
            h,
            "<dt>closing width</dt><dd>{:.1} mm</dd><dt>grip force</dt><dd>{:.1} N \
             (squeeze {:.1} N)</dd><dt>lift</dt><dd>{:.1} mm, slip {:.1} mm</dd>",
            o.closing_width_m * 1000.0,
            o.peak_grip_force_n,
            o.peak_squeeze_force_n,
            tenths(o.lift_m * 1000.0),
            tenths(o.slip_mm)
        );
    }
    if let Some(r) = s.best_sampled() {
        let failures: Vec<String> = r
            .failures
            .iter()
            .map(|(k, n)| format!("{} {n}", text(k)))
            .collect();
        let _ = write!(
            h,
            "<dt>p success</dt><dd class=\"p\">{:.2} (95 %: {:.2}–{:.2}; {} of {} samples held{})</dd>",
            r.p_success,
            r.p_success_ci95.0,
            r.p_success_ci95.1,
            r.held,
            r.samples,
            if failures.is_empty() {
                String::new()
            } else {
                format!("; failed: {}", failures.join(", "))
            }
        );
    }
    if let Some(r) = s.rectangle {
        let _ = write!(
            h,
            "<dt>rectangle</dt><dd>{} (IoU {:.2}, angle {:.1}°; {} positive(s))</dd>",
            if r.pass { "pass" } else { "fail" },
            r.max_iou,
            r.angle_err_deg,
            s.ground_truth_positives
        );
    } else {
        h.push_str("<dt>rectangle</dt><dd>no ground truth</dd>");
    }
    if let (Some(m), Some(mu)) = (s.mass_kg, s.friction) {
        let _ = write!(h, "<dt>object</dt><dd>{:.0} g, μ {mu:.2}</dd>", m * 1000.0);
    }
    if let Some(r) = &s.round {
        let _ = write!(
            h,
            "<dt>round</dt><dd>cleared {} of {} in {} attempt(s), ended {}</dd>",
            r.cleared,
            r.placed,
            r.attempts.len(),
            text(&super::report::snake(&r.end))
        );
    }
    if let Some(b) = baseline {
        let _ = write!(
            h,
            "<dt>baseline</dt><dd>{} ({})</dd>",
            outcome_name(b),
            text(&reason_name(b))
        );
    }
    let _ = writeln!(
        h,
        "<dt>time</dt><dd>detect {:.1} ms, trial {:.0} ms</dd></dl>",
        s.detect_ms, s.trial_ms
    );
    if let Some(strip) = &files.1 {
        let _ = writeln!(
            h,
            "<img class=\"strip\" src=\"{}\" alt=\"the trial's key moments\" loading=\"lazy\">",
            attr(strip)
        );
    }
    h.push_str("</article>\n");
}

fn footer(h: &mut String, report: &Report) {
    let _ = write!(
        h,
        "<footer><dl class=\"identity\"><dt>graspsim</dt><dd>{}</dd><dt>commit</dt><dd>{}</dd>\
         <dt>suite</dt><dd>{} (sha256 {})</dd><dt>detector</dt><dd>{}</dd><dt>model</dt>\
         <dd>{}</dd><dt>seed</dt><dd>{}</dd><dt>command</dt><dd><code>{}</code></dd>",
        text(&report.graspsim_version),
        text(report.git_commit.as_deref().unwrap_or("unknown")),
        text(&report.suite),
        text(&report.suite_hash),
        text(&report.detector),
        text(&match (&report.model, &report.model_sha256) {
            (Some(m), Some(h)) => format!("{m} (sha256 {h})"),
            (Some(m), None) => m.clone(),
            _ => "none".into(),
        }),
        report.seed,
        text(&report.command_line),
    );
    for r in report.recording.iter().chain(&report.recordings) {
        let _ = write!(h, "<dt>recording</dt><dd>{}</dd>", text(r));
    }
    h.push_str("</dl></footer>\n");
}

const STYLE: &str = r#"
body{font:14px/1.4 system-ui,sans-serif;margin:0 24px 40px;color:#1d1f24;background:#f7f7f9}
h1{font-size:22px;margin:18px 0 4px}h2{font-size:17px;margin:22px 0 8px}h3{font-size:14px;margin:0 0 6px}
table.rows{border-collapse:collapse;background:#fff}
table.rows th,table.rows td{border:1px solid #ddd;padding:3px 8px;text-align:right}
table.rows td:first-child,table.rows th:first-child{text-align:left}
svg.bars{display:block;margin:12px 0;font-size:11px}
svg.bars rect.physical{fill:#2f8f4e}svg.bars rect.rectangle{fill:#4a6fd1}
#filters{display:flex;flex-wrap:wrap;gap:12px;align-items:center;margin-bottom:12px;position:sticky;top:0;background:#f7f7f9;padding:6px 0;z-index:2}
#cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(280px,1fr));gap:12px}
.card{background:#fff;border:1px solid #ddd;border-left:5px solid #aaa;border-radius:4px;padding:8px}
.card.held{border-left-color:#2f8f4e}.card.failed{border-left-color:#c93636}.card.fault{border-left-color:#d99a1c}
.card[hidden]{display:none}
.badge{font-size:11px;padding:1px 6px;border-radius:8px;color:#fff !important;background:#888;font-weight:normal}
.badge.held{background:#2f8f4e}.badge.failed{background:#c93636}.badge.fault{background:#d99a1c}
.t-held{color:#2f8f4e}.t-failed{color:#c93636}
.shot{position:relative;display:inline-block;line-height:0}.shot img{image-rendering:pixelated}
.shot svg{position:absolute;left:0;top:0;width:100%;height:100%}
polygon{fill:none;stroke-width:1.2;vector-effect:non-scaling-stroke}
polygon.gt{stroke:#3bc2ff;stroke-width:1;opacity:.8}polygon.exec.held{stroke:#25e060;stroke-width:2.5}
polygon.exec.failed{stroke:#ff3030;stroke-width:2.5}
body.hide-gt polygon.gt{display:none}
.notice{background:#fff4d6;border:1px solid #e0b84c;padding:6px 10px;margin:6px 0}
dl{display:grid;grid-template-columns:auto 1fr;gap:1px 10px;margin:6px 0;font-size:12px}dt{color:#666}dd{margin:0}
img.strip{width:100%;display:block;margin-top:4px;border-top:1px solid #eee}
.regressions{display:flex;flex-wrap:wrap;gap:12px}.regression{display:flex;gap:8px;background:#fff;border:1px solid #e3b4b4;padding:6px}
.missing{color:#888;font-style:italic}
footer{margin-top:28px;border-top:1px solid #ccc;padding-top:8px;color:#555}
footer dl{font-size:12px}code{white-space:pre-wrap;word-break:break-all}
"#;

const SCRIPT: &str = r#"
(function () {
  const cards = Array.from(document.querySelectorAll('#cards .card'));
  const $ = (id) => document.getElementById(id);
  const order = { failed: 0, fault: 1, none: 2, held: 3 };
  function apply() {
    const family = $('f-family').value, outcome = $('f-outcome').value;
    const reason = $('f-reason').value, agreement = $('f-agreement').value;
    let shown = 0;
    for (const c of cards) {
      const d = c.dataset;
      const ok = (!family || d.family === family) &&
        (!outcome || (outcome === 'not-held' ? d.outcome !== 'held' : d.outcome === outcome)) &&
        (!reason || d.reason === reason) && (!agreement || d.agreement === agreement);
      c.hidden = !ok;
      if (ok) shown++;
    }
    $('shown').textContent = shown + ' of ' + cards.length + ' shown';
  }
  function sort() {
    const key = $('f-sort').value;
    const num = (c, k) => parseFloat(c.dataset[k]);
    const by = {
      index: (a, b) => num(a, 'index') - num(b, 'index'),
      scene: (a, b) => a.dataset.scene.localeCompare(b.dataset.scene),
      outcome: (a, b) => (order[a.dataset.outcome] - order[b.dataset.outcome]) || num(a, 'index') - num(b, 'index'),
      force: (a, b) => num(b, 'force') - num(a, 'force'),
      iou: (a, b) => num(b, 'iou') - num(a, 'iou'),
      trial: (a, b) => num(b, 'trial') - num(a, 'trial'),
      p: (a, b) => (num(a, 'p') - num(b, 'p')) || num(a, 'index') - num(b, 'index'),
    }[key];
    const box = $('cards');
    cards.slice().sort(by).forEach((c) => box.appendChild(c));
  }
  for (const id of ['f-family', 'f-outcome', 'f-reason', 'f-agreement']) $(id).addEventListener('change', apply);
  $('f-sort').addEventListener('change', sort);
  $('f-gt').addEventListener('change', () => document.body.classList.toggle('hide-gt', !$('f-gt').checked));
  // A link may carry filters: report.html#outcome=failed&family=box
  // One that names no filter, or no choice of one, is said, not silently dropped.
  const q = new URLSearchParams(location.hash.slice(1));
  const ignored = [];
  for (const [k, v] of q) {
    const el = $('f-' + k);
    const known = el && el.tagName === 'SELECT' && [...el.options].some((o) => o.value === v);
    if (known) el.value = v; else ignored.push(k + '=' + v);
  }
  if (ignored.length) {
    $('notice').textContent = 'Ignored in the address: ' + ignored.join(', ') +
      ' (not a filter, or not one of its choices); showing every scene it does not filter.';
    $('notice').hidden = false;
  }
  sort();
  apply();
  document.body.dataset.ready = 'true';
})();
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_stems_are_unique_and_safe() {
        assert_eq!(file_stem(7, "cube/../x y"), "0007-cube____x_y");
        assert_ne!(file_stem(1, "a b"), file_stem(2, "a b"));
    }
}
