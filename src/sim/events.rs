//! What happens at a mode event: the new mode and the state put exactly on the constraint
//! it meets (MODEL.md §5, §11). Standstill and ratio stops as before; the clutches lock,
//! release and reverse their slip, and the synchronous shift strategy starts a shift when
//! the off-going mode's free clutch reaches zero slip speed.

use serde::Serialize;

use super::dynamics::{Direction, Mode, Motion, R_G, RatioStop, State, W_IN, W_OUT};
use super::mode::{CapacityCommand, ClutchState, DriveState, PowerFlow};
use super::segment::{Guard, Segment, slip_band_rad_s};
use crate::model::Model;
use crate::params::DrivelineKind;

/// What changed at a mode event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ModeEventKind {
    #[serde(rename = "standstill released")]
    StandstillReleased,
    #[serde(rename = "standstill")]
    Standstill,
    #[serde(rename = "direction reversed")]
    DirectionReversed,
    #[serde(rename = "ratio at low limit")]
    RatioAtLowLimit,
    #[serde(rename = "ratio at high limit")]
    RatioAtHighLimit,
    #[serde(rename = "ratio leaves limit")]
    RatioLeavesLimit,
    /// C2 reached zero slip speed in Low: C2 is commanded to full capacity.
    #[serde(rename = "upshift started")]
    UpshiftStarted,
    /// C1 reached zero slip speed in High: C1 is commanded to full capacity.
    #[serde(rename = "downshift started")]
    DownshiftStarted,
    #[serde(rename = "c1 locked")]
    C1Locked,
    #[serde(rename = "c2 locked")]
    C2Locked,
    #[serde(rename = "c1 released")]
    C1Released,
    #[serde(rename = "c2 released")]
    C2Released,
    #[serde(rename = "c1 slip reversed")]
    C1SlipReversed,
    #[serde(rename = "c2 slip reversed")]
    C2SlipReversed,
    /// An off-going clutch's capacity ramp reached zero.
    #[serde(rename = "handover done")]
    HandoverDone,
    /// A shift held back by the hold-off could not start at its end (the car stood).
    #[serde(rename = "pending shift dropped")]
    PendingShiftDropped,
    /// TC-CVT: a belt that slipped at rest grips (its turbine slowed into the slip's
    /// regularisation band and stops).
    #[serde(rename = "belt grips")]
    BeltGrips,
    /// TC-CVT: the lock-up's engage condition was met; its capacity ramps up.
    #[serde(rename = "lockup engaging")]
    LockupEngaging,
    #[serde(rename = "lockup locked")]
    LockupLocked,
    /// TC-CVT: the locked lock-up clutch could not carry its torque and slips.
    #[serde(rename = "lockup slipping")]
    LockupSlipping,
    /// TC-CVT: below the release speed the lock-up is opened.
    #[serde(rename = "lockup released")]
    LockupReleased,
    #[serde(rename = "lockup slip reversed")]
    LockupSlipReversed,
    #[serde(rename = "lockup ramp done")]
    LockupRampDone,
}

/// A mode change found during the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ModeEvent {
    pub time_s: f64,
    pub event: ModeEventKind,
}

/// Why an event cannot be carried out (the run then fails with this as its reason).
pub type EventError = String;

/// The new mode and state at the event of guard `which` at `te_s` in segment `seg` (mode
/// `mode`).
pub fn resolve(
    model: &Model,
    seg: &Segment,
    which: Guard,
    mode: Mode,
    te_s: f64,
    mut y: State,
) -> Result<(Mode, State, ModeEventKind), EventError> {
    if model.driveline == DrivelineKind::TcCvt {
        return super::tc_events::resolve(model, seg, which, mode, te_s, y);
    }
    let mut next = mode;
    let kind = match (which, mode.ratio) {
        (Guard::Motion, _) => motion_event(model, seg, &mut next, te_s, &mut y),
        (Guard::RatioLow | Guard::RatioHigh, _) => {
            let kind = ratio_event(model, which, &mut next, &mut y);
            if kind == ModeEventKind::RatioAtLowLimit {
                downshift_from_low_stop(model, seg, &mut next, te_s, &y);
            }
            kind
        }
        (Guard::ClutchC1, _) => clutch_event(model, seg, &mut next, 0, te_s, &mut y)?,
        (Guard::ClutchC2, _) => clutch_event(model, seg, &mut next, 1, te_s, &mut y)?,
        (Guard::Handover, _) => match next.clutches.pending_shift_s {
            Some(at_s) if at_s <= te_s => start_pending_shift(seg, &mut next, te_s, &y),
            _ => {
                for c in next.clutches.command.iter_mut() {
                    if matches!(c, CapacityCommand::RampDown { .. }) {
                        *c = CapacityCommand::Zero;
                    }
                }
                ModeEventKind::HandoverDone
            }
        },
    };
    Ok((next, y, kind))
}

