//! A configuration problem, naming the key or flag and what it expected.
use std::fmt;

/// A configuration problem.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// (The OS error is in the message, not a source as well: printed as a
    /// chain it would appear twice.)
    #[error("cannot read config file {path}: {error}")]
    Read { path: String, error: std::io::Error },
    /// TOML syntax, unknown key, missing key or wrong type (the message names
    /// the key and, for syntax errors, the line).
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value outside what the key accepts.
    #[error("{key}: expected {expected}, found {found}")]
    Invalid {
        key: String,
        expected: String,
        found: String,
    },
}

impl ConfigError {
    pub(crate) fn invalid(key: &str, expected: impl Into<String>, found: impl fmt::Display) -> Self {
        Self::Invalid {
            key: key.to_string(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }
}

impl ConfigError {
    /// The same error with its key renamed (a flag checked by a file key's rule).
    pub(crate) fn renamed(self, rename: impl Fn(&str) -> String) -> Self {
        match self {
            Self::Invalid { key, expected, found } => Self::Invalid { key: rename(&key), expected, found },
            other => other,
        }
    }
}

pub(crate) type Result<T> = std::result::Result<T, ConfigError>;
