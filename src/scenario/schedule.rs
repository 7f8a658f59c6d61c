//! The validated time schedule of a run's setpoints: one channel per setpoint, steps and
//! ramps in time order, live changes inserted where they belong, and the breakpoints where
//! the integrator restarts.

use super::{BrakeValue, CustomScenario, EngineSpeed, Modes, SetpointValues, Setpoints};
use crate::control::SlipController;
use crate::error::{Range, ValidationError};
use crate::model::Model;
use crate::params::DrivelineKind;

/// One setpoint signal over time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    EngineSpeed = 0,
    TorqueDemand = 1,
    Brake = 2,
    Slip = 3,
    /// 1 while the engine speed comes from the operating line (steps only).
    EngineAuto = 4,
}

impl Channel {
    pub const ALL: [Channel; 5] = [
        Channel::EngineSpeed,
        Channel::TorqueDemand,
        Channel::Brake,
        Channel::Slip,
        Channel::EngineAuto,
    ];

    /// The setpoint field the channel comes from.
    pub fn name(self) -> &'static str {
        match self {
            Channel::EngineSpeed | Channel::EngineAuto => "engine_speed_setpoint_rad_s",
            Channel::TorqueDemand => "torque_out_demand_nm",
            Channel::Brake => "brake",
            Channel::Slip => "slip_setpoint",
        }
    }

    /// The channel's value in a set of setpoint values, if they give one. An `"auto"`
    /// engine speed sets the auto channel to 1 and leaves the speed as it was; a speed
    /// sets both.
    pub fn of(self, v: &SetpointValues) -> Option<f64> {
        match self {
            Channel::EngineSpeed => match v.engine_speed_setpoint_rad_s? {
                EngineSpeed::RadS(w) => Some(w),
                EngineSpeed::Auto => None,
            },
            Channel::EngineAuto => v
                .engine_speed_setpoint_rad_s
                .map(|e| f64::from(u8::from(e == EngineSpeed::Auto))),
            Channel::TorqueDemand => v.torque_out_demand_nm,
            Channel::Brake => v.brake.map(BrakeValue::level),
            Channel::Slip => v.slip_setpoint,
        }
    }
}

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
    channels: [ChannelSchedule; 5],
    pub t_end_s: f64,
    modes: Modes,
    /// The speed trace the driver follows, if any.
    trace: Option<crate::cycles::Trace>,
    limits: Limits,
    /// Every step time and ramp end, sorted: where the integrator restarts.
    breakpoints: Vec<f64>,
}

/// The admissible value of each channel (the engine speed range is the model's).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Limits {
    engine_speed_rad_s: Range,
}

impl Limits {
    fn range(&self, ch: Channel) -> Range {
        match ch {
            Channel::EngineSpeed => self.engine_speed_rad_s,
            Channel::TorqueDemand => Setpoints::TORQUE_OUT_DEMAND_NM,
            Channel::Brake => Setpoints::BRAKE,
            Channel::Slip => SlipController::SLIP_SETPOINT,
            Channel::EngineAuto => Range::new(0.0, 1.0),
        }
    }

    fn check(
        &self,
        ch: Channel,
        v: f64,
        field: impl FnOnce() -> String,
    ) -> Result<f64, ValidationError> {
        let range = self.range(ch);
        if range.contains(v) {
            return Ok(v);
        }
        let field = field();
        let e = ValidationError::new(field.clone(), range.requirement());
        // An engine speed's range is the engine's: a named scenario's setpoint (which the
        // request did not write) can be out of it because the request moved a limit.
        Err(match ch {
            Channel::EngineSpeed if v > range.max => e.or_at(
                "parameters.engine.speed_max_rad_s",
                format!("is {}, below the setpoint {field} = {v}", range.max),
            ),
            Channel::EngineSpeed if v < range.min => e.or_at(
                "parameters.engine.idle_speed_rad_s",
                format!("is {}, above the setpoint {field} = {v}", range.min),
            ),
            _ => e,
        })
    }
}

/// Why the TC-CVT baseline cannot run a setpoint (MODEL.md §13), or `None`.
pub fn tc_cvt_refuses(channel: Channel, value: f64) -> Option<&'static str> {
    match channel {
        Channel::Slip => Some(
            "applies to the GN-CVT only: the TC-CVT's variator is clamped by a safety factor, \
             not slip-controlled (parameters.tc_cvt_control)",
        ),
        Channel::TorqueDemand if value < 0.0 => Some(
            "must be >= 0 on the TC-CVT: the baseline has no reverse (its D/N/R set is a fixed \
             forward link)",
        ),
        _ => None,
    }
}