/// High mode met the variator's low stop while the car slows: it has passed C1's
/// synchronous point (which lies just above the stop) without the downshift — the point
/// came during an upshift's overlap, or a shift made within the hold-off — and below the
/// stop's speed High can only go on with the belt slipping, to 100 % at rest (WLTC with a
/// High slip setpoint of 0.0075 upshifted at 378 s on a light acceleration in a
/// deceleration, met the stop and stopped in High: 26 s of macro slip). The downshift is
/// made as a shift held back by the hold-off is: at once, or at the hold-off's end, with C1
/// slipping until it locks ([`start_pending_shift`]).
fn downshift_from_low_stop(model: &Model, seg: &Segment, next: &mut Mode, te_s: f64, y: &State) {
    if next.drive() != DriveState::High
        || next.motion != Motion::Moving(Direction::Forward)
        || next.clutches.command[0] != CapacityCommand::Zero
        || next.clutches.pending_shift_s.is_some()
    {
        return;
    }
    // Slowing, driven or not (up a grade a driven car slows past the point too: WLTC at
    // 1500 kg on a 3 % grade met the stop at 379 s under a 4 N m demand, stopped in High
    // and left again on the slipping belt, 15 s of macro slip). A driven car also
    // decelerates for a moment after an upshift (the shift's own transient); the shift
    // pended there is dropped at the hold-off's end if the car is back above the point
    // ([`start_pending_shift`]), where before it was made and hunted each hold-off (WLTC
    // with a weak slip loop, 1540 s), which had limited the rule to undriven cars.
    let p = seg.point_in(*next, te_s, y);
    if p.sample.vehicle_accel_m_s2 >= 0.0 {
        return;
    }
    next.clutches.pend_shift(te_s, model.clutches.hold_off_s);
}

/// A ratio stop reached (the ratio put exactly on it) or left.
pub(super) fn ratio_event(
    model: &Model,
    which: Guard,
    next: &mut Mode,
    y: &mut State,
) -> ModeEventKind {
    match (which, next.ratio) {
        (Guard::RatioLow, RatioStop::Free) => {
            y[R_G] = model.variator.ratio_min;
            next.ratio = RatioStop::AtMin;
            ModeEventKind::RatioAtLowLimit
        }
        (Guard::RatioHigh, RatioStop::Free) => {
            y[R_G] = model.variator.ratio_max;
            next.ratio = RatioStop::AtMax;
            ModeEventKind::RatioAtHighLimit
        }
        _ => {
            next.ratio = RatioStop::Free;
            ModeEventKind::RatioLeavesLimit
        }
    }
}

fn motion_event(
    model: &Model,
    seg: &Segment,
    next: &mut Mode,
    te_s: f64,
    y: &mut State,
) -> ModeEventKind {
    match next.motion {
        Motion::Held => {
            depart(model, seg, next, te_s, y);
            ModeEventKind::StandstillReleased
        }
        Motion::Moving(_) => {
            y[W_OUT] = 0.0;
            arrive(model, seg, next, te_s, y)
        }
    }
}

/// The car leaves standstill, both drivelines: it moves the way the net torque at rest
/// pushes it. Returns that point at rest (what the belt carried while the car stood).
pub(super) fn depart(
    model: &Model,
    seg: &Segment,
    next: &mut Mode,
    te_s: f64,
    y: &State,
) -> super::dynamics::Point {
    let at_rest = seg.point_in(held(*next), te_s, y);
    next.motion = Motion::Moving(model.departure_direction(&at_rest));
    at_rest
}

