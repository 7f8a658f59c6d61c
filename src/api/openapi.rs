//! The OpenAPI 3.1 document (committed as `openapi/openapi.json`) and the vendored docs UI.

use std::borrow::Cow;
use std::sync::LazyLock;

use axum::Router;
use axum::http::header;
use axum::response::IntoResponse;
use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Schema, Type};
use utoipa::openapi::{RefOr, ServerBuilder};
use utoipa::{OpenApi, PartialSchema, ToSchema};
use utoipa_swagger_ui::{Config, SwaggerUi};

use super::{AppState, datasets, defaults, error, fits, health, simulations};

#[derive(OpenApi)]
#[openapi(
    info(title = "gncvt", description = "Simulator and traction-curve fitter for a vehicle with a V-belt geared-neutral CVT under variator slip control. Every quantity is SI and its name carries its unit. The live WebSocket run is at `GET /api/v1/simulations/live` (messages in CONTRACT.md)."),
    paths(health::get, defaults::get, simulations::post, fits::post, datasets::bench_default),
    components(schemas(error::ErrorBody, error::ErrorDetail, FitRequestSchema, FitDocumentSchema)),
    tags((name = "service"), (name = "simulation"), (name = "fit")),
)]
struct ApiDoc;

/// The spec as served and committed: pretty JSON with a trailing newline.
pub fn spec_json() -> String {
    let mut doc = ApiDoc::openapi();
    doc.servers = Some(vec![ServerBuilder::new().url("/").build()]);
    let mut s = doc.to_pretty_json().unwrap_or_default();
    s.push('\n');
    s
}

static SPEC: LazyLock<String> = LazyLock::new(spec_json);

pub async fn get() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], SPEC.as_str())
}

/// `/docs`: Swagger UI from files inside the binary, reading `/openapi.json`.
pub fn swagger_ui() -> Router<AppState> {
    SwaggerUi::new("/docs").config(Config::from("/openapi.json")).into()
}

/// `POST /api/v1/fits` JSON body (the fitter's `FitRequest`).
pub struct FitRequestSchema;

impl PartialSchema for FitRequestSchema {
    fn schema() -> RefOr<Schema> {
        let number = || ObjectBuilder::new().schema_type(Type::Number);
        let row = crate::fit::input::COLUMNS
            .iter()
            .fold(ObjectBuilder::new().description(Some("One bench sample (CSV columns)")), |b, c| {
                b.property(*c, number()).required(*c)
            });
        ObjectBuilder::new()
            .property("measurements", ArrayBuilder::new().items(row))
            .required("measurements")
            .property(
                "model",
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some(["auto", "tanh", "exp", "magic"]))
                    .default(Some("auto".into())),
            )
            .additional_properties(Some(utoipa::openapi::schema::AdditionalProperties::FreeForm(false)))
            .into()
    }
}

impl ToSchema for FitRequestSchema {
    fn name() -> Cow<'static, str> {
        "FitRequest".into()
    }
}

/// The fit document (CONTRACT.md).
pub struct FitDocumentSchema;

impl PartialSchema for FitDocumentSchema {
    fn schema() -> RefOr<Schema> {
        let object = |d: &str| ObjectBuilder::new().schema_type(Type::Object).description(Some(d.to_string()));
        ObjectBuilder::new()
            .property(
                "operating_points",
                ArrayBuilder::new().items(object(
                    "One operating point: ratio_geometric, force_sec_n, omega_pri_rad_s, n, r_torque, torque_loss_nm, r_speed_no_slip, model, params {name: {value, stderr}}, mu_max, slip_saturation, slip_eta_max, eta_max, rmse, r2",
                )),
            )
            .required("operating_points")
            .property("tables", object("Fitted tables: mu_eff and torque_loss_nm"))
            .required("tables")
            .property("variator", object("Partial `parameters.variator` override carrying the fitted tables"))
            .required("variator")
            .into()
    }
}

impl ToSchema for FitDocumentSchema {
    fn name() -> Cow<'static, str> {
        "FitDocument".into()
    }
}
