//! The crate-wide error type. Library functions return [`Result`]; only the CLI prints.

use std::path::PathBuf;

/// Everything that can go wrong in the library, with the file and the reason where there is one.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input or output file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// An input file is malformed, truncated, or holds something we cannot use.
    #[error("{}: {message}", path.display())]
    BadInput {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong with it, in words a user can act on.
        message: String,
    },
    /// A parameter (config value or flag) is out of range or inconsistent.
    #[error("invalid parameter `{name}`: {message}")]
    InvalidParam {
        /// The parameter's name as it appears in the config file.
        name: String,
        /// Why it is invalid.
        message: String,
    },
    /// The inputs are valid one by one but do not fit together (e.g. CRS mismatch).
    #[error("{0}")]
    Mismatch(String),
    /// An output exists and `--force` was not given.
    #[error("{}: already exists (use --force to overwrite)", path.display())]
    OutputExists {
        /// The existing output.
        path: PathBuf,
    },
    /// A computation could not produce a result (e.g. a singular fit).
    #[error("{0}")]
    Numeric(String),
    /// An error that ended a run after it had gathered warnings (a header count smaller than
    /// the data, polygons without attributes, …), which often explain the error: a program
    /// shows them before it.
    #[error("{error}")]
    AfterWarnings {
        /// The error that ended the run.
        #[source]
        error: Box<Error>,
        /// The warnings gathered before it, in order.
        warnings: Vec<String>,
    },
}

impl Error {
    /// Shorthand for [`Error::BadInput`].
    pub fn bad_input(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::BadInput {
            path: path.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// This error with `warnings` gathered before it ([`Error::AfterWarnings`]); itself when
    /// there are none. Warnings it already carries come first.
    pub fn after_warnings(self, warnings: Vec<String>) -> Self {
        if warnings.is_empty() {
            return self;
        }
        match self {
            Error::AfterWarnings {
                error,
                warnings: mut earlier,
            } => {
                earlier.extend(warnings);
                Error::AfterWarnings {
                    error,
                    warnings: earlier,
                }
            }
            error => Error::AfterWarnings {
                error: Box::new(error),
                warnings,
            },
        }
    }

    /// The warnings gathered before this error ([`Error::AfterWarnings`]); empty otherwise.
    pub fn warnings(&self) -> &[String] {
        match self {
            Error::AfterWarnings { warnings, .. } => warnings,
            _ => &[],
        }
    }

    /// Shorthand for [`Error::InvalidParam`].
    pub fn param(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::InvalidParam {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// The crate-wide result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
