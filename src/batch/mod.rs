//! Batches (MODEL.md §14): one base simulation request and variations over its request
//! paths, combined as a grid or zipped; every run is independent, so runs go in parallel,
//! and the answer is a table with one row per run (its varied values and the chosen summary
//! figures, or its error). A batch splits by run index into shards that any scheduler can
//! run, and the shards' tables merge back into the whole one.
//!
//! Validation happens once, before any run ([`BatchRequest::plan`]): each path must exist in
//! the `SimulationRequest` schema, each varied value applied to the base must pass the same
//! parsing path as a simulation body, and the run count and the simulated time are capped.
//! What only a run can find (the model rejects a combination, the integrator fails) is that
//! run's row error, not a failed batch.

pub mod path;
mod run;
mod table;

use std::sync::LazyLock;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::ValidationError;
use crate::params::DrivelineKind;
use crate::sim::SimulationRequest;
use crate::sim::report::Summary;
use crate::sim::request::unread_in_run;

pub use path::RequestPath;
use path::Segment;
pub use run::{Row, RowError, run_rows, thread_pool};
pub use table::{MergeError, Table, TableDoc, csv_header, merge, write_csv_row};

/// How the value lists of `vary` make runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Combine {
    /// Every combination; the first path of `vary` varies slowest (row-major).
    #[default]
    Grid,
    /// The i-th run takes the i-th value of every path (all lists the same length).
    Zip,
}

/// The values of one varied path: a list, or `{"linspace": [first, last, count]}`.
#[derive(Debug, Clone, PartialEq)]
pub enum VaryValues {
    List(Vec<Value>),
    /// The count is checked to be a whole number in [`expand`]: JSON has one number type,
    /// and a client generated from the spec (`number`) writes 3 as `3.0`.
    Linspace {
        linspace: (f64, f64, f64),
    },
}

impl<'de> Deserialize<'de> for VaryValues {
    /// Either shape, with a message that says what was expected (an untagged enum answered
    /// "data did not match any variant of untagged enum VaryValues").
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const EXPECTED: &str =
            "expected a list of values or {\"linspace\": [first, last, count]} (three numbers)";
        // `{"linspace": [a, b, n]}` and nothing else beside it.
        let linspace =
            |m: &serde_json::Map<String, Value>| match m.get("linspace")?.as_array()?.as_slice() {
                [a, b, n] if m.len() == 1 => Some((a.as_f64()?, b.as_f64()?, n.as_f64()?)),
                _ => None,
            };
        match Value::deserialize(d)? {
            Value::Array(list) => Ok(VaryValues::List(list)),
            Value::Object(m) => linspace(&m)
                .map(|linspace| VaryValues::Linspace { linspace })
                .ok_or_else(|| serde::de::Error::custom(EXPECTED)),
            _ => Err(serde::de::Error::custom(EXPECTED)),
        }
    }
}

/// `POST /api/v1/batches` and `gncvt batch --request`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchRequest {
    /// A simulation request; every run starts from it.
    #[serde(default = "empty_object")]
    pub base: Value,
    /// Request paths (`parameters.vehicle.mass_kg`, `scenario`, `scenario.steps[1].t_s`) and
    /// their values. Kept in the order they were written (see [`BatchRequest::from_json`]).
    #[serde(default, deserialize_with = "ordered_vary")]
    pub vary: Vec<(String, VaryValues)>,
    #[serde(default)]
    pub combine: Combine,
    /// Summary figures in the table; all of them when absent.
    #[serde(default)]
    pub outputs: Option<Vec<String>>,
}

fn empty_object() -> Value {
    Value::Object(Default::default())
}

fn ordered_vary<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Vec<(String, VaryValues)>, D::Error> {
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = Vec<(String, VaryValues)>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of request paths and their values")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut m: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out: Vec<(String, VaryValues)> = Vec::new();
            while let Some((k, v)) = m.next_entry::<String, VaryValues>()? {
                if out.iter().any(|(p, _)| *p == k) {
                    return Err(serde::de::Error::custom(format!("duplicate path `{k}`")));
                }
                out.push((k, v));
            }
            Ok(out)
        }
    }
    d.deserialize_map(V)
}

/// The summary figures a batch can report (the `Summary` schema's properties, by name).
pub static SUMMARY_NAMES: LazyLock<Vec<String>> = LazyLock::new(|| {
    use utoipa::PartialSchema;
    let schema = serde_json::to_value(Summary::schema()).unwrap_or_default();
    schema["properties"]
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default()
});

/// A validated batch: what runs, in which order.
#[derive(Debug, Clone)]
pub struct BatchPlan {
    /// The base request as JSON, with the batch's sample interval applied.
    base: Value,
    paths: Vec<RequestPath>,
    values: Vec<Vec<Value>>,
    pub combine: Combine,
    pub outputs: Vec<String>,
    pub runs: usize,
    /// Runs × the longest simulated time any varied value gives (an upper bound).
    pub work_s: f64,
    /// What the base sets, away from its defaults, that no run's driveline reads
    /// ([`crate::params::Parameters::without_effect_on`]): said, not dropped in silence.
    pub parameters_without_effect: Vec<String>,
}

