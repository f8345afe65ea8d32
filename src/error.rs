//! Exit codes of the `vff` command and the errors that lead to them.

use core::fmt;
use std::io;
use std::path::{Path, PathBuf};

use vff_core::scenario::ScenarioError;
use vff_core::sim::SimError;

use crate::load::LoadError;
use crate::rosmap::MapLoadError;

/// The `vff` command's exit status. Scripts can rely on these numbers.
///
/// In a batch (several scenarios, or `check` of several files) every input is attempted and
/// the command exits with the highest code of them all.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Exit {
    /// 0: every run reached its target (for `check`: every file is valid).
    Success = 0,
    /// 1: a run ended without reaching its target (collided, timeout or stuck).
    NotReached = 1,
    /// 2: bad usage or a bad scenario or map file (the message names file:line:column, the
    /// key and the value).
    BadInput = 2,
    /// 3: a file could not be read or written.
    Io = 3,
    /// 4: the simulation itself failed (integrator error).
    SimFailed = 4,
    /// 130: interrupted by Ctrl-C (`vff bench` writes the runs that finished first).
    Interrupted = 130,
}

impl Exit {
    /// The process exit code.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// The text of `--help` that documents the exit codes.
pub const EXIT_CODES_HELP: &str = "\
Exit codes:
  0  every run reached its target (check: every file is valid)
  1  a run ended without reaching its target (collided, timeout, stuck)
  2  bad usage, or a bad scenario or map file (file:line:column: key = value: message)
  3  a file could not be read or written
  4  the simulation failed (integrator error)
In a batch every input is attempted; the exit code is the highest of them.";

/// An error of the `vff` command. Every variant names the input it concerns.
#[derive(Debug)]
pub enum CliError {
    /// An invalid scenario (or `--set` override), located in its file.
    Scenario(Box<ScenarioError>),
    /// A ROS map named by `world.map` could not be loaded.
    Map {
        /// The scenario file (or `--builtin NAME`) that names the map.
        scenario: String,
        /// What went wrong, naming the map file.
        error: MapLoadError,
    },
    /// Bad usage that the argument parser cannot see (e.g. a file that is not UTF-8 text).
    Usage(String),
    /// A file could not be read or written.
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done: `read`, `write`, `create the folder`, ...
        action: &'static str,
        /// The operating system's error.
        source: io::Error,
    },
    /// An output file would overwrite one of the inputs.
    WouldOverwriteInput {
        /// The output path.
        path: PathBuf,
    },
    /// The simulation failed.
    Sim {
        /// The scenario's name.
        scenario: String,
        /// The engine's error.
        error: Box<SimError>,
    },
    /// The picture could not be drawn.
    Plot {
        /// The scenario's name.
        scenario: String,
        /// The plotting library's message.
        message: String,
    },
}

impl CliError {
    /// An I/O error on `path` while doing `action`.
    pub fn io(path: &Path, action: &'static str, source: io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    }

    /// The exit status this error leads to.
    pub fn exit(&self) -> Exit {
        match self {
            Self::Scenario(_) | Self::Usage(_) => Exit::BadInput,
            Self::Map { error, .. } => match error {
                MapLoadError::Io { .. } => Exit::Io,
                MapLoadError::Format { .. } => Exit::BadInput,
            },
            Self::Io { .. } | Self::WouldOverwriteInput { .. } | Self::Plot { .. } => Exit::Io,
            Self::Sim { .. } => Exit::SimFailed,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Map { scenario, error } => {
                write!(f, "{error} (the map named by world.map in {scenario})")
            }
            Self::Usage(m) => write!(f, "{m}"),
            Self::Io {
                path,
                action,
                source,
            } => write!(f, "cannot {action} `{}`: {source}", path.display()),
            Self::WouldOverwriteInput { path } => write!(
                f,
                "refusing to write `{}`: it is one of the input files; choose another --out",
                path.display()
            ),
            Self::Sim { scenario, error } => write!(f, "{scenario}: simulation failed: {error}"),
            Self::Plot { scenario, message } => {
                write!(f, "{scenario}: cannot draw the picture: {message}")
            }
        }
    }
}

impl core::error::Error for CliError {}

impl From<LoadError> for CliError {
    fn from(e: LoadError) -> Self {
        match e {
            LoadError::Scenario(e) => Self::Scenario(e),
            LoadError::Map { scenario, error } => Self::Map { scenario, error },
            LoadError::Read { path, source } => Self::Io {
                path,
                action: "read",
                source,
            },
            e @ (LoadError::BadFile { .. } | LoadError::UnknownBuiltin { .. }) => {
                Self::Usage(e.to_string())
            }
        }
    }
}

impl From<ScenarioError> for CliError {
    fn from(e: ScenarioError) -> Self {
        Self::Scenario(Box::new(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_have_their_documented_numbers() {
        assert_eq!(Exit::Success.code(), 0);
        assert_eq!(Exit::NotReached.code(), 1);
        assert_eq!(Exit::BadInput.code(), 2);
        assert_eq!(Exit::Io.code(), 3);
        assert_eq!(Exit::SimFailed.code(), 4);
    }

    #[test]
    fn the_worst_exit_is_the_highest() {
        let worst = [Exit::NotReached, Exit::Io, Exit::BadInput]
            .into_iter()
            .max();
        assert_eq!(worst, Some(Exit::Io));
    }

    #[test]
    fn map_read_failure_is_io_and_bad_map_content_is_bad_input() {
        let io = CliError::Map {
            scenario: "s.toml".into(),
            error: MapLoadError::Io {
                path: "m.yaml".into(),
                source: io::Error::from(io::ErrorKind::NotFound),
            },
        };
        let bad = CliError::Map {
            scenario: "s.toml".into(),
            error: MapLoadError::Format {
                path: "m.pgm".into(),
                message: "bad magic".into(),
            },
        };
        assert_eq!(io.exit(), Exit::Io);
        assert_eq!(bad.exit(), Exit::BadInput);
        assert!(bad.to_string().contains("m.pgm") && bad.to_string().contains("s.toml"));
    }

    #[test]
    fn integrator_failure_is_exit_4_naming_the_scenario() {
        let e = CliError::Sim {
            scenario: "fig".into(),
            error: Box::new(SimError::Ode(vff_core::ode::OdeError::InvalidSpan {
                t0: 0.0,
                t1: f64::NAN,
            })),
        };
        assert_eq!(e.exit(), Exit::SimFailed);
        assert!(e.to_string().starts_with("fig: simulation failed: "), "{e}");
    }

    #[test]
    fn io_error_names_the_file_and_the_action() {
        let e = CliError::io(
            Path::new("nope.toml"),
            "read",
            io::Error::from(io::ErrorKind::NotFound),
        );
        assert_eq!(e.exit(), Exit::Io);
        assert!(e.to_string().starts_with("cannot read `nope.toml`"), "{e}");
    }
}
