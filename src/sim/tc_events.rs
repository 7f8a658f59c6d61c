//! What happens at a TC-CVT mode event (MODEL.md §13): the car leaves or reaches
//! standstill, the ratio meets or leaves a stop, and the lock-up clutch engages, locks,
//! slips, reverses its slip or is released.

use super::dynamics::{E_SLIP, J_PER_STATE, Mode, Motion, R_G, State, W_IN, W_OUT, W_TURB};
use super::events::{EventError, ModeEventKind, arrive, depart, ratio_event};
use super::mode::{CapacityCommand, ClutchState, Direction};
use super::segment::{Guard, Segment, slip_band_rad_s};
use crate::model::Model;

/// The new mode and state at an event at `te_s` whose first guard is `which`.
pub fn resolve(
    model: &Model,
    seg: &Segment,
    which: Guard,
    mode: Mode,
    te_s: f64,
    mut y: State,
) -> Result<(Mode, State, ModeEventKind), EventError> {
    let mut next = mode;
    let kind = match which {
        Guard::Motion => motion_event(model, seg, &mut next, te_s, &mut y),
        Guard::RatioLow | Guard::RatioHigh => ratio_event(model, which, &mut next, &mut y),
        Guard::ClutchC1 => stick_slip_event(seg, &mut next, te_s, &mut y),
        Guard::ClutchC2 => command_event(&mut next, te_s, &y),
        Guard::Handover => {
            next.clutches.command[0] = CapacityCommand::Full;
            ModeEventKind::LockupRampDone
        }
    };
    Ok((next, y, kind))
}

/// The car leaves standstill (the turbine is given the micro-slip speed at which the belt
/// carries what it carried while it stuck), or comes to rest (turbine and output stop; a
/// lock-up still locked is opened, or it would stop the engine).
fn motion_event(
    model: &Model,
    seg: &Segment,
    next: &mut Mode,
    te_s: f64,
    y: &mut State,
) -> ModeEventKind {
    match next.motion {
        Motion::Held if y[W_TURB] != 0.0 => {
            // The belt slips at rest: either it grips (the turbine reached the grip speed
            // first) or the car departs with it slipping (the turbine keeps its speed).
            let at_rest = seg.point_in(*next, te_s, y);
            if y[W_TURB] - model.tc_grip_speed_rad_s(y[R_G]) <= -at_rest.departure_push_nm() {
                // The turbine stops as the belt grips: its kinetic energy at the band's edge
                // (0.17 J on the lowest ratio) goes into the belt as slip heat.
                let j_t = model.converter.turbine_inertia_kg_m2;
                y[E_SLIP] += 0.5 * j_t * y[W_TURB] * y[W_TURB] / J_PER_STATE;
                y[W_TURB] = 0.0;
                return ModeEventKind::BeltGrips;
            }
            next.motion = Motion::Moving(model.departure_direction(&at_rest));
            y[W_OUT] = 0.0;
            ModeEventKind::StandstillReleased
        }
        Motion::Held => {
            let at_rest = depart(model, seg, next, te_s, y);
            y[W_OUT] = 0.0;
            y[W_TURB] = departure_turbine_speed_rad_s(
                model,
                seg,
                *next,
                te_s,
                y,
                at_rest.sample.torque_secondary_nm,
            );
            ModeEventKind::StandstillReleased
        }
        Motion::Moving(_) => {
            y[W_OUT] = 0.0;
            // A belt that still slips forwards beyond the regularisation band keeps its
            // turbine turning (see `Model::point_tc`); otherwise the turbine stops with the
            // car (its micro-slip speed carries micro-joules).
            if y[W_TURB] <= model.tc_grip_speed_rad_s(y[R_G]) {
                y[W_TURB] = 0.0;
            }
            if next.clutches.c1 == ClutchState::Locked {
                next.clutches.c1 = ClutchState::Slipping(Direction::Forward);
                next.clutches.command[0] = CapacityCommand::Zero;
            }
            arrive(model, seg, next, te_s, y)
        }
    }
}