impl BatchRequest {
    /// At most this many runs in one batch (summary only: a table of about 30 MB).
    pub const MAX_RUNS: usize = 100_000;
    /// At most this much simulated time over all runs (runs × seconds per run); about
    /// 4 CPU minutes at the fig-8 speed of 0.1 ms per simulated second.
    pub const MAX_WORK_S: f64 = 2_000_000.0;
    /// At most this many varied paths.
    pub const MAX_PATHS: usize = 16;
    /// Without an explicit `sample_interval_s` in the base, runs sample at the coarsest
    /// admissible interval: the summary does not depend on the grid (within 0.5 %,
    /// `tests/summary_sampling.rs`), and a run then keeps almost no signals.
    pub const SAMPLE_INTERVAL_S: f64 = SimulationRequest::SAMPLE_INTERVAL_S.max;

    /// Parse JSON text through the service's parsing path (schema `BatchRequest`, then serde
    /// with field paths), keeping `vary` in the order written.
    pub fn from_json(text: &str) -> Result<Self, ValidationError> {
        use crate::api::{ApiError, request};
        let value = request::json_value(text, "the batch request").map_err(|e| match e {
            ApiError::Validation(v) => v,
            other => ValidationError::new("request", other.to_string()),
        })?;
        Self::from_value(&value, text)
    }

    /// The parsed `value` of JSON `text` checked against the schema and deserialized; the
    /// order of `vary` is read from `text` (a JSON value's map is sorted).
    pub fn from_value(value: &Value, text: &str) -> Result<Self, ValidationError> {
        use crate::api::{ApiError, request};
        let mut req: BatchRequest =
            request::from_value(value, "BatchRequest", "").map_err(|e| match e {
                ApiError::Validation(v) => v,
                other => ValidationError::new("request", other.to_string()),
            })?;
        if let Ok(order) = serde_json::from_str::<VaryOrder>(text) {
            let pos = |p: &str| order.0.iter().position(|o| o == p).unwrap_or(usize::MAX);
            req.vary.sort_by_key(|(p, _)| pos(p));
        }
        Ok(req)
    }

    /// Validate everything that can be checked before a run.
    pub fn plan(&self) -> Result<BatchPlan, ValidationError> {
        let mut base: SimulationRequest = parse_request(&self.base, "base")?;
        let mut base_json = self.base.clone();
        let varies_dt = self.vary.iter().any(|(p, _)| p == "sample_interval_s");
        if base_json
            .get("sample_interval_s")
            .is_none_or(Value::is_null)
            && !varies_dt
        {
            base_json["sample_interval_s"] = Value::from(Self::SAMPLE_INTERVAL_S);
            base.sample_interval_s = Some(Self::SAMPLE_INTERVAL_S);
        }
        if self.vary.len() > Self::MAX_PATHS {
            return Err(ValidationError::new(
                "vary",
                format!(
                    "has {} paths; at most {} are allowed",
                    self.vary.len(),
                    Self::MAX_PATHS
                ),
            ));
        }
        let outputs = self.outputs()?;
        let mut paths = Vec::new();
        let mut values = Vec::new();
        let base_scenario = base.resolved_scenario().map_err(|e| e.under("base"))?;
        let mut longest_s = base_scenario.t_end_s;
        // What no run reads whatever its driveline: unread in the base and in the base with
        // each varied value (each condition of `unread_in_run` is decided by one path).
        let mut unread_everywhere = unread_in_run(&base.parameters, &base_scenario);
        // The drivelines the runs use: those of a path that sets the kind, else the base's.
        let mut kinds: Vec<DrivelineKind> = Vec::new();
        for (name, vary) in &self.vary {
            let field = format!("vary.{name}");
            let path = RequestPath::parse(name).map_err(|m| ValidationError::new(&field, m))?;
            // A path inside another (or the same one written again) sets what the other
            // sets: the later value won and the row showed the earlier one, a value never
            // run (`parameters.vehicle.mass_kg` 1500 beside `parameters.vehicle` holding
            // 1600: the row read 1500 and the run had 1600).
            if let Some(other) = paths.iter().find(|p: &&RequestPath| p.overlaps(&path)) {
                return Err(ValidationError::new(
                    &field,
                    format!(
                        "overlaps vary.{}: one path sets what the other does; vary each value once",
                        other.as_str()
                    ),
                ));
            }
            if !crate::api::schema_check::has_path("SimulationRequest", path.segments()) {
                return Err(ValidationError::new(
                    &field,
                    "is not a path of a simulation request (see the SimulationRequest schema)",
                ));
            }
            let list = expand(vary, &field)?;
            for (i, v) in list.iter().enumerate() {
                let mut probe = base_json.clone();
                path.set(&mut probe, v.clone())
                    .map_err(|m| ValidationError::new(&field, m))?;
                let req =
                    parse_request(&probe, "").map_err(|e| value_error(&field, i, v, &path, e))?;
                let sc = req
                    .resolved_scenario()
                    .map_err(|e| value_error(&field, i, v, &path, e))?;
                longest_s = longest_s.max(sc.t_end_s);
                let unread = unread_in_run(&req.parameters, &sc);
                unread_everywhere.retain(|u| unread.contains(u));
                if sets_driveline(&path) && !kinds.contains(&req.parameters.driveline.kind) {
                    kinds.push(req.parameters.driveline.kind);
                }
            }
            paths.push(path);
            values.push(list);
        }
        if kinds.is_empty() {
            kinds.push(base.parameters.driveline.kind);
        }
        unread_by_every_run(&self.vary, &kinds, &unread_everywhere)?;
        let mut parameters_without_effect = base.parameters.without_effect_on(kinds[0]);
        for kind in &kinds[1..] {
            let other = base.parameters.without_effect_on(*kind);
            parameters_without_effect.retain(|p| other.contains(p));
        }
        let in_no_run: Vec<&str> = unread_everywhere.iter().map(|(p, _)| *p).collect();
        parameters_without_effect.extend(base.parameters.set_among(&in_no_run));
        parameters_without_effect.sort();
        parameters_without_effect.dedup();
        let runs = self.count_runs(&values)?;
        let work_s = runs as f64 * longest_s;
        if work_s > Self::MAX_WORK_S {
            return Err(ValidationError::new(
                "vary",
                format!(
                    "asks for {runs} runs of up to {longest_s} s: {work_s} simulated seconds; at most {} are allowed",
                    Self::MAX_WORK_S
                ),
            ));
        }
        Ok(BatchPlan {
            base: base_json,
            paths,
            values,
            combine: self.combine,
            outputs,
            runs,
            work_s,
            parameters_without_effect,
        })
    }

