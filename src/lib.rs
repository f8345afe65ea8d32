//! `vff`: the Virtual Force Field obstacle-avoidance toolkit.
//!
//! This root package re-exports [`vff_core`], the algorithm core. The `vff` command line and
//! the simulator front end grow here.
#![warn(missing_docs)]

pub use vff_core as core;