/// The turbine speed at which the belt of a car leaving standstill carries
/// `torque_sec_nm` (so the output torque does not jump at the departure): at zero output
/// speed the regularised slip is `r_G w_t` up to `w_t = 1 / r_G` rad/s. The kinetic energy
/// this gives the turbine is of the order of micro-joules.
fn departure_turbine_speed_rad_s(
    model: &Model,
    seg: &Segment,
    moving: Mode,
    te_s: f64,
    y: &State,
    torque_sec_nm: f64,
) -> f64 {
    let w_hi = model.tc_grip_speed_rad_s(y[R_G]);
    let at = |w_t: f64| {
        let mut z = *y;
        z[W_TURB] = w_t;
        seg.point_in(moving, te_s, &z).sample.torque_secondary_nm - torque_sec_nm
    };
    if torque_sec_nm <= 0.0 {
        return 0.0;
    }
    if at(w_hi) <= 0.0 {
        return w_hi;
    }
    let mut conv = roots::SimpleConvergency {
        eps: 1e-12,
        max_iter: 100,
    };
    roots::find_root_brent(0.0, w_hi, at, &mut conv).unwrap_or(0.0)
}

/// The lock-up clutch met its stick/slip guard: a locked one slips the way its torque
/// pushed; a slipping one reached zero slip speed, where it locks if the torque it must
/// then carry is within its capacity (also while its capacity decays after a release: a
/// clutch that can hold, sticks), else slips on the way that torque pushes.
fn stick_slip_event(seg: &Segment, next: &mut Mode, te_s: f64, y: &mut State) -> ModeEventKind {
    match next.clutches.c1 {
        ClutchState::Locked => {
            let p = seg.point_in(*next, te_s, y);
            next.clutches.c1 = ClutchState::Slipping(Direction::of(p.sample.torque_lockup_nm));
            y[W_TURB] = y[W_IN];
            ModeEventKind::LockupSlipping
        }
        ClutchState::Slipping(_) => {
            let mut locked = *next;
            locked.clutches.c1 = ClutchState::Locked;
            let mut y_locked = *y;
            y_locked[W_TURB] = y_locked[W_IN];
            let p = seg.point_in(locked, te_s, &y_locked);
            // It holds where its locked guard does (see `Model::lockup_hold_nm`).
            if p.lockup_hold_nm >= 0.0 {
                *next = locked;
                *y = y_locked;
                ModeEventKind::LockupLocked
            } else {
                // It cannot hold: it slips on the way the torque it would have to carry
                // pushes (with the Coulomb torque against that slip, the slip then grows
                // that way; a plain reversal could point back and chatter). Unless the
                // slip already runs past its band the other way, which that direction's
                // guard would meet again at once, and the event would repeat without end:
                // at the start of an engagement in a coast (turbine and engine within
                // micro-radians per second, a fraction of a newton metre of capacity) the
                // locked torque and the slip's trend disagreed in sign, and a trial engage
                // rule ended WLTC with 10 000 events at one instant. The clutch then slips
                // the way it slips.
                let slip = y[W_IN] - y[W_TURB];
                let mut dir = Direction::of(p.sample.torque_lockup_nm);
                if dir.sign() * slip + slip_band_rad_s(next.clutches.command[0]) <= 0.0 {
                    dir = Direction::of(slip);
                }
                next.clutches.c1 = ClutchState::Slipping(dir);
                ModeEventKind::LockupSlipReversed
            }
        }
    }
}

/// The lock-up's command switches: engage (ramp up) or release (to zero). A locked clutch
/// stays locked until its falling capacity no longer carries its torque (its stick guard),
/// then slips the way the torque pushed: opened at once at full capacity, its Coulomb
/// torque would far exceed what it carried and its slip would chatter about zero.
fn command_event(next: &mut Mode, te_s: f64, y: &State) -> ModeEventKind {
    if next.clutches.command[0] == CapacityCommand::Zero {
        engage(next, te_s, y);
        return ModeEventKind::LockupEngaging;
    }
    next.clutches.command[0] = CapacityCommand::Zero;
    ModeEventKind::LockupReleased
}

/// The lock-up's capacity starts to ramp up; a slipping clutch slips the way it slips now.
/// The direction it was left with when it opened may be stale (its stick/slip guard does
/// not act while it is open): engaging in a coast, with the turbine overrunning the engine,
/// a forward direction would put its guard below zero at the ramp's start.
fn engage(next: &mut Mode, te_s: f64, y: &State) {
    next.clutches.command[0] = CapacityCommand::RampUp { from_s: te_s };
    if let ClutchState::Slipping(_) = next.clutches.c1 {
        next.clutches.c1 = ClutchState::Slipping(Direction::of(y[W_IN] - y[W_TURB]));
    }
}
