//! Small helpers shared by every stage.

use std::fs;
use std::io::{self, Write};
use std::path::Path;

/// Writes `bytes` to `path` whole or not at all: a temporary file in the same folder, synced,
/// then renamed over the target, so a crash never leaves a half-written file under the real name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Logs a warning about an input file once per process: a suite builds the same object's world
/// for every scene and trial, and one line a file is what a reader can use.
pub fn warn_once(message: &str) {
    use std::collections::HashSet;
    use std::sync::{Mutex, OnceLock};
    static SAID: OnceLock<Mutex<HashSet<String>>> = OnceLock::new();
    let mut said = SAID
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if said.insert(message.to_string()) {
        tracing::warn!("{message}");
    }
}

/// SHA-256 of some bytes as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    format!("{:x}", Sha256::digest(bytes))
}

/// The git commit of the working folder, if it is a repository (recorded in outputs).
pub fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Now, as an RFC 3339 timestamp (UTC).
pub fn now_rfc3339() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// Where long work reports how far it has come. The library only counts; the command line draws
/// the bar (or prints nothing).
pub trait Progress: Sync {
    /// The number of units the work has (may be set again once known better).
    fn set_length(&self, units: u64);
    fn inc(&self, units: u64);
    /// A line for the user, printed so that the bar is not torn.
    fn say(&self, line: String);
}

/// Progress that goes nowhere (tests, benchmarks, nested work).
pub struct Silent;

impl Progress for Silent {
    fn set_length(&self, _: u64) {}
    fn inc(&self, _: u64) {}
    fn say(&self, _: String) {}
}

/// The command line's progress bar on stderr, with rate and ETA; hidden when stderr is not a
/// terminal (its lines then go to stderr as they are). Cleared when dropped.
pub struct TerminalBar(indicatif::ProgressBar);

impl TerminalBar {
    pub fn new(unit: &str) -> TerminalBar {
        let bar = indicatif::ProgressBar::new(0);
        let style = indicatif::ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{per_sec}}, ETA {{eta}})"
        ))
        .expect("a valid template")
        .progress_chars("=> ");
        bar.set_style(style);
        TerminalBar(bar)
    }
}

impl Progress for TerminalBar {
    fn set_length(&self, units: u64) {
        self.0.set_length(units);
    }
    fn inc(&self, units: u64) {
        self.0.inc(units);
    }
    fn say(&self, line: String) {
        if self.0.is_hidden() {
            eprintln!("{line}");
        } else {
            self.0.println(line);
        }
    }
}

impl Drop for TerminalBar {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// True once the user asked to stop (Ctrl-C): long loops finish the item in hand and stop.
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed)
}

/// Asks long loops to stop (what the Ctrl-C handler calls).
pub fn interrupt() {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Forgets an earlier [`interrupt`], for a process that goes on after an interrupted job (the
/// Python package's: the interpreter outlives a run stopped by Ctrl-C).
pub fn clear_interrupt() {
    INTERRUPTED.store(false, std::sync::atomic::Ordering::Relaxed);
}

/// SplitMix64: derives independent seeds from (suite seed, scene, generator).
pub fn mix_seed(a: u64, b: u64) -> u64 {
    let mut z = a ^ b
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The first Ctrl-C lets the scenes in hand finish and the run report them (and close its
/// recording); a second one quits at once.
pub fn stop_on_ctrl_c() {
    let result = ctrlc::set_handler(|| {
        if interrupted() {
            eprintln!("\nstopped");
            std::process::exit(130);
        }
        interrupt();
        eprintln!("\nstopping after the scenes in hand (Ctrl-C again to quit now)");
    });
    if let Err(e) = result {
        tracing::warn!("cannot catch Ctrl-C: {e}");
    }
}