    fn outputs(&self) -> Result<Vec<String>, ValidationError> {
        let Some(list) = &self.outputs else {
            return Ok(SUMMARY_NAMES.clone());
        };
        for (i, name) in list.iter().enumerate() {
            if !SUMMARY_NAMES.contains(name) {
                return Err(ValidationError::new(
                    format!("outputs[{i}]"),
                    format!(
                        "`{name}` is not a summary figure; they are {}",
                        SUMMARY_NAMES.join(", ")
                    ),
                ));
            }
            if list[..i].contains(name) {
                return Err(ValidationError::new(
                    format!("outputs[{i}]"),
                    format!("`{name}` is listed twice"),
                ));
            }
        }
        Ok(list.clone())
    }

    fn count_runs(&self, values: &[Vec<Value>]) -> Result<usize, ValidationError> {
        let max = Self::MAX_RUNS;
        let too_many = |n: String| {
            ValidationError::new("vary", format!("gives {n} runs; at most {max} are allowed"))
        };
        let runs = match self.combine {
            Combine::Grid => values.iter().try_fold(1usize, |acc, v| {
                acc.checked_mul(v.len()).filter(|&n| n <= max)
            }),
            Combine::Zip => {
                let n = values.first().map_or(1, Vec::len);
                if let Some(k) = values.iter().position(|v| v.len() != n) {
                    let (first, other) = (&self.vary[0].0, &self.vary[k].0);
                    return Err(ValidationError::new(
                        format!("vary.{other}"),
                        format!(
                            "has {} values, but `zip` needs as many as every path ({n} for vary.{first})",
                            values[k].len()
                        ),
                    ));
                }
                Some(n)
            }
        };
        match runs {
            Some(n) if n <= max => Ok(n),
            Some(n) => Err(too_many(n.to_string())),
            None => Err(too_many(format!("more than {max}"))),
        }
    }
}

/// Whether setting `path` may change a run's driveline.
fn sets_driveline(path: &RequestPath) -> bool {
    let kind = ["parameters", "driveline", "kind"];
    let segs = path.segments();
    segs.len() <= kind.len()
        && segs
            .iter()
            .zip(kind)
            .all(|(s, k)| matches!(s, Segment::Member(m) if m == k))
}

