//! Geometry: exact circular-arc films and the periodic channel.
pub mod arc;
pub mod domain;
pub mod outline;

pub use arc::Vec2;
