//! gncvt: simulator and traction-curve fitter for a vehicle with a V-belt (push-belt)
//! geared-neutral CVT under variator slip control. The module tree follows MODEL.md.

pub mod control;
pub mod engine;
pub mod error;
pub mod gearset;
pub mod model;
pub mod params;
pub mod table;
pub mod variator;
pub mod vehicle;