/// The car reaches standstill, both drivelines (the caller has put the driveline's output
/// speeds at 0): held if brake and rolling resistance can hold it, else it reverses.
pub(super) fn arrive(
    model: &Model,
    seg: &Segment,
    next: &mut Mode,
    te_s: f64,
    y: &State,
) -> ModeEventKind {
    let at_rest = seg.point_in(held(*next), te_s, y);
    next.motion = model.motion_from_standstill(&at_rest);
    if next.motion == Motion::Held {
        ModeEventKind::Standstill
    } else {
        ModeEventKind::DirectionReversed
    }
}

fn held(mode: Mode) -> Mode {
    Mode {
        motion: Motion::Held,
        ..mode
    }
}

/// The state consistent with the mode: in the overlap the output turns at `r_F w_in`.
fn project(model: &Model, mode: &Mode, y: &mut State) {
    if mode.drive() == DriveState::Overlap {
        y[W_OUT] = model.gear.chain_ratio * y[W_IN];
    }
}

/// Clutch `i` (0: C1, 1: C2) met its guard: a locked clutch releases (slipping the way its
/// torque pushed it); a slipping one reached zero slip speed, where the shift strategy may
/// start a shift, and it locks if the torque it must then carry is within its capacity,
/// else slips on the other way.
fn clutch_event(
    model: &Model,
    seg: &Segment,
    next: &mut Mode,
    i: usize,
    te_s: f64,
    y: &mut State,
) -> Result<ModeEventKind, EventError> {
    let name = ["C1", "C2"][i];
    let p = seg.point(te_s, y);
    let torque = [p.sample.torque_clutch_c1_nm, p.sample.torque_clutch_c2_nm];
    let leaving_overlap = next.drive() == DriveState::Overlap;
    match next.clutches.state(i) {
        ClutchState::Locked => {
            next.clutches
                .set_state(i, ClutchState::Slipping(Direction::of(torque[i])));
            if next.clutches.drive().is_none() {
                // The torque meets the capacity exactly at the event, so the two figures
                // the message once gave read alike ("216 N m cannot carry 216 N m"): it
                // names what ran out, how far the capacity had come (its lag, or the
                // handover's ramp), the other clutch and the capacity to raise: the other
                // clutch's when this one is being released (an on-coming clutch too small
                // for the torque slips, and the off-going one then lets go), else its own.
                let other = 1 - i;
                let releasing = matches!(
                    next.clutches.command[i],
                    CapacityCommand::RampDown { .. } | CapacityCommand::Zero
                );
                let raise = if releasing { other } else { i };
                return Err(format!(
                    "{name} must slip: the torque it carries reached its present capacity \
                     ({:.0} N m, of {:.0} N m full{}) while {} slips, and with neither clutch \
                     locked the driveline has no drive state (both clutches slipping is not \
                     modelled); raise parameters.clutches.{}",
                    torque[i].abs(),
                    model.clutches.capacity_nm[i],
                    if releasing { ", being released" } else { "" },
                    ["C1", "C2"][other],
                    ["capacity_c1_nm", "capacity_c2_nm"][raise],
                ));
            }
            // A released off-going clutch has done its part in the shift.
            if matches!(next.clutches.command[i], CapacityCommand::RampDown { .. }) {
                next.clutches.command[i] = CapacityCommand::Zero;
            }
            if leaving_overlap {
                // The output state followed r_F w_in in the overlap; keep it exact.
                y[W_OUT] = model.gear.chain_ratio * y[W_IN];
                // Leaving the overlap against the car's speed (into High while it brakes,
                // into Low while it speeds up) is leaving past the synchronous point at
                // once, with no crossing left to start the shift back: it is pending, as a
                // crossing within the hold-off is (a launch braked during its upshift's
                // overlap stopped in High with the belt slipping at up to 100 %). Only
                // beyond `shift_back_accel_m_s2`: on any sign of the acceleration a cruise
                // near the synchronous speed shifted up and down every hold-off.
                let a = p.sample.vehicle_accel_m_s2;
                let a_back = model.clutches.shift_back_accel_m_s2;
                let forward = next.motion == Motion::Moving(Direction::Forward);
                let against = match next.clutches.drive() {
                    Some(DriveState::High) => a < -a_back,
                    Some(DriveState::Low) => {
                        forward && a > a_back && p.sample.torque_out_demand_nm >= 0.0
                    }
                    _ => false,
                };
                if against {
                    next.clutches.pend_shift(te_s, model.clutches.hold_off_s);
                }
            }
            Ok([ModeEventKind::C1Released, ModeEventKind::C2Released][i])
        }
        ClutchState::Slipping(dir) => {
            let started = start_shift(model, next, i, te_s, &p);
            // An open clutch (commanded to zero, only a decaying residual capacity left)
            // does not lock again: its slip just turns (locking it would hand torque to a
            // clutch that is being emptied, and chatter against its release).
            if next.clutches.command[i] == CapacityCommand::Zero {
                next.clutches
                    .set_state(i, ClutchState::Slipping(dir.reversed()));
                return Ok([ModeEventKind::C1SlipReversed, ModeEventKind::C2SlipReversed][i]);
            }
            let mut locked = *next;
            locked.clutches.set_state(i, ClutchState::Locked);
            let mut y_locked = *y;
            project(model, &locked, &mut y_locked);
            let at_lock = seg.point_in(locked, te_s, &y_locked);
            let carried = [
                at_lock.sample.torque_clutch_c1_nm,
                at_lock.sample.torque_clutch_c2_nm,
            ][i];
            let capacity = [
                at_lock.sample.capacity_clutch_c1_nm,
                at_lock.sample.capacity_clutch_c2_nm,
            ][i];
            if carried.abs() <= capacity {
                // Locked: in the overlap the other clutch hands over, when this one is the
                // on-coming clutch of a shift.
                *next = locked;
                *y = y_locked;
                if next.drive() == DriveState::Overlap
                    && next.clutches.command[i] == CapacityCommand::Full
                {
                    // Without a drive demand (a shift made coasting or braking) there is no
                    // drive torque to hand over, and the off-going clutch is let go at once,
                    // as an automatic's power-off shift (its capacity still falls with its
                    // lag). The handover's ramp, made for a shift under load, tied the engine
                    // to a braking car for 0.35 s: a downshift at the synchronous point
                    // braking to rest (about 9 km/h at idle, NEDC's stops from 10 km/h at
                    // 0.93 m/s^2) drew the engine from 86.8 to 74.5 rad/s, and its recovery
                    // to idle in Low, faster than the ratio could follow, slipped the belt
                    // at up to 12 % for 0.25 s at each of those stops (NEDC: 1.82 s).
                    next.clutches.command[1 - i] = if at_lock.sample.torque_out_demand_nm > 0.0 {
                        CapacityCommand::RampDown { from_s: te_s }
                    } else {
                        CapacityCommand::Zero
                    };
                }
                return Ok(started.unwrap_or([ModeEventKind::C1Locked, ModeEventKind::C2Locked][i]));
            }
            next.clutches
                .set_state(i, ClutchState::Slipping(dir.reversed()));
            Ok(
                started
                    .unwrap_or([ModeEventKind::C1SlipReversed, ModeEventKind::C2SlipReversed][i]),
            )
        }
    }
}

