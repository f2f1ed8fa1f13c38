//! A detector in another process, in any language: one JSON line per image on its stdin, one JSON
//! line of grasps back on its stdout. Request:
//! `{"image": ID, "rgb": PATH, "depth": PATH|null, "camera": {...}|null, "top_k": K}`;
//! answer: `{"grasps": [{"x":…, "y":…, "theta_deg":…, "h":…, "w":…, "score":…}, …]}` (best first).
//! A process that is slow, dies or answers something else is an error, never a hang.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use serde::Deserialize;

use super::{DetectError, DetectInput, Detection, Detector};
use crate::grasp::Grasp;

struct Running {
    child: Child,
    stdin: ChildStdin,
    lines: Receiver<std::io::Result<String>>,
    scratch: tempfile::TempDir,
}

/// The longest answer line read from an external detector; a longer one is an error, not an
/// ever-growing buffer.
pub const MAX_ANSWER_BYTES: u64 = 16 << 20;

/// One line without its newline; `None` at the end of the stream.
fn read_line_limited(r: &mut impl BufRead, limit: u64) -> std::io::Result<Option<String>> {
    let mut buf = Vec::new();
    let n = std::io::Read::take(&mut *r, limit + 1).read_until(b'\n', &mut buf)?;
    if n == 0 {
        return Ok(None);
    }
    if buf.last() == Some(&b'\n') {
        buf.pop();
    } else if n as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("an answer line longer than {} MiB", limit >> 20),
        ));
    }
    String::from_utf8(buf).map(Some).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "an answer that is not UTF-8",
        )
    })
}

/// Parses one answer line into at most `k` valid rectangles.
pub fn parse_answer(line: &str, k: usize) -> Result<Vec<Grasp>, String> {
    let parsed: Answer = serde_json::from_str(line).map_err(|e| {
        let shown: String = line.chars().take(120).collect();
        let non_finite = ["NaN", "Infinity"].iter().any(|w| line.contains(w));
        let hint = if non_finite {
            " (it holds NaN or Infinity, which JSON has no numbers for: Python's json.dumps writes \
             them for float('nan') and float('inf'); answer finite numbers)"
        } else if line.trim_start().starts_with('{') {
            ""
        } else {
            " (its own logging belongs on standard error: stdout carries only answers)"
        };
        format!("answered {shown:?}, which is not {{\"grasps\": [...]}} ({e}){hint}")
    })?;
    for (i, g) in parsed.grasps.iter().enumerate() {
        let problem =
            crate::grasp::rectangle_problem(g.x, g.y, ("theta_deg", g.theta_deg), g.h, g.w);
        if let Some(p) = problem {
            return Err(format!("answered rectangle {} with {p}", i + 1));
        }
    }
    let mut grasps: Vec<Grasp> = parsed
        .grasps
        .into_iter()
        .map(|g| {
            let mut n = Grasp::new(g.x, g.y, g.theta_deg, g.h, g.w);
            n.score = g.score;
            n
        })
        .collect();
    grasps.truncate(k.max(1));
    Ok(grasps)
}

/// The files a request names.
struct RequestFiles {
    rgb: PathBuf,
    /// A 16-bit PNG in 0.1 mm, or the file the depth came from.
    depth: Option<PathBuf>,
    /// The same depth as float32 metres in NumPy's own format, which `numpy.load` reads with
    /// no image library: the PNG's 0.1 mm steps and decoding are what a numpy-only detector
    /// would otherwise have to write itself.
    depth_npy: Option<PathBuf>,
}

/// Writes what an external detector reads that is not on disk yet.
fn request_files(input: &DetectInput, dir: &Path) -> std::io::Result<RequestFiles> {
    let rgb = match &input.rgb_path {
        Some(p) => p.clone(),
        None => {
            let p = dir.join(format!("{}.png", input.id));
            input
                .rgb
                .save(&p)
                .map_err(|e| std::io::Error::other(e.to_string()))?;
            p
        }
    };
    let (w, h) = (input.rgb.width(), input.rgb.height());
    // Nothing hit, or no reading: 0, as in the PNG.
    let metres = |z: f32| if z.is_finite() && z > 0.0 { z } else { 0.0 };
    let depth = match (&input.depth_path, input.depth) {
        (Some(p), _) => Some(p.clone()),
        (None, Some((d, _))) => {
            let p = dir.join(format!("{}-depth.png", input.id));
            let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w, h, |u, v| {
                let z = metres(d[(v * w + u) as usize]);
                image::Luma([(z * 10_000.0).round().clamp(0.0, 65_535.0) as u16])
            });
            img.save(&p)
                .map_err(|e| std::io::Error::other(e.to_string()))?;
            Some(p)
        }
        (None, None) => None,
    };
    let depth_npy = match input.depth {
        Some((d, _)) => {
            use npyz::WriterBuilder;
            let p = dir.join(format!("{}-depth.npy", input.id));
            let mut file = std::io::BufWriter::new(std::fs::File::create(&p)?);
            let mut writer = npyz::WriteOptions::new()
                .default_dtype()
                .shape(&[u64::from(h), u64::from(w)])
                .writer(&mut file)
                .begin_nd()?;
            writer.extend(d.iter().map(|&z| metres(z)))?;
            writer.finish()?;
            file.flush()?;
            Some(p)
        }
        None => None,
    };
    Ok(RequestFiles {
        rgb,
        depth,
        depth_npy,
    })
}