/// Why a setpoint cannot be set on a run that follows a speed trace, if it cannot: the
/// driver model sets the demand and the brake, the operating line the engine speed (MODEL.md
/// §12), so a value for them would be ignored. The slip setpoint and an `"auto"` engine
/// speed apply. `initial` may also hold the driver's own values at rest (no demand, the
/// brake on), which a shipped cycle's scenario carries.
pub fn speed_trace_refuses(channel: Channel, value: f64, initial: bool) -> Option<&'static str> {
    match channel {
        Channel::TorqueDemand if !(initial && value == 0.0) => Some(
            "cannot be set with a speed_trace: the driver model sets the demand (parameters.driver)",
        ),
        Channel::Brake if !(initial && value == 1.0) => Some(
            "cannot be set with a speed_trace: the driver model sets the brake (parameters.driver)",
        ),
        Channel::EngineSpeed => Some(
            "cannot be set with a speed_trace: the operating line sets the engine speed (\"auto\" is accepted)",
        ),
        _ => None,
    }
}

/// The first of `channels`' values in the scenario's `initial` and steps that `refuses`
/// (given the channel, the value and whether it is the initial value) gives a reason for,
/// as the error naming it.
fn first_refused(
    sc: &CustomScenario,
    prefix: &str,
    channels: &[Channel],
    refuses: impl Fn(Channel, f64, bool) -> Option<&'static str>,
) -> Result<(), ValidationError> {
    let values = std::iter::once(("initial".to_string(), sc.initial.clone(), true)).chain(
        sc.steps
            .iter()
            .enumerate()
            .map(|(i, st)| (format!("steps[{i}]"), st.values(), false)),
    );
    for (at, v, initial) in values {
        for &ch in channels {
            if let Some(x) = ch.of(&v)
                && let Some(why) = refuses(ch, x, initial)
            {
                return Err(ValidationError::new(
                    format!("{prefix}.{at}.{}", ch.name()),
                    why,
                ));
            }
        }
    }
    Ok(())
}

/// What the driver model and the operating line set on a speed trace is refused in the
/// scenario, not ignored.
fn speed_trace_admits(sc: &CustomScenario, prefix: &str) -> Result<(), ValidationError> {
    let channels = [Channel::EngineSpeed, Channel::TorqueDemand, Channel::Brake];
    first_refused(sc, prefix, &channels, speed_trace_refuses)
}

/// What a scenario asks of the GN-CVT alone is a clear error on the TC-CVT, not ignored.
fn tc_cvt_admits(sc: &CustomScenario, prefix: &str) -> Result<(), ValidationError> {
    if sc.modes == Modes::LowOnly {
        return Err(ValidationError::new(
            format!("{prefix}.modes"),
            "`low_only` applies to the GN-CVT only (the TC-CVT has no Low mode): `paper_fig8` \
             and `reverse_launch` hold it; a custom scenario can use \"auto\", or run the \
             GN-CVT (parameters.driveline.kind = \"gn_cvt\")",
        ));
    }
    first_refused(
        sc,
        prefix,
        &[Channel::Slip, Channel::TorqueDemand],
        |ch, x, _| tc_cvt_refuses(ch, x),
    )
}

