//! Scenarios: timed setpoint changes (steps or ramps) for engine speed, output-torque
//! demand, brake and slip setpoint; the named reference runs of MODEL.md §8.

use serde::{Deserialize, Serialize};

use crate::error::ValidationError;
use crate::params::{Parameters, RPM};

/// The setpoints the driver (scenario or live client) gives at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Setpoints {
    pub engine_speed_setpoint_rad_s: f64,
    pub torque_out_demand_nm: f64,
    /// Brake application in `[0, 1]` of its capacity.
    pub brake: f64,
    /// Slip magnitude to hold.
    pub slip_setpoint: f64,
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

/// Any subset of the setpoints.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SetpointValues {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine_speed_setpoint_rad_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_out_demand_nm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brake: Option<BrakeValue>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip_setpoint: Option<f64>,
}

/// A change of some setpoints at `t_s`, as a step (`ramp_s = 0`) or a linear ramp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SetpointStep {
    pub t_s: f64,
    #[serde(default)]
    pub ramp_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine_speed_setpoint_rad_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_out_demand_nm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brake: Option<BrakeValue>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip_setpoint: Option<f64>,
}

impl SetpointStep {
    // serde cannot flatten with deny_unknown_fields, so the step repeats the four fields.
    pub fn values(&self) -> SetpointValues {
        SetpointValues {
            engine_speed_setpoint_rad_s: self.engine_speed_setpoint_rad_s,
            torque_out_demand_nm: self.torque_out_demand_nm,
            brake: self.brake,
            slip_setpoint: self.slip_setpoint,
        }
    }
}

/// A scenario: initial setpoints and timed changes. The vehicle starts at rest with the
/// engine at its initial setpoint and the variator in equilibrium.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CustomScenario {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub t_end_s: f64,
    /// Unset values: idle speed, zero demand, brake on, the controller's slip setpoint.
    #[serde(default)]
    pub initial: SetpointValues,
    #[serde(default)]
    pub steps: Vec<SetpointStep>,
}

/// Names of the built-in scenarios.
pub const NAMED_SCENARIOS: &[&str] = &["paper_fig8", "reverse_launch"];

/// MODEL.md §8: idle with the brake on; at 3 s a 400 N m demand with the engine at
/// 2200 rpm (stall); at 5 s the brake is released and the engine set to 4500 rpm (launch).
/// `reverse_launch` is the same run with -400 N m.
pub fn named(name: &str) -> Option<CustomScenario> {
    let demand = match name {
        "paper_fig8" => 400.0,
        "reverse_launch" => -400.0,
        _ => return None,
    };
    let step = |t_s: f64, v: SetpointValues| SetpointStep {
        t_s,
        ramp_s: 0.0,
        engine_speed_setpoint_rad_s: v.engine_speed_setpoint_rad_s,
        torque_out_demand_nm: v.torque_out_demand_nm,
        brake: v.brake,
        slip_setpoint: v.slip_setpoint,
    };
    Some(CustomScenario {
        name: Some(name.to_string()),
        t_end_s: 15.0,
        initial: SetpointValues {
            engine_speed_setpoint_rad_s: Some(800.0 * RPM),
            torque_out_demand_nm: Some(0.0),
            brake: Some(BrakeValue::On(true)),
            slip_setpoint: None,
        },
        steps: vec![
            step(
                3.0,
                SetpointValues {
                    torque_out_demand_nm: Some(demand),
                    engine_speed_setpoint_rad_s: Some(2200.0 * RPM),
                    ..Default::default()
                },
            ),
            step(
                5.0,
                SetpointValues {
                    engine_speed_setpoint_rad_s: Some(4500.0 * RPM),
                    brake: Some(BrakeValue::On(false)),
                    ..Default::default()
                },
            ),
        ],
    })
}

/// One setpoint signal over time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    EngineSpeed = 0,
    TorqueDemand = 1,
    Brake = 2,
    Slip = 3,
}

