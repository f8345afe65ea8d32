//! `vff-io`: the std layer between the algorithm core ([`vff_core`], which does no I/O) and
//! the programs that use it: the `vff` command, the Python module and the `vff-robot`
//! binary all load through it.
//! - [`load`]: scenarios from files or the built-ins, `--set` overrides, and the ROS map a
//!   scenario's `world.map` names, resolved by the one path rule ([`load::MapContext`]);
//! - [`rosmap`]: reading ROS `map_server` maps (`map.yaml` + PGM) from disk, and the maps
//!   built into vff (`builtin:NAME`);
//! - [`bench`](mod@bench): the benchmark suites (BARN, TurtleBot3, generated, classic) with their data,
//!   their runs, summaries, tables and pictures;
//! - [`pool`]: many independent runs on a few threads (`vff bench`, Python's `run_many`);
//! - [`record`]: Foxglove-viewable MCAP run logs, written on a thread of their own, and
//!   reading them back.
//!
//! Units are SI throughout: metres, seconds, radians.
#![forbid(unsafe_code)]
#![cfg_attr(test, allow(clippy::std_instead_of_core))]

extern crate alloc;

pub mod bench;
pub mod load;
pub mod pool;
pub mod record;
pub mod rosmap;