/// A varied parameter that no run reads (by its driveline, or by what every run is:
/// `unread_everywhere`, from [`crate::sim::request::unread_in_run`]: a noise seed where no
/// run has noise, the driver where no run follows a trace) would give rows that differ in
/// it alone: refused, naming it, rather than run.
fn unread_by_every_run(
    vary: &[(String, VaryValues)],
    kinds: &[DrivelineKind],
    unread_everywhere: &[(&str, &str)],
) -> Result<(), ValidationError> {
    for (name, _) in vary {
        let Some(rest) = name.strip_prefix("parameters.") else {
            continue;
        };
        if let Some((_, why)) = unread_everywhere
            .iter()
            .find(|(u, _)| crate::params::at_or_below(rest, u))
        {
            return Err(ValidationError::new(
                format!("vary.{name}"),
                format!(
                    "is read by no run of this batch ({why} in every run): its rows would \
                     differ in this value alone"
                ),
            ));
        }
        if kinds.iter().all(|k| !k.reads(rest)) {
            let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
            return Err(ValidationError::new(
                format!("vary.{name}"),
                format!(
                    "is not read by the {} driveline, which every run of this batch uses: \
                     its rows would differ in this value alone (vary parameters.driveline.kind \
                     as well, or leave it out)",
                    names.join(" or ")
                ),
            ));
        }
    }
    Ok(())
}

impl utoipa::PartialSchema for BatchRequest {
    /// Written out, since `vary` is a map of paths to one of two value shapes and every cap
    /// is this type's constant.
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        let max = Self::MAX_RUNS;
        let schema = serde_json::json!({
            "type": "object", "additionalProperties": false,
            "description": format!(
                "A batch (MODEL.md §14): runs of `base` with the values of `vary` laid over it. At most {max} runs and {} simulated seconds in all (runs × the longest run); a path that a simulation request cannot hold, or a parameter that no run reads (`parameters.controller.slip_gain_n` on a TC-CVT base, `parameters.sensor.seed` where no run has slip noise, the driver where no run follows a speed trace), is refused naming `vary.<path>`, a value its schema rejects naming `vary.<path>[i]`. Unless `base` sets `sample_interval_s`, runs sample every {} s (the summary does not depend on it).",
                Self::MAX_WORK_S, Self::SAMPLE_INTERVAL_S),
            "properties": {
                "base": {"$ref": "#/components/schemas/SimulationRequest"},
                "vary": {"type": "object", "maxProperties": Self::MAX_PATHS,
                    "description": "Request paths (`parameters.vehicle.mass_kg`, `scenario`, `parameters.driveline`, `scenario.steps[1].t_s`) and their values; a path is set in `base` (missing objects on the way are made). In a grid the first path varies slowest.",
                    "additionalProperties": {"$ref": "#/components/schemas/VaryValues"}},
                // The `Combine` component (an inline enum made openapi-python-client write
                // three identical enum classes for this one field).
                "combine": {"$ref": "#/components/schemas/Combine",
                    "description": "`grid` (the default): every combination, row-major in the order of `vary`; `zip`: the i-th value of every path together (all lists as long)"},
                "outputs": {"type": "array", "items": {"type": "string", "enum": *SUMMARY_NAMES},
                    "description": "Summary figures in the table (default: all)"},
            },
        });
        serde_json::from_value(schema).unwrap_or_default()
    }
}

impl BatchRequest {
    /// The component schemas `BatchRequest` refers to: the two shapes of a path's values.
    pub fn value_schemas() -> Vec<(&'static str, Value)> {
        let max = Self::MAX_RUNS;
        vec![
            (
                "VaryValues",
                serde_json::json!({"oneOf": [{"$ref": "#/components/schemas/VaryList"},
                {"$ref": "#/components/schemas/VaryLinspace"}],
                "description": "The values of one path: a list, or evenly spaced numbers"}),
            ),
            (
                "VaryList",
                serde_json::json!({"type": "array", "minItems": 1, "maxItems": max,
                "items": {"description": "A value the path admits"},
                "description": "The values, each a JSON value the path admits"}),
            ),
            (
                "VaryLinspace",
                serde_json::json!({"type": "object", "additionalProperties": false,
                "required": ["linspace"],
                "properties": {"linspace": {"type": "array", "minItems": 3, "maxItems": 3,
                    "items": {"type": "number", "format": "double"},
                    "description": format!("[first, last, count]: `count` values evenly from first to last inclusive; count an integer within [1, {max}]")}}}),
            ),
        ]
    }
}

impl utoipa::ToSchema for BatchRequest {}

/// Reads only the key order of `vary`.
struct VaryOrder(Vec<String>);

impl<'de> Deserialize<'de> for VaryOrder {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        struct Outer {
            #[serde(default, deserialize_with = "keys")]
            vary: Vec<String>,
        }
        fn keys<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<String>, D::Error> {
            let m: Vec<(String, serde::de::IgnoredAny)> = ordered_pairs(d)?;
            Ok(m.into_iter().map(|(k, _)| k).collect())
        }
        Outer::deserialize(d).map(|o| VaryOrder(o.vary))
    }
}

fn ordered_pairs<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Vec<(String, T)>, D::Error> {
    struct V<T>(std::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for V<T> {
        type Value = Vec<(String, T)>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut m: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(e) = m.next_entry()? {
                out.push(e);
            }
            Ok(out)
        }
    }
    d.deserialize_map(V(std::marker::PhantomData))
}

