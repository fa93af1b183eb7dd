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
    /// A world file is not valid TOML or does not match the schema (missing, misspelled or
    /// mistyped key). The message comes from the TOML parser and names the key and the line.
    #[error("{}: {message}", file.display())]
    ParseWorld {
        /// The world file.
        file: PathBuf,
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
    /// A user-supplied dynamics produced a non-finite value.
    #[error(
        "the dynamics returned a non-finite value integrating from x = {x:?} with u = {u:?} (check abstraction.tau_secs and the system's parameters)"
    )]
    NonFinite {
        /// The state.
        x: Vec<f64>,
        /// The input.
        u: Vec<f64>,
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
    /// Writing an output file failed.
    #[error("{}: cannot write: {source}", file.display())]
    Write {
        /// The output file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidParameter`].
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::InvalidParameter { what: what.into(), message: message.into() }
    }
}

/// A number for messages: plain in the usual range, in scientific notation outside it.
pub(crate) fn number(x: f64) -> String {
    if x == 0.0 || (1e-4..1e6).contains(&x.abs()) { format!("{x}") } else { format!("{x:e}") }
}