pub struct External {
    command: String,
    timeout: Duration,
    running: Option<Running>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Answer {
    grasps: Vec<Grasp>,
}

impl External {
    pub fn new(command: &str, timeout: Duration) -> External {
        External {
            command: command.to_string(),
            timeout,
            running: None,
        }
    }

    fn err(&self, message: impl Into<String>) -> DetectError {
        DetectError::External {
            command: self.command.clone(),
            message: message.into(),
        }
    }

    fn start(&mut self) -> Result<(), DetectError> {
        if self.running.is_some() {
            return Ok(());
        }
        let mut cmd = Command::new("sh");
        cmd.arg("-c")
            .arg(&self.command)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        // Its own process group, so that stopping it also stops what its shell started (a
        // script's `sleep` would otherwise outlive it holding our output pipes).
        #[cfg(unix)]
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        let mut child = cmd
            .spawn()
            .map_err(|e| self.err(format!("cannot start: {e}")))?;
        let stdin = child.stdin.take().expect("piped stdin");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = mpsc::channel();
        // A reader thread, so that waiting for an answer can time out.
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            loop {
                let line = read_line_limited(&mut reader, MAX_ANSWER_BYTES);
                let end = matches!(line, Ok(None) | Err(_));
                let sent = match line {
                    Ok(Some(l)) => tx.send(Ok(l)),
                    Ok(None) => break,
                    Err(e) => tx.send(Err(e)),
                };
                if sent.is_err() || end {
                    break;
                }
            }
        });
        let scratch =
            tempfile::tempdir().map_err(|e| self.err(format!("no scratch folder: {e}")))?;
        self.running = Some(Running {
            child,
            stdin,
            lines: rx,
            scratch,
        });
        Ok(())
    }

    fn stop(&mut self) {
        if let Some(mut r) = self.running.take() {
            #[cfg(unix)]
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", r.child.id())])
                .stderr(Stdio::null())
                .status();
            let _ = r.child.kill();
            let _ = r.child.wait();
        }
    }

    fn exit_note(&mut self) -> String {
        match self.running.as_mut().map(|r| r.child.try_wait()) {
            Some(Ok(Some(status))) => format!(" (it exited: {status})"),
            _ => String::new(),
        }
    }
}

impl Drop for External {
    fn drop(&mut self) {
        self.stop();
    }
}

impl Detector for External {
    fn name(&self) -> String {
        format!("external:{}", self.command)
    }

    fn detect(
        &mut self,
        input: &DetectInput,
        k: usize,
        _seed: u64,
    ) -> Result<Detection, DetectError> {
        let started = Instant::now();
        self.start()?;
        let r = self.running.as_mut().expect("started");
        let files = request_files(input, r.scratch.path()).map_err(|e| DetectError::External {
            command: self.command.clone(),
            message: format!("cannot write the image for it: {e}"),
        })?;
        let request = serde_json::json!({
            "image": input.id,
            "rgb": files.rgb,
            "depth": files.depth,
            "depth_npy": files.depth_npy,
            "camera": input.camera,
            "top_k": k,
        });
        let sent = writeln!(r.stdin, "{request}").and_then(|_| r.stdin.flush());
        if let Err(e) = sent {
            let note = self.exit_note();
            self.stop();
            return Err(self.err(format!("cannot send the request: {e}{note}")));
        }
        let answer = r.lines.recv_timeout(self.timeout);
        let line = match answer {
            Ok(Ok(line)) => line,
            Ok(Err(e)) => {
                self.stop();
                return Err(self.err(format!("reading its answer failed: {e}")));
            }
            Err(RecvTimeoutError::Timeout) => {
                self.stop();
                return Err(self.err(format!(
                    "no answer within {:.1} s for image {}; stopped it",
                    self.timeout.as_secs_f32(),
                    input.id
                )));
            }
            Err(RecvTimeoutError::Disconnected) => {
                // Give a process that just closed its output a moment to report its status.
                std::thread::sleep(Duration::from_millis(50));
                let note = self.exit_note();
                self.stop();
                return Err(self.err(format!("closed its output without answering{note}")));
            }
        };
        let grasps = parse_answer(&line, k).map_err(|m| self.err(m))?;
        Ok(Detection::since(started, grasps, 0, Vec::new()))
    }
}
