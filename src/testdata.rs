//! Locating the read-only `shared/` folder (SPEC, fixtures, flight logs).
//!
//! CI clones the repository with a copy of `shared/` beside it; developers may
//! work in nested checkouts, so we walk up from the crate root. Tests that need
//! the data call [`shared_file`] and skip cleanly when it returns `None`.
use std::path::PathBuf;

/// The `shared/` directory: `$UAVBEAM_SHARED` if set, else the first
/// `shared/` holding `SPEC.md` found beside the crate root or any ancestor.
pub fn shared_dir() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("UAVBEAM_SHARED") {
        let p = PathBuf::from(p);
        return p.is_dir().then_some(p);
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    root.ancestors()
        .map(|a| a.join("shared"))
        .find(|c| c.join("SPEC.md").is_file())
}

/// A file under `shared/`, if present (e.g. `"fixtures/gpr_sklearn.json"`).
pub fn shared_file(rel: &str) -> Option<PathBuf> {
    let p = shared_dir()?.join(rel);
    p.is_file().then_some(p)
}

/// The repository's Python virtualenv interpreter (`.venv/bin/python`, made
/// by `.ci/run`), for the pymavlink/MAVSDK interoperability tests; `None`
/// (the caller skips, saying so) when it has not been created.
pub fn venv_python() -> Option<PathBuf> {
    let py = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    py.is_file().then_some(py)
}

/// [`venv_python`], printing the skip note (and how to create the venv)
/// when it is missing — for tests that skip without it.
pub fn venv_python_or_skip() -> Option<PathBuf> {
    let py = venv_python();
    if py.is_none() {
        eprintln!("SKIP: no .venv/bin/python; create it with `python3 -m venv .venv && .venv/bin/pip install -r tests/python-requirements.txt` (.ci/run does)");
    }
    py
}
