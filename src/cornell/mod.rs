//! Cornell-format grasp datasets: a folder of `pcdNNNNr.png` (RGB), `pcdNNNNcpos.txt` and
//! `pcdNNNNcneg.txt` (four `x y` lines per rectangle, first edge = opening), optional depth as
//! `pcdNNNNd.tiff` (32-bit float metres, as ggcnn/GR-ConvNet tooling writes) or our own 16-bit
//! `pcdNNNNd.png` (0.1 mm), and our `pcdNNNN.scene.json` beside each labelled scene.
//!
//! The real Cornell files hold some rectangles with `NaN` corners; those are skipped with a
//! warning, as the field's loaders do. Any other malformed line is an error naming file and line.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::RgbImage;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::grasp::Grasp;
use crate::util::write_atomic;

/// The manifest `label` writes first into its output folder. A folder with one is a labelling
/// output: its samples count only once their `scene.json` (written last) exists.
pub const MANIFEST: &str = "label.json";

#[derive(Debug, thiserror::Error)]
pub enum CornellError {
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Image(#[from] crate::image_io::ImageIoError),
}

/// Rectangles read from one file, and how many were skipped for NaN corners.
#[derive(Debug, Clone, Default)]
pub struct Rectangles {
    pub grasps: Vec<Grasp>,
    pub skipped_nan: usize,
}

/// Parses a Cornell rectangle file's text. `path` is for messages.
pub fn parse_rectangles(text: &str, path: &Path) -> Result<Rectangles, CornellError> {
    let parse_err = |line: usize, message: String| CornellError::Parse {
        path: path.into(),
        line,
        message,
    };
    let mut points: Vec<(usize, [f32; 2])> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let mut it = line.split_whitespace();
        let mut num = |what: &str| -> Result<f32, CornellError> {
            let tok = it.next().ok_or_else(|| {
                parse_err(i + 1, format!("expected two numbers `x y`, got {line:?}"))
            })?;
            tok.parse::<f32>()
                .map_err(|_| parse_err(i + 1, format!("{what} is not a number: {tok:?}")))
        };
        let x = num("x")?;
        let y = num("y")?;
        if it.next().is_some() {
            return Err(parse_err(
                i + 1,
                format!("expected two numbers `x y`, got {line:?}"),
            ));
        }
        points.push((i + 1, [x, y]));
    }
    if points.len() % 4 != 0 {
        return Err(CornellError::Invalid {
            path: path.into(),
            message: format!(
                "{} corner lines is not a multiple of 4 (each rectangle has 4 corners); the last rectangle starts at line {}",
                points.len(),
                points[points.len() / 4 * 4].0
            ),
        });
    }
    let mut out = Rectangles::default();
    for chunk in points.chunks_exact(4) {
        let corners = [chunk[0].1, chunk[1].1, chunk[2].1, chunk[3].1];
        match Grasp::from_corners(&corners) {
            Some(g) => out.grasps.push(g),
            None if corners.iter().flatten().any(|v| v.is_nan()) => out.skipped_nan += 1,
            None => {
                return Err(parse_err(
                    chunk[0].0,
                    "degenerate rectangle (zero width or height, or infinite corner)".into(),
                ))
            }
        }
    }
    Ok(out)
}

/// Reads a rectangle file; NaN rectangles are skipped with a warning.
pub fn read_rectangles(path: &Path) -> Result<Rectangles, CornellError> {
    let text = std::fs::read_to_string(path).map_err(|e| CornellError::Io {
        path: path.into(),
        source: e,
    })?;
    let r = parse_rectangles(&text, path)?;
    if r.skipped_nan > 0 {
        tracing::warn!(
            "{}: skipped {} rectangle(s) with NaN corners",
            path.display(),
            r.skipped_nan
        );
    }
    Ok(r)
}