impl Schedule {
    /// Validate a scenario (fields named from `prefix`, e.g. `scenario`) against the
    /// model and build its schedule.
    pub fn new(
        sc: &CustomScenario,
        model: &Model,
        prefix: &str,
        t_end_max_s: f64,
    ) -> Result<Self, ValidationError> {
        if model.driveline == DrivelineKind::TcCvt {
            tc_cvt_admits(sc, prefix)?;
        } else if sc.modes == Modes::Auto {
            // The synchronous point lies at r_G = r_F / (1 + |s|), below the chain ratio: a
            // ratio range that ends at or above it never reaches it, and a run that may
            // shift modes would stay in Low without a word (HWFET at 0.40: the engine at its
            // speed limit from 65 s, 16.6 L/100 km, 565 s off the trace).
            let (r_min, r_f) = (model.variator.ratio_min, model.gear.chain_ratio);
            if r_min >= r_f {
                let why = "the synchronous point lies at r_G = r_F / (1 + |s|), so the car could \
                           never shift to High; hold Low with the scenario's modes = \"low_only\" \
                           if that is meant";
                return Err(ValidationError::new(
                    "parameters.variator.ratio_min",
                    format!("is {r_min}, at or above the chain ratio r_F = {r_f}: {why}"),
                )
                .or_at(
                    "parameters.transmission.chain_ratio",
                    format!("is {r_f}, at or below the variator's ratio_min = {r_min}: {why}"),
                ));
            }
        }
        let trace = match &sc.speed_trace {
            Some(spec) => {
                speed_trace_admits(sc, prefix)?;
                Some(spec.trace(&format!("{prefix}.speed_trace"))?)
            }
            None => None,
        };
        let t_end_s = match &trace {
            Some(t) if sc.t_end_s == 0.0 => {
                let end_s = t.duration_s();
                if end_s > t_end_max_s {
                    // The run's end is the trace's: the point past the limit is what to fix.
                    let last = t.time_s.len() - 1;
                    return Err(ValidationError::new(
                        match &sc.speed_trace {
                            Some(spec) if spec.is_points() => {
                                format!("{prefix}.speed_trace.time_s[{last}]")
                            }
                            _ => format!("{prefix}.speed_trace"),
                        },
                        format!(
                            "the trace ends at {end_s} s, and a run is at most {t_end_max_s} s \
                             (set t_end_s to run its first part)"
                        ),
                    ));
                }
                end_s
            }
            _ => sc.t_end_s,
        };
        if t_end_s == 0.0 && trace.is_none() {
            return Err(ValidationError::new(
                format!("{prefix}.t_end_s"),
                format!(
                    "missing: a scenario without a speed_trace needs its end, within (0, {t_end_max_s}] s"
                ),
            ));
        }
        if !(t_end_s.is_finite() && t_end_s > 0.0 && t_end_s <= t_end_max_s) {
            return Err(ValidationError::new(
                format!("{prefix}.t_end_s"),
                format!("must be within (0, {t_end_max_s}] s"),
            ));
        }
        let e = &model.engine;
        let limits = Limits {
            engine_speed_rad_s: Range::new(e.idle_speed_rad_s, e.speed_max_rad_s),
        };
        let defaults = [
            e.idle_speed_rad_s,
            0.0,
            1.0,
            model.slip_controller.slip_setpoint,
            0.0,
        ];
        let mut channels = Channel::ALL.map(|ch| ChannelSchedule {
            initial: ch.of(&sc.initial).unwrap_or(defaults[ch as usize]),
            changes: Vec::new(),
        });
        for ch in Channel::ALL {
            if let Some(v) = ch.of(&sc.initial) {
                limits.check(ch, v, || format!("{prefix}.initial.{}", ch.name()))?;
            }
        }
        if sc.steps.len() > CustomScenario::MAX_STEPS {
            return Err(ValidationError::new(
                format!("{prefix}.steps"),
                format!(
                    "has {} steps; at most {} are allowed",
                    sc.steps.len(),
                    CustomScenario::MAX_STEPS
                ),
            ));
        }
        add_steps(&mut channels, sc, t_end_s, &limits, prefix)?;
        // Step times, ramp ends and the trace's points (its slope jumps there).
        let trace_points = trace.iter().flat_map(|t| t.time_s.iter().copied());
        let mut breakpoints: Vec<f64> = sc
            .steps
            .iter()
            .flat_map(|s| [s.t_s, s.t_s + s.ramp_s])
            .chain(trace_points.filter(|&t| t > 0.0 && t < t_end_s))
            .collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup();
        Ok(Self {
            channels,
            t_end_s,
            modes: sc.modes,
            trace,
            limits,
            breakpoints,
        })
    }

    /// Whether the run may shift modes.
    pub fn modes(&self) -> Modes {
        self.modes
    }

    /// The speed trace the driver follows, if any.
    pub fn trace(&self) -> Option<&crate::cycles::Trace> {
        self.trace.as_ref()
    }

    /// Setpoints at `t` (right-continuous: a step at `t` is in force at `t`).
    pub fn at(&self, t: f64) -> Setpoints {
        self.at_since(t, t)
    }

