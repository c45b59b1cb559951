//! The one error type of the config module: why a config (or a `--set`, or a `set_si`) was
//! refused, with the key path, the value as written and what to write instead.

use std::fmt;
use std::path::PathBuf;

use crate::units::{format_value, Dim, UnitError};

/// Why a config was refused. Every message names the key path; most say what to write instead.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file `{}`: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("the config is not valid TOML: {message}")]
    Syntax { message: String },
    #[error("bad --set `{text}`: {reason}")]
    BadOverride { text: String, reason: String },
    #[error("unknown key `{key}`{location}: {advice}")]
    UnknownKey {
        key: String,
        location: String,
        advice: String,
    },
    #[error("missing required key `{key}`: {advice}")]
    MissingKey { key: String, advice: String },
    #[error("`{key}` = {written}{location}: {error}")]
    Unit {
        key: String,
        written: String,
        location: String,
        error: UnitError,
    },
    #[error("`{key}`{}{location}: {advice}", written.as_ref().map(|w| format!(" = {w}")).unwrap_or_default())]
    Invalid {
        key: String,
        written: Option<String>,
        location: String,
        advice: String,
    },
    #[error("{0}")]
    OutOfRange(Box<OutOfRange>),
    #[error("`{key}` {which} bound {value}{location} is not allowed: {inner}")]
    Bound {
        key: String,
        /// "lower" or "upper".
        which: &'static str,
        value: String,
        location: String,
        inner: Box<ConfigError>,
    },
    #[error("unknown parameter key `{key}`: {advice}")]
    UnknownParam { key: String, advice: String },
    #[error("`{key}` does not apply to this config: {reason}")]
    NotApplicable { key: String, reason: String },
    #[error("cannot edit `{key}` in the config text: {reason}")]
    Edit { key: String, reason: String },
    /// A `[calibration.fit]` that does not hold together (sizes, keys, a covariance that is not
    /// symmetric positive semi-definite).
    #[error("`{key}`{location}: {advice}")]
    Fit {
        key: String,
        location: String,
        advice: String,
    },
}

impl ConfigError {
    /// The key path the error is about, where it has one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } | ConfigError::Syntax { .. } => None,
            ConfigError::BadOverride { text, .. } => Some(text),
            ConfigError::UnknownKey { key, .. }
            | ConfigError::MissingKey { key, .. }
            | ConfigError::Unit { key, .. }
            | ConfigError::Invalid { key, .. }
            | ConfigError::Bound { key, .. }
            | ConfigError::UnknownParam { key, .. }
            | ConfigError::NotApplicable { key, .. }
            | ConfigError::Edit { key, .. }
            | ConfigError::Fit { key, .. } => Some(key),
            ConfigError::OutOfRange(o) => Some(&o.key),
        }
    }
}

/// A value outside its allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct OutOfRange {
    pub key: String,
    /// The value as the config wrote it (None when it came from `set_si` or a default).
    pub written: Option<String>,
    /// " (line 12)", " (from --set)", " (default)" or "".
    pub location: String,
    pub value_si: f64,
    pub dim: Dim,
    /// The allowed range, with units ("(0, 1]", "<= cylinder.rated_pressure (1101325 Pa)").
    pub allowed: String,
    pub advice: String,
}

impl fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let value = format_value(self.value_si, self.dim);
        match &self.written {
            // A bare TOML number is SI already: no need to repeat it.
            Some(w) if w.parse::<f64>() == Ok(self.value_si) && self.dim.si_unit().is_empty() => {
                write!(f, "`{}` = {w}{}", self.key, self.location)?
            }
            Some(w) => write!(f, "`{}` = {w}{} (= {value})", self.key, self.location)?,
            None => write!(f, "`{}` = {value}{}", self.key, self.location)?,
        }
        write!(f, " is out of range: allowed {}", self.allowed)?;
        let mut advice = self.advice.chars();
        if let Some(first) = advice.next() {
            write!(f, ". {}{}", first.to_uppercase(), advice.as_str())?;
        }
        Ok(())
    }
}
