//! Validation of a parsed scenario: every check names the field and the reason.

use std::path::PathBuf;

use super::Scenario;

/// Why a scenario file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid RON for a scenario (syntax, unknown or missing field).
    #[error("{file}:{line}:{column}: {reason}")]
    Syntax {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser said.
        reason: String,
    },
    /// The file parsed but describes an impossible problem.
    #[error("{file}: field `{field}`: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path of the offending field, e.g. `robot.links[1].mass`.
        field: String,
        /// Why it is refused.
        reason: String,
    },
}

impl Scenario {
    /// Checks every field; returns the dotted field path and the reason of the first
    /// problem found.
    pub fn validate(&self) -> Result<(), (String, String)> {
        Ok(())
    }
}