/// The synchronous shift strategy (MODEL.md §11): at C2's zero slip speed in Low, with a
/// forward demand and the vehicle moving forward and not slowing, an upshift; at C1's zero
/// slip speed in High with the vehicle slowing, a downshift; never within the hold-off time
/// of the last shift. The on-coming clutch is commanded to full capacity and the controller
/// takes the new mode's slip sign.
///
/// "Not slowing" is beyond MODEL.md, whose upshift asks only for a demand `>= 0`: braking
/// through the synchronous speed at idle (about 9 km/h), the engine speed's swing after a
/// downshift can bring C2 to zero slip speed while the car slows with zero demand, and the
/// upshift then put the car in High with the variator on its low stop below the speed that
/// stop allows, where only belt slip lets it slow further (UDDS with a 2 % slip setpoint:
/// 20-93 % slip for 9 s, the car never reaching rest). The upshift's own condition mirrors
/// the downshift's, so neither fires against the direction the car's speed goes.
///
/// A synchronous point within the hold-off is not dropped: the car that passed it would be
/// left in the old mode beyond the speed its ratio range allows (a launch that upshifts
/// and brakes at once passed C1's synchronous point 0.63 s after the upshift, stayed in
/// High and stopped there with the ratio on its low stop and the belt slipping at up to
/// 100 %). The shift then starts at the hold-off's end ([`start_pending_shift`]), with the
/// on-coming clutch slipping until its slip speed crosses zero, unless the clutch crosses
/// back to its side before (the car no longer past the point).
fn start_shift(
    model: &Model,
    next: &mut Mode,
    i: usize,
    te_s: f64,
    p: &super::dynamics::Point,
) -> Option<ModeEventKind> {
    let drive = next.drive();
    let forward = next.motion == Motion::Moving(Direction::Forward);
    let c = &mut next.clutches;
    if c.command[i] != CapacityCommand::Zero {
        return None;
    }
    let in_hold_off = te_s - c.last_shift_s < model.clutches.hold_off_s;
    // Crossing back: the car is on the old mode's side of the point again.
    if c.pending_shift_s.take().is_some() && in_hold_off {
        return None;
    }
    let (kind, flow) = match (i, drive) {
        (1, DriveState::Low)
            if forward
                && p.sample.torque_out_demand_nm >= 0.0
                && p.sample.vehicle_accel_m_s2 >= 0.0 =>
        {
            (ModeEventKind::UpshiftStarted, PowerFlow::High)
        }
        (0, DriveState::High) if p.sample.vehicle_accel_m_s2 < 0.0 => {
            (ModeEventKind::DownshiftStarted, PowerFlow::Low)
        }
        _ => return None,
    };
    if in_hold_off {
        c.pend_shift(te_s, model.clutches.hold_off_s);
        return None;
    }
    begin_shift(c, i, flow, te_s);
    Some(kind)
}

