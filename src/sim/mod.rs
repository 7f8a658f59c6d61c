//! Running the model: hybrid integration, output sampling, invariants and results.

pub mod dynamics;
pub mod signals;
pub mod integrate;
pub mod run;

pub use integrate::Simulation;
pub use run::{simulate, ScenarioSpec, SimulationRequest, SimulationResult};
