//! Running the model: hybrid integration, output sampling, invariants and results.

pub mod dynamics;
pub mod integrate;
pub mod run;
pub mod signals;

pub use integrate::Simulation;
pub use run::{ScenarioSpec, SimulationRequest, SimulationResult, simulate};