impl Channel {
    const ALL: [Channel; 4] = [
        Channel::EngineSpeed,
        Channel::TorqueDemand,
        Channel::Brake,
        Channel::Slip,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Channel::EngineSpeed => "engine_speed_setpoint_rad_s",
            Channel::TorqueDemand => "torque_out_demand_nm",
            Channel::Brake => "brake",
            Channel::Slip => "slip_setpoint",
        }
    }

    fn of(self, v: &SetpointValues) -> Option<f64> {
        match self {
            Channel::EngineSpeed => v.engine_speed_setpoint_rad_s,
            Channel::TorqueDemand => v.torque_out_demand_nm,
            Channel::Brake => v.brake.map(BrakeValue::level),
            Channel::Slip => v.slip_setpoint,
        }
    }
}

/// Largest output-torque demand magnitude accepted.
pub const TORQUE_DEMAND_MAX_NM: f64 = 5_000.0;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Change {
    t_s: f64,
    ramp_s: f64,
    from: f64,
    to: f64,
}

#[derive(Debug, Clone, PartialEq)]
struct ChannelSchedule {
    initial: f64,
    changes: Vec<Change>,
}

impl ChannelSchedule {
    fn value(&self, t: f64) -> f64 {
        self.value_since(t, t)
    }

    /// Value at `t` counting only the changes made up to `t_from` (ramps run on).
    fn value_since(&self, t: f64, t_from: f64) -> f64 {
        value_of(self.initial, &self.changes, t, t_from)
    }

    /// A change from whatever value holds at `t_s`; a later change cuts a running ramp.
    /// Changes come in time order (scenario steps are validated ordered).
    fn push(&mut self, t_s: f64, ramp_s: f64, to: f64) {
        let from = self.value(t_s);
        self.changes.push(Change {
            t_s,
            ramp_s,
            from,
            to,
        });
    }

    /// A step to `to` at `t_s` among the changes already there (a live set): it goes in time
    /// order, after any change at the same instant, so the scenario's later changes still
    /// apply from their times, exactly as when the recorded scenario is run again. Sets at
    /// the same instant replace each other (the last holds). The changes after it start
    /// from the values it leaves.
    fn insert_step(&mut self, t_s: f64, to: f64) {
        let k = self.changes.partition_point(|c| c.t_s <= t_s);
        let first = match k.checked_sub(1) {
            Some(j) if self.changes[j].t_s == t_s && self.changes[j].ramp_s == 0.0 => {
                self.changes[j].to = to;
                j
            }
            _ => {
                let from = self.value(t_s);
                self.changes.insert(
                    k,
                    Change {
                        t_s,
                        ramp_s: 0.0,
                        from,
                        to,
                    },
                );
                k
            }
        };
        for j in first + 1..self.changes.len() {
            let t = self.changes[j].t_s;
            self.changes[j].from = value_of(self.initial, &self.changes[..j], t, t);
        }
    }
}

/// Value at `t` of a channel starting at `initial` with the time-ordered `changes`,
/// counting those made up to `t_from`.
fn value_of(initial: f64, changes: &[Change], t: f64, t_from: f64) -> f64 {
    let k = changes.partition_point(|c| c.t_s <= t_from);
    let Some(c) = k.checked_sub(1).map(|j| &changes[j]) else {
        return initial;
    };
    if c.ramp_s > 0.0 && t < c.t_s + c.ramp_s {
        c.from + (c.to - c.from) * (t - c.t_s) / c.ramp_s
    } else {
        c.to
    }
}

/// Validated setpoint schedule of a run. Changes can be appended while it runs (live mode).
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    channels: [ChannelSchedule; 4],
    pub t_end_s: f64,
    limits: Limits,
    /// Every step time and ramp end, sorted: where the integrator restarts.
    breakpoints: Vec<f64>,
}

/// Most steps a scenario may have (bounds the work of validating and running it).
pub const MAX_SCENARIO_STEPS: usize = 10_000;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Limits {
    speed_min_rad_s: f64,
    speed_max_rad_s: f64,
}

impl Limits {
    fn check(&self, ch: Channel, v: f64) -> Result<f64, String> {
        let (lo, hi) = match ch {
            Channel::EngineSpeed => (self.speed_min_rad_s, self.speed_max_rad_s),
            Channel::TorqueDemand => (-TORQUE_DEMAND_MAX_NM, TORQUE_DEMAND_MAX_NM),
            Channel::Brake => (0.0, 1.0),
            Channel::Slip => (1e-4, 0.2),
        };
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(format!("must be within [{lo}, {hi}]"))
        }
    }
}

