//! One error type for the library: what kind of failure it was, which file it concerns, and a
//! message that names the problem, so a caller can match on the kind and the CLI can print the
//! whole thing on one line and exit non-zero instead of panicking.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, for callers that react differently (retry on `Io`, fix a config on `Config`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file system refused: a missing file, no permission, a full disk.
    Io,
    /// A file's contents are malformed or inconsistent (parse errors, wrong shapes, NaN values).
    Format,
    /// A configuration is invalid: a prior TOML, a kernel, an option value.
    Config,
    /// Well-formed inputs this computation cannot use (too few landmarks, a degenerate system).
    Input,
    /// The GPU device, or a shader on it, failed.
    Gpu,
    /// A malformed command line: flags that do not go together, or a value out of range for
    /// these inputs (the CLI exits 2, as for a value clap refuses).
    Usage,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Error {
    kind: ErrorKind,
    path: Option<PathBuf>,
    message: String,
}

pub type Result<T> = std::result::Result<T, Error>;

/// Something that can be the problem of an [`Error::file`]: a message, or an error whose type says
/// which kind of failure it is.
pub trait Problem: fmt::Display {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Format
    }
}

impl Problem for String {}
impl Problem for &str {}
impl Problem for &String {}
impl Problem for std::io::Error {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Io
    }
}
impl Problem for toml::de::Error {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Config
    }
}
impl Problem for serde_json::Error {}
impl Problem for image::ImageError {
    fn kind(&self) -> ErrorKind {
        match self {
            image::ImageError::IoError(_) => ErrorKind::Io,
            _ => ErrorKind::Format,
        }
    }
}
impl Problem for hdf5::Error {}
impl Problem for Error {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl Error {
    /// A problem with the inputs of a computation, not tied to one file.
    pub fn msg(m: impl Into<String>) -> Self {
        Error::new(ErrorKind::Input, m)
    }
    pub fn new(kind: ErrorKind, m: impl Into<String>) -> Self {
        Error {
            kind,
            path: None,
            message: m.into(),
        }
    }
    /// An invalid configuration or option.
    pub fn config(m: impl Into<String>) -> Self {
        Error::new(ErrorKind::Config, m)
    }
    /// The GPU failed.
    pub fn gpu(m: impl Into<String>) -> Self {
        Error::new(ErrorKind::Gpu, m)
    }
    /// A malformed command line (name the flag in the message).
    pub fn usage(m: impl Into<String>) -> Self {
        Error::new(ErrorKind::Usage, m)
    }
    /// `path: problem`, the form every reader uses; the kind follows the problem's type (an
    /// `io::Error` is `Io`, a message `Format`).
    pub fn file<P: Problem>(path: &Path, problem: P) -> Self {
        Error {
            kind: problem.kind(),
            path: Some(path.to_path_buf()),
            message: problem.to_string(),
        }
    }
    /// The same error, said of `path` (an error that already names a file keeps that name in
    /// its message).
    pub fn in_file(self, path: &Path) -> Self {
        Error {
            kind: self.kind,
            message: match &self.path {
                Some(p) => format!("{}: {}", p.display(), self.message),
                None => self.message,
            },
            path: Some(path.to_path_buf()),
        }
    }
    /// The same error with every mention of the file `from` (its path, its name in the message)
    /// replaced by `to`: a writer's temporary file is no name to show a user.
    pub fn renamed(self, from: &Path, to: &Path) -> Self {
        let (f, t) = (from.display().to_string(), to.display().to_string());
        Error {
            kind: self.kind,
            // A file inside a temporary folder is named inside the real one.
            path: self.path.map(|p| match p.strip_prefix(from) {
                Ok(rest) if rest.as_os_str().is_empty() => to.to_path_buf(),
                Ok(rest) => to.join(rest),
                Err(_) => p,
            }),
            message: self.message.replace(&f, &t),
        }
    }
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }
    /// The file the error concerns, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }
    /// The problem, without the file name.
    pub fn message(&self) -> &str {
        &self.message
    }
}

/// `s` with control characters escaped (`\n` as two characters): an error is one line even
/// when it quotes a name from a file that holds a line break.
fn one_line(f: &mut fmt::Formatter<'_>, s: &str) -> fmt::Result {
    for c in s.chars() {
        if c.is_control() {
            write!(f, "{}", c.escape_default())?;
        } else {
            write!(f, "{c}")?;
        }
    }
    Ok(())
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.path {
            one_line(f, &p.display().to_string())?;
            f.write_str(": ")?;
        }
        one_line(f, &self.message)
    }
}

impl std::error::Error for Error {}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::new(ErrorKind::Io, e.to_string())
    }
}

/// `bail!(...)` returns an `Input` error built like `format!`.
#[macro_export]
macro_rules! bail {
    ($($t:tt)*) => { return Err($crate::error::Error::msg(format!($($t)*))) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quoted_line_break_stays_on_the_line() {
        let e = Error::file(Path::new("a\nb.toml"), "unknown region '\nner_face'");
        assert_eq!(e.to_string(), "a\\nb.toml: unknown region '\\nner_face'");
    }

    #[test]
    fn kinds_follow_the_problem_and_messages_stay_one_line() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = Error::file(Path::new("a.ply"), io);
        assert_eq!(e.kind(), ErrorKind::Io);
        assert_eq!(e.to_string(), "a.ply: gone");
        let e = Error::file(Path::new("a.ply"), "line 3: bad vertex");
        assert_eq!(e.kind(), ErrorKind::Format);
        assert_eq!(e.path(), Some(Path::new("a.ply")));
        let e = e.in_file(Path::new("list.txt"));
        assert_eq!(e.to_string(), "list.txt: a.ply: line 3: bad vertex");
        assert_eq!(e.kind(), ErrorKind::Format);
        let e = Error::config("sigma must be positive").in_file(Path::new("p.toml"));
        assert_eq!(
            (e.kind(), e.to_string().as_str()),
            (ErrorKind::Config, "p.toml: sigma must be positive")
        );
    }
}
