//! Scenarios: timed setpoint changes (steps or ramps) for engine speed, output-torque
//! demand, brake and slip setpoint. The spec types are here; the named reference runs of
//! MODEL.md §8 in [`named`], the validated time schedule a run follows in `schedule`.

mod named;
mod schedule;

pub use named::{IDLE_RAD_S, NAMED_SCENARIOS, all_names, named, named_idling_at};
pub use schedule::{Channel, Schedule, speed_trace_refuses, tc_cvt_refuses};

use serde::{Deserialize, Serialize};

use crate::error::Range;

/// The setpoints the driver (scenario or live client) gives at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Setpoints {
    /// The explicit engine speed setpoint (the last one given while `engine_speed_auto`).
    pub engine_speed_setpoint_rad_s: f64,
    /// The engine speed comes from the operating line (MODEL.md §12).
    pub engine_speed_auto: bool,
    /// Whether synchronous mode shifts are allowed (the scenario's `modes`).
    pub modes: Modes,
    pub torque_out_demand_nm: f64,
    /// Brake application in `[0, 1]` of its capacity.
    pub brake: f64,
    /// The driver brings a car still rolling at a trace standstill to rest at this
    /// deceleration (m/s²): the brake then takes whatever the driveline, the grade and the
    /// road load leave (see [`crate::driver`]); `brake` is its application with nothing
    /// but the vehicle's inertia, which the controllers read ahead of the driveline.
    #[serde(skip)]
    pub stop_decel_m_s2: Option<f64>,
    /// With a speed trace: the target speed and its slope (the driver model sets the
    /// demand and the brake from them).
    pub speed_target: Option<(f64, f64)>,
    /// Slip magnitude to hold.
    pub slip_setpoint: f64,
}

impl Setpoints {
    /// Admissible output-torque demands.
    pub const TORQUE_OUT_DEMAND_NM: Range = Range::new(-5_000.0, 5_000.0);
    /// Admissible brake applications.
    pub const BRAKE: Range = Range::new(0.0, 1.0);
}

/// Which driveline modes a run may use.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Modes {
    /// Synchronous shifts between Low and High allowed.
    #[default]
    Auto,
    /// Low mode only (the paper's runs).
    LowOnly,
}

/// An engine speed setpoint: a speed, or `"auto"` for the operating line (its schema is
/// written in `api::openapi`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EngineSpeed {
    Auto,
    RadS(f64),
}

impl Serialize for EngineSpeed {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            EngineSpeed::Auto => s.serialize_str("auto"),
            EngineSpeed::RadS(w) => s.serialize_f64(*w),
        }
    }
}

