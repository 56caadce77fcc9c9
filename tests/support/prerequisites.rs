//! Test prerequisites outside the repository — the read-only `shared/` folder and the Python venv — found, or skipped (saying so), or failed under `UAVBEAM_REQUIRE_ALL=1`.
//!
//! CI clones the repository with a copy of `shared/` beside it and creates
//! `.venv` (`.ci/run`), and sets `UAVBEAM_REQUIRE_ALL=1`: there a missing
//! prerequisite is a failure, never a silently passing test. A developer
//! without them gets a `SKIP:` line naming what is missing and how to get it.
use std::path::PathBuf;

/// Whether a missing prerequisite must fail the test (`UAVBEAM_REQUIRE_ALL=1`).
pub fn require_all() -> bool {
    std::env::var("UAVBEAM_REQUIRE_ALL").is_ok_and(|v| v == "1")
}

/// A prerequisite is missing: panic under `UAVBEAM_REQUIRE_ALL=1`, else say
/// `SKIP: …` and return `None` (the caller returns).
pub fn missing<T>(what: &str) -> Option<T> {
    if require_all() {
        panic!("UAVBEAM_REQUIRE_ALL=1 but a test prerequisite is missing: {what}");
    }
    eprintln!("SKIP: {what}");
    None
}

/// The `shared/` directory: `$UAVBEAM_SHARED` if set, else the first
/// `shared/` holding `SPEC.md` beside the repository root or any ancestor.
pub fn shared_dir() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("UAVBEAM_SHARED") {
        let p = PathBuf::from(p);
        return p.is_dir().then_some(p);
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    root.ancestors().map(|a| a.join("shared")).find(|c| c.join("SPEC.md").is_file())
}

/// A file under `shared/` (e.g. `"fixtures/gpr_sklearn.json"`); `None` after
/// [`missing`] when it is not there.
pub fn shared_file(rel: &str) -> Option<PathBuf> {
    match shared_dir().map(|d| d.join(rel)) {
        Some(p) if p.is_file() => Some(p),
        _ => missing(&format!("shared/{rel} not found (set UAVBEAM_SHARED or check out shared/ beside the repository)")),
    }
}

/// The repository's Python interpreter (`.venv/bin/python`, made by `.ci/run`)
/// for the pymavlink/MAVSDK interoperability tests; `None` after [`missing`].
pub fn venv_python() -> Option<PathBuf> {
    let py = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    if py.is_file() {
        Some(py)
    } else {
        missing("no .venv/bin/python; create it with `python3 -m venv .venv && .venv/bin/pip install -r tests/python-requirements.txt` (.ci/run does)")
    }
}

/// Whether the venv's Python imports `module`; `None` after [`missing`] when not.
pub fn python_module(py: &std::path::Path, module: &str) -> Option<()> {
    let ok = std::process::Command::new(py).args(["-c", &format!("import {module}")]).output().is_ok_and(|o| o.status.success());
    if ok {
        Some(())
    } else {
        missing(&format!("the Python module {module} is missing in .venv (pip install -r tests/python-requirements.txt)"))
    }
}

/// `socat` (Debian package `socat`, installed by `.ci/run`) for the serial
/// link tests' pty pairs; `None` after [`missing`] when it is not on PATH.
pub fn socat() -> Option<PathBuf> {
    let found = std::env::var_os("PATH")
        .and_then(|p| std::env::split_paths(&p).map(|d| d.join("socat")).find(|c| c.is_file()));
    match found {
        Some(p) => Some(p),
        None => missing("socat is not installed (apt-get install socat; .ci/run does)"),
    }
}

/// An executable from a Debian package (e.g. `chromium`, `chromium-driver`,
/// installed by `.ci/run`): the first of `paths` that exists, else on PATH;
/// `None` after [`missing`] when it is nowhere.
pub fn binary(name: &str, package: &str, paths: &[&str]) -> Option<PathBuf> {
    let found = paths.iter().map(PathBuf::from).find(|p| p.is_file()).or_else(|| {
        std::env::var_os("PATH").and_then(|p| std::env::split_paths(&p).map(|d| d.join(name)).find(|c| c.is_file()))
    });
    match found {
        Some(p) => Some(p),
        None => missing(&format!("{name} is not installed (apt-get install {package}; .ci/run does)")),
    }
}