/// Rectangle file text: four `x y` lines per rectangle, Cornell's corner order.
pub fn format_rectangles(grasps: &[Grasp]) -> String {
    let mut s = String::new();
    for g in grasps {
        for c in g.corners() {
            s.push_str(&format!("{:.2} {:.2}\n", c[0], c[1]));
        }
    }
    s
}

/// One image of a dataset.
#[derive(Debug, Clone)]
pub struct Sample {
    /// The stem shared by the sample's files, e.g. `pcd0100`.
    pub id: String,
    /// The RGB file name, e.g. `pcd0100r.png`: how predictions refer to the image.
    pub image: String,
    pub rgb_path: PathBuf,
    pub positives: Vec<Grasp>,
    pub negatives: Vec<Grasp>,
    pub depth_path: Option<PathBuf>,
    /// The object (or scene family) this image shows, for object-wise splits.
    pub group: Option<String>,
    /// The camera's height above the table, where the sample records it (ours do; Cornell's
    /// depth is relative to no known camera).
    pub camera_height_m: Option<f32>,
    pub number: u32,
}

impl Sample {
    pub fn load_rgb(&self) -> Result<RgbImage, CornellError> {
        Ok(crate::image_io::read_rgb(&self.rgb_path)?)
    }

    /// Depth in metres, row-major, if the sample has a depth file.
    pub fn load_depth(&self) -> Result<Option<(u32, u32, Vec<f32>)>, CornellError> {
        self.depth_path
            .as_deref()
            .map(|p| crate::image_io::read_depth(p).map_err(CornellError::from))
            .transpose()
    }
}

/// What `label` stores beside a scene; `group` drives object-wise splits, the camera's height
/// turns depth into height above the table.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SceneInfo {
    #[serde(default)]
    pub group: Option<String>,
    #[serde(default)]
    pub camera: Option<CameraHeight>,
}

/// The part of a scene's camera that depth needs.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct CameraHeight {
    pub height_m: f32,
}

/// A Cornell-format folder.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub dir: PathBuf,
    pub samples: Vec<Sample>,
}

/// The number in a `pcdNNNNr.png` name.
fn sample_number(name: &str) -> Option<u32> {
    let digits = name.strip_prefix("pcd")?.strip_suffix("r.png")?;
    (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())?
}