/// A simulation request from JSON through the simulation body's parsing path.
fn parse_request(value: &Value, prefix: &str) -> Result<SimulationRequest, ValidationError> {
    use crate::api::{ApiError, request};
    request::simulation_request(value, prefix).map_err(|e| match e {
        ApiError::Validation(v) => v,
        other => ValidationError::new(prefix, other.to_string()),
    })
}

/// The error of the `i`-th value of `vary.<path>`: the field `vary.<path>[i]`, the message
/// names the value and, when deeper than the path, the request field at fault.
fn value_error(
    field: &str,
    i: usize,
    v: &Value,
    path: &RequestPath,
    e: ValidationError,
) -> ValidationError {
    let shown = {
        let s = v.to_string();
        if s.chars().count() > 60 {
            format!("{}…", s.chars().take(57).collect::<String>())
        } else {
            s
        }
    };
    let message = if e.field == path.as_str() || e.field == "request" {
        format!("{shown}: {}", e.message)
    } else {
        format!("{shown}: {} {}", e.field, e.message)
    };
    ValidationError::new(format!("{field}[{i}]"), message)
}

/// The values of one path: a list as given, a linspace evenly from its first to its last.
fn expand(vary: &VaryValues, field: &str) -> Result<Vec<Value>, ValidationError> {
    let max = BatchRequest::MAX_RUNS;
    match vary {
        VaryValues::List(list) if list.is_empty() => {
            Err(ValidationError::new(field, "must hold at least one value"))
        }
        VaryValues::List(list) if list.len() > max => Err(ValidationError::new(
            field,
            format!("holds {} values; at most {max} are allowed", list.len()),
        )),
        VaryValues::List(list) => Ok(list.clone()),
        &VaryValues::Linspace {
            linspace: (a, b, n),
        } => {
            let f = format!("{field}.linspace");
            if !(a.is_finite() && b.is_finite()) {
                return Err(ValidationError::new(
                    f,
                    "first and last must be finite numbers",
                ));
            }
            if !(n.fract() == 0.0 && (1.0..=max as f64).contains(&n)) {
                return Err(ValidationError::new(
                    f,
                    format!("count must be a whole number within [1, {max}], not {n}"),
                ));
            }
            Ok(linspace(a, b, n as usize)
                .into_iter()
                .map(Value::from)
                .collect())
        }
    }
}

/// `n` values from `a` to `b` inclusive (just `a` for one).
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![a];
    }
    (0..n)
        // Weighted ends over one division: decimal steps stay decimal (0.01..0.03 gives 0.02).
        .map(|i| match i {
            0 => a,
            _ if i == n - 1 => b,
            _ => (a * (n - 1 - i) as f64 + b * i as f64) / (n - 1) as f64,
        })
        .collect()
}