/// A shift begins at `te_s`: clutch `i` is the on-coming one, commanded to full capacity,
/// and the controller takes `flow`'s slip sign.
fn begin_shift(c: &mut super::mode::Clutches, i: usize, flow: PowerFlow, te_s: f64) {
    c.command[i] = CapacityCommand::Full;
    c.flow = flow;
    c.last_shift_s = te_s;
}

/// A shift held back by the hold-off starts at its end (see [`start_shift`]): the
/// on-coming clutch of the present mode's shift (C2 in Low, C1 in High) is commanded to
/// full capacity while it still slips. While the car stands (it stopped within the
/// hold-off) the shift is not made: the car starts again in the mode it stands in. Nor
/// when the car is back on the present mode's side of the synchronous point: the shift
/// was held back for a car past it, and the on-coming clutch would engage far from its
/// synchronous speed (a 900 kg car on US06 up a 3 % grade left an upshift's overlap in
/// the shift's own deceleration, which pended the downshift back; at the hold-off's end
/// it was at 75 km/h with the ratio at 0.92 and C1 155 rad/s from synchronous, and the
/// engagement decelerated the car at 20 m/s²).
fn start_pending_shift(seg: &Segment, next: &mut Mode, te_s: f64, y: &State) -> ModeEventKind {
    let moving = next.motion != Motion::Held;
    let slip = {
        let s = seg.point_in(*next, te_s, y).sample;
        [s.slip_speed_clutch_c1_rad_s, s.slip_speed_clutch_c2_rad_s]
    };
    let c = &mut next.clutches;
    c.pending_shift_s = None;
    let (i, kind, flow) = match c.drive() {
        Some(DriveState::Low) => (1, ModeEventKind::UpshiftStarted, PowerFlow::High),
        Some(DriveState::High) => (0, ModeEventKind::DownshiftStarted, PowerFlow::Low),
        _ => return ModeEventKind::PendingShiftDropped,
    };
    if !moving
        || c.command[i] != CapacityCommand::Zero
        || !past_synchronous(i, slip[i], slip_band_rad_s(c.command[i]))
    {
        return ModeEventKind::PendingShiftDropped;
    }
    begin_shift(c, i, flow, te_s);
    kind
}

/// Whether the present mode has passed the synchronous point of its on-coming clutch `i`
/// (C2 in Low, C1 in High), from that clutch's slip speed, to within `band_rad_s`. Both
/// modes pass it the same way: the secondary slower than `r_F w_in`, the speed ratio
/// below the chain ratio (Low's ratio falls through it as the car speeds up, High's as the
/// car slows), which is C2's slip `w_sec - w_out` below zero in Low and C1's slip
/// `r_F w_in - w_carrier` above zero in High.
fn past_synchronous(i: usize, slip_rad_s: f64, band_rad_s: f64) -> bool {
    if i == 0 {
        slip_rad_s >= -band_rad_s
    } else {
        slip_rad_s <= band_rad_s
    }
}
