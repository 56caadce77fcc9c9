//! Checks for the command-line flags of every command (clap value parsers, the one-line clap error, a writable `--out`).
//!
//! A value parser's `Err` is what was expected; clap prints it after the
//! flag and the value (`invalid value '-3' for '--gps-noise <M>': expected
//! a finite number ≥ 0`). Numeric flags set `allow_hyphen_values`, so `-3`
//! (or `-10,-200`, `-inf`) reaches the range check instead of being refused
//! as an unknown flag.
use std::path::Path;

fn number(s: &str) -> Result<f64, String> {
    s.trim().parse::<f64>().map_err(|_| "expected a number".to_string())
}

/// A finite number.
pub fn finite(s: &str) -> Result<f64, String> {
    match number(s)? {
        v if v.is_finite() => Ok(v),
        _ => Err("expected a finite number".into()),
    }
}

/// A pilot SNR per element in dB: finite, in [-50, 100] (as `frontend.snr_db`).
pub fn snr_db(s: &str) -> Result<f64, String> {
    match number(s)? {
        v if v.is_finite() && (-50.0..=100.0).contains(&v) => Ok(v),
        _ => Err("expected an SNR in dB within [-50, 100]".into()),
    }
}

/// A finite number ≥ 0 (a distance, a noise σ, a duration).
pub fn non_negative(s: &str) -> Result<f64, String> {
    match number(s)? {
        v if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err("expected a finite number ≥ 0".into()),
    }
}

/// A finite number > 0.
pub fn positive(s: &str) -> Result<f64, String> {
    match number(s)? {
        v if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err("expected a finite number > 0".into()),
    }
}

/// A half-angle of a field of view in degrees, (0, 90] (beyond 90° is
/// behind the array's plane).
pub fn fov_deg(s: &str) -> Result<f64, String> {
    match number(s)? {
        v if v.is_finite() && v > 0.0 && v <= 90.0 => Ok(v),
        _ => Err("expected an angle in degrees within (0, 90]".into()),
    }
}

/// A count ≥ 1 (trials, blocks, threads, vehicles).
pub fn count(s: &str) -> Result<usize, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 1 => usize::try_from(n).map_err(|_| "expected a whole number ≥ 1 that fits in memory".to_string()),
        _ => Err("expected a whole number ≥ 1".into()),
    }
}

/// A scheme name of the registry (the list in the error).
pub fn scheme(s: &str) -> Result<String, String> {
    s.parse::<super::Scheme>()
        .map(|n| n.as_str().to_string())
        .map_err(|names| format!("expected {names}"))
}

/// Parse the command line; a usage error is printed as one line (the first
/// paragraph of clap's message, without the usage block) with exit code 2.
/// `--help` and `--version` print as usual.
pub fn parse_or_exit<P: clap::Parser>() -> P {
    P::try_parse().unwrap_or_else(|e| exit_one_line(e))
}

/// Print a clap error as one line and exit (2; 0 for help/version output).
pub fn exit_one_line(e: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand) {
        e.exit()
    }
    eprintln!("{}", one_line(&e.render().to_string()));
    std::process::exit(2)
}

/// Clap's message up to its usage block, joined on one line.
pub fn one_line(rendered: &str) -> String {
    rendered
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Check up front that `dir` can take the output files (made if missing),
/// so a long run does not fail at its end: `flag` names the option.
pub fn writable_dir(flag: &str, dir: &Path) -> anyhow::Result<()> {
    let shown = dir.display();
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{flag} {shown}: cannot create the directory: {e}"))?;
    let probe = dir.join(format!(".uavbeam-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| anyhow::anyhow!("{flag} {shown}: cannot write there: {e}"))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