impl Schedule {
    /// Validate a scenario (fields named from `prefix`, e.g. `scenario`) against the
    /// parameters and build its schedule.
    pub fn new(
        sc: &CustomScenario,
        params: &Parameters,
        prefix: &str,
        t_end_max_s: f64,
    ) -> Result<Self, ValidationError> {
        let t_end_s = sc.t_end_s;
        if !(t_end_s.is_finite() && t_end_s > 0.0 && t_end_s <= t_end_max_s) {
            return Err(ValidationError::new(
                format!("{prefix}.t_end_s"),
                format!("must be within (0, {t_end_max_s}] s"),
            ));
        }
        let limits = Limits {
            speed_min_rad_s: params.engine.idle_speed_rad_s,
            speed_max_rad_s: params.engine.speed_max_rad_s,
        };
        let defaults = [
            params.engine.idle_speed_rad_s,
            0.0,
            1.0,
            params.controller.slip_setpoint,
        ];
        let mut channels = Channel::ALL.map(|ch| ChannelSchedule {
            initial: ch.of(&sc.initial).unwrap_or(defaults[ch as usize]),
            changes: Vec::new(),
        });
        for ch in Channel::ALL {
            if ch.of(&sc.initial).is_some() {
                limits
                    .check(ch, channels[ch as usize].initial)
                    .map_err(|m| {
                        ValidationError::new(format!("{prefix}.initial.{}", ch.name()), m)
                    })?;
            }
        }
        if sc.steps.len() > MAX_SCENARIO_STEPS {
            return Err(ValidationError::new(
                format!("{prefix}.steps"),
                format!(
                    "has {} steps; at most {MAX_SCENARIO_STEPS} are allowed",
                    sc.steps.len()
                ),
            ));
        }
        let mut t_prev = 0.0;
        for (i, step) in sc.steps.iter().enumerate() {
            let values = step.values();
            let field = |name: &str| format!("{prefix}.steps[{i}].{name}");
            if !(step.t_s.is_finite() && step.t_s >= t_prev && step.t_s <= t_end_s) {
                return Err(ValidationError::new(
                    field("t_s"),
                    format!(
                        "must be within [{t_prev}, {t_end_s}] s (steps in time order, inside the run)"
                    ),
                ));
            }
            if !(step.ramp_s.is_finite() && step.ramp_s >= 0.0) {
                return Err(ValidationError::new(field("ramp_s"), "must be >= 0"));
            }
            let mut any = false;
            for ch in Channel::ALL {
                if let Some(v) = ch.of(&values) {
                    limits
                        .check(ch, v)
                        .map_err(|m| ValidationError::new(field(ch.name()), m))?;
                    channels[ch as usize].push(step.t_s, step.ramp_s, v);
                    any = true;
                }
            }
            if !any {
                return Err(ValidationError::new(
                    format!("{prefix}.steps[{i}]"),
                    "changes no setpoint",
                ));
            }
            t_prev = step.t_s;
        }
        let mut breakpoints: Vec<f64> = sc
            .steps
            .iter()
            .flat_map(|s| [s.t_s, s.t_s + s.ramp_s])
            .collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup();
        Ok(Self {
            channels,
            t_end_s,
            limits,
            breakpoints,
        })
    }

    /// Setpoints at `t` (right-continuous: a step at `t` is in force at `t`).
    pub fn at(&self, t: f64) -> Setpoints {
        self.at_since(t, t)
    }

    /// Setpoints at `t` counting only the changes made up to `t_from`: within an
    /// integration segment that starts at `t_from` they are smooth up to and including its
    /// end, where the next change (the segment's end) has not yet happened.
    pub fn at_since(&self, t: f64, t_from: f64) -> Setpoints {
        Setpoints {
            engine_speed_setpoint_rad_s: self.channels[0].value_since(t, t_from),
            torque_out_demand_nm: self.channels[1].value_since(t, t_from),
            brake: self.channels[2].value_since(t, t_from),
            slip_setpoint: self.channels[3].value_since(t, t_from),
        }
    }