impl<'de> Deserialize<'de> for EngineSpeed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = EngineSpeed;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "an engine speed in rad/s or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<EngineSpeed, E> {
                Ok(EngineSpeed::RadS(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<EngineSpeed, E> {
                Ok(EngineSpeed::RadS(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<EngineSpeed, E> {
                Ok(EngineSpeed::RadS(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<EngineSpeed, E> {
                if v == "auto" {
                    Ok(EngineSpeed::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// A brake value: `true`/`false` or an application in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum BrakeValue {
    On(bool),
    Level(f64),
}

impl BrakeValue {
    pub fn level(self) -> f64 {
        match self {
            BrakeValue::On(on) => on as u8 as f64,
            BrakeValue::Level(x) => x,
        }
    }
}

impl Serialize for BrakeValue {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            BrakeValue::On(b) => s.serialize_bool(*b),
            BrakeValue::Level(x) => s.serialize_f64(*x),
        }
    }
}

/// The setpoint fields, listed once: [`SetpointValues`] and [`SetpointStep`] both carry them
/// (serde cannot flatten a struct into one that denies unknown fields), with the
/// conversions between the two.
macro_rules! setpoint_structs {
    ($($(#[$doc:meta])* $field:ident: $ty:ty,)*) => {
        /// Any subset of the setpoints.
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
        #[serde(deny_unknown_fields)]
        pub struct SetpointValues {
            $($(#[$doc])*
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub $field: Option<$ty>,)*
        }

        /// A change of some setpoints at `t_s`, as a step (`ramp_s = 0`) or a linear ramp.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
        #[serde(deny_unknown_fields)]
        pub struct SetpointStep {
            pub t_s: f64,
            #[serde(default)]
            pub ramp_s: f64,
            $($(#[$doc])*
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub $field: Option<$ty>,)*
        }

        impl SetpointValues {
            /// These values with those of `newer` laid over them (each field the newer one
            /// where it has one).
            pub fn overlaid_with(&self, newer: &SetpointValues) -> SetpointValues {
                SetpointValues { $($field: newer.$field.or(self.$field),)* }
            }
        }

        impl SetpointStep {
            /// A change of `values` at `t_s` (a ramp of `ramp_s`, 0 for a step).
            pub fn new(t_s: f64, ramp_s: f64, values: SetpointValues) -> Self {
                Self { t_s, ramp_s, $($field: values.$field,)* }
            }

            pub fn values(&self) -> SetpointValues {
                SetpointValues { $($field: self.$field,)* }
            }
        }
    };
}

setpoint_structs! {
    /// A speed (rad/s) or `"auto"`: the operating line.
    engine_speed_setpoint_rad_s: EngineSpeed,
    torque_out_demand_nm: f64,
    /// `true`/`false` or an application in `[0, 1]`.
    brake: BrakeValue,
    /// Slip magnitude to hold.
    slip_setpoint: f64,
}

impl CustomScenario {
    /// Most steps a scenario may have (bounds the work of validating and running it; a live
    /// run records its changes as steps within the same bound).
    pub const MAX_STEPS: usize = 10_000;
}

/// A scenario: initial setpoints and timed changes. The vehicle starts at rest with the
/// engine at its initial setpoint and the variator in equilibrium.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CustomScenario {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// End of the run; with a `speed_trace` it may be left out (or 0): the trace's end.
    #[serde(default)]
    pub t_end_s: f64,
    /// Unset values: idle speed, zero demand, brake on, the controller's slip setpoint.
    #[serde(default)]
    pub initial: SetpointValues,
    #[serde(default)]
    pub steps: Vec<SetpointStep>,
    /// Whether the run may shift to High mode (default) or stays in Low.
    #[serde(default)]
    pub modes: Modes,
    /// A drive cycle the driver model follows (MODEL.md §12): the demand and the brake then
    /// come from the driver, and the engine speed from the operating line.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_trace: Option<SpeedTraceSpec>,
}

/// A speed trace: a shipped cycle by name (`cycle`), or the points of one (`time_s` and
/// `speed_m_s`), not both.
// One object with every field rather than two shapes (an untagged enum, `oneOf` in the
// spec), so that an unknown field, a missing array or both forms at once are each named:
// the two shapes took unknown fields silently and answered a missing `speed_m_s` with
// "scenario.speed_trace.cycle: missing field".
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SpeedTraceSpec {
    /// One of `GET /api/v1/cycles`; or leave it out and give `time_s` and `speed_m_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_s: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_m_s: Option<Vec<f64>>,
}

impl SpeedTraceSpec {
    /// A shipped cycle by name.
    pub fn cycle(name: &str) -> Self {
        Self {
            cycle: Some(name.to_string()),
            ..Self::default()
        }
    }

    /// The validated trace, fields named from `prefix` (`scenario.speed_trace`).
    pub fn trace(
        &self,
        prefix: &str,
    ) -> Result<crate::cycles::Trace, crate::error::ValidationError> {
        use crate::error::ValidationError;
        let points = "a trace given by its points needs both time_s and speed_m_s";
        match (&self.cycle, &self.time_s, &self.speed_m_s) {
            (Some(cycle), None, None) => crate::cycles::Trace::shipped(cycle).ok_or_else(|| {
                ValidationError::new(
                    format!("{prefix}.cycle"),
                    format!(
                        "unknown cycle `{cycle}`; shipped cycles are {}",
                        crate::cycles::names().collect::<Vec<_>>().join(", ")
                    ),
                )
            }),
            (Some(_), _, _) => Err(ValidationError::new(
                format!("{prefix}.cycle"),
                "give either a shipped cycle or time_s and speed_m_s, not both",
            )),
            (None, Some(time_s), Some(speed_m_s)) => {
                crate::cycles::Trace::new(time_s.clone(), speed_m_s.clone())
                    .map_err(|e| e.under(prefix))
            }
            (None, Some(_), None) => Err(ValidationError::new(
                format!("{prefix}.speed_m_s"),
                format!("missing: {points}"),
            )),
            (None, None, Some(_)) => Err(ValidationError::new(
                format!("{prefix}.time_s"),
                format!("missing: {points}"),
            )),
            (None, None, None) => Err(ValidationError::new(
                prefix,
                "empty: give cycle (a shipped cycle) or time_s and speed_m_s",
            )),
        }
    }

    /// Whether the trace is given by its points (not a shipped cycle's name).
    pub fn is_points(&self) -> bool {
        self.cycle.is_none()
    }
}