    /// Setpoints at `t` counting only the changes made up to `t_from`: within an
    /// integration segment that starts at `t_from` they are smooth up to and including its
    /// end, where the next change (the segment's end) has not yet happened.
    pub fn at_since(&self, t: f64, t_from: f64) -> Setpoints {
        let target = self.trace.as_ref().map(|tr| tr.at_since(t, t_from));
        self.at_since_with_target(t, t_from, target)
    }

    /// [`Schedule::at_since`] with the trace's target already known (an integration
    /// segment looks its trace piece up once, [`crate::cycles::Trace::piece_since`]).
    pub fn at_since_with_target(
        &self,
        t: f64,
        t_from: f64,
        speed_target: Option<(f64, f64)>,
    ) -> Setpoints {
        Setpoints {
            engine_speed_setpoint_rad_s: self.channels[0].value_since(t, t_from),
            engine_speed_auto: self.channels[4].value_since(t, t_from) > 0.5,
            modes: self.modes,
            torque_out_demand_nm: self.channels[1].value_since(t, t_from),
            brake: self.channels[2].value_since(t, t_from),
            stop_decel_m_s2: None,
            slip_setpoint: self.channels[3].value_since(t, t_from),
            speed_target,
        }
    }

    /// Whether a channel's ramp runs on from `t` (so its setpoint changes before the next
    /// breakpoint). A trace's target changes all the time too, but along one line up to
    /// the next breakpoint ([`crate::cycles::Trace::piece_since`]).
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
        self.limits.check(ch, value, || ch.name().to_string())?;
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

/// The scenario's steps, checked and put on their channels.
fn add_steps(
    channels: &mut [ChannelSchedule; 5],
    sc: &CustomScenario,
    t_end_s: f64,
    limits: &Limits,
    prefix: &str,
) -> Result<(), ValidationError> {
    let mut t_prev = 0.0;
    // Where each channel was last set (step index and time): two steps setting one channel
    // at one instant kept the later value alone, the earlier silently dropped.
    let mut last_set: [Option<(usize, f64)>; 5] = [None; 5];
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
                limits.check(ch, v, || field(ch.name()))?;
                if let Some((j, t_j)) = last_set[ch as usize]
                    && t_j == step.t_s
                {
                    return Err(ValidationError::new(
                        field(ch.name()),
                        format!(
                            "is set by steps[{j}] at the same time ({t_j} s) too; one value per setpoint and instant"
                        ),
                    ));
                }
                last_set[ch as usize] = Some((i, step.t_s));
                // The auto flag switches at the step's time; only speeds ramp.
                let ramp_s = if ch == Channel::EngineAuto {
                    0.0
                } else {
                    step.ramp_s
                };
                channels[ch as usize].push(step.t_s, ramp_s, v);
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::params::{Parameters, RAD_S_PER_RPM};
    use crate::scenario::named;

    fn params() -> Model {
        Model::try_from(&Parameters::default()).unwrap()
    }

    #[test]
    fn paper_fig8_schedule() {
        let s = Schedule::new(&named("paper_fig8").unwrap(), &params(), "scenario", 600.0).unwrap();
        let a = s.at(1.0);
        assert!((a.engine_speed_setpoint_rad_s - 800.0 * RAD_S_PER_RPM).abs() < 1e-9);
        assert_eq!(
            (a.torque_out_demand_nm, a.brake, a.slip_setpoint),
            (0.0, 1.0, 0.035)
        );
        let b = s.at(4.0);
        assert_eq!(b.torque_out_demand_nm, 400.0);
        assert!((b.engine_speed_setpoint_rad_s - 2200.0 * RAD_S_PER_RPM).abs() < 1e-9);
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
        // One setpoint set twice at one instant; two setpoints at one instant are fine.
        assert_eq!(
            bad(
                r#"{"t_end_s": 5, "steps": [{"t_s": 2, "torque_out_demand_nm": 100}, {"t_s": 2, "brake": 0, "torque_out_demand_nm": 200}]}"#
            ),
            "scenario.steps[1].torque_out_demand_nm"
        );
        let sc: CustomScenario = serde_json::from_str(
            r#"{"t_end_s": 5, "steps": [{"t_s": 2, "brake": 0}, {"t_s": 2, "torque_out_demand_nm": 200}]}"#,
        )
        .unwrap();
        assert!(Schedule::new(&sc, &params(), "scenario", 600.0).is_ok());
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
