//! The crate's error type and the text-file helpers every reader shares.

use std::path::PathBuf;

/// Errors of the dataset readers; each names the file (and line) at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A malformed line in a text file (or a malformed file, with line 0).
    #[error("{}{}: {reason}", path.display(), at_line(*line))]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number; 0 when the problem is not on one line (shown without one).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// An I/O failure on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A listed frame that could not be loaded; lists are read at open, files lazily, so the
    /// error names both the list lines and the file.
    // The message carries the whole cause, so it is not also chained as a `source`.
    #[error("{listed_at}: {error}")]
    Frame {
        /// Where the frame is listed (`rgb.txt line 12, depth.txt line 11`).
        listed_at: String,
        /// What loading it reported.
        error: Box<Error>,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Reads a text file, naming it in the error.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The lines of a text format that carry data — neither blank nor `#` comments — trimmed,
/// with their 1-based line numbers for error messages.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// `:N` for a line number, nothing for 0 (a whole-file problem).
fn at_line(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}")
    }
}
