//! Errors of the library: bad input (naming the field) and runs that fail numerically.

use crate::table::TableError;
use crate::variator::geometry::GeometryError;
use crate::variator::loss::LossError;
use crate::variator::traction::TractionError;

/// A request field that does not hold a usable value. `field` is the path from the request
/// root (`parameters.vehicle.mass_kg`), `message` says what is wrong in words an engineer
/// can act on; together they read as a sentence. Where a domain type found the fault (a
/// table, the belt geometry) it stays in `cause` with its own type.
///
/// A rule over several fields (`ratio_max > ratio_min`, one torque per speed of a curve)
/// names the field it is about, and carries the same fault as read from each other field
/// it reads (`readings`): [`Self::naming_sent`] then names the field the request set,
/// since a request that sets only `ratio_min` cannot act on an error about `ratio_max`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} {message}")]
pub struct ValidationError {
    pub field: String,
    pub message: String,
    #[source]
    pub cause: Option<DomainError>,
    pub readings: Vec<Reading>,
}

/// The fault of a rule over several fields, read from one of its other fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    pub field: String,
    pub message: String,
}

/// `path` below `prefix`: `prefix.path`, `prefix[3]`, or either alone when the other is
/// empty.
fn joined(prefix: &str, path: &str) -> String {
    match (prefix.is_empty(), path.is_empty()) {
        (true, _) => path.to_string(),
        (false, true) => prefix.to_string(),
        (false, false) if path.starts_with('[') => format!("{prefix}{path}"),
        (false, false) => format!("{prefix}.{path}"),
    }
}

/// Whether the request `sent` holds a value at `path` (`parameters.engine.idle_speed_rad_s`,
/// `scenario.steps[2].t_s`); `null` is no value (it means absent).
fn is_sent(sent: &serde_json::Value, path: &str) -> bool {
    crate::batch::RequestPath::parse(path).is_ok_and(|p| p.get(sent).is_some_and(|v| !v.is_null()))
}

