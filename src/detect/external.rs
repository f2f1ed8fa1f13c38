//! A detector in another process, in any language: one JSON line per image on its stdin, one JSON
//! line of grasps back on its stdout. Request:
//! `{"image": ID, "rgb": PATH, "depth": PATH|null, "camera": {...}|null, "top_k": K}`;
//! answer: `{"grasps": [{"x":…, "y":…, "theta_deg":…, "h":…, "w":…, "score":…}, …]}` (best first).
//! A process that is slow, dies or answers something else is an error, never a hang.

use std::io::{BufRead, BufReader, Write};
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
        format!("answered something that is not {{\"grasps\": [...]}} ({e}): {shown:?}")
    })?;
    let mut grasps: Vec<Grasp> = parsed
        .grasps
        .into_iter()
        .map(|g| {
            let mut n = Grasp::new(g.x, g.y, g.theta_deg, g.h, g.w);
            n.score = g.score;
            n
        })
        .collect();
    if let Some(bad) = grasps
        .iter()
        .find(|g| !g.is_finite() || g.w <= 0.0 || g.h <= 0.0)
    {
        return Err(format!("answered an invalid rectangle {bad:?}"));
    }
    grasps.truncate(k.max(1));
    Ok(grasps)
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
        let (rgb, depth) =
            super::ensure_files(input, r.scratch.path()).map_err(|e| DetectError::External {
                command: self.command.clone(),
                message: format!("cannot write the image for it: {e}"),
            })?;
        let request = serde_json::json!({
            "image": input.id,
            "rgb": rgb,
            "depth": depth,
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
