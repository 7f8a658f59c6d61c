//! The named runs: the paper's (MODEL.md §8) and the whole-car ones of CONTRACT.md.

use super::{BrakeValue, CustomScenario, EngineSpeed, Modes, SetpointStep, SetpointValues};
use crate::params::RAD_S_PER_RPM;

/// Names of the built-in scenarios besides the cycles (`cycle_<name>` for each shipped
/// trace, see [`all_names`]).
pub const NAMED_SCENARIOS: &[&str] = &[
    "paper_fig8",
    "reverse_launch",
    "full_launch",
    "full_launch_auto",
    "kickdown",
    "launch_and_stop",
    "stall_compare",
];

/// Every named scenario, the cycles included.
pub fn all_names() -> Vec<String> {
    NAMED_SCENARIOS
        .iter()
        .map(|s| s.to_string())
        .chain(crate::cycles::names().map(|c| format!("cycle_{c}")))
        .collect()
}

/// `cycle_<name>`: the shipped trace followed by the driver model from rest, on the
/// operating line, shifts allowed, to the trace's end.
fn cycle_scenario(name: &str, idle_rad_s: f64) -> Option<CustomScenario> {
    let cycle = name.strip_prefix("cycle_")?;
    let trace = crate::cycles::Trace::shipped(cycle)?;
    let mut sc = scenario(
        name,
        trace.duration_s(),
        Modes::Auto,
        Vec::new(),
        idle_rad_s,
    );
    sc.initial.engine_speed_setpoint_rad_s = AUTO;
    sc.speed_trace = Some(super::SpeedTraceSpec::cycle(cycle));
    Some(sc)
}

fn rpm(n: f64) -> Option<EngineSpeed> {
    Some(EngineSpeed::RadS(n * RAD_S_PER_RPM))
}

const AUTO: Option<EngineSpeed> = Some(EngineSpeed::Auto);

/// The engine's idle speed the named scenarios start at unless the request's parameters set
/// another (`engine.idle_speed_rad_s`): 800 rpm, MODEL.md §8.
pub const IDLE_RAD_S: f64 = 800.0 * RAD_S_PER_RPM;

/// Idle with the brake on and no demand.
fn idle_braked(idle_rad_s: f64) -> SetpointValues {
    SetpointValues {
        engine_speed_setpoint_rad_s: Some(EngineSpeed::RadS(idle_rad_s)),
        torque_out_demand_nm: Some(0.0),
        brake: Some(BrakeValue::On(true)),
        slip_setpoint: None,
    }
}

fn step(t_s: f64, v: SetpointValues) -> SetpointStep {
    SetpointStep::new(t_s, 0.0, v)
}

fn demand(nm: f64, engine: Option<EngineSpeed>) -> SetpointValues {
    SetpointValues {
        torque_out_demand_nm: Some(nm),
        engine_speed_setpoint_rad_s: engine,
        ..Default::default()
    }
}

fn release_brake() -> SetpointValues {
    SetpointValues {
        brake: Some(BrakeValue::On(false)),
        ..Default::default()
    }
}

fn scenario(
    name: &str,
    t_end_s: f64,
    modes: Modes,
    steps: Vec<SetpointStep>,
    idle_rad_s: f64,
) -> CustomScenario {
    CustomScenario {
        name: Some(name.to_string()),
        t_end_s,
        initial: idle_braked(idle_rad_s),
        steps,
        modes,
        speed_trace: None,
    }
}

/// A named scenario:
/// - `paper_fig8` (MODEL.md §8): idle with the brake on; at 3 s a 400 N m demand with the
///   engine at 2200 rpm (stall); at 5 s the brake is released and the engine set to
///   4500 rpm (launch); Low mode only, to 15 s. `reverse_launch` is the same with -400 N m.
/// - `full_launch`: idle with brake to 2 s, then 400 N m and 4500 rpm, brake released at
///   3 s, through the synchronous shift to High, to 25 s; `full_launch_auto` the same with
///   the operating line choosing the engine speed.
/// - `kickdown`: from rest, 800 N m (about what the tyres of a 1.5 t front-driven car carry,
///   0.6 g) from 1 s with the operating line; from a few km/h on the power cap limits it, so
///   the engine runs at its power, to 30 s.
/// - `launch_and_stop`: launch with 400 N m on the operating line, at 8 s (about 80 km/h)
///   lift off and brake at 30 % to rest: an upshift and a downshift, to 22 s.
/// - `stall_compare` (MODEL.md §13): idle with the brake on; at 2 s a 400 N m demand on the
///   operating line (stall), brake released at 4 s, to 15 s: the run both drivelines are
///   compared on.
pub fn named(name: &str) -> Option<CustomScenario> {
    named_idling_at(name, IDLE_RAD_S)
}

/// [`named`] with the engine idling at `idle_rad_s` while it stands braked before the demand
/// (where the scenario sets the speed: `paper_fig8`, `reverse_launch` and `full_launch`; the
/// others start on the operating line), so that a request's `engine.idle_speed_rad_s` is
/// the idle its run starts at.
pub fn named_idling_at(name: &str, idle_rad_s: f64) -> Option<CustomScenario> {
    let paper = |demand_nm: f64| {
        scenario(
            name,
            15.0,
            Modes::LowOnly,
            vec![
                step(3.0, demand(demand_nm, rpm(2200.0))),
                step(
                    5.0,
                    SetpointValues {
                        engine_speed_setpoint_rad_s: rpm(4500.0),
                        ..release_brake()
                    },
                ),
            ],
            idle_rad_s,
        )
    };
    Some(match name {
        "paper_fig8" => paper(400.0),
        "reverse_launch" => paper(-400.0),
        "full_launch" | "full_launch_auto" => {
            let engine = if name == "full_launch" {
                rpm(4500.0)
            } else {
                AUTO
            };
            let mut sc = scenario(
                name,
                25.0,
                Modes::Auto,
                vec![step(2.0, demand(400.0, engine)), step(3.0, release_brake())],
                idle_rad_s,
            );
            if name == "full_launch_auto" {
                sc.initial.engine_speed_setpoint_rad_s = AUTO;
            }
            sc
        }
        "kickdown" => {
            let mut sc = scenario(
                name,
                30.0,
                Modes::Auto,
                vec![step(
                    1.0,
                    SetpointValues {
                        torque_out_demand_nm: Some(800.0),
                        ..release_brake()
                    },
                )],
                idle_rad_s,
            );
            sc.initial.engine_speed_setpoint_rad_s = AUTO;
            sc
        }
        "launch_and_stop" => {
            let mut sc = scenario(
                name,
                22.0,
                Modes::Auto,
                vec![
                    step(
                        1.0,
                        SetpointValues {
                            torque_out_demand_nm: Some(400.0),
                            ..release_brake()
                        },
                    ),
                    step(
                        8.0,
                        SetpointValues {
                            torque_out_demand_nm: Some(0.0),
                            brake: Some(BrakeValue::Level(0.3)),
                            ..Default::default()
                        },
                    ),
                ],
                idle_rad_s,
            );
            sc.initial.engine_speed_setpoint_rad_s = AUTO;
            sc
        }
        "stall_compare" => {
            let mut sc = scenario(
                name,
                15.0,
                Modes::Auto,
                vec![step(2.0, demand(400.0, AUTO)), step(4.0, release_brake())],
                idle_rad_s,
            );
            sc.initial.engine_speed_setpoint_rad_s = AUTO;
            sc
        }
        _ => return cycle_scenario(name, idle_rad_s),
    })
}
