//! `graspsim bench`: what every stage costs on this machine, with one worker and with two, against
//! the project's goals. Measured on the default suite's first scenes with the bundled model and
//! gripper; one table (or JSON).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::detect::{self, DetectInput, DetectorSettings};
use crate::grasp::GraspPose;
use crate::gripper::Gripper;
use crate::label::{self, LabelSettings};
use crate::model::{Model, PATCH};
use crate::pipeline::{self, Prepared};
use crate::run::{self, RunConfig};
use crate::scene::{MeshCache, Suite};

/// A goal: its wording, and whether (1-worker figure, 2-worker figure) meets it.
type Goal<'a> = Option<(&'a str, &'a dyn Fn(f64, f64) -> bool)>;

/// One measurement with 1 and with 2 workers.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub stage: String,
    pub measure: String,
    pub unit: String,
    pub jobs_1: f64,
    pub jobs_2: f64,
    /// The goal and whether it is met (by the 2-worker figure; per-core goals by the 1-worker one).
    pub goal: Option<String>,
    pub meets_goal: Option<bool>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub graspsim_version: String,
    pub quick: bool,
    pub scenes: usize,
    pub cpus: usize,
    pub rows: Vec<BenchRow>,
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{0}")]
    Setup(String),
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .expect("worker threads start")
}

/// One timed pass of a detector over the bench's images.
#[derive(Debug, Clone, Copy)]
struct LatencySample {
    median_ms: f64,
    p95_ms: f64,
    median_evaluations: f64,
    p95_evaluations: f64,
}

/// The nearest-rank percentile `p` (0–1) of `v`.
fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    // The smallest value with at least a fraction p of the sample at or below it.
    let rank = (p * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

/// What the benchmarks run on.
pub struct BenchInputs {
    pub suite: Suite,
    /// The pile suite, for the clearing loop's cost.
    pub pile: Suite,
    pub gripper: Gripper,
    pub model: Arc<Model>,
    pub cache: MeshCache,
}

impl BenchInputs {
    /// The bundled default suite, gripper and model, from the repository root.
    pub fn bundled(root: &Path) -> Result<BenchInputs, BenchError> {
        let e = |m: String| BenchError::Setup(m);
        let suite = Suite::load(&root.join("scenes/default.toml")).map_err(|x| e(x.to_string()))?;
        let pile = Suite::load(&root.join("scenes/pile.toml")).map_err(|x| e(x.to_string()))?;
        let cache = MeshCache::from_env();
        let gripper =
            Gripper::load(&suite.gripper_path(), &[], &cache).map_err(|x| e(x.to_string()))?;
        let model = Model::load(&root.join("models/graspingnet.safetensors"))
            .map_err(|x| e(x.to_string()))?;
        // The run rows judge against the suites' ground truth: a stale one is said here, with the
        // command that relabels it, not met half-way through the table.
        for s in [&suite, &pile] {
            let g = Gripper::load(&s.gripper_path(), &[], &cache).map_err(|x| e(x.to_string()))?;
            crate::label::truth::GroundTruth::load(s, &g).map_err(|x| e(x.to_string()))?;
        }
        Ok(BenchInputs {
            suite,
            pile,
            gripper,
            model: Arc::new(model),
            cache,
        })
    }
}

/// What a detector sees of a prepared scene.
fn detect_input(p: &Prepared) -> DetectInput<'_> {
    DetectInput::from_frame(&p.frame, "bench".into())
}

