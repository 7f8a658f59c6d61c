//! Request bodies are checked against the published spec before they are deserialized, so the
//! server accepts exactly what `openapi/openapi.json` describes (serde alone would take, say,
//! an array for a struct). The `jsonschema` crate validates (JSON Schema 2020-12, which
//! OpenAPI 3.1 schemas are); this module only compiles the component schemas once and turns
//! the crate's first error into the 422 naming its field (`parameters.vehicle.mass_kg`).
//! Semantic checks (physics, caps) stay with the request types.

use std::collections::HashMap;
use std::sync::LazyLock;

use jsonschema::error::{TypeKind, ValidationErrorKind};
use jsonschema::paths::{Location, LocationSegment};
use jsonschema::{Draft, ValidationError as SchemaError, Validator};
use serde_json::{Value, json};

use crate::error::ValidationError;

/// One compiled validator per component schema of the committed spec (the drift test keeps
/// it equal to what the types generate), so the checks read the document clients read, and
/// this module needs nothing of the routes. References (`#/components/schemas/...`) resolve
/// inside the same document.
static VALIDATORS: LazyLock<HashMap<String, Validator>> = LazyLock::new(|| {
    let spec: Value =
        serde_json::from_str(include_str!("../../openapi/openapi.json")).unwrap_or_default();
    let schemas = &spec["components"]["schemas"];
    let names = schemas.as_object().into_iter().flat_map(|m| m.keys());
    names
        .filter_map(|name| {
            let root = json!({
                "$ref": format!("#/components/schemas/{name}"),
                "components": {"schemas": schemas},
            });
            let v = jsonschema::options()
                .with_draft(Draft::Draft202012)
                .build(&root)
                .inspect_err(|e| tracing::error!("schema {name} does not compile: {e}"))
                .ok()?;
            Some((name.clone(), v))
        })
        .collect()
});

/// Compiles the validators now (about 40 ms for the whole spec in a release build), so the
/// first request does not wait for them.
pub fn prepare() {
    LazyLock::force(&VALIDATORS);
}

/// Checks `value` against the component schema `name` (e.g. `SimulationRequest`); fields are
/// named from `prefix` (`""` for the body root, `"request"` inside a live `start` message).
pub fn check(name: &str, value: &Value, prefix: &str) -> Result<(), ValidationError> {
    let Some(validator) = VALIDATORS.get(name) else {
        return Ok(());
    };
    match validator.validate(value) {
        Ok(()) => Ok(()),
        Err(e) => Err(describe(&e, value, prefix)),
    }
}

static SCHEMAS: LazyLock<Value> = LazyLock::new(|| {
    let spec: Value =
        serde_json::from_str(include_str!("../../openapi/openapi.json")).unwrap_or_default();
    spec["components"]["schemas"].clone()
});

/// Whether a value at `path` (members and indices from the root) is something the component
/// schema `name` describes: a batch may vary exactly the paths a request can hold.
pub fn has_path(name: &str, path: &[crate::batch::path::Segment]) -> bool {
    SCHEMAS.get(name).is_some_and(|s| reaches(s, path))
}

fn reaches(schema: &Value, path: &[crate::batch::path::Segment]) -> bool {
    use crate::batch::path::Segment;
    if let Some(name) = schema["$ref"]
        .as_str()
        .and_then(|r| r.strip_prefix("#/components/schemas/"))
    {
        return SCHEMAS.get(name).is_some_and(|s| reaches(s, path));
    }
    let Some((first, rest)) = path.split_first() else {
        return true;
    };
    let branches = ["oneOf", "anyOf", "allOf"]
        .iter()
        .filter_map(|k| schema[*k].as_array())
        .flatten();
    if branches.clone().any(|b| reaches(b, path)) {
        return true;
    }
    match first {
        Segment::Member(m) => match schema["properties"].get(m.as_str()) {
            Some(child) => reaches(child, rest),
            None => {
                schema["additionalProperties"].is_object()
                    && reaches(&schema["additionalProperties"], rest)
            }
        },
        Segment::Index(_) => schema["items"].is_object() && reaches(&schema["items"], rest),
    }
}