    /// Whether a ramp runs on from `t` (so the setpoints change before the next breakpoint).
    pub fn ramping_at(&self, t: f64) -> bool {
        self.channels.iter().any(|ch| {
            let k = ch.changes.partition_point(|c| c.t_s <= t);
            k > 0 && t < ch.changes[k - 1].t_s + ch.changes[k - 1].ramp_s
        })
    }

    /// Live change at `t_s` (a step, as if the scenario had it; see
    /// `ChannelSchedule::insert_step`). Checked like a scenario step; the field is named by
    /// its channel.
    pub fn set(&mut self, t_s: f64, ch: Channel, value: f64) -> Result<(), ValidationError> {
        self.limits
            .check(ch, value)
            .map_err(|m| ValidationError::new(ch.name(), m))?;
        self.channels[ch as usize].insert_step(t_s, value);
        let k = self.breakpoints.partition_point(|&b| b < t_s);
        if self.breakpoints.get(k) != Some(&t_s) {
            self.breakpoints.insert(k, t_s);
        }
        Ok(())
    }

    /// Times after `t` (and up to the end) where a setpoint jumps or a ramp starts or
    /// ends: the integrator restarts there instead of stepping over a kink.
    pub fn next_breakpoint_after(&self, t: f64) -> f64 {
        let k = self.breakpoints.partition_point(|&b| b <= t);
        self.breakpoints
            .get(k)
            .map_or(self.t_end_s, |&b| b.min(self.t_end_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Parameters {
        Parameters::default()
    }

    #[test]
    fn paper_fig8_schedule() {
        let s = Schedule::new(&named("paper_fig8").unwrap(), &params(), "scenario", 600.0).unwrap();
        let a = s.at(1.0);
        assert!((a.engine_speed_setpoint_rad_s - 800.0 * RPM).abs() < 1e-9);
        assert_eq!(
            (a.torque_out_demand_nm, a.brake, a.slip_setpoint),
            (0.0, 1.0, 0.035)
        );
        let b = s.at(4.0);
        assert_eq!(b.torque_out_demand_nm, 400.0);
        assert!((b.engine_speed_setpoint_rad_s - 2200.0 * RPM).abs() < 1e-9);
        assert_eq!(s.at(3.0).torque_out_demand_nm, 400.0);
        assert_eq!(s.at(5.0).brake, 0.0);
        assert_eq!(s.next_breakpoint_after(0.0), 3.0);
        assert_eq!(s.next_breakpoint_after(3.0), 5.0);
        assert_eq!(s.next_breakpoint_after(5.0), 15.0);
    }

    #[test]
    fn ramps_and_live_sets() {
        let sc: CustomScenario = serde_json::from_str(
            r#"{"t_end_s": 10, "steps": [{"t_s": 1, "ramp_s": 2, "torque_out_demand_nm": 200, "brake": false}]}"#,
        )
        .unwrap();
        let mut s = Schedule::new(&sc, &params(), "scenario", 600.0).unwrap();
        assert_eq!(s.at(2.0).torque_out_demand_nm, 100.0);
        // The ramp applies to every value of the step.
        assert_eq!(s.at(2.0).brake, 0.5);
        assert_eq!(s.at(3.0).brake, 0.0);
        assert_eq!(s.next_breakpoint_after(1.0), 3.0);
        // A live set cuts the ramp and holds.
        s.set(2.5, Channel::TorqueDemand, -50.0).unwrap();
        assert!((s.at(2.4).torque_out_demand_nm - 140.0).abs() < 1e-9);
        assert_eq!(s.at(4.0).torque_out_demand_nm, -50.0);
        let e = s.set(3.0, Channel::Brake, 2.0).unwrap_err();
        assert_eq!(e.field, "brake");
        assert_eq!(s.next_breakpoint_after(2.0), 2.5);
        // Repeated sets before one sample keep the last value and one change.
        s.set(4.0, Channel::TorqueDemand, 10.0).unwrap();
        s.set(4.0, Channel::TorqueDemand, 20.0).unwrap();
        assert_eq!(s.at(4.5).torque_out_demand_nm, 20.0);
        assert_eq!(s.channels[1].changes.len(), 3);
        assert_eq!(s.next_breakpoint_after(3.5), 4.0);
    }

    #[test]
    fn a_live_set_before_scripted_changes_is_what_the_recorded_scenario_replays() {
        let scripted = r#"{"t_s": 3, "torque_out_demand_nm": 400},
            {"t_s": 6, "ramp_s": 2, "torque_out_demand_nm": 0}"#;
        let sc: CustomScenario =
            serde_json::from_str(&format!(r#"{{"t_end_s": 10, "steps": [{scripted}]}}"#)).unwrap();
        let mut live = Schedule::new(&sc, &params(), "scenario", 600.0).unwrap();
        live.set(1.0, Channel::TorqueDemand, 123.0).unwrap();
        live.set(7.0, Channel::TorqueDemand, 50.0).unwrap();
        // The set holds until the scenario's own step at 3 s, which still applies; the
        // second one cuts the ramp.
        assert_eq!(live.at(0.5).torque_out_demand_nm, 0.0);
        assert_eq!(live.at(2.0).torque_out_demand_nm, 123.0);
        assert_eq!(live.at(4.0).torque_out_demand_nm, 400.0);
        assert_eq!(live.at(6.5).torque_out_demand_nm, 300.0);
        assert_eq!(live.at(7.5).torque_out_demand_nm, 50.0);
        // The same changes written as a scenario give the same schedule.
        let sc: CustomScenario = serde_json::from_str(&format!(
            r#"{{"t_end_s": 10, "steps": [{{"t_s": 1, "torque_out_demand_nm": 123}}, {scripted},
                {{"t_s": 7, "torque_out_demand_nm": 50}}]}}"#
        ))
        .unwrap();
        let replay = Schedule::new(&sc, &params(), "scenario", 600.0).unwrap();
        for k in 0..=1000 {
            let t = 0.01 * k as f64;
            assert_eq!(live.at(t), replay.at(t), "t = {t}");
            assert_eq!(
                live.next_breakpoint_after(t),
                replay.next_breakpoint_after(t)
            );
        }
    }

    #[test]
    fn bad_scenarios_name_the_field() {
        let bad = |json: &str| {
            let sc: CustomScenario = serde_json::from_str(json).unwrap();
            Schedule::new(&sc, &params(), "scenario", 600.0)
                .unwrap_err()
                .field
        };
        assert_eq!(bad(r#"{"t_end_s": -1}"#), "scenario.t_end_s");
        assert_eq!(bad(r#"{"t_end_s": 1e9}"#), "scenario.t_end_s");
        assert_eq!(
            bad(r#"{"t_end_s": 5, "steps": [{"t_s": 2, "brake": 0}, {"t_s": 1, "brake": 1}]}"#),
            "scenario.steps[1].t_s"
        );
        assert_eq!(
            bad(r#"{"t_end_s": 5, "steps": [{"t_s": 2, "ramp_s": -1, "brake": 0}]}"#),
            "scenario.steps[0].ramp_s"
        );
        assert_eq!(
            bad(r#"{"t_end_s": 5, "steps": [{"t_s": 2, "brake": 3}]}"#),
            "scenario.steps[0].brake"
        );
        assert_eq!(
            bad(r#"{"t_end_s": 5, "steps": [{"t_s": 2, "engine_speed_setpoint_rad_s": 10}]}"#),
            "scenario.steps[0].engine_speed_setpoint_rad_s"
        );
        assert_eq!(
            bad(r#"{"t_end_s": 5, "steps": [{"t_s": 2}]}"#),
            "scenario.steps[0]"
        );
        assert_eq!(
            bad(r#"{"t_end_s": 5, "initial": {"slip_setpoint": 0.9}}"#),
            "scenario.initial.slip_setpoint"
        );
    }

    #[test]
    fn unknown_step_fields_are_rejected() {
        let e = serde_json::from_str::<CustomScenario>(
            r#"{"t_end_s": 5, "steps": [{"t_s": 1, "brakes": 1}]}"#,
        );
        assert!(e.is_err());
    }
}
