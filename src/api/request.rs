//! The one way a JSON request is read: UTF-8, JSON, the published schema, then serde with
//! field paths into the request type. Simulations, fits and live `start` messages all come
//! through here, so they answer bad input alike (400 for what is not JSON, 422 naming the
//! field for what the schema or the type rejects).

use std::borrow::Cow;

use serde::de::DeserializeOwned;
use serde_json::Value;

use super::{ApiError, accept, schema_check};
use axum::http::HeaderMap;

/// The body as UTF-8 text (400 otherwise).
pub fn utf8(body: &[u8]) -> Result<&str, ApiError> {
    std::str::from_utf8(body).map_err(|_| ApiError::Malformed("the body is not UTF-8".into()))
}

/// JSON text as a value (400 otherwise); `what` names it in the message. A member given
/// twice in one object is refused: parsed into a map, the first would be dropped unseen
/// (`{"mass_kg": 1500, "mass_kg": 3000}` ran 3000 kg).
pub fn json_value(text: &str, what: &str) -> Result<Value, ApiError> {
    serde_json::from_str::<Unique>(text)
        .map(|u| u.0)
        .map_err(|e| ApiError::Malformed(format!("{what} is not valid JSON: {e}")))
}

/// A JSON value whose objects have no member twice (see [`json_value`]).
struct Unique(Value);

impl<'de> serde::Deserialize<'de> for Unique {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(UniqueVisitor).map(Unique)
    }
}

struct UniqueVisitor;

impl<'de> serde::de::Visitor<'de> for UniqueVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(Unique(v)) = seq.next_element()? {
            items.push(v);
        }
        Ok(Value::Array(items))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut members = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let Unique(v) = map.next_value()?;
            if members.contains_key(&key) {
                return Err(serde::de::Error::custom(format_args!(
                    "the member `{key}` is given twice in one object"
                )));
            }
            members.insert(key, v);
        }
        Ok(Value::Object(members))
    }
}

/// A parsed value checked against the component schema `schema` and deserialized, with
/// fields named from `prefix` (`""` for a body, `"request"` inside a live `start`).
pub fn from_value<T: DeserializeOwned>(
    value: &Value,
    schema: &str,
    prefix: &str,
) -> Result<T, ApiError> {
    schema_check::check(schema, value, prefix)?;
    let value = if has_null_member(value) {
        Cow::Owned(without_nulls(value))
    } else {
        Cow::Borrowed(value)
    };
    crate::error::deserialize_named(value.as_ref()).map_err(|e| {
        // The root of a nested request is the prefix itself.
        let e = if e.field == "request" && !prefix.is_empty() {
            crate::error::ValidationError::new(prefix, e.message)
        } else {
            e.under(prefix)
        };
        ApiError::Validation(e)
    })
}

/// A simulation request through [`from_value`], remembering the JSON it came as so that an
/// error of a rule over several fields names the field the request set
/// ([`crate::sim::SimulationRequest::sent`]).
pub fn simulation_request(
    value: &Value,
    prefix: &str,
) -> Result<crate::sim::SimulationRequest, ApiError> {
    from_value::<crate::sim::SimulationRequest>(value, "SimulationRequest", prefix)
        .map(|r| r.sent_as(value.clone()))
}

fn has_null_member(value: &Value) -> bool {
    match value {
        Value::Object(m) => m.values().any(|v| v.is_null() || has_null_member(v)),
        Value::Array(a) => a.iter().any(has_null_member),
        _ => false,
    }
}

/// `value` with every null object member dropped: explicit `null` means "absent" (a generated
/// client sends an unset optional field as `null`; the spec admits null exactly where a field
/// is optional, so after the schema check a null member is an optional one, and serde then
/// applies its default). Nulls inside arrays are values and stay.
fn without_nulls(value: &Value) -> Value {
    match value {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(_, v)| !v.is_null())
                .map(|(k, v)| (k.clone(), without_nulls(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_nulls).collect()),
        other => other.clone(),
    }
}

/// The text of a JSON body: 415 when it is not declared JSON, 400 when it is not UTF-8.
pub fn json_text<'a>(headers: &HeaderMap, body: &'a [u8]) -> Result<&'a str, ApiError> {
    match accept::content_type(headers) {
        Some(ct) if accept::is_json(&ct) => utf8(body),
        other => Err(ApiError::UnsupportedMediaType(format!(
            "expected Content-Type application/json, got {}",
            other.as_deref().unwrap_or("none")
        ))),
    }
}

/// A simulation request's JSON body ([`json_body`]), remembering the JSON it came as, as
/// [`simulation_request`] does; the JSON comes back too.
pub fn simulation_body(
    headers: &HeaderMap,
    body: &[u8],
) -> Result<(crate::sim::SimulationRequest, Value), ApiError> {
    let (req, value): (crate::sim::SimulationRequest, Value) =
        json_body(headers, body, "SimulationRequest")?;
    Ok((req.sent_as(value.clone()), value))
}

/// A JSON body: 415 when it is not declared JSON, then as [`from_value`].
pub fn json_body<T: DeserializeOwned>(
    headers: &HeaderMap,
    body: &[u8],
    schema: &str,
) -> Result<(T, Value), ApiError> {
    let value = json_value(json_text(headers, body)?, "the body")?;
    Ok((from_value(&value, schema, "")?, value))
}
