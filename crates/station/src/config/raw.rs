//! The TOML layers as written: parsing a file to a table with one-line errors, the merge of a user file over the defaults, and the one-or-many string value (the sections' mirrors are the table's, `table.rs`).
use super::error::ConfigError;
use serde::{Deserialize, Serialize};

/// A string or a list of strings.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(untagged)]
pub(super) enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

impl OneOrMany {
    pub(super) fn items(&self) -> Vec<&str> {
        match self {
            Self::One(s) => vec![s.as_str()],
            Self::Many(v) => v.iter().map(String::as_str).collect(),
        }
    }
}

/// Merge `over` into `base`, table by table; other values are replaced.
pub(super) fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

pub(super) fn parse_table(origin: &str, text: &str) -> Result<toml::Table, ConfigError> {
    // toml's Display draws the offending line over several lines; an error
    // here is one line: where, then what.
    text.parse::<toml::Table>().map_err(|e| {
        let at = e
            .span()
            .and_then(|s| text.get(..s.start))
            .map(|before| {
                let line = before.matches('\n').count() + 1;
                let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
                format!("line {line}, column {column}: ")
            })
            .unwrap_or_default();
        ConfigError::Parse {
            origin: origin.to_string(),
            message: format!("{at}{}", e.message().trim().replace('\n', "; ")),
        }
    })
}
