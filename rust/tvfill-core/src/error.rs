//! The errors of the core: every invalid input is reported, never a panic.

use std::fmt;

/// Why a call was refused. The message (`Display`) names the argument and the problem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    /// An array that must hold points holds none.
    Empty { name: String },
    /// Fewer points than the operation needs.
    TooFewPoints { message: String },
    /// A NaN or infinite value, at the first row that holds one.
    NonFinite { name: String, row: usize, what: &'static str },
    /// Arrays whose lengths must agree do not (normals and points, tokens and voters).
    LengthMismatch { message: String },
    /// Another invalid value in an array (a zero normal, an index out of range).
    InvalidValue { message: String },
    /// A parameter out of its range (`k`, `sigma`, `reach`, `distance`, `scale`, `workers`).
    InvalidParameter { message: String },
    /// A parameter that would make the work take hours (a `sigma` reaching most of the cloud).
    TooMuchWork { message: String },
    /// The worker threads could not be started.
    Threads { message: String },
}

impl Error {
    pub(crate) fn empty(name: &str) -> Self {
        Error::Empty { name: name.to_string() }
    }

    pub(crate) fn too_few(message: impl Into<String>) -> Self {
        Error::TooFewPoints { message: message.into() }
    }

    pub(crate) fn mismatch(message: impl Into<String>) -> Self {
        Error::LengthMismatch { message: message.into() }
    }

    pub(crate) fn value(message: impl Into<String>) -> Self {
        Error::InvalidValue { message: message.into() }
    }

    pub(crate) fn parameter(message: impl Into<String>) -> Self {
        Error::InvalidParameter { message: message.into() }
    }

    /// Whether the error is about the data (points, normals, tensors) rather than a setting.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            Error::Empty { .. }
                | Error::TooFewPoints { .. }
                | Error::NonFinite { .. }
                | Error::LengthMismatch { .. }
                | Error::InvalidValue { .. }
        )
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Empty { name } => write!(f, "{name} is empty"),
            Error::NonFinite { name, row, what } => {
                write!(f, "{name} contain NaN or infinite {what} (first at row {row})")
            }
            Error::TooFewPoints { message }
            | Error::LengthMismatch { message }
            | Error::InvalidValue { message }
            | Error::InvalidParameter { message }
            | Error::TooMuchWork { message }
            | Error::Threads { message } => f.write_str(message),
        }
    }
}

impl std::error::Error for Error {}
