//! The OpenAPI 3.1 document (committed as `openapi/openapi.json`) and the vendored docs UI.

use std::sync::LazyLock;

use axum::Router;
use axum::http::header;
use axum::response::IntoResponse;
use serde_json::{Value, json};
use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Schema, Type};
use utoipa::openapi::{RefOr, ServerBuilder};
use utoipa::{OpenApi, PartialSchema, ToSchema};
use utoipa_swagger_ui::{Config, SwaggerUi};

use super::{
    AppState, batches, comparisons, cycles, datasets, defaults, error, fits, health, simulations,
};
use crate::control::SlipController;
use crate::scenario::Setpoints;
use crate::sim::live::LiveRun;
use crate::sim::signals::{Signal, Signals};
use crate::sim::{Simulation, SimulationRequest};

#[derive(OpenApi)]
#[openapi(
    info(title = "gncvt", description = "Simulator and traction-curve fitter for a vehicle with a V-belt geared-neutral CVT under variator slip control. Every quantity is SI and its name carries its unit. Every 4xx/5xx body is an `ErrorBody`. The live WebSocket run is at `GET /api/v1/simulations/live`; its messages are the `LiveClientMessage` and `LiveServerMessage` schemas, referenced from the route's `x-websocket-messages`."),
    paths(health::get, defaults::get, simulations::post, comparisons::post, fits::post, datasets::bench_default, cycles::list, cycles::get, batches::post, batches::get, batches::delete, batches::events, get),
    components(schemas(crate::fit::ModelChoice, error::ErrorBody, error::ErrorDetail)),
    tags((name = "service"), (name = "simulation"), (name = "fit"), (name = "batch")),
)]
struct ApiDoc;

/// The spec as served and committed: pretty JSON with a trailing newline.
pub fn spec_json() -> String {
    let mut doc = ApiDoc::openapi();
    doc.servers = Some(vec![ServerBuilder::new().url("/").build()]);
    let mut v = serde_json::to_value(&doc).unwrap_or_default();
    refine(&mut v);
    let mut s = serde_json::to_string_pretty(&v).unwrap_or_default();
    s.push('\n');
    s
}

static SPEC: LazyLock<String> = LazyLock::new(spec_json);

/// Each operation's query parameters by method and path template (`("post",
/// "/api/v1/comparisons")`), read from this document: what a route takes is what its spec
/// says, in one place.
static QUERY_PARAMS: LazyLock<std::collections::HashMap<(String, String), Vec<String>>> =
    LazyLock::new(|| {
        let spec: Value = serde_json::from_str(&SPEC).unwrap_or_default();
        let mut out = std::collections::HashMap::new();
        for (path, item) in spec["paths"].as_object().into_iter().flatten() {
            for (method, op) in item.as_object().into_iter().flatten() {
                let names = op["parameters"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter(|p| p["in"] == "query")
                    .filter_map(|p| p["name"].as_str().map(String::from))
                    .collect();
                out.insert((method.clone(), path.clone()), names);
            }
        }
        out
    });

/// The query parameters the operation at `method` and `path` (a route's template) takes;
/// `None` for a route the document does not describe (the docs UI, the dashboard).
pub fn query_params(method: &str, path: &str) -> Option<&'static [String]> {
    QUERY_PARAMS
        .get(&(method.to_ascii_lowercase(), path.to_string()))
        .map(Vec::as_slice)
}

/// This document.
#[utoipa::path(get, path = "/openapi.json", tag = "service", operation_id = "openapi",
    responses((status = 200, description = "This OpenAPI 3.1 document, identical to the committed openapi/openapi.json",
        body = Object, content_type = "application/json"),
        (status = 406, description = "JSON is not acceptable", body = super::error::ErrorBody)))]
pub async fn get(headers: axum::http::HeaderMap) -> Result<impl IntoResponse, super::ApiError> {
    super::accept::negotiate(&headers, &["application/json"])?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::VARY, "accept"),
        ],
        SPEC.as_str(),
    ))
}

fn error_response(description: &str) -> Value {
    json!({"description": description,
        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}})
}

