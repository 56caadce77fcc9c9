//! The log options every command of both binaries shares: `-v`/`-q` set the level (`RUST_LOG` wins), colour only on a terminal.
//!
//! The binaries build their `tracing_subscriber` from [`LogArgs::filter`] and
//! [`ansi`]; this crate only decides, so it needs no subscriber itself.
use std::ffi::OsStr;
use std::io::IsTerminal;

/// `-v`/`-q`, global: accepted before or after the subcommand.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::Args)]
pub struct LogArgs {
    /// More log output on stderr: -v debug, -vv trace (RUST_LOG, when set, wins).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Less log output on stderr: -q warnings and errors only, -qq errors only.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub quiet: u8,
}

impl LogArgs {
    /// The level the flags ask for: info by default, each -v one more
    /// detailed, each -q one less (they cancel).
    pub fn level(&self) -> &'static str {
        match i16::from(self.verbose) - i16::from(self.quiet) {
            i16::MIN..=-2 => "error",
            -1 => "warn",
            0 => "info",
            1 => "debug",
            _ => "trace",
        }
    }

    /// The filter directives: `RUST_LOG` if it is set (and not blank), else [`Self::level`].
    pub fn filter(&self) -> String {
        filter_for(self.level(), std::env::var("RUST_LOG").ok().as_deref())
    }
}

/// `rust_log` if set and not blank, else `level`.
pub fn filter_for(level: &str, rust_log: Option<&str>) -> String {
    match rust_log {
        Some(s) if !s.trim().is_empty() => s.to_string(),
        _ => level.to_string(),
    }
}

/// Whether log lines on stderr get ANSI colours: only on a terminal, and
/// never with `NO_COLOR` set to anything but the empty string (no-color.org).
pub fn ansi() -> bool {
    ansi_for(std::io::stderr().is_terminal(), std::env::var_os("NO_COLOR").as_deref())
}

/// [`ansi`] for a given terminal-ness and `NO_COLOR` value.
pub fn ansi_for(terminal: bool, no_color: Option<&OsStr>) -> bool {
    terminal && no_color.is_none_or(|v| v.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_map_to_levels_and_rust_log_wins() {
        let l = |verbose, quiet| LogArgs { verbose, quiet }.level();
        assert_eq!([l(0, 0), l(1, 0), l(2, 0), l(5, 0), l(0, 1), l(0, 2), l(0, 9), l(1, 1)], ["info", "debug", "trace", "trace", "warn", "error", "error", "info"]);
        assert_eq!(filter_for("warn", Some("uavbeam_station=trace")), "uavbeam_station=trace");
        assert_eq!(filter_for("warn", Some("  ")), "warn");
        assert_eq!(filter_for("debug", None), "debug");
    }

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        assert!(ansi_for(true, None));
        assert!(ansi_for(true, Some(OsStr::new(""))));
        assert!(!ansi_for(true, Some(OsStr::new("1"))));
        assert!(!ansi_for(false, None));
    }
}
