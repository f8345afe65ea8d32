//! `vff`: the Virtual Force Field obstacle-avoidance toolkit.
//!
//! This root package re-exports [`vff_core`], the algorithm core, as [`core`], and the std
//! layer [`vff_io`] as [`io`] (with its modules [`bench`](mod@bench), [`load`], [`pool`] and [`rosmap`]
//! under their old paths), and holds the `vff` command line's building blocks:
//! - [`cli`]: the argument definitions and the commands `run`, `list`, `check`, `show`,
//!   `inspect` and `bench`;
//! - [`output`]: trajectory and readings CSV, the JSON summary, the metrics table;
//! - [`plot`]: the SVG picture of a run;
//! - [`progress`]: the progress line on a terminal;
//! - [`error`]: exit codes and errors.
#![warn(missing_docs)]

pub use vff_core as core;
pub use vff_io as io;
pub use vff_io::{bench, load, pool, rosmap};

pub mod cli;
pub mod error;
pub mod output;
pub mod plot;
pub mod progress;
