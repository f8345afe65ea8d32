//! Helpers shared by the world's tests.

use alloc::vec::Vec;

use super::{Obstacle, Shape, World};
use crate::math::Vec2;

pub(super) fn v(x: f64, y: f64) -> Vec2 {
    Vec2::new(x, y)
}

pub(super) fn world_of(shapes: Vec<Shape>) -> World {
    World::new(shapes.into_iter().map(Obstacle::fixed).collect()).unwrap()
}

pub(super) fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}
