//! Errors of the library: bad input (naming the field) and runs that fail numerically.

use serde::Serialize;

/// A request field that does not hold a usable value. `field` is the path from the request
/// root (`parameters.vehicle.mass_kg`), `message` says what is wrong in words an engineer
/// can act on; together they read as a sentence.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[error("{field} {message}")]
pub struct ValidationError {
    pub field: String,
    pub message: String,
}

impl ValidationError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// A run that could not be completed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    #[error(transparent)]
    Invalid(#[from] ValidationError),
    /// The integrator failed or the state left the physical range (never NaN signals).
    #[error("the simulation failed at t = {time_s:.4} s: {reason}")]
    Numerical { time_s: f64, reason: String },
    #[error("the run was cancelled")]
    Cancelled,
}
