//! The one error type of the core: every message says what was wrong and what is accepted.

use std::fmt;

/// A problem with the caller's input; the Python layer turns it into `ValueError`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError(pub String);

impl InputError {
    /// An error with the given message.
    pub fn new(message: impl Into<String>) -> Self {
        Self(message.into())
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, InputError>;

/// Fails unless every value is finite, naming the argument.
pub fn require_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(InputError::new(format!(
            "{name} must be finite, got {} at flat index {i}",
            values[i]
        ))),
    }
}
