//! One error type for the whole crate: a message that names the file and the problem, so the CLI
//! can print it on one line and exit non-zero instead of panicking.

use std::fmt;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct Error(pub String);

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn msg(m: impl Into<String>) -> Self {
        Error(m.into())
    }
    /// `path: problem`, the form every reader uses.
    pub fn file(path: &Path, problem: impl fmt::Display) -> Self {
        Error(format!("{}: {}", path.display(), problem))
    }
    /// Prefix an existing error with the file it came from.
    pub fn in_file(self, path: &Path) -> Self {
        Error(format!("{}: {}", path.display(), self.0))
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error(e.to_string())
    }
}

/// `bail!(...)` returns an `Error` built like `format!`.
#[macro_export]
macro_rules! bail {
    ($($t:tt)*) => { return Err($crate::error::Error(format!($($t)*))) };
}