impl Dataset {
    /// Reads every `pcdNNNNr.png` in `dir` with its rectangle files. A sample needs its
    /// `cpos.txt`; `cneg.txt`, depth and `scene.json` are optional.
    pub fn open(dir: &Path) -> Result<Dataset, CornellError> {
        let entries = std::fs::read_dir(dir).map_err(|e| CornellError::Io {
            path: dir.into(),
            source: e,
        })?;
        let mut numbered: Vec<(u32, String)> = Vec::new();
        for e in entries {
            let e = e.map_err(|e| CornellError::Io {
                path: dir.into(),
                source: e,
            })?;
            let name = e.file_name().to_string_lossy().to_string();
            if let Some(n) = sample_number(&name) {
                numbered.push((n, name));
            }
        }
        if numbered.is_empty() {
            return Err(CornellError::Invalid {
                path: dir.into(),
                message: "no Cornell images (pcdNNNNr.png) in this folder".into(),
            });
        }
        numbered.sort();
        // In a folder `label` wrote, a sample is complete once its scene.json (written last)
        // exists; the rest are what an interrupted run left.
        let labelled = dir.join(MANIFEST).is_file();
        let mut samples = Vec::with_capacity(numbered.len());
        for (number, image) in numbered {
            let id = image.trim_end_matches("r.png").to_string();
            if labelled && !dir.join(format!("{id}.scene.json")).is_file() {
                tracing::warn!(
                    "{}: {id} is incomplete (labelling was interrupted); skipped",
                    dir.display()
                );
                continue;
            }
            let pos_path = dir.join(format!("{id}cpos.txt"));
            if !pos_path.is_file() {
                return Err(CornellError::Invalid {
                    path: pos_path,
                    message: format!(
                        "missing: every image needs its positive rectangles ({image} has none)"
                    ),
                });
            }
            let positives = read_rectangles(&pos_path)?.grasps;
            if positives.is_empty() {
                // Physics labelling can find no grasp that holds (an object too wide for the
                // gripper); such an image stays, and no prediction on it can be correct.
                tracing::warn!("{}: no positive rectangles", pos_path.display());
            }
            let neg_path = dir.join(format!("{id}cneg.txt"));
            let negatives = if neg_path.is_file() {
                read_rectangles(&neg_path)?.grasps
            } else {
                Vec::new()
            };
            let depth_path = ["d.tiff", "d.tif", "d.png"]
                .iter()
                .map(|s| dir.join(format!("{id}{s}")))
                .find(|p| p.is_file());
            let info_path = dir.join(format!("{id}.scene.json"));
            let info = if info_path.is_file() {
                let text = std::fs::read_to_string(&info_path).map_err(|e| CornellError::Io {
                    path: info_path.clone(),
                    source: e,
                })?;
                serde_json::from_str::<SceneInfo>(&text).map_err(|e| CornellError::Invalid {
                    path: info_path.clone(),
                    message: format!("malformed JSON: {e}"),
                })?
            } else {
                SceneInfo::default()
            };
            samples.push(Sample {
                rgb_path: dir.join(&image),
                id,
                image,
                positives,
                negatives,
                depth_path,
                group: info.group,
                camera_height_m: info.camera.map(|c| c.height_m),
                number,
            });
        }
        if samples.is_empty() {
            return Err(CornellError::Invalid {
                path: dir.into(),
                message: "no complete samples: labelling was interrupted before any scene finished"
                    .into(),
            });
        }
        Ok(Dataset {
            dir: dir.into(),
            samples,
        })
    }

    pub fn find(&self, image: &str) -> Option<usize> {
        self.samples
            .iter()
            .position(|s| s.image == image || s.id == image)
    }

