//! The Python package (python/) passes its own tests: pytest in python/tests, with the Python
//! that `GRASPSIM_PYTHON` names, where `.ci/run` installed it (`pip install ./python`). The CLI
//! built here is handed to them (`GRASPSIM_BIN`) so that they compare the package's reports
//! with the command line's.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::SystemTime;

/// The newest modification time of the Rust sources under `dir`.
fn newest_source(dir: &Path) -> SystemTime {
    let mut newest = SystemTime::UNIX_EPOCH;
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        let t = if p.is_dir() {
            newest_source(&p)
        } else if p.extension().is_some_and(|e| e == "rs") {
            entry.metadata().and_then(|m| m.modified()).unwrap()
        } else {
            continue;
        };
        newest = newest.max(t);
    }
    newest
}

#[test]
fn the_python_package_passes_its_tests() {
    let python = std::env::var("GRASPSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let found = Command::new(&python)
        .args([
            "-c",
            "import graspsim._graspsim as g, pytest; print(g.__file__)",
        ])
        .output();
    let extension = match found {
        Ok(o) if o.status.success() => String::from_utf8(o.stdout).unwrap().trim().to_string(),
        _ => {
            assert!(
                std::env::var("CI").is_err(),
                "CI must install the Python package and pytest into GRASPSIM_PYTHON's venv \
                 (.ci/run: pip install ./python pytest)"
            );
            common::skipped(
                "no Python with the graspsim package and pytest: its tests are left to CI",
            );
            return;
        }
    };
    // A package built before the sources last changed would test old code.
    let built = std::fs::metadata(&extension)
        .and_then(|m| m.modified())
        .unwrap();
    let sources =
        newest_source(&common::repo("src")).max(newest_source(&common::repo("python/src")));
    assert!(
        built >= sources,
        "{extension} is older than the Rust sources: reinstall it ({python} -m pip install ./python)"
    );
    let out = Command::new(&python)
        .args([
            "-m",
            "pytest",
            "python/tests",
            "-q",
            "-p",
            "no:cacheprovider",
        ])
        .current_dir(common::repo("."))
        .env("GRASPSIM_BIN", env!("CARGO_BIN_EXE_graspsim"))
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    println!("{text}");
    assert!(out.status.success(), "pytest failed:\n{text}");
}