/// Runs every benchmark; `quick` uses fewer scenes and repetitions.
pub fn bench(
    inputs: &BenchInputs,
    quick: bool,
    say: &dyn Fn(&str),
) -> Result<BenchReport, BenchError> {
    let n_scenes = if quick { 4 } else { 16 };
    let suite = &inputs.suite;
    let gripper = &inputs.gripper;
    let model = &inputs.model;
    let scenes: Vec<_> = suite.scenes.iter().take(n_scenes).collect();
    say("settling and rendering the scenes");
    let prepared: Vec<Prepared> = scenes
        .par_iter()
        .map(|s| pipeline::prepare(suite, s, &inputs.cache, None))
        .collect::<Result<_, _>>()
        .map_err(|e| BenchError::Setup(e.to_string()))?;
    let camera = prepared[0].camera;
    let settings = DetectorSettings::new(camera.m_to_px(gripper.max_opening_m));
    let mut rows = Vec::new();
    let mut row =
        |stage: &str, measure: &str, unit: &str, f: &(dyn Fn(usize) -> f64 + Sync), goal: Goal| {
            say(&format!("{stage}: {measure}"));
            // Each figure after a first untimed round (caches, allocator, lazily built state).
            let measure_with = |n: usize| {
                pool(n).install(|| {
                    f(n);
                    f(n)
                })
            };
            let (a, b) = (measure_with(1), measure_with(2));
            rows.push(BenchRow {
                stage: stage.into(),
                measure: measure.into(),
                unit: unit.into(),
                jobs_1: a,
                jobs_2: b,
                goal: goal.map(|g| g.0.to_string()),
                meets_goal: goal.map(|g| (g.1)(a, b)),
            });
        };

    // Render: one frame at a time, its rows split over the pool.
    let reps = if quick { 5 } else { 20 };
    let render_ms = |_: usize| {
        let t = Instant::now();
        for _ in 0..reps {
            for p in &prepared {
                std::hint::black_box(crate::render::render(
                    &p.world,
                    &camera,
                    &suite.spec.render,
                    suite.spec.camera.noise.as_ref(),
                    1,
                ));
            }
        }
        t.elapsed().as_secs_f64() * 1000.0 / (reps * prepared.len()) as f64
    };
    row(
        "render",
        "224×224 RGB-D frame",
        "ms",
        &render_ms,
        Some(("≤ 5 ms on 2 cores", &|_, v| v <= 5.0)),
    );

    // The CNN on batches of 256 random patches.
    let per = model.channels.count() * PATCH * PATCH;
    let batch = 256;
    let patches: Vec<f32> = {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        (0..batch * per)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect()
    };
    let cnn = |reference: bool, batches: usize| {
        let t = Instant::now();
        for _ in 0..batches {
            let p = if reference {
                model.probabilities_reference(&patches, batch)
            } else {
                model.probabilities(&patches, batch)
            };
            std::hint::black_box(p.expect("the model runs"));
        }
        (batches * batch) as f64 / t.elapsed().as_secs_f64()
    };
    let nb = if quick { 8 } else { 40 };
    row(
        "cnn",
        "patches/s, reference (candle)",
        "1/s",
        &|_| cnn(true, nb / 4 + 1),
        None,
    );
    row(
        "cnn",
        "patches/s, fast path",
        "1/s",
        &|_| cnn(false, nb),
        Some(("≥ 8000/s on 2 cores", &|_, v| v >= 8000.0)),
    );

    // Detection per image: each worker its own detector, images shared out. The median and the
    // p95 rows (and the evaluations) come from one timed sample per worker count: measured
    // separately, the p95 of one sample fell below the median of another on `--quick`.
    let detect_sample = |name: &str| {
        let mut sample: Vec<(f64, f64)> = prepared
            .par_iter()
            .map_init(
                || detect::by_name(name, Some(model.clone()), &settings).expect("known detector"),
                |det, p| {
                    let input = detect_input(p);
                    let s = Instant::now();
                    let d = det.detect(&input, 1, 0).expect("detection runs");
                    (s.elapsed().as_secs_f64() * 1000.0, d.evaluations as f64)
                },
            )
            .collect();
        let mut ms: Vec<f64> = sample.iter().map(|s| s.0).collect();
        let mut evals: Vec<f64> = sample.drain(..).map(|s| s.1).collect();
        LatencySample {
            median_ms: percentile(&mut ms, 0.5),
            p95_ms: percentile(&mut ms, 0.95),
            median_evaluations: percentile(&mut evals, 0.5),
            p95_evaluations: percentile(&mut evals, 0.95),
        }
    };
    for name in ["pso-cnn", "grid-cnn"] {
        let goal: Goal =
            (name == "pso-cnn").then_some(("≤ 50 ms median on 2 cores", &|_, v| v <= 50.0));
        // By worker count, the timed sample the median row took (its second call).
        let samples = std::sync::Mutex::new([None::<LatencySample>; 3]);
        row(
            "detect",
            &format!("{name} median per image"),
            "ms",
            &|n| {
                let s = detect_sample(name);
                samples.lock().expect("never poisoned")[n.min(2)] = Some(s);
                s.median_ms
            },
            goal,
        );
        let samples = samples.into_inner().expect("never poisoned");
        let of = |n: usize| samples[n.min(2)].expect("the median row measured it");
        row(
            "detect",
            &format!("{name} p95 per image"),
            "ms",
            &|n| of(n).p95_ms,
            None,
        );
        row(
            "detect",
            &format!("{name} CNN evaluations, median"),
            "",
            &|n| of(n).median_evaluations,
            None,
        );
        row(
            "detect",
            &format!("{name} CNN evaluations, p95"),
            "",
            &|n| of(n).p95_evaluations,
            None,
        );
    }

    // Physics: the top antipodal grasp of each scene, executed on copies of the settled world.
    let grasps: Vec<GraspPose> = prepared
        .iter()
        .map(|p| {
            let mut det = detect::by_name("antipodal", None, &settings).expect("known detector");
            let input = detect_input(p);
            let g = det.detect(&input, 1, 0).expect("detection runs").grasps;
            p.frame.grasp_pose(
                &g.first()
                    .copied()
                    .unwrap_or(crate::grasp::Grasp::new(112.0, 112.0, 0.0, 20.0, 60.0)),
            )
        })
        .collect();
    let trial_reps = if quick { 1 } else { 3 };
    let trials = |_: usize| {
        let t = Instant::now();
        let n: usize = (0..trial_reps)
            .map(|_| {
                prepared
                    .par_iter()
                    .zip(&grasps)
                    .map(|(p, g)| {
                        std::hint::black_box(pipeline::execute(p, gripper, g, &suite.spec.trial));
                        1
                    })
                    .sum::<usize>()
            })
            .sum();
        n as f64 / t.elapsed().as_secs_f64()
    };
    row(
        "physics",
        "trials/s (default protocol)",
        "1/s",
        &trials,
        Some(("≥ 40/s per core", &|one, _| one >= 40.0)),
    );

    // Labelling: candidates executed per second on the first scenes.
    let label_scenes = if quick { 1 } else { 2 };
    let candidates = 32;
    let label_rate = |_: usize| {
        let settings = LabelSettings::new(candidates, suite.spec.seed);
        let bar = crate::util::Silent;
        let t = Instant::now();
        for (s, p) in scenes.iter().zip(&prepared).take(label_scenes) {
            std::hint::black_box(label::label_scene(suite, s, p, gripper, &settings, &bar));
        }
        (label_scenes * candidates) as f64 / t.elapsed().as_secs_f64()
    };
    row("label", "candidates/s", "1/s", &label_rate, None);

    // The main job end to end (settle, render, detect, trial, judge), without the recording.
    let mut sub = suite.clone();
    sub.scenes.truncate(n_scenes);
    let cfg = RunConfig {
        detector: "pso-cnn".into(),
        top_k: 1,
        seed: 0,
        ..RunConfig::default()
    };
    let run_rate = |_: usize| {
        let bar = crate::util::Silent;
        let t = Instant::now();
        let out = run::run_suite(
            &sub,
            gripper,
            Some(model.clone()),
            &cfg,
            &inputs.cache,
            &bar,
            None,
        )
        .expect("the default suite runs");
        out.results.len() as f64 / t.elapsed().as_secs_f64()
    };
    row("run", "scenes/s (pso-cnn, top-1)", "1/s", &run_rate, None);

    // Success as a probability: 16 samples per grasp share the settled scene and the detection,
    // so they cost 15 more trials, not 15 more scenes.
    let sampled_cfg = RunConfig {
        sampling: Some(crate::trial::uncertainty::Sampling::new(
            crate::trial::uncertainty::preset("typical").expect("a preset"),
            16,
            crate::trial::uncertainty::ROBUST_THRESHOLD,
        )),
        ..cfg.clone()
    };
    let sampled_ratio = |_: usize| {
        let time = |cfg: &RunConfig| {
            let t = Instant::now();
            let m = Some(model.clone());
            run::run_suite(
                &sub,
                gripper,
                m,
                cfg,
                &inputs.cache,
                &crate::util::Silent,
                None,
            )
            .expect("the default suite runs");
            t.elapsed().as_secs_f64()
        };
        time(&sampled_cfg) / time(&cfg)
    };
    let twelve_times: &dyn Fn(f64, f64) -> bool = &|_, two| two <= 12.0;
    row(
        "run",
        "16 samples (typical) ÷ nominal time",
        "x",
        &sampled_ratio,
        Some(("≤ 12× on 2 cores", twelve_times)),
    );

    // Clearing piles: every attempt's render, detection, trial and re-settle.
    let mut piles = inputs.pile.clone();
    piles.scenes.truncate(if quick { 2 } else { 6 });
    let clear_rate = |_: usize| {
        let t = Instant::now();
        let out = run::run_suite(
            &piles,
            gripper,
            Some(model.clone()),
            &cfg,
            &inputs.cache,
            &crate::util::Silent,
            None,
        )
        .expect("the pile suite runs");
        out.results.len() as f64 / t.elapsed().as_secs_f64()
    };
    let forty_in_a_minute: &dyn Fn(f64, f64) -> bool = &|_, two| two * 60.0 >= 40.0;
    row(
        "clear",
        "pile rounds/s (pso-cnn, 5 objects)",
        "1/s",
        &clear_rate,
        Some(("40 rounds in ≤ 60 s", forty_in_a_minute)),
    );

    Ok(BenchReport {
        graspsim_version: crate::VERSION.into(),
        quick,
        scenes: n_scenes,
        cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        rows,
    })
}

