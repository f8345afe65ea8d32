//! `vff`: run Virtual Force Field scenarios from the command line.
//!
//! ```text
//! vff run [FILE... | --builtin NAME...] [--set KEY=VALUE]... [--out DIR] [--json | --quiet]
//! vff list
//! vff check FILE... [--set KEY=VALUE]...
//! vff show NAME
//! ```
//!
//! `vff run` with no arguments runs the built-in `paper-fig2b` into `./out`.
//!
//! # Exit codes
//! - 0: every run reached its target (for `check`: every file is valid);
//! - 1: a run ended without reaching its target (collided, timeout, stuck);
//! - 2: bad usage, or a bad scenario or map file (the message names
//!   `file:line:column: key = value: message`);
//! - 3: a file could not be read or written;
//! - 4: the simulation failed (integrator error).
//!
//! In a batch every input is attempted and the exit code is the highest of them. Errors go
//! to stderr; input files are never modified.

use std::process::ExitCode;

use clap::Parser;
use vff::cli::{Cli, execute};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // --help and --version print to stdout and exit 0; usage errors exit 2.
            let code = e.exit_code();
            let _ = e.print();
            return ExitCode::from(u8::try_from(code).unwrap_or(2));
        }
    };
    ExitCode::from(execute(cli).code())
}
