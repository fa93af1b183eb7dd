//! The error helper of world validation: every error names the file and the dotted key, and
//! library errors (which name only a parameter) are re-labelled with the key they came from. The
//! checks that several tables share live here too, so that their messages read the same
//! everywhere.

use std::path::Path;

use crate::error::{Error, Result};

/// The world file being validated, to name it in errors.
pub(super) struct Ctx<'a> {
    file: &'a Path,
}

impl<'a> Ctx<'a> {
    pub(super) fn new(file: &'a Path) -> Self {
        Ctx { file }
    }

    pub(super) fn err(&self, key: &str, message: impl Into<String>) -> Error {
        Error::InvalidWorld { file: self.file.to_path_buf(), key: key.to_string(), message: message.into() }
    }

    /// Re-labels a library error with the world key it came from.
    pub(super) fn wrap(&self, key: &str, error: Error) -> Error {
        match error {
            Error::InvalidParameter { what, message } => self.err(&format!("{key}.{what}"), message),
            Error::TooLarge { what, count, limit } => self.err(
                key,
                format!("{what}: {count} exceeds the limit {limit}; coarsen the quantizer or shrink the set"),
            ),
            other => other,
        }
    }

    /// Re-labels a library error whose parameter name is already the world's dotted key.
    pub(super) fn rekey(&self, error: Error) -> Error {
        match error {
            Error::InvalidParameter { what, message } => self.err(&what, message),
            other => other,
        }
    }

    pub(super) fn positive(&self, key: &str, value: f64) -> Result<f64> {
        if value > 0.0 && value.is_finite() {
            Ok(value)
        } else {
            Err(self.err(key, format!("must be positive and finite, got {value}")))
        }
    }

    pub(super) fn finite(&self, key: &str, value: f64) -> Result<f64> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(self.err(key, format!("must be finite (either sign), got {value}")))
        }
    }

    pub(super) fn non_negative(&self, key: &str, value: f64) -> Result<f64> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(self.err(key, format!("must be non-negative and finite, got {value}")))
        }
    }

    /// Fails on the first of `present` that is set: the tables keep the keys of every kind, so
    /// that a key of another kind is named as such rather than reported as unknown.
    pub(super) fn only_of_kind(&self, table: &str, kind: &str, present: &[(&str, bool)]) -> Result<()> {
        match present.iter().find(|(_, set)| *set) {
            Some((name, _)) => {
                Err(self.err(&format!("{table}.{name}"), format!("not a parameter of kind = \"{kind}\"")))
            }
            None => Ok(()),
        }
    }
}