impl BenchReport {
    pub fn table(&self) -> String {
        let mut s = format!(
            "graspsim bench{} on {} CPU(s), {} scenes of the default suite\n",
            if self.quick { " --quick" } else { "" },
            self.cpus,
            self.scenes
        );
        s += &format!(
            "{:<8} {:<34} {:>11} {:>11}  {}\n",
            "stage", "measure", "--jobs 1", "--jobs 2", "goal"
        );
        for r in &self.rows {
            let fmt = |v: f64| match r.unit.as_str() {
                "ms" => format!("{v:.2} ms"),
                "1/s" => format!("{v:.1}/s"),
                "x" => format!("{v:.1}×"),
                _ => format!("{v:.0}"),
            };
            let goal = match (&r.goal, r.meets_goal) {
                (Some(g), Some(true)) => format!("{g}: met"),
                (Some(g), _) => format!("{g}: NOT met"),
                _ => String::new(),
            };
            s += &format!(
                "{:<8} {:<34} {:>11} {:>11}  {}\n",
                r.stage,
                r.measure,
                fmt(r.jobs_1),
                fmt(r.jobs_2),
                goal
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::percentile;

    #[test]
    fn percentiles_are_nearest_rank_and_ordered() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(percentile(&mut v, 0.5), 50.0);
        assert_eq!(percentile(&mut v, 0.95), 95.0);
        assert_eq!(percentile(&mut v, 1.0), 100.0);
        assert_eq!(percentile(&mut v, 0.0), 1.0);
        // Four images, as `--quick` times: the median is the second, the p95 the largest.
        let mut four = vec![7.0, 512.0, 3.0, 9.0];
        assert_eq!(percentile(&mut four, 0.5), 7.0);
        assert_eq!(percentile(&mut four, 0.95), 512.0);
        assert!(percentile(&mut [], 0.5).is_nan());
    }
}
