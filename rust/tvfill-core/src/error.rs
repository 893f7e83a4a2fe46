//! The one error type of the core: every invalid input is reported, never a panic.

use std::fmt;

/// An invalid argument, with a message that names the problem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    /// The input cannot be processed as given (empty, non-finite, too few points, ...).
    InvalidInput(String),
}

impl Error {
    pub(crate) fn invalid(message: impl Into<String>) -> Self {
        Error::InvalidInput(message.into())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidInput(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for Error {}