/// `path` as named beside `field`: without the sections they share
/// (`full_load_torque_nm` beside `parameters.engine.full_load_speed_rad_s`,
/// `variator.ratio_min` beside `parameters.transmission.chain_ratio`).
fn beside(field: &str, path: &str) -> String {
    let shared: usize = field
        .split('.')
        .zip(path.split('.'))
        .take_while(|(a, b)| a == b)
        .map(|(a, _)| a.len() + 1)
        .sum();
    path.get(shared..)
        .filter(|p| !p.is_empty())
        .unwrap_or(path)
        .to_string()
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
            readings: Vec::new(),
        }
    }

    /// `field` is wrong because of a fault a domain type found; the message is its own.
    pub fn caused_by(field: impl Into<String>, cause: impl Into<DomainError>) -> Self {
        let cause = cause.into();
        Self {
            message: cause.to_string(),
            cause: Some(cause),
            ..Self::new(field, "")
        }
    }

    /// `field` (a table, say) is wrong at the place in it the domain fault names, `(path
    /// from the field, what is wrong there)`: `traction.mu_eff[2][5]` "must be >= 0" for
    /// `traction`, which the fault's own message gave as "(row 2, column 5)".
    pub fn caused_within(
        field: &str,
        (path, message): (String, String),
        cause: impl Into<DomainError>,
    ) -> Self {
        Self {
            cause: Some(cause.into()),
            ..Self::new(joined(field, &path), message)
        }
    }

    /// The same fault read from `field`, another field the rule reads, in words that follow
    /// that field's name (`ratio_min` "must be < ratio_max (2.3)" beside `ratio_max` "must be
    /// > ratio_min (3)"); readings added first are preferred.
    pub fn or_at(mut self, field: impl Into<String>, message: impl Into<String>) -> Self {
        self.readings.push(Reading {
            field: field.into(),
            message: message.into(),
        });
        self
    }

    /// The same error with its field paths under `prefix` (`mass_kg` under
    /// `parameters.vehicle`); an empty field becomes the prefix itself.
    pub fn under(mut self, prefix: &str) -> Self {
        self.field = joined(prefix, &self.field);
        for r in &mut self.readings {
            r.field = joined(prefix, &r.field);
        }
        self
    }

    /// The error of a rule over several fields as the request `sent` (the JSON it came as,
    /// fields named from its root) can act on it: named at the rule's own field when the
    /// request set it, else at the first other field the request set, and saying which of
    /// the fields the rule read were left at their defaults. An error of one field, or of a
    /// rule none of whose fields the request set, stays as it is.
    pub fn naming_sent(mut self, sent: &serde_json::Value) -> Self {
        let readings = std::mem::take(&mut self.readings);
        if !is_sent(sent, &self.field)
            && let Some(r) = readings.iter().find(|r| is_sent(sent, &r.field))
        {
            let own = Reading {
                field: std::mem::replace(&mut self.field, r.field.clone()),
                message: std::mem::replace(&mut self.message, r.message.clone()),
            };
            // The rule's own field first among the others.
            let others = readings.into_iter().filter(|x| x.field != self.field);
            self.readings = std::iter::once(own).chain(others).collect();
            return self.with_defaults_named(sent);
        }
        if is_sent(sent, &self.field) {
            self.readings = readings;
            return self.with_defaults_named(sent);
        }
        self
    }

    /// The message with the rule's other fields that `sent` left out named as defaults.
    fn with_defaults_named(mut self, sent: &serde_json::Value) -> Self {
        let defaults: Vec<String> = std::mem::take(&mut self.readings)
            .iter()
            .filter(|r| !is_sent(sent, &r.field))
            .map(|r| beside(&self.field, &r.field))
            .collect();
        let (list, verb) = match defaults.as_slice() {
            [] => return self,
            [one] => (one.clone(), "is the default"),
            [init @ .., last] => (
                format!("{} and {last}", init.join(", ")),
                "are the defaults",
            ),
        };
        self.message = format!("{} ({list} {verb})", self.message);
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
            return Err(
                ValidationError::new(name, format!("must be > {other} ({bound})"))
                    .or_at(other, format!("must be < {name} ({v})")),
            );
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
    fn a_rule_over_two_fields_names_the_one_the_request_set() {
        let e = Fields::greater("ratio_max", 2.3, "ratio_min", 3.0)
            .unwrap_err()
            .under("parameters.variator");
        let sent = |v: serde_json::Value| e.clone().naming_sent(&v);
        // Only the other field set: that one, in its own words, the rule's field a default.
        let only_min = sent(serde_json::json!({"parameters": {"variator": {"ratio_min": 3}}}));
        assert_eq!(
            only_min.to_string(),
            "parameters.variator.ratio_min must be < ratio_max (2.3) (ratio_max is the default)"
        );
        assert!(only_min.readings.is_empty());
        // Both set: the rule's own field, the other in its message.
        let both = sent(
            serde_json::json!({"parameters": {"variator": {"ratio_min": 3, "ratio_max": 2.3}}}),
        );
        assert_eq!(
            both.to_string(),
            "parameters.variator.ratio_max must be > ratio_min (3)"
        );
        // Only the rule's field, or neither (no request to read): as it was.
        let only_max = sent(serde_json::json!({"parameters": {"variator": {"ratio_max": 2.3}}}));
        assert_eq!(only_max.field, "parameters.variator.ratio_max");
        assert!(only_max.message.ends_with("(ratio_min is the default)"));
        assert_eq!(sent(serde_json::json!({})).field, e.field);
        // A null member is absent; indices reach into arrays.
        assert!(!is_sent(&serde_json::json!({"a": {"b": null}}), "a.b"));
        assert!(is_sent(&serde_json::json!({"a": [[0, 1]]}), "a[0][1]"));
        assert!(!is_sent(&serde_json::json!({"a": [[0, 1]]}), "a[0][2]"));
        assert!(!is_sent(
            &serde_json::json!({"s": "paper_fig8"}),
            "s.steps[0]"
        ));
        assert_eq!(beside("p.t.chain", "p.v.ratio_min"), "v.ratio_min");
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