/// What the derived document cannot say by itself: the bounds the server checks, the
/// parameter-override tree, the answers every route can give (500 from a caught panic, 503
/// from load shedding or the request timeout) and the live WebSocket route with its messages.
fn refine(doc: &mut Value) {
    let (live_path, live_client, live_server) = live_route();
    if let Some(paths) = doc["paths"].as_object_mut() {
        paths.insert("/api/v1/simulations/live".into(), live_path);
        for (path, item) in paths.iter_mut() {
            // The live route is outside the layer that checks query parameters.
            let checks_query = path != "/api/v1/simulations/live";
            for op in item
                .as_object_mut()
                .into_iter()
                .flat_map(|m| m.values_mut())
            {
                let Some(responses) = op.get_mut("responses").and_then(Value::as_object_mut) else {
                    continue;
                };
                responses.entry("500").or_insert_with(|| {
                    error_response("Internal error (a caught panic); the body carries no internals")
                });
                responses.entry("503").or_insert_with(|| {
                    error_response("Overloaded (every request slot taken) or the request timed out")
                });
                // `layers::known_query`, on every REST route this document describes.
                if checks_query {
                    responses.entry("422").or_insert_with(|| {
                        error_response(
                            "A query parameter the route does not take (named in `field`)",
                        )
                    });
                }
            }
        }
    }
    // The job store's bounds, from their constants.
    {
        use super::batches::Batches;
        doc["paths"]["/api/v1/batches"]["post"]["description"] = json!(format!(
            "Validates the batch (before any run) and queues it; one batch runs at a time, on a pool at a lower priority than requests. A finished job (done, cancelled, failed) is held for `--batch-expiry-s` (default {} s), then dropped (404). The server holds at most `--batch-max-jobs` jobs (default {}) and `--batch-max-bytes` of tables (default {} bytes); beyond, 429 `batch_capacity`.",
            Batches::EXPIRY_DEFAULT_S,
            Batches::MAX_JOBS_DEFAULT,
            Batches::MAX_BYTES_DEFAULT
        ));
    }
    // Read two ways: an SSE-aware tool (schemathesis) checks each event against the schema,
    // a generated client parses the whole body with it. So: an event (its name and a
    // `BatchStatus` as JSON text), or the stream's text. Declared as the event alone,
    // openapi-python-client's `batch_events` called `from_dict` on the text and failed; as
    // text alone, schemathesis found each event "not of type string".
    let event = json!({
        "type": "object", "required": ["event", "data"],
        "properties": {"event": {"type": "string", "enum": ["progress", "end"]},
            "data": {"type": "string", "contentMediaType": "application/json",
                "contentSchema": {"$ref": "#/components/schemas/BatchStatus"}}}});
    doc["paths"]["/api/v1/batches/{id}/events"]["get"]["responses"]["200"]["content"]["text/event-stream"]
        ["schema"] = json!({
        "description": "Server-sent events: `event: progress` or `event: end`, then `data: ` and a `BatchStatus` as JSON, a blank line between events. Each event is the object; the body as a whole is its text",
        "anyOf": [event, {"type": "string"}]});
    let schemas = &mut doc["components"]["schemas"];
    for (name, schema) in live_client.into_iter().chain(live_server) {
        schemas[name] = schema;
    }
    for (name, schema) in crate::batch::BatchRequest::value_schemas() {
        schemas[name] = schema;
    }

    let req = &mut schemas["SimulationRequest"]["properties"];
    let mut dt = SimulationRequest::SAMPLE_INTERVAL_S.schema();
    dt["type"] = json!(["number", "null"]);
    dt["description"] = json!(format!(
        "Output grid spacing; at most {} samples per run. Unset: {} s on a scripted run, {} s on \
         a speed trace (the drive cycles; the summary does not depend on the grid)",
        Simulation::MAX_SAMPLES,
        SimulationRequest::SAMPLE_INTERVAL_DEFAULT_S,
        SimulationRequest::SAMPLE_INTERVAL_SPEED_TRACE_S
    ));
    req["sample_interval_s"] = dt;
    req["t_end_s"] = json!({"type": ["number", "null"], "format": "double", "exclusiveMinimum": 0.0,
        "maximum": Simulation::MAX_DURATION_S, "description": "Overrides the scenario's end time. A named scenario's steps after it are not run (the run is that scenario cut short); a scenario sent in the request must have its steps within it (422 naming the step: nothing sent is dropped)"});
    schemas["ScenarioSpec"]["oneOf"][0] = json!({"type": "string", "enum": crate::scenario::all_names(),
        "title": "ScenarioName", "description": "A named scenario (`GET /api/v1/defaults` lists them)"});
    // No bounds here: a request's own `t_end_s` replaces this one before it is checked.
    schemas["CustomScenario"]["properties"]["t_end_s"] = json!({"type": "number", "format": "double",
        "description": format!("End of the run; must be within (0, {}] s unless the request's `t_end_s` overrides it",
            Simulation::MAX_DURATION_S)});
    schemas["CustomScenario"]["properties"]["steps"]["maxItems"] =
        json!(crate::scenario::CustomScenario::MAX_STEPS);
    for values in ["SetpointStep", "SetpointValues"] {
        let p = &mut schemas[values]["properties"];
        if p.is_object() {
            p["torque_out_demand_nm"] = nullable(Setpoints::TORQUE_OUT_DEMAND_NM.schema());
            p["slip_setpoint"] = nullable(SlipController::SLIP_SETPOINT.schema());
        }
    }
    schemas["SetpointStep"]["properties"]["t_s"] =
        json!({"type": "number", "format": "double", "minimum": 0.0});
    schemas["SetpointStep"]["properties"]["ramp_s"] =
        json!({"type": "number", "format": "double", "minimum": 0.0, "default": 0.0});
    schemas["BrakeValue"]["oneOf"][1] = Setpoints::BRAKE.schema();
    // A trace's points, with the bounds `Trace::new` checks.
    {
        use crate::cycles::Trace;
        let points = &mut schemas["SpeedTraceSpec"]["properties"];
        for field in ["time_s", "speed_m_s"] {
            points[field]["minItems"] = json!(2);
            points[field]["maxItems"] = json!(Trace::MAX_POINTS);
        }
        points["time_s"]["description"] =
            json!("Times of the points (s): from 0, strictly increasing, finite");
        points["time_s"]["items"]["minimum"] = json!(0.0);
        points["speed_m_s"]["description"] = json!(format!(
            "Speeds at the points (m/s), linear between them: the first 0 (the car starts at rest), all within [0, {:.4}] m/s; as many as `time_s`",
            Trace::SPEED_MAX_M_S
        ));
        points["speed_m_s"]["items"]["minimum"] = json!(0.0);
        points["speed_m_s"]["items"]["maximum"] = json!(Trace::SPEED_MAX_M_S);
    }
    // Every parameter's bounds from the constant its type checks it with (descriptions and
    // defaults kept): the spec and the messages read the one number.
    for b in parameter_bounds() {
        let p = &mut schemas[b.schema]["properties"];
        for (field, range) in b.ranges {
            bound(&mut p[field], range);
        }
        for (field, sign) in b.signs {
            match sign {
                Sign::Positive => p[field]["exclusiveMinimum"] = json!(0.0),
                Sign::NonNegative => p[field]["minimum"] = json!(0.0),
            }
            p[field]["maximum"] = json!(crate::error::Fields::MAGNITUDE_MAX);
        }
        for (field, range) in b.items {
            bound(&mut p[field]["items"], range);
        }
    }
    // The tolerances' bounds and the defaults of the two kinds of run, from `SolverConfig`.
    {
        use crate::sim::solver::{RunKind, SolverConfig};
        let (rs, ats) = SolverConfig::defaults(RunKind::Scripted);
        let (rt, att) = SolverConfig::defaults(RunKind::SpeedTrace);
        let p = &mut schemas["SolverParams"]["properties"];
        for (field, range, scripted, trace, what) in [
            ("rtol", SolverConfig::RTOL, rs, rt, "Relative"),
            ("atol", SolverConfig::ATOL, ats, att, "Absolute"),
        ] {
            let mut schema = nullable(range.schema());
            schema["description"] = json!(format!(
                "{what} tolerance of the integrator's error test. Unset: {scripted:e} for a scripted run, {trace:e} for a run on a speed trace (a result's `parameters` state the value that ran)"
            ));
            p[field] = schema;
        }
    }
    schemas["FitRequest"]["properties"]["measurements"]["minItems"] = json!(1);
    schemas["FitRequest"]["properties"]["measurements"]["maxItems"] =
        json!(crate::fit::input::MAX_ROWS);
    // The bench row's cell checks (`fit::input::check_rows`), from their constants.
    {
        use crate::fit::input::{FORCE_BIN_N, FORCE_SEC_N, OMEGA_BIN_RAD_S, OMEGA_PRI_RAD_S};
        let p = &mut schemas["BenchRow"]["properties"];
        for (field, range, what) in [
            ("force_sec_n", FORCE_SEC_N, "Secondary clamping force (N)"),
            ("omega_pri_rad_s", OMEGA_PRI_RAD_S, "Primary speed (rad/s)"),
        ] {
            bound(&mut p[field], range);
            p[field]["description"] = json!(format!(
                "{what}, within [{}, {}]; operating points are grouped by ratio, force to {FORCE_BIN_N} N and primary speed to {OMEGA_BIN_RAD_S} rad/s",
                range.min, range.max
            ));
        }
        for field in ["ratio_geometric", "omega_sec_rad_s"] {
            p[field]["exclusiveMinimum"] = json!(0.0);
        }
    }
    // utoipa says `int64` for a u64, whose largest values a client may send.
    let seed = &mut schemas["SensorParams"]["properties"]["seed"];
    seed["format"] = json!("uint64");
    seed["maximum"] = json!(u64::MAX);
    schemas["Parameters"]["description"] = json!(
        "A parameter set. In a request: partial overrides of the defaults (`GET /api/v1/defaults`), any subset of the tree; physical consistency is checked by the server (422 naming the field). In a result: the full set that ran."
    );
    if let Some(all) = schemas.as_object_mut() {
        all.values_mut().for_each(null_means_absent);
    }
}