/// `prefix` and the instance location as a field name: `a.b[2].c`; `request` for the root.
fn field(prefix: &str, location: &Location, member: Option<&str>) -> String {
    let mut out = prefix.to_string();
    let name = |p: &str, out: &mut String| {
        if !out.is_empty() {
            out.push('.');
        }
        out.push_str(p);
    };
    for segment in location.iter() {
        match segment {
            LocationSegment::Property(p) => name(&p, &mut out),
            LocationSegment::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    if let Some(m) = member {
        name(m, &mut out);
    }
    if out.is_empty() {
        "request".into()
    } else {
        out
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(n) if n.is_i64() || n.is_u64() => "integer",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// The types a failed `type` keyword wanted (`null` last: "number or null").
fn expected_types(kind: &TypeKind) -> Vec<String> {
    let mut types: Vec<String> = match kind {
        TypeKind::Single(t) => vec![t.to_string()],
        TypeKind::Multiple(ts) => ts.iter().map(|t| t.to_string()).collect(),
    };
    types.sort_by_key(|t| t == "null");
    types
}

/// Within a failed `oneOf`/`anyOf`, the error to report: the one that got deepest into the
/// value (the branch that matched its type), else the branches' types together.
fn branch_error<'a>(
    context: &'a [Vec<SchemaError<'static>>],
    at: &Location,
) -> Result<&'a SchemaError<'static>, Vec<String>> {
    let depth = |e: &SchemaError| e.instance_path().iter().count();
    let here = at.iter().count();
    let wrong_type = |e: &&SchemaError| matches!(e.kind(), ValidationErrorKind::Type { .. });
    // The branches whose type the value has: a custom scenario object with an unknown
    // field is the object branch's error, not the name branch's "must be one of" (its
    // `enum` failed beside its `type`).
    let of_its_type: Vec<_> = context
        .iter()
        .filter(|branch| !branch.iter().any(|e| depth(e) == here && wrong_type(&e)))
        .flatten()
        .collect();
    let errors: Vec<_> = context.iter().flatten().collect();
    // Among `errors`, the one that got deepest into the value, else the first that is not
    // about the value's type.
    let telling =
        |errors: &[&'a SchemaError<'static>]| match errors.iter().copied().max_by_key(|e| depth(e))
        {
            Some(deepest) if depth(deepest) > here => Some(deepest),
            _ => errors.iter().copied().find(|e| !wrong_type(e)),
        };
    if let Some(e) = telling(&of_its_type).or_else(|| telling(&errors)) {
        return Ok(e);
    }
    let mut types: Vec<String> = Vec::new();
    for e in errors {
        if let ValidationErrorKind::Type { kind } = e.kind() {
            for t in expected_types(kind) {
                if !types.contains(&t) {
                    types.push(t);
                }
            }
        }
    }
    Err(types)
}

/// A schema's limit as a person writes it: `0`, `0.5`, `1e-12`, `50000`.
fn number(limit: &Value) -> String {
    match limit.as_f64() {
        Some(x) if x == 0.0 || (1e-4..1e15).contains(&x.abs()) => format!("{x}"),
        Some(x) => format!("{x:e}"),
        None => limit.to_string(),
    }
}

fn describe(e: &SchemaError, value: &Value, prefix: &str) -> ValidationError {
    let at = e.instance_path();
    let here = |message: String| ValidationError::new(field(prefix, at, None), message);
    let actual = || {
        let v = value.pointer(at.as_str()).unwrap_or(&Value::Null);
        type_name(v)
    };
    match e.kind() {
        ValidationErrorKind::OneOfNotValid { context } | ValidationErrorKind::AnyOf { context } => {
            match branch_error(context, at) {
                Ok(inner) => describe(inner, value, prefix),
                Err(types) => here(format!("must be {}, not {}", types.join(" or "), actual())),
            }
        }
        ValidationErrorKind::Type { kind } => here(format!(
            "must be {}, not {}",
            expected_types(kind).join(" or "),
            actual()
        )),
        ValidationErrorKind::AdditionalProperties { unexpected } => ValidationError::new(
            field(prefix, at, unexpected.first().map(String::as_str)),
            "unknown field",
        ),
        ValidationErrorKind::Required { property } => {
            ValidationError::new(field(prefix, at, property.as_str()), "missing field")
        }
        ValidationErrorKind::Enum { options } => {
            let names: Vec<String> = options
                .as_array()
                .into_iter()
                .flatten()
                .filter(|o| !o.is_null())
                .map(|o| o.as_str().map_or(o.to_string(), String::from))
                .collect();
            here(format!("must be one of {}", names.join(", ")))
        }
        ValidationErrorKind::Constant { expected_value } => {
            here(format!("must be {expected_value}"))
        }
        // In the words of the types' own checks (`Fields::positive`: "must be > 0").
        ValidationErrorKind::Minimum { limit } => here(format!("must be >= {}", number(limit))),
        ValidationErrorKind::Maximum { limit } => here(format!("must be <= {}", number(limit))),
        ValidationErrorKind::ExclusiveMinimum { limit } => {
            here(format!("must be > {}", number(limit)))
        }
        ValidationErrorKind::ExclusiveMaximum { limit } => {
            here(format!("must be < {}", number(limit)))
        }
        ValidationErrorKind::MinItems { limit } => {
            here(format!("must hold at least {limit} item(s)"))
        }
        ValidationErrorKind::MaxItems { limit } => {
            here(format!("must hold at most {limit} item(s)"))
        }
        _ => here(e.masked().to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_component_schema_compiles() {
        let spec: Value = serde_json::from_str(include_str!("../../openapi/openapi.json")).unwrap();
        let n = spec["components"]["schemas"].as_object().unwrap().len();
        assert_eq!(VALIDATORS.len(), n);
    }

    #[test]
    fn arrays_for_objects_and_unknown_fields_are_named() {
        let e = check(
            "SimulationRequest",
            &json!({"scenario": {"t_end_s": 1, "initial": [null]}}),
            "",
        )
        .unwrap_err();
        assert_eq!(e.field, "scenario.initial");
        let e = check("SimulationRequest", &json!({"bogus": 1}), "").unwrap_err();
        assert_eq!(e.field, "bogus");
        assert_eq!(e.message, "unknown field");
        let e = check("SimulationRequest", &json!({"scenario": "nope"}), "request").unwrap_err();
        assert_eq!(e.field, "request.scenario");
        let e = check(
            "SimulationRequest",
            &json!({"parameters": {"vehicle": {"mass_kg": "x"}}}),
            "",
        )
        .unwrap_err();
        assert_eq!(e.field, "parameters.vehicle.mass_kg");
        assert_eq!(e.message, "must be number or null, not string");
        let e = check("SimulationRequest", &json!([]), "").unwrap_err();
        assert_eq!(e.field, "request");
        let e = check(
            "SimulationRequest",
            &json!({"scenario": {"t_end_s": 1, "steps": [{"t_s": -1}]}}),
            "",
        )
        .unwrap_err();
        assert_eq!(e.field, "scenario.steps[0].t_s");
        // An unknown or misspelt field of a custom scenario is named, not answered with the
        // scenario names of the other shape.
        for (bad, field) in [
            (json!({"t_end_s": 5, "step": []}), "scenario.step"),
            (json!({"tend_s": 5}), "scenario.tend_s"),
            (json!({"t_end_s": 5, "zz": 1}), "scenario.zz"),
        ] {
            let e = check("SimulationRequest", &json!({"scenario": bad}), "").unwrap_err();
            assert_eq!(
                (e.field.as_str(), e.message.as_str()),
                (field, "unknown field")
            );
        }
        let e = check("FitRequest", &json!({"measurements": [{}]}), "").unwrap_err();
        assert_eq!(e.field, "measurements[0].ratio_geometric");
        assert_eq!(e.message, "missing field");
        check(
            "SimulationRequest",
            &json!({"scenario": "paper_fig8", "parameters": {"vehicle": {"mass_kg": 1800}}}),
            "",
        )
        .unwrap();
    }

    #[test]
    fn null_is_accepted_where_a_field_is_optional() {
        check(
            "SimulationRequest",
            &json!({"scenario": null, "parameters": null, "t_end_s": null, "sample_interval_s": null}),
            "",
        )
        .unwrap();
        check(
            "SimulationRequest",
            &json!({"parameters": {"vehicle": null, "solver": {"method": null, "rtol": null}}}),
            "",
        )
        .unwrap();
        let e = check(
            "FitRequest",
            &json!({"measurements": null, "model": null}),
            "",
        )
        .unwrap_err();
        assert_eq!(e.field, "measurements");
    }
}
