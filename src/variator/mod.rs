//! The push-belt variator: geometry, traction, torque loss, hydraulic clamping and shifting.

pub mod geometry;
pub mod hydraulics;
pub mod loss;
pub mod shift;
pub mod traction;
