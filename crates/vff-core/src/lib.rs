//! # vff-core
//!
//! The algorithm core of **vff**: Borenstein & Koren's Virtual Force Field (VFF) method for a
//! target-oriented, obstacle-avoiding differential-drive robot with one rotating ultrasonic
//! rangefinder.
//!
//! Everything here is `#![no_std]` + `alloc`; the `std` feature (on by default) only adds
//! conveniences such as `std::error::Error` impls. The core does no I/O and reads no clock:
//! time always comes in as an argument.
//!
//! **Units are SI everywhere**: metres, seconds, radians (angles counter-clockwise from the
//! world x axis), metres per second and radians per second. Forces are in the VFF's own
//! arbitrary force units (`Fcr`, `Fct`).
//!
//! The pieces, in the order data flows through them:
//! - [`math`]: [`math::Pose2`], angle wrapping, the shortest rotational difference.
//! - [`grid`]: the certainty (histogram) grid with the HIMM update.
//! - [`readings`]: the reading table of the last range in each scan direction.
//! - [`schedule`]: which bearings the single turret-mounted sonar measures each cycle.
//! - [`vff`]: repulsive, attractive and resultant forces.
//! - [`control`]: steering and speed law producing a [`control::Command`].
//! - [`kinematics`]: the unicycle model, differential-drive wheel mapping, odometry.
//! - [`ode`]: the adaptive RK23 integrator (scipy RK23 semantics, the same Bogacki–Shampine
//!   3(2) pair as MATLAB's `ode23`).
//! - [`safety`]: the safety governor, a speed that the readings can back.
//! - [`escape`]: trap detection and escape by boundary following (Bug2's leaving rule).
//! - [`vfh`]: VFH+ (Ulrich & Borenstein 1998), the navigator's other method, on the same grid.
//! - [`navigator`]: the one type that composes all of the above per reading.
//!
//! And the simulator around it:
//! - [`world`]: obstacles as parry shapes (static and moving) with BVH ray casts;
//! - [`sonar`]: the SRF-08-like sensor model and the seeded RNG; [`beam`]: its beam pattern;
//! - [`rosmap`]: ROS `map_server` maps (parsing only; the caller reads the files);
//! - [`sim`]: the closed loop, sampled (the robot as built) or continuous (the paper's
//!   `ode23` model); [`metrics`]: the outcome and metrics of a run; [`map_score`]: how
//!   well the certainty grid maps the world (precision, recall, false blocking);
//! - `scenario` (feature `scenario`): the TOML scenario format and the built-in scenarios.
//!
//! Run logs (MCAP) are written by the std layer, `vff-io`'s `record` module.
#![no_std]
#![warn(missing_docs)]
#![cfg_attr(test, allow(clippy::std_instead_of_core))]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;
#[cfg(all(test, not(feature = "std")))]
extern crate std;

pub mod beam;
pub mod control;
pub mod error;
pub mod escape;
pub mod grid;
pub mod kinematics;
pub mod map_score;
pub mod math;
pub mod metrics;
pub mod navigator;
pub mod ode;
pub mod readings;
pub mod rosmap;
pub mod safety;
#[cfg(feature = "scenario")]
pub mod scenario;
pub mod schedule;
pub mod sim;
pub mod sonar;
pub mod vff;
pub mod vfh;
pub mod world;

pub use error::ParamError;
pub use math::{Pose2, Vec2};
