//! Errors of the library: bad input (naming the field) and runs that fail numerically.

use crate::table::TableError;
use crate::variator::geometry::GeometryError;
use crate::variator::loss::LossError;
use crate::variator::traction::TractionError;

/// A request field that does not hold a usable value. `field` is the path from the request
/// root (`parameters.vehicle.mass_kg`), `message` says what is wrong in words an engineer
/// can act on; together they read as a sentence. Where a domain type found the fault (a
/// table, the belt geometry) it stays in `cause` with its own type.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} {message}")]
pub struct ValidationError {
    pub field: String,
    pub message: String,
    #[source]
    pub cause: Option<DomainError>,
}

/// The domain faults a validation error can carry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DomainError {
    #[error(transparent)]
    Table(#[from] TableError),
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    #[error(transparent)]
    Traction(#[from] TractionError),
    #[error(transparent)]
    Loss(#[from] LossError),
}

impl ValidationError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
            cause: None,
        }
    }

    /// `field` is wrong because of a fault a domain type found; the message is its own.
    pub fn caused_by(field: impl Into<String>, cause: impl Into<DomainError>) -> Self {
        let cause = cause.into();
        Self {
            field: field.into(),
            message: cause.to_string(),
            cause: Some(cause),
        }
    }

    /// The same error with its field path under `prefix` (`mass_kg` under
    /// `parameters.vehicle`); an empty field becomes the prefix itself.
    pub fn under(mut self, prefix: &str) -> Self {
        self.field = match (prefix.is_empty(), self.field.is_empty()) {
            (true, _) => self.field,
            (false, true) => prefix.to_string(),
            (false, false) if self.field.starts_with('[') => format!("{prefix}{}", self.field),
            (false, false) => format!("{prefix}.{}", self.field),
        };
        self
    }
}

/// Field checks for one section of a request, each naming the field it checks (relative
/// to the section; [`ValidationError::under`] puts them under the section's path). The
/// bounds they check are the constants of the type being built.
pub struct Fields;

impl Fields {
    pub fn finite(name: &str, v: f64) -> Result<f64, ValidationError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(ValidationError::new(name, "must be a finite number"))
        }
    }

    /// The largest value a parameter checked only for its sign may take (SI units): above
    /// every physical value of them (the largest default is the fuel's heating value,
    /// 4.3e7 J/kg), and far enough below `f64::MAX` that the model's products of them stay
    /// finite (a mass of 1e308 kg made the first evaluation infinite, and the run then
    /// failed on its step budget without naming the field).
    pub const MAGNITUDE_MAX: f64 = 1e9;

    pub fn positive(name: &str, v: f64) -> Result<f64, ValidationError> {
        if Self::finite(name, v)? <= 0.0 {
            return Err(ValidationError::new(name, "must be > 0"));
        }
        Self::at_most_magnitude(name, v)
    }

    pub fn non_negative(name: &str, v: f64) -> Result<f64, ValidationError> {
        if Self::finite(name, v)? < 0.0 {
            return Err(ValidationError::new(name, "must be >= 0"));
        }
        Self::at_most_magnitude(name, v)
    }

    fn at_most_magnitude(name: &str, v: f64) -> Result<f64, ValidationError> {
        if v <= Self::MAGNITUDE_MAX {
            Ok(v)
        } else {
            Err(ValidationError::new(
                name,
                format!("must be <= {}", Self::MAGNITUDE_MAX),
            ))
        }
    }

    /// `v` within the closed range `bounds`.
    pub fn within(name: &str, v: f64, bounds: Range) -> Result<f64, ValidationError> {
        if bounds.contains(Self::finite(name, v)?) {
            Ok(v)
        } else {
            Err(ValidationError::new(name, bounds.requirement()))
        }
    }

    /// `v > bound`, the value of the field `other` (itself sign-checked), and at most
    /// [`Self::MAGNITUDE_MAX`].
    pub fn greater(name: &str, v: f64, other: &str, bound: f64) -> Result<f64, ValidationError> {
        if Self::finite(name, v)? <= bound {
            return Err(ValidationError::new(
                name,
                format!("must be > {other} ({bound})"),
            ));
        }
        Self::at_most_magnitude(name, v)
    }
}

/// A closed range of admissible values, kept as a constant on the type it bounds so the
/// check, its message and the OpenAPI schema all read the same numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl Range {
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    pub fn contains(self, v: f64) -> bool {
        v.is_finite() && (self.min..=self.max).contains(&v)
    }

    /// The message of a value outside the range.
    pub fn requirement(self) -> String {
        format!("must be within [{}, {}]", self.min, self.max)
    }

    /// Checks `v` against the range (finite and inside), naming `field`.
    pub fn check(self, field: &str, v: f64) -> Result<f64, ValidationError> {
        Fields::within(field, v, self)
    }

    /// `minimum` and `maximum` of a JSON schema.
    pub fn schema(self) -> serde_json::Value {
        serde_json::json!({"type": "number", "format": "double", "minimum": self.min, "maximum": self.max})
    }
}

/// Deserializes `T`, naming the field of any error by its path from the root
/// (`parameters.vehicle.mass_kg`; `request` for the root itself) in serde's words without
/// its line and column. Used for request bodies (text or an already parsed JSON value), so
/// every request is read the same way.
pub fn deserialize_named<'de, T, D>(de: D) -> Result<T, ValidationError>
where
    T: serde::Deserialize<'de>,
    D: serde::Deserializer<'de>,
    D::Error: std::fmt::Display,
{
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        // A body that is not an object at all fails at its root (or its first element).
        let field = if path == "." || path.starts_with('[') {
            "request".to_string()
        } else {
            path
        };
        let msg = e.inner().to_string();
        ValidationError::new(field, msg.split(" at line ").next().unwrap_or(&msg))
    })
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

impl SimulationError {
    /// The same error, saying which of several runs (a driveline of a comparison) it is.
    pub fn on(self, which: &str) -> Self {
        match self {
            SimulationError::Invalid(mut e) => {
                e.message = format!("{} (on the {which} run)", e.message);
                SimulationError::Invalid(e)
            }
            SimulationError::Numerical { time_s, reason } => SimulationError::Numerical {
                time_s,
                reason: format!("{reason} (on the {which} run)"),
            },
            SimulationError::Cancelled => SimulationError::Cancelled,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_go_under_their_section() {
        let e = Fields::positive("mass_kg", 0.0).unwrap_err();
        assert_eq!(
            e.under("parameters.vehicle").field,
            "parameters.vehicle.mass_kg"
        );
        let e = ValidationError::new("[3]", "must be >= 0").under("torque_nm");
        assert_eq!(e.field, "torque_nm[3]");
        assert_eq!(ValidationError::new("", "x").under("p").field, "p");
        let e = Range::new(1.0, 2.0).check("x", 3.0).unwrap_err();
        assert_eq!(e.to_string(), "x must be within [1, 2]");
        assert!(Range::new(1.0, 2.0).check("x", f64::NAN).is_err());
    }

    #[test]
    fn a_domain_fault_keeps_its_type() {
        let t = crate::table::Table1::new(vec![1.0, 0.0], vec![1.0, 2.0]).unwrap_err();
        let e = ValidationError::caused_by("parameters.engine.full_load_speed_rad_s", t.clone());
        assert_eq!(e.cause, Some(DomainError::Table(t.clone())));
        assert_eq!(e.message, t.to_string());
        let source = std::error::Error::source(&e).map(|s| s.to_string());
        assert_eq!(source, Some(t.to_string()));
    }
}