/// A number schema that also admits `null` (an optional field).
/// `range` as the `minimum` and `maximum` of `schema` (its type and description kept).
fn bound(schema: &mut Value, range: crate::error::Range) {
    let bounds = range.schema();
    schema["minimum"] = bounds["minimum"].clone();
    schema["maximum"] = bounds["maximum"].clone();
}

fn nullable(mut schema: Value) -> Value {
    schema["type"] = json!(["number", "null"]);
    schema
}

/// Every optional property (one not `required`) of every object schema also admits `null`:
/// a generated client sends an unset optional field as `null`, and the server reads it as
/// absent (`request::from_value` drops null members before serde).
fn null_means_absent(schema: &mut Value) {
    let required: Vec<String> = schema["required"]
        .as_array()
        .map(|r| {
            r.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    if let Some(props) = schema.get_mut("properties").and_then(Value::as_object_mut) {
        for (name, p) in props.iter_mut() {
            if !required.contains(name) {
                admit_null(p);
            }
        }
    }
    let Some(obj) = schema.as_object_mut() else {
        return;
    };
    for (key, sub) in obj.iter_mut() {
        match (key.as_str(), sub) {
            ("properties", Value::Object(m)) => m.values_mut().for_each(null_means_absent),
            ("oneOf" | "anyOf" | "allOf", Value::Array(a)) => {
                a.iter_mut().for_each(null_means_absent)
            }
            ("items" | "additionalProperties", s @ Value::Object(_)) => null_means_absent(s),
            _ => {}
        }
    }
}

/// `schema` widened to admit `null` as well.
fn admit_null(schema: &mut Value) {
    let null = json!({"type": "null"});
    if let Some(alts) = schema.get_mut("oneOf").and_then(Value::as_array_mut) {
        if !alts.contains(&null) {
            alts.push(null);
        }
        return;
    }
    if let Some(r) = schema.get("$ref").cloned() {
        let description = schema.get("description").cloned();
        *schema = json!({"oneOf": [{"$ref": r}, {"type": "null"}]});
        if let Some(d) = description {
            schema["description"] = d;
        }
        return;
    }
    match schema.get_mut("type") {
        Some(Value::String(t)) if t != "null" => {
            let t = t.clone();
            schema["type"] = json!([t, "null"]);
        }
        Some(Value::Array(ts)) if !ts.contains(&json!("null")) => ts.push(json!("null")),
        _ => return,
    }
    if let Some(e) = schema.get_mut("enum").and_then(Value::as_array_mut) {
        e.push(Value::Null);
    }
}

/// Component schemas by name.
type Schemas = Vec<(&'static str, Value)>;

/// A message union `name` and its variants, each a component schema of its own (titled, so
/// generators name it) selected by its `type` (the discriminator maps each to its schema).
fn messages<const N: usize>(
    name: &'static str,
    description: &str,
    example: Value,
    variants: [(&str, &'static str, Value, &[&str]); N],
) -> Schemas {
    let reference = |schema: &str| format!("#/components/schemas/{schema}");
    let mut mapping = serde_json::Map::new();
    let mut refs = Vec::new();
    let mut out = Vec::new();
    for (tag, schema, mut props, required) in variants {
        props["type"] = json!({"type": "string", "const": tag});
        let mut req = vec!["type"];
        req.extend_from_slice(required);
        mapping.insert(tag.into(), json!(reference(schema)));
        refs.push(json!({"$ref": reference(schema)}));
        out.push((
            schema,
            json!({"type": "object", "title": schema,
            "description": format!("`{tag}` message"), "properties": props,
            "required": req, "additionalProperties": false}),
        ));
    }
    out.push((
        name,
        json!({"title": name, "description": description, "oneOf": refs,
        "discriminator": {"propertyName": "type", "mapping": mapping}, "example": example}),
    ));
    out
}

/// The live route (OpenAPI has no WebSocket): the handshake, its 426 answer to plain HTTP,
/// and the message schemas under `x-websocket-messages`.
fn live_route() -> (Value, Schemas, Schemas) {
    let path = json!({"get": {
        "tags": ["simulation"],
        "operationId": "simulate_live",
        "summary": "Live run over a WebSocket",
        "description": "Open a WebSocket here and send one `start` message; the server streams `frame` (a batch of consecutive samples, same signal names as the REST result) and `progress` messages and ends with `done` (summary, diagnostics and the scenario that ran, live changes included: rerunning it reproduces the run) or `error`. `pace` is simulated seconds per wall second; null runs as fast as the client reads. `set` takes effect at the next sample; `pause`, `resume` and `stop` do what they say; closing the socket cancels the run. Bad messages get an `error` message and the socket stays open; the cap on concurrent live runs answers with `too_many_live_runs`. Client messages: `LiveClientMessage`; server messages: `LiveServerMessage`.",
        "responses": {
            "101": {"description": "Switching Protocols: the WebSocket is open"},
            "426": error_response("Not a WebSocket handshake (plain HTTP request)"),
        },
        "x-websocket-messages": {
            "client": {"$ref": "#/components/schemas/LiveClientMessage"},
            "server": {"$ref": "#/components/schemas/LiveServerMessage"},
        },
    }});
    let num = |d: &str| json!({"type": "number", "format": "double", "description": d});
    let client = messages(
        "LiveClientMessage",
        "Client to server, one JSON text message each",
        json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 1.0}),
        [
            (
                "start",
                "LiveStart",
                json!({
                    "request": {"$ref": "#/components/schemas/SimulationRequest"},
                    "pace": {"type": ["number", "null"], "exclusiveMinimum": 0.0, "maximum": LiveRun::PACE_MAX,
                        "description": "Simulated seconds per wall second; omitted or null: as fast as the client reads"},
                }),
                &["request"][..],
            ),
            (
                "set",
                "LiveSet",
                json!({
                    // The scenario's own type (a speed or "auto"), as a step takes it.
                    "engine_speed_setpoint_rad_s": {"$ref": "#/components/schemas/EngineSpeed",
                        "description": "Engine speed setpoint: a speed (rad/s) or `\"auto\"`, the operating line"},
                    "torque_out_demand_nm": Setpoints::TORQUE_OUT_DEMAND_NM.schema(),
                    "brake": {"$ref": "#/components/schemas/BrakeValue"},
                    "slip_setpoint": SlipController::SLIP_SETPOINT.schema(),
                }),
                &[],
            ),
            ("pause", "LivePause", json!({}), &[]),
            ("resume", "LiveResume", json!({}), &[]),
            ("stop", "LiveStop", json!({}), &[]),
        ],
    );
    let server = messages(
        "LiveServerMessage",
        "Server to client, one JSON text message each",
        json!({"type": "progress", "simulated_s": 2.5, "t_end_s": 15.0}),
        [
            (
                "frame",
                "LiveFrame",
                json!({"signals": {"$ref": "#/components/schemas/Signals"}}),
                &["signals"][..],
            ),
            (
                "progress",
                "LiveProgress",
                json!({"simulated_s": num("Simulated time reached"), "t_end_s": num("End of the run")}),
                &["simulated_s", "t_end_s"],
            ),
            (
                "done",
                "LiveDone",
                json!({
                    "summary": {"$ref": "#/components/schemas/Summary"},
                    "diagnostics": {"$ref": "#/components/schemas/Diagnostics"},
                    "scenario": {"$ref": "#/components/schemas/CustomScenario"},
                    "parameters": {"$ref": "#/components/schemas/Parameters",
                        "description": "The fully resolved parameter set that ran (as a REST result's)"},
                }),
                &["summary", "diagnostics", "scenario", "parameters"],
            ),
            (
                "error",
                "LiveError",
                json!({"error": {"$ref": "#/components/schemas/ErrorDetail"}}),
                &["error"],
            ),
        ],
    );
    (path, client, server)
}

/// `/docs`: Swagger UI from files inside the binary, reading `/openapi.json`.
pub fn swagger_ui() -> Router<AppState> {
    SwaggerUi::new("/docs")
        .config(Config::from("/openapi.json"))
        .into()
}

/// Schema of the signals: an object of equal-length number arrays, one per [`Signal`],
/// described by the signal table.
impl PartialSchema for Signals {
    fn schema() -> RefOr<Schema> {
        let column = |s: Signal| {
            ArrayBuilder::new()
                .items(ObjectBuilder::new().schema_type(Type::Number))
                .description(Some(s.description()))
        };
        let obj = Signal::ALL.iter().fold(
            ObjectBuilder::new().description(Some(
                "Columnar signals on a uniform time grid, equal lengths, SI units.",
            )),
            |b, &s| b.property(s.name(), column(s)).required(s.name()),
        );
        obj.into()
    }
}

impl ToSchema for Signals {}

/// An engine speed setpoint: a number (rad/s) or `"auto"`.
impl PartialSchema for crate::scenario::EngineSpeed {
    fn schema() -> RefOr<Schema> {
        use utoipa::openapi::schema::OneOfBuilder;
        OneOfBuilder::new()
            .item(
                ObjectBuilder::new()
                    .schema_type(Type::Number)
                    .description(Some("Engine speed setpoint (rad/s)")),
            )
            .item(
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some(["auto"]))
                    .description(Some(
                        "The operating line chooses the engine speed (MODEL.md §12)",
                    )),
            )
            .into()
    }
}

impl ToSchema for crate::scenario::EngineSpeed {}

/// A sign rule a parameter's type checks (`Fields::positive`, `Fields::non_negative`), each with
/// the common upper bound `Fields::MAGNITUDE_MAX`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    Positive,
    NonNegative,
}

/// The bounds of one parameter section (`parameters.<section>`, schema `schema`): each
/// property checked against a [`Range`](crate::error::Range) constant of the type that
/// reads it, each checked to be positive or non-negative, and each array property whose
/// every value is checked against a range (`tests`: each property exists, and a value past
/// its bound is refused by the schema and by the type, naming it).
pub struct ParameterBounds {
    pub section: &'static str,
    pub schema: &'static str,
    pub ranges: Vec<(&'static str, crate::error::Range)>,
    pub signs: Vec<(&'static str, Sign)>,
    pub items: Vec<(&'static str, crate::error::Range)>,
}

impl ParameterBounds {
    fn with_items(mut self, items: Vec<(&'static str, crate::error::Range)>) -> Self {
        self.items = items;
        self
    }
}

/// Every parameter section's [`ParameterBounds`].
pub fn parameter_bounds() -> Vec<ParameterBounds> {
    use crate::clutch::ClutchSet;
    use crate::converter::{TcControl, TorqueConverter};
    use crate::driver::Driver;
    use crate::engine::{Engine, SpeedController};
    use crate::fuel::FuelModel;
    use crate::gearset::GearSet;
    use crate::operating_line::OperatingLine;
    use crate::sensor::SensorModel;
    use crate::variator::Variator;
    use crate::vehicle::Vehicle;
    use Sign::{NonNegative, Positive};
    let bounds = |section, schema, ranges, signs| ParameterBounds {
        section,
        schema,
        ranges,
        signs,
        items: vec![],
    };
    vec![
        bounds(
            "controller",
            "ControllerParams",
            vec![
                ("slip_setpoint", SlipController::SLIP_SETPOINT),
                ("slip_setpoint_high", SlipController::SLIP_SETPOINT),
                ("ratio_feedforward_low", SlipController::RATIO_FEEDFORWARD),
                ("ratio_feedforward_high", SlipController::RATIO_FEEDFORWARD),
                (
                    "engine_rate_shift_share",
                    SlipController::ENGINE_RATE_SHIFT_SHARE,
                ),
                (
                    "ratio_feedforward_engine_band_rad_s",
                    SlipController::RATIO_FEEDFORWARD_ENGINE_BAND_RAD_S,
                ),
                (
                    "engine_torque_slip_margin",
                    SlipController::ENGINE_TORQUE_SLIP_MARGIN,
                ),
                (
                    "engine_torque_slip_band",
                    SlipController::ENGINE_TORQUE_SLIP_BAND,
                ),
            ],
            vec![
                ("slip_gain_n", Positive),
                ("clamp_force_min_n", Positive),
                // Above `clamp_force_min_n` (the type says so; the spec, that it is > 0).
                ("clamp_force_max_n", Positive),
                ("zero_demand_threshold_nm", NonNegative),
            ],
        ),
        bounds(
            "variator",
            "VariatorParams",
            vec![
                ("sheave_half_angle_rad", Variator::SHEAVE_HALF_ANGLE_RAD),
                (
                    "hydraulic_time_constant_s",
                    Variator::HYDRAULIC_TIME_CONSTANT_S,
                ),
                ("slip_relaxation_time_s", Variator::SLIP_RELAXATION_TIME_S),
                ("macro_slip_threshold", Variator::MACRO_SLIP_THRESHOLD),
                ("shift_gain_per_n_rad", Variator::SHIFT_GAIN_PER_N_RAD),
            ],
            vec![
                ("ratio_min", Positive),
                // Above `ratio_min`, `pressure_min_pa` (the type says so).
                ("ratio_max", Positive),
                ("center_distance_m", Positive),
                ("belt_length_m", Positive),
                ("pressure_min_pa", NonNegative),
                ("pressure_max_pa", Positive),
                ("area_pri_m2", Positive),
                ("area_sec_m2", Positive),
                ("centrifugal_pri_n_s2", NonNegative),
                ("centrifugal_sec_n_s2", NonNegative),
                ("spring_pri_n", NonNegative),
                ("spring_sec_n", NonNegative),
            ],
        ),
        bounds(
            "clutches",
            "ClutchParams",
            vec![("time_constant_s", ClutchSet::TIME_CONSTANT_S)],
            vec![("capacity_c1_nm", Positive), ("capacity_c2_nm", Positive)],
        ),
        bounds(
            "mode_shift",
            "ModeShiftParams",
            vec![
                ("handover_s", ClutchSet::HANDOVER_S),
                ("hold_off_s", ClutchSet::HOLD_OFF_S),
                ("shift_back_accel_m_s2", ClutchSet::SHIFT_BACK_ACCEL_M_S2),
                ("overlap_torque_share", ClutchSet::OVERLAP_TORQUE_SHARE),
            ],
            vec![],
        ),
        bounds(
            "driver",
            "DriverParams",
            vec![
                ("tracking_time_constant_s", Driver::TRACKING_TIME_CONSTANT_S),
                ("stop_decel_m_s2", Driver::STOP_DECEL_M_S2),
                ("trace_off_speed_m_s", Driver::TRACE_OFF_SPEED_M_S),
            ],
            vec![
                ("kp_n_s_per_m", NonNegative),
                ("ki_n_per_m", NonNegative),
                ("integral_max_n", NonNegative),
            ],
        ),
        bounds(
            "transmission",
            "TransmissionParams",
            vec![
                ("planetary_ratio", GearSet::PLANETARY_RATIO),
                ("chain_ratio", GearSet::CHAIN_RATIO),
            ],
            vec![],
        ),
        bounds(
            "sensor",
            "SensorParams",
            vec![
                ("slip_offset", SensorModel::SLIP_OFFSET),
                ("slip_noise_std", SensorModel::SLIP_NOISE_STD),
                ("slip_noise_interval_s", SensorModel::SLIP_NOISE_INTERVAL_S),
            ],
            vec![],
        ),
        bounds(
            "engine",
            "EngineParams",
            vec![
                ("torque_time_constant_s", Engine::TORQUE_TIME_CONSTANT_S),
                (
                    "speed_tracking_time_constant_s",
                    SpeedController::TRACKING_TIME_CONSTANT_S,
                ),
            ],
            vec![
                ("idle_speed_rad_s", Positive),
                // Above the idle speed (the type says so).
                ("speed_max_rad_s", Positive),
                ("inertia_kg_m2", Positive),
                ("speed_kp_nm_s_per_rad", Positive),
                ("speed_ki_nm_per_rad", NonNegative),
                ("friction_torque_nm", NonNegative),
                ("friction_torque_per_rad_s", NonNegative),
                ("friction_torque_per_rad2_s2", NonNegative),
            ],
        )
        .with_items(vec![("full_load_torque_nm", Engine::FULL_LOAD_TORQUE_NM)]),
        bounds(
            "fuel",
            "FuelParams",
            vec![
                ("indicated_efficiency", FuelModel::INDICATED_EFFICIENCY),
                (
                    "lower_heating_value_j_kg",
                    FuelModel::LOWER_HEATING_VALUE_J_KG,
                ),
                ("density_kg_l", FuelModel::DENSITY_KG_L),
            ],
            vec![],
        ),
        bounds(
            "vehicle",
            "VehicleParams",
            vec![
                (
                    "rolling_resistance_coefficient",
                    Vehicle::ROLLING_RESISTANCE,
                ),
                ("grade_rad", Vehicle::GRADE_RAD),
            ],
            vec![
                ("mass_kg", Positive),
                ("wheel_radius_m", Positive),
                ("final_drive_ratio", Positive),
                ("drag_area_m2", NonNegative),
                ("air_density_kg_m3", NonNegative),
                ("wheel_inertia_kg_m2", NonNegative),
                ("brake_torque_capacity_wheel_nm", NonNegative),
            ],
        ),
        bounds(
            "torque_converter",
            "TorqueConverterParams",
            vec![
                (
                    "turbine_inertia_kg_m2",
                    TorqueConverter::TURBINE_INERTIA_KG_M2,
                ),
                ("lockup_speed_ratio", TorqueConverter::LOCKUP_SPEED_RATIO),
                ("lockup_ramp_s", TorqueConverter::LOCKUP_RAMP_S),
                ("lockup_engage_speed_m_s", TorqueConverter::LOCKUP_SPEED_M_S),
                (
                    "lockup_release_speed_m_s",
                    TorqueConverter::LOCKUP_SPEED_M_S,
                ),
            ],
            vec![
                ("lockup_capacity_nm", NonNegative),
                ("lockup_engine_speed_min_rad_s", Positive),
                // Below `lockup_engine_speed_min_rad_s` (the type says so).
                ("lockup_release_engine_speed_rad_s", Positive),
            ],
        )
        .with_items(vec![
            ("speed_ratio", TorqueConverter::SPEED_RATIO),
            ("k_factor_rad_s_per_sqrt_nm", TorqueConverter::K_FACTOR),
            ("torque_ratio", TorqueConverter::TORQUE_RATIO),
        ]),
        bounds(
            "tc_cvt_control",
            "TcCvtControlParams",
            vec![
                ("safety_factor", TcControl::SAFETY_FACTOR),
                ("variator_efficiency", TcControl::VARIATOR_EFFICIENCY),
                ("torque_kp", TcControl::TORQUE_KP),
                ("torque_ki_per_s", TcControl::TORQUE_KI_PER_S),
                (
                    "slip_regularisation_speed_rad_s",
                    TcControl::SLIP_REGULARISATION_SPEED_RAD_S,
                ),
                ("belt_capacity_share", TcControl::BELT_CAPACITY_SHARE),
                ("belt_protection_gain", TcControl::BELT_PROTECTION_GAIN),
                ("downshift_torque_share", TcControl::DOWNSHIFT_TORQUE_SHARE),
            ],
            vec![
                ("clamp_force_min_n", Positive),
                ("ratio_gain_n", Positive),
                ("idle_kp_nm_s_per_rad", Positive),
                ("idle_ki_nm_per_rad", NonNegative),
            ],
        ),
        bounds(
            "operating_line",
            "OperatingLineParams",
            vec![
                ("full_load_fraction", OperatingLine::FULL_LOAD_FRACTION),
                ("driveline_efficiency", OperatingLine::DRIVELINE_EFFICIENCY),
                ("power_cap_fraction", OperatingLine::POWER_CAP_FRACTION),
                ("run_up_time_s", OperatingLine::RUN_UP_TIME_S),
                (
                    "run_up_reserve_max_share",
                    OperatingLine::RUN_UP_RESERVE_MAX_SHARE,
                ),
            ],
            vec![],
        ),
        bounds(
            "solver",
            "SolverParams",
            vec![(
                "lag_tolerance_factor",
                crate::sim::solver::SolverConfig::LAG_TOLERANCE_FACTOR,
            )],
            vec![],
        ),
    ]
}

#[cfg(test)]
mod bound_tests {
    use super::*;
    use crate::model::Model;
    use crate::params::Parameters;

    /// `value` at `parameters.<section>.<field>`: refused by the spec's schema and by the
    /// type's own check, both naming the field.
    fn refused_by_both(section: &str, field: &str, value: f64) {
        refused_by_both_at(section, field, json!(value), &format!("{value}"), "");
    }

    /// The default array at `parameters.<section>.<field>` with its first value `value`:
    /// refused by both, naming that value (`field[0]`).
    fn value_refused_by_both(section: &str, field: &str, value: f64) {
        let mut values =
            serde_json::to_value(Parameters::default()).unwrap()[section][field].clone();
        values[0] = json!(value);
        refused_by_both_at(section, field, values, &format!("[{value}, ...]"), "[0]");
    }

    fn refused_by_both_at(section: &str, field: &str, sent: Value, value: &str, at: &str) {
        let path = format!("parameters.{section}.{field}{at}");
        let mut req = json!({"parameters": {}});
        req["parameters"][section] = json!({ field: sent.clone() });
        match crate::api::request::from_value::<SimulationRequest>(&req, "SimulationRequest", "") {
            Err(crate::api::ApiError::Validation(e)) => assert_eq!(e.field, path, "{value}"),
            other => panic!(
                "{path} = {value}: the schema let it through ({:?})",
                other.err()
            ),
        }
        let mut p = serde_json::to_value(Parameters::default()).unwrap();
        p[section][field] = sent;
        let p: Parameters = serde_json::from_value(p).unwrap();
        let e = Model::try_from(&p).err();
        assert_eq!(
            e.map(|e| e.field),
            Some(path.clone()),
            "{value}: the type let it through"
        );
    }

    #[test]
    fn every_parameter_bound_is_in_the_spec_and_is_the_types_own() {
        let spec: Value = serde_json::from_str(&SPEC).unwrap();
        let schemas = &spec["components"]["schemas"];
        for b in parameter_bounds() {
            let (section, schema) = (b.section, b.schema);
            for (field, range) in b.ranges {
                let p = &schemas[schema]["properties"][field];
                assert_eq!(p["minimum"], json!(range.min), "{schema}.{field}");
                assert_eq!(p["maximum"], json!(range.max), "{schema}.{field}");
                let past = (range.max.abs() + 1.0) * 2.0;
                refused_by_both(section, field, range.max + past);
                refused_by_both(section, field, range.min - past);
            }
            for (field, range) in b.items {
                let p = &schemas[schema]["properties"][field]["items"];
                assert_eq!(p["minimum"], json!(range.min), "{schema}.{field}");
                assert_eq!(p["maximum"], json!(range.max), "{schema}.{field}");
                let past = (range.max.abs() + 1.0) * 2.0;
                value_refused_by_both(section, field, range.max + past);
                value_refused_by_both(section, field, range.min - past);
            }
            for (field, sign) in b.signs {
                let p = &schemas[schema]["properties"][field];
                let max = crate::error::Fields::MAGNITUDE_MAX;
                assert_eq!(p["maximum"], json!(max), "{schema}.{field}");
                refused_by_both(section, field, 2.0 * max);
                match sign {
                    Sign::Positive => {
                        assert_eq!(p["exclusiveMinimum"], json!(0.0), "{schema}.{field}");
                        refused_by_both(section, field, 0.0);
                    }
                    Sign::NonNegative => {
                        assert_eq!(p["minimum"], json!(0.0), "{schema}.{field}");
                        refused_by_both(section, field, -1.0);
                    }
                }
            }
        }
    }
}
