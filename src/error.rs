//! The crate's one error type. Every variant carries enough structure (file, key, allowed values)
//! for `main.rs` to print a message a user can act on; the library never panics on user data.

use std::path::PathBuf;

/// Errors returned by the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A world file could not be read.
    #[error("{}: cannot read the world file: {source}", file.display())]
    ReadWorld {
        /// The world file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A world file is not valid TOML or does not match the schema (missing, misspelled,
    /// mistyped or duplicated key). The message comes from the TOML parser and shows the line;
    /// `key` names the dotted key it is about, when it is about one (a syntax error may not be).
    #[error("{}: {}{message}", file.display(), key.as_ref().map(|k| format!("key `{k}`: ")).unwrap_or_default())]
    ParseWorld {
        /// The world file.
        file: PathBuf,
        /// The dotted key, for example `abstraction.tau_secs`, if the error is about a key.
        key: Option<String>,
        /// The parser's message.
        message: String,
    },
    /// A key of a world file has a value outside its allowed range.
    #[error("{}: key `{key}`: {message}", file.display())]
    InvalidWorld {
        /// The world file.
        file: PathBuf,
        /// The dotted key, for example `state.quantizer.eta`.
        key: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A world lacks a section that a command needs.
    #[error("{}: the world has no [{section}] section; {needed_by}", file.display())]
    MissingSection {
        /// The world file.
        file: PathBuf,
        /// The section, for example `spec`.
        section: String,
        /// Which commands need it.
        needed_by: String,
    },
    /// A parameter of a library call is invalid (the library's own validation, independent of
    /// world files; world validation maps these onto keys).
    #[error("{what}: {message}")]
    InvalidParameter {
        /// The parameter.
        what: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The partition or the abstraction does not fit the id types (`u32` cell and input ids).
    #[error("{what}: {count} exceeds the limit {limit}")]
    TooLarge {
        /// What overflowed (cells, pairs, transitions).
        what: String,
        /// The requested count (saturated at `u128::MAX` when it overflows).
        count: u128,
        /// The limit.
        limit: u128,
    },
    /// The dynamics produced a non-finite value while the model was built; `file` is the world
    /// whose model was being built, once the caller that knows it has named it
    /// ([`Error::in_world`]).
    #[error(
        "{}the dynamics returned a non-finite value {} s into the period, integrating {}from x = {x:?} with u = {u:?} (check abstraction.tau_secs and the system's parameters)",
        file.as_ref().map(|f| format!("{}: ", f.display())).unwrap_or_default(),
        number(*t_secs),
        cell.map(|c| format!("cell {c} ")).unwrap_or_default()
    )]
    NonFinite {
        /// The world file, if known.
        file: Option<PathBuf>,
        /// The cell whose reach set was being computed, if any.
        cell: Option<u64>,
        /// The start of the nominal solution.
        x: Vec<f64>,
        /// The input.
        u: Vec<f64>,
        /// The time into the period at the end of the first substep with a non-finite value, s.
        t_secs: f64,
    },
    /// Writing a Rerun recording failed.
    #[error("{}: cannot write the recording: {message}", file.display())]
    Record {
        /// The recording file.
        file: PathBuf,
        /// The recorder's message.
        message: String,
    },
    /// A plant's state became non-finite or left its divergence box (far outside X) during a
    /// physics step.
    #[error("the plant diverged at t = {t_secs} s: x = {x:?} is non-finite or far outside the state set")]
    Diverged {
        /// Time at the end of the offending physics step, s.
        t_secs: f64,
        /// The state there.
        x: Vec<f64>,
    },
    /// A value could not be encoded as JSON.
    #[error("cannot encode JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Writing an output file failed.
    #[error("{}: cannot write: {source}", file.display())]
    Write {
        /// The output file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An output folder (`figures --out`) cannot be created or written into; checked before any
    /// work.
    #[error("{}: cannot write into this folder: {source}", folder.display())]
    OutputFolder {
        /// The folder.
        folder: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A stop was requested ([`crate::interrupt`]) and the work stopped before it had a result;
    /// nothing of it was written.
    #[error("interrupted during {stage}")]
    Interrupted {
        /// What was running, for example `the abstraction`.
        stage: &'static str,
    },
    /// Drawing a figure failed (the plotting library's message: a font, a backend error).
    #[error("{}: cannot draw the figure: {message}", file.display())]
    Figure {
        /// The figure's file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// The error with the world `file` named, for the errors of building a world's model that
    /// are raised where the file is not known (a non-finite value of the dynamics, a growth
    /// matrix refused for the world's `[system]`, a validated step too long).
    pub fn in_world(self, file: &std::path::Path) -> Self {
        match self {
            Error::InvalidParameter { what, message } if what == "growth_matrix" => {
                Error::InvalidWorld { file: file.to_path_buf(), key: "system".into(), message }
            }
            Error::InvalidParameter { what, message } if what == "nominal_substeps" => Error::InvalidWorld {
                file: file.to_path_buf(),
                key: "abstraction.nominal_substeps".into(),
                message,
            },
            Error::InvalidParameter { what, message } if what == "integration" => Error::InvalidWorld {
                file: file.to_path_buf(),
                key: "abstraction.integration".into(),
                message,
            },
            Error::NonFinite { file: None, cell, x, u, t_secs } => {
                Error::NonFinite { file: Some(file.to_path_buf()), cell, x, u, t_secs }
            }
            other => other,
        }
    }

    /// An [`Error::InvalidParameter`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::InvalidParameter { what: what.into(), message: message.into() }
    }
}

/// A number for messages: plain in the usual range, in scientific notation outside it.
pub(crate) fn number(x: f64) -> String {
    if x == 0.0 || (1e-4..1e6).contains(&x.abs()) { format!("{x}") } else { format!("{x:e}") }
}
