//! The crate's error type: a scenario that cannot be read or built, a controller that refuses its
//! input, or an output that cannot be written. A scenario that runs but fails its checks is not
//! an error: it is a verdict in its [`crate::Metrics`].

use std::path::PathBuf;
use thiserror::Error;

/// Everything that can go wrong reading a scenario, running it or writing its outputs.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or folder that cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A scenario whose text does not parse, with a key of the wrong type, a missing or an
    /// unknown key. `field` is the key's path in the file, e.g. `obstacles[1].radius`.
    #[error("{file}: `{field}`: {message}")]
    Parse {
        /// The scenario file (or `<text>`).
        file: String,
        /// Path of the offending key (`.` for the whole file).
        field: String,
        /// What the parser said.
        message: String,
    },
    /// A value that parses but is out of range; `field` is its path in the file.
    #[error("{file}: `{field}`: {problem}")]
    Invalid {
        /// The scenario file (or `<text>`).
        file: String,
        /// Path of the offending key.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// The controller tables (`[robot]`, `[controller]`, `[ocp]`, `[planner]`) or the
    /// controller's API refused the scenario.
    #[error("{file}: {source}")]
    Controller {
        /// The scenario file (or `<text>`).
        file: String,
        /// The controller's error, which names the key.
        source: nmpc_ocp::Error,
    },
    /// An output file that cannot be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The cause.
        message: String,
    },
}

/// Shorthand for this crate's results.
pub type Result<T> = std::result::Result<T, Error>;
