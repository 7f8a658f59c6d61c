//! gncvt: simulator and traction-curve fitter for a vehicle with a V-belt (push-belt)
//! geared-neutral CVT under variator slip control. The module tree follows MODEL.md.

pub mod api;
pub mod batch;
pub mod clutch;
pub mod control;
pub mod converter;
pub mod cycles;
pub mod driveline;
pub mod driver;
pub mod engine;
pub mod error;
pub mod fit;
pub mod fuel;
pub mod gearset;
pub mod model;
pub mod operating_line;
pub mod params;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod table;
pub mod variator;
pub mod vehicle;

/// The `gncvt defaults` / `GET /api/v1/defaults` document: the full default parameter set
/// and the scenarios by name.
pub fn defaults_document() -> serde_json::Value {
    let scenarios: serde_json::Map<String, serde_json::Value> = scenario::all_names()
        .into_iter()
        .filter_map(|n| {
            scenario::named(&n).map(|s| (n.clone(), serde_json::to_value(s).unwrap_or_default()))
        })
        .collect();
    serde_json::json!({
        "parameters": params::Parameters::default(),
        "scenarios": scenarios,
        "sample_interval_s": sim::SimulationRequest::SAMPLE_INTERVAL_DEFAULT_S,
        "sample_interval_speed_trace_s": sim::SimulationRequest::SAMPLE_INTERVAL_SPEED_TRACE_S,
    })
}