/// Which runs of a batch one shard holds: run `r` belongs to shard `r mod count`, so the
/// shards of a grid whose slow axis makes long and short runs get their share of both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };
    /// At most this many shards.
    pub const MAX_COUNT: usize = 100_000;

    /// `I/N` with `0 <= I < N`.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || {
            format!(
                "`{s}`: a shard is I/N with 0 <= I < N <= {}",
                Self::MAX_COUNT
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count || count > Self::MAX_COUNT {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The runs of this shard of a batch of `runs`, in run order.
    pub fn runs(self, runs: usize) -> impl Iterator<Item = usize> + Clone {
        (self.index..runs).step_by(self.count)
    }

    pub fn len(self, runs: usize) -> usize {
        runs.saturating_sub(self.index).div_ceil(self.count)
    }

    pub fn is_empty(self, runs: usize) -> bool {
        self.len(runs) == 0
    }
}

impl BatchPlan {
    pub fn paths(&self) -> impl Iterator<Item = &str> {
        self.paths.iter().map(RequestPath::as_str)
    }

    /// What identifies the batch: SHA-256 (hex) of its base request as it runs, its paths
    /// with their expanded values, `combine` and the outputs. Every shard of one batch
    /// carries the same, so a merge refuses shards of another sweep with the same paths
    /// (it merged them into one table before: stale shard files of an earlier sweep).
    pub fn fingerprint(&self) -> String {
        use sha2::{Digest, Sha256};
        let doc = serde_json::json!({
            "base": self.base,
            "vary": self.paths().zip(&self.values).collect::<Vec<_>>(),
            "combine": self.combine,
            "outputs": self.outputs,
        });
        Sha256::digest(doc.to_string().as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// The index into each path's values that run `run` takes.
    pub fn value_indices(&self, run: usize) -> Vec<usize> {
        match self.combine {
            Combine::Zip => vec![run; self.values.len()],
            Combine::Grid => {
                let mut rest = run;
                let mut out = vec![0; self.values.len()];
                for (k, v) in self.values.iter().enumerate().rev() {
                    out[k] = rest % v.len();
                    rest /= v.len();
                }
                out
            }
        }
    }

    /// The varied values of run `run`, in path order.
    pub fn values_of(&self, run: usize) -> Vec<&Value> {
        self.value_indices(run)
            .into_iter()
            .zip(&self.values)
            .map(|(i, v)| &v[i])
            .collect()
    }

    /// The simulation request of run `run` (the same parsing path as a simulation body).
    pub fn request(&self, run: usize) -> Result<SimulationRequest, ValidationError> {
        let mut v = self.base.clone();
        for (path, value) in self.paths.iter().zip(self.values_of(run)) {
            path.set(&mut v, value.clone())
                .map_err(|m| ValidationError::new(format!("vary.{}", path.as_str()), m))?;
        }
        parse_request(&v, "")
    }

    /// A rough size of the finished table in memory, for the server's byte budget.
    pub fn table_bytes(&self) -> usize {
        let per_row = 8 + 8 * self.paths.len() + 16 * self.outputs.len() + 8;
        self.runs.saturating_mul(per_row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn plan(v: Value) -> Result<BatchPlan, ValidationError> {
        BatchRequest::from_json(&v.to_string())?.plan()
    }

    #[test]
    fn a_grid_is_row_major_in_the_written_order() {
        let text = r#"{"base": {"t_end_s": 1}, "vary": {"parameters.vehicle.mass_kg": [1500, 1800],
            "parameters.controller.slip_setpoint": {"linspace": [0.01, 0.03, 3]}}}"#;
        let p = BatchRequest::from_json(text).unwrap().plan().unwrap();
        assert_eq!(p.runs, 6);
        assert_eq!(
            p.paths().collect::<Vec<_>>()[0],
            "parameters.vehicle.mass_kg"
        );
        let rows: Vec<Vec<f64>> = (0..6)
            .map(|r| p.values_of(r).iter().map(|v| v.as_f64().unwrap()).collect())
            .collect();
        assert_eq!(rows[0], [1500.0, 0.01]);
        assert_eq!(rows[1], [1500.0, 0.02]);
        assert_eq!(rows[2], [1500.0, 0.03]);
        assert_eq!(rows[3], [1800.0, 0.01]);
        let req = p.request(4).unwrap();
        assert_eq!(req.parameters.vehicle.mass_kg, 1800.0);
        assert_eq!(req.sample_interval_s, Some(BatchRequest::SAMPLE_INTERVAL_S));
    }

    #[test]
    fn a_parameter_no_run_reads_is_refused_by_name() {
        let tc = json!({"parameters": {"driveline": {"kind": "tc_cvt"}}});
        let gain = json!([3e5, 4e5]);
        let e = plan(json!({"base": tc, "vary": {"parameters.controller.slip_gain_n": gain}}))
            .unwrap_err();
        assert_eq!(e.field, "vary.parameters.controller.slip_gain_n");
        assert!(e.message.contains("tc_cvt"), "{}", e.message);
        let e = plan(json!({"vary": {"parameters.torque_converter.lockup_ramp_s": [0.3, 0.5]}}))
            .unwrap_err();
        assert_eq!(e.field, "vary.parameters.torque_converter.lockup_ramp_s");
        // Read by one of the runs' drivelines, or by the TC-CVT too: kept.
        let both = json!(["gn_cvt", "tc_cvt"]);
        let p = plan(json!({"vary": {"parameters.driveline.kind": both,
            "parameters.controller.slip_gain_n": gain}}))
        .unwrap();
        assert_eq!(p.runs, 4);
        let p = plan(
            json!({"vary": {"parameters.driveline": [{"kind": "tc_cvt"}],
            "parameters.tc_cvt_control.safety_factor": [1.2, 1.4]}}),
        )
        .unwrap();
        assert_eq!(p.runs, 2);
        let p =
            plan(json!({"base": tc, "vary": {"parameters.controller.clamp_force_max_n": [4e4]}}))
                .unwrap();
        assert!(p.parameters_without_effect.is_empty());
        // Set in the base: said with the plan (and the job's status), not refused.
        let base = json!({"parameters": {"driveline": {"kind": "tc_cvt"},
            "controller": {"slip_gain_n": 5e5}, "tc_cvt_control": {"safety_factor": 1.4}}});
        let p =
            plan(json!({"base": base, "vary": {"parameters.vehicle.mass_kg": [1500]}})).unwrap();
        assert_eq!(
            p.parameters_without_effect,
            ["parameters.controller.slip_gain_n"]
        );
        let p = plan(json!({"base": base, "vary": {"parameters.driveline.kind": both}})).unwrap();
        assert!(
            p.parameters_without_effect.is_empty(),
            "{:?}",
            p.parameters_without_effect
        );
    }

    #[test]
    fn a_parameter_no_run_reads_whatever_its_driveline_is_refused_or_named() {
        // Seeds swept without noise: every row the same run.
        let seeds = json!({"linspace": [1, 5, 5]});
        let e = plan(json!({"vary": {"parameters.sensor.seed": seeds}})).unwrap_err();
        assert_eq!(e.field, "vary.parameters.sensor.seed");
        assert!(e.message.contains("slip_noise_std is 0"), "{}", e.message);
        // With noise in the base, or in some run: read.
        let noisy = json!({"parameters": {"sensor": {"slip_noise_std": 0.002}}});
        assert_eq!(
            plan(json!({"base": noisy, "vary": {"parameters.sensor.seed": seeds}}))
                .unwrap()
                .runs,
            5
        );
        let p = plan(
            json!({"vary": {"parameters.sensor.slip_noise_std": [0.0, 0.002],
            "parameters.sensor.seed": [1, 2]}}),
        )
        .unwrap();
        assert_eq!(p.runs, 4);
        // The driver on scripted runs (paper_fig8, the default scenario), but not where a
        // run follows a trace.
        let kp = json!([5000, 8000]);
        let e = plan(json!({"vary": {"parameters.driver.kp_n_s_per_m": kp}})).unwrap_err();
        assert_eq!(e.field, "vary.parameters.driver.kp_n_s_per_m");
        assert!(e.message.contains("no speed trace"), "{}", e.message);
        let p = plan(json!({"vary": {"scenario": ["paper_fig8", "cycle_udds"],
            "parameters.driver.kp_n_s_per_m": kp}}))
        .unwrap();
        assert_eq!(p.runs, 4);
        // Set in the base, unread by every run: named with the plan.
        let base = json!({"parameters": {"sensor": {"seed": 9}, "driver": {"ki_n_per_m": 100}}});
        let p =
            plan(json!({"base": base, "vary": {"parameters.vehicle.mass_kg": [1500]}})).unwrap();
        assert_eq!(
            p.parameters_without_effect,
            ["parameters.driver.ki_n_per_m", "parameters.sensor.seed"]
        );
    }

    #[test]
    fn a_linspace_count_is_a_whole_number_however_it_is_written() {
        // A client generated from the spec (`number`) writes the count 3 as 3.0.
        for n in [json!(3), json!(3.0), json!(3e0)] {
            let p = plan(
                json!({"vary": {"parameters.vehicle.mass_kg": {"linspace": [1000, 2000, n]}}}),
            )
            .unwrap();
            assert_eq!(p.runs, 3);
        }
        for n in [json!(2.5), json!(-1), json!(0)] {
            let e = plan(
                json!({"vary": {"parameters.vehicle.mass_kg": {"linspace": [1000, 2000, n]}}}),
            )
            .unwrap_err();
            assert_eq!(e.field, "vary.parameters.vehicle.mass_kg.linspace");
            assert!(e.message.contains("whole number"), "{}", e.message);
        }
        // Another shape is named with what is wrong with it.
        for bad in [
            json!({"linspace": [1, 2]}),
            json!({"lin": [1, 2, 3]}),
            json!(5),
        ] {
            let e = BatchRequest::from_json(
                &json!({"vary": {"parameters.vehicle.mass_kg": bad}}).to_string(),
            )
            .unwrap_err();
            assert!(
                e.field.starts_with("vary.parameters.vehicle.mass_kg")
                    && !e.message.contains("untagged"),
                "{}: {}",
                e.field,
                e.message
            );
        }
    }

    #[test]
    fn zip_pairs_values_and_needs_equal_lengths() {
        let p = plan(json!({"combine": "zip", "vary": {"t_end_s": [1, 2], "parameters.vehicle.mass_kg": [1500, 1600]}}))
            .unwrap();
        assert_eq!(p.runs, 2);
        let e = plan(json!({"combine": "zip", "vary": {"t_end_s": [1, 2], "parameters.vehicle.mass_kg": [1500]}}))
            .unwrap_err();
        // A `json!` object is sorted: the mass is the first path, `t_end_s` the odd one.
        assert_eq!(e.field, "vary.t_end_s");
    }

    #[test]
    fn bad_paths_values_and_caps_are_named() {
        let e = plan(json!({"vary": {"parameters.vehicle.mass": [1]}})).unwrap_err();
        assert_eq!(e.field, "vary.parameters.vehicle.mass");
        let e = plan(json!({"vary": {"parameters.vehicle.mass_kg": [1500, 1600, 1700, "heavy"]}}))
            .unwrap_err();
        assert_eq!(e.field, "vary.parameters.vehicle.mass_kg[3]");
        assert!(e.message.contains("number"), "{}", e.message);
        let e = plan(json!({"vary": {"scenario": ["paper_fig8", "nope"]}})).unwrap_err();
        assert_eq!(e.field, "vary.scenario[1]");
        let e = plan(json!({"vary": {"t_end_s": {"linspace": [0.1, 1, 400]},
            "parameters.vehicle.mass_kg": {"linspace": [1000, 2000, 400]}}}))
        .unwrap_err();
        assert_eq!(e.field, "vary");
        assert!(
            e.message.contains(&BatchRequest::MAX_RUNS.to_string()),
            "{}",
            e.message
        );
        let e = plan(json!({"vary": {"t_end_s": [3600], "parameters.vehicle.mass_kg": {"linspace": [1000, 2000, 1000]}}}))
            .unwrap_err();
        assert_eq!(e.field, "vary");
        assert!(e.message.contains("simulated seconds"), "{}", e.message);
        let e = plan(json!({"outputs": ["fuel_g", "bogus"]})).unwrap_err();
        assert_eq!(e.field, "outputs[1]");
        let e = plan(json!({"base": {"parameters": {"vehicle": {"mass_kg": "x"}}}})).unwrap_err();
        assert_eq!(e.field, "base.parameters.vehicle.mass_kg");
        let e = plan(json!({"vary": {"parameters.vehicle.mass_kg": []}})).unwrap_err();
        assert_eq!(e.field, "vary.parameters.vehicle.mass_kg");
        // A path inside another is refused, naming the later one.
        for (text, later, earlier) in [
            (
                r#"{"vary": {"parameters.vehicle.mass_kg": [1500], "parameters.vehicle": [{"mass_kg": 1600}]}}"#,
                "vary.parameters.vehicle",
                "vary.parameters.vehicle.mass_kg",
            ),
            (
                r#"{"vary": {"scenario": ["paper_fig8"], "scenario.t_end_s": [3]}}"#,
                "vary.scenario.t_end_s",
                "vary.scenario",
            ),
        ] {
            let e = BatchRequest::from_json(text).unwrap().plan().unwrap_err();
            assert_eq!(e.field, later, "{text}");
            assert!(e.message.contains(earlier), "{}", e.message);
        }
        // Siblings and a path beside an index are not overlaps.
        assert!(
            plan(json!({"vary": {"parameters.vehicle.mass_kg": [1500],
            "parameters.vehicle.wheel_radius_m": [0.3]}}))
            .is_ok()
        );
    }

    #[test]
    fn whole_sections_and_nested_paths_can_vary() {
        let p = plan(
            json!({"vary": {"scenario": ["paper_fig8", "reverse_launch"],
            "parameters.vehicle": [{"mass_kg": 1500}, {"mass_kg": 1900, "wheel_radius_m": 0.31}]}}),
        );
        let p = p.unwrap();
        assert_eq!(p.runs, 4);
        assert_eq!(p.request(3).unwrap().parameters.vehicle.mass_kg, 1900.0);
        let e = plan(json!({"vary": {"parameters.vehicle": [{"mass": 1}]}})).unwrap_err();
        assert_eq!(e.field, "vary.parameters.vehicle[0]");
        assert!(
            e.message.contains("parameters.vehicle.mass"),
            "{}",
            e.message
        );
        let p = plan(json!({"base": {"scenario": {"t_end_s": 2, "steps": [{"t_s": 0.5, "torque_out_demand_nm": 100}]}},
            "vary": {"scenario.steps[0].torque_out_demand_nm": [100, 200]}}))
        .unwrap();
        let sc = serde_json::to_value(p.request(1).unwrap().resolved_scenario().unwrap()).unwrap();
        assert_eq!(sc["steps"][0]["torque_out_demand_nm"], json!(200.0));
        // The driveline is a request path like any other.
        let p = plan(json!({"vary": {"parameters.driveline.kind": ["gn_cvt", "tc_cvt"]}})).unwrap();
        assert_eq!(
            p.request(1).unwrap().parameters.driveline.kind,
            crate::params::DrivelineKind::TcCvt
        );
        let e = plan(json!({"vary": {"scenario.steps[3].t_s": [1]}})).unwrap_err();
        assert_eq!(e.field, "vary.scenario.steps[3].t_s");
    }

    #[test]
    fn shards_partition_the_runs() {
        let s = Shard::parse("2/3").unwrap();
        assert_eq!(s.runs(8).collect::<Vec<_>>(), [2, 5]);
        assert!(Shard::parse("3/3").is_err());
        assert!(Shard::parse("0/0").is_err());
        assert!(Shard::parse("x").is_err());
        let mut all: Vec<usize> = (0..7)
            .flat_map(|i| Shard { index: i, count: 7 }.runs(20))
            .collect();
        all.sort();
        assert_eq!(all, (0..20).collect::<Vec<_>>());
    }

    #[test]
    fn linspace_hits_both_ends() {
        assert_eq!(linspace(1.0, 2.0, 3), [1.0, 1.5, 2.0]);
        assert_eq!(linspace(0.01, 0.03, 3), [0.01, 0.02, 0.03]);
        assert_eq!(linspace(0.1, 0.7, 7)[6], 0.7);
        assert_eq!(linspace(5.0, 9.0, 1), [5.0]);
    }
}