    /// Indices of the test fold and of the rest (training), sorted.
    pub fn split(&self, split: &Split) -> Result<(Vec<usize>, Vec<usize>), CornellError> {
        if split.folds < 2 || split.fold >= split.folds {
            return Err(CornellError::Invalid {
                path: self.dir.clone(),
                message: format!(
                    "a split needs folds ≥ 2 and 0 ≤ fold < folds, got fold {} of {}",
                    split.fold, split.folds
                ),
            });
        }
        let n = self.samples.len();
        // A fixed shuffle: folds must not depend on anything but the dataset.
        let mut rng = ChaCha8Rng::seed_from_u64(0x6772_6173_7073_696d);
        let fold_of: Vec<usize> = match split.kind {
            SplitKind::Image => {
                let mut order: Vec<usize> = (0..n).collect();
                order.shuffle(&mut rng);
                let mut f = vec![0; n];
                for (rank, &i) in order.iter().enumerate() {
                    f[i] = rank % split.folds;
                }
                f
            }
            SplitKind::Object => {
                if self.samples.iter().all(|s| s.group.is_some()) {
                    let mut groups: BTreeMap<&str, usize> = BTreeMap::new();
                    for s in &self.samples {
                        let next = groups.len();
                        groups
                            .entry(s.group.as_deref().unwrap_or_default())
                            .or_insert(next);
                    }
                    let mut names: Vec<&str> = groups.keys().copied().collect();
                    names.shuffle(&mut rng);
                    let fold: BTreeMap<&str, usize> = names
                        .iter()
                        .enumerate()
                        .map(|(r, g)| (*g, r % split.folds))
                        .collect();
                    self.samples
                        .iter()
                        .map(|s| fold[s.group.as_deref().unwrap_or_default()])
                        .collect()
                } else {
                    // Cornell numbers the images of one object consecutively: contiguous blocks
                    // keep an object's images together (but at block edges).
                    (0..n).map(|i| i * split.folds / n).collect()
                }
            }
        };
        let test = (0..n).filter(|&i| fold_of[i] == split.fold).collect();
        let train = (0..n).filter(|&i| fold_of[i] != split.fold).collect();
        Ok((test, train))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitKind {
    /// Images shuffled into folds.
    Image,
    /// All images of one object in the same fold.
    Object,
}

impl std::str::FromStr for SplitKind {
    type Err = String;
    fn from_str(s: &str) -> Result<SplitKind, String> {
        match s {
            "image" => Ok(SplitKind::Image),
            "object" => Ok(SplitKind::Object),
            _ => Err(format!("unknown split {s:?}: use image or object")),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    pub kind: SplitKind,
    pub folds: usize,
    pub fold: usize,
}

/// What one written sample consists of.
pub struct SampleData<'a> {
    pub rgb: &'a RgbImage,
    pub depth_m: Option<&'a [f32]>,
    pub positives: &'a [Grasp],
    pub negatives: &'a [Grasp],
    /// Written as `pcdNNNN.scene.json` when given.
    pub scene_json: Option<&'a str>,
}

/// Writes sample `number` into `dir`. Every file is written atomically, and `scene.json` last, so
/// a sample with a `scene.json` is complete.
pub fn write_sample(dir: &Path, number: u32, data: &SampleData) -> Result<(), CornellError> {
    let id = format!("pcd{number:04}");
    let w = |name: String, bytes: &[u8]| {
        let path = dir.join(name);
        write_atomic(&path, bytes).map_err(|e| CornellError::Write { path, source: e })
    };
    let mut png = Cursor::new(Vec::new());
    data.rgb
        .write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| CornellError::Invalid {
            path: dir.join(format!("{id}r.png")),
            message: e.to_string(),
        })?;
    w(format!("{id}r.png"), png.get_ref())?;
    w(
        format!("{id}cpos.txt"),
        format_rectangles(data.positives).as_bytes(),
    )?;
    w(
        format!("{id}cneg.txt"),
        format_rectangles(data.negatives).as_bytes(),
    )?;
    if let Some(d) = data.depth_m {
        let path = dir.join(format!("{id}d.tiff"));
        let tiff =
            crate::image_io::depth_tiff_bytes(data.rgb.width(), data.rgb.height(), d, &path)?;
        w(format!("{id}d.tiff"), &tiff)?;
    }
    if let Some(j) = data.scene_json {
        w(format!("{id}.scene.json"), j.as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Rectangles, CornellError> {
        parse_rectangles(text, Path::new("pcd0001cpos.txt"))
    }

    #[test]
    fn reads_rectangles_and_skips_nan_ones() {
        let text = "10 10\n30 10\n30 20\n10 20\nNaN NaN\nNaN NaN\n1 1\n2 2\n";
        let r = parse(text).unwrap();
        assert_eq!((r.grasps.len(), r.skipped_nan), (1, 1));
        let g = r.grasps[0];
        assert!(
            (g.x - 20.0).abs() < 1e-5 && (g.w - 20.0).abs() < 1e-5 && (g.h - 10.0).abs() < 1e-5
        );
    }

    #[test]
    fn malformed_files_name_the_line() {
        let e = parse("1 2\n3 4\n5 x\n7 8\n").unwrap_err().to_string();
        assert!(
            e.contains("pcd0001cpos.txt:3") && e.contains("not a number"),
            "{e}"
        );
        let e = parse("1 2\n3 4\n5 6\n").unwrap_err().to_string();
        assert!(e.contains("not a multiple of 4"), "{e}");
        let e = parse("1 2 3\n").unwrap_err().to_string();
        assert!(e.contains(":1:"), "{e}");
        assert!(parse("").unwrap().grasps.is_empty());
    }

    #[test]
    fn written_rectangles_read_back() {
        let gs = [
            Grasp::new(50.0, 60.0, 35.0, 15.0, 40.0),
            Grasp::new(10.0, 12.0, -80.0, 8.0, 20.0),
        ];
        let back = parse(&format_rectangles(&gs)).unwrap().grasps;
        for (a, b) in gs.iter().zip(&back) {
            assert!(
                (a.x - b.x).abs() < 0.01
                    && (a.w - b.w).abs() < 0.02
                    && crate::grasp::angle_diff_deg(a.theta_deg, b.theta_deg) < 0.1
            );
        }
    }

    fn toy_dataset(dir: &Path, groups: &[Option<&str>]) -> Dataset {
        let rgb = RgbImage::new(8, 6);
        let depth: Vec<f32> = (0..48).map(|i| i as f32 * 0.001).collect();
        let pos = [Grasp::new(4.0, 3.0, 10.0, 2.0, 4.0)];
        for (n, g) in groups.iter().enumerate() {
            let json = g.map(|g| format!("{{\"group\": \"{g}\"}}"));
            let data = SampleData {
                rgb: &rgb,
                depth_m: Some(&depth),
                positives: &pos,
                negatives: &pos,
                scene_json: json.as_deref(),
            };
            write_sample(dir, n as u32 * 2 + 100, &data).unwrap();
        }
        Dataset::open(dir).unwrap()
    }

    #[test]
    fn written_samples_read_back_with_depth() {
        let dir = tempfile::tempdir().unwrap();
        let ds = toy_dataset(dir.path(), &[None, None]);
        assert_eq!(ds.samples.len(), 2);
        assert_eq!(ds.samples[1].image, "pcd0102r.png");
        assert_eq!(
            (ds.samples[0].positives.len(), ds.samples[0].negatives.len()),
            (1, 1)
        );
        let (w, h, d) = ds.samples[0].load_depth().unwrap().unwrap();
        assert_eq!((w, h), (8, 6));
        assert!((d[47] - 0.047).abs() < 1e-7);
        assert_eq!(ds.samples[0].load_rgb().unwrap().dimensions(), (8, 6));
    }

    #[test]
    fn object_wise_splits_keep_a_group_in_one_fold() {
        let dir = tempfile::tempdir().unwrap();
        let names = ["a", "a", "b", "c", "c", "c", "d", "e", "e", "f"];
        let ds = toy_dataset(dir.path(), &names.map(Some));
        let mut seen_test = vec![0; ds.samples.len()];
        for fold in 0..5 {
            let (test, train) = ds
                .split(&Split {
                    kind: SplitKind::Object,
                    folds: 5,
                    fold,
                })
                .unwrap();
            assert_eq!(test.len() + train.len(), ds.samples.len());
            for &i in &test {
                seen_test[i] += 1;
                let g = &ds.samples[i].group;
                assert!(
                    train.iter().all(|&j| &ds.samples[j].group != g),
                    "group {g:?} on both sides of fold {fold}"
                );
            }
        }
        assert!(
            seen_test.iter().all(|&n| n == 1),
            "each image is tested exactly once: {seen_test:?}"
        );
        // Image-wise: every image in exactly one test fold, folds near-equal.
        let sizes: Vec<usize> = (0..5)
            .map(|fold| {
                ds.split(&Split {
                    kind: SplitKind::Image,
                    folds: 5,
                    fold,
                })
                .unwrap()
                .0
                .len()
            })
            .collect();
        assert_eq!(sizes, vec![2; 5]);
        assert!(ds
            .split(&Split {
                kind: SplitKind::Image,
                folds: 5,
                fold: 5
            })
            .is_err());
    }

    #[test]
    fn object_wise_without_groups_uses_contiguous_numbering() {
        let dir = tempfile::tempdir().unwrap();
        let ds = toy_dataset(dir.path(), &[None; 10]);
        let (test, _) = ds
            .split(&Split {
                kind: SplitKind::Object,
                folds: 5,
                fold: 1,
            })
            .unwrap();
        assert_eq!(test, vec![2, 3]);
    }
}
