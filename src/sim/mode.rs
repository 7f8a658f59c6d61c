//! The discrete state of the hybrid system: how the output moves, whether the ratio rests
//! on a stop, and the state of the two mode clutches with their capacity commands (MODEL.md
//! §5, §11). Every change of it is an event located by the integrator.

/// Which way a shaft turns or a clutch slips.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Forward,
    Reverse,
}

impl Direction {
    /// `+1` forward, `-1` reverse.
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        }
    }

    /// The direction of a signed value (forward at exactly zero).
    #[inline]
    pub fn of(v: f64) -> Self {
        if v >= 0.0 {
            Direction::Forward
        } else {
            Direction::Reverse
        }
    }

    pub fn reversed(self) -> Self {
        match self {
            Direction::Forward => Direction::Reverse,
            Direction::Reverse => Direction::Forward,
        }
    }
}

/// How the output shaft moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Held at exactly zero speed by the brake and rolling-resistance stiction.
    Held,
    /// Moving (or just leaving standstill) in a direction; the friction torques act
    /// against it.
    Moving(Direction),
}

/// Whether the ratio rests on a mechanical stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RatioStop {
    Free,
    AtMin,
    AtMax,
}

/// A mode clutch: locked (stick), or slipping with Coulomb torque `T_cap sign(slip)` in a
/// direction fixed until its slip speed crosses zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClutchState {
    Locked,
    Slipping(Direction),
}

/// What a clutch's capacity is commanded to (its capacity follows with a first-order lag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CapacityCommand {
    Full,
    Zero,
    /// From full to zero over the handover time, starting at `from_s`.
    RampDown {
        from_s: f64,
    },
    /// From zero to full over the ramp time, starting at `from_s` (the TC-CVT's lock-up).
    RampUp {
        from_s: f64,
    },
}

impl CapacityCommand {
    /// The capacity this command asks for at `t_s` of a clutch with full capacity
    /// `full_nm` whose ramps take `ramp_s` (the mode clutches' handover, the lock-up's
    /// engagement).
    #[inline]
    pub fn capacity_nm(self, full_nm: f64, t_s: f64, ramp_s: f64) -> f64 {
        match self {
            CapacityCommand::Full => full_nm,
            CapacityCommand::Zero => 0.0,
            CapacityCommand::RampDown { from_s } => {
                full_nm * (1.0 - (t_s - from_s) / ramp_s).clamp(0.0, 1.0)
            }
            CapacityCommand::RampUp { from_s } => {
                full_nm * ((t_s - from_s) / ramp_s).clamp(0.0, 1.0)
            }
        }
    }
}

/// The driveline state the clutches make (MODEL.md §11).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveState {
    /// C1 locked, C2 not: the power split with the geared-neutral point.
    Low,
    /// Both locked: one degree of freedom, `w_out = r_F w_in`.
    Overlap,
    /// C2 locked, C1 not: the planetary turns as a block, an ordinary CVT.
    High,
}

/// Which mode the controller drives for (the slip sign rule of MODEL.md §11): the present
/// one, or during a shift the one being shifted into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerFlow {
    Low,
    High,
}

/// The two clutches, their commands and the shift bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clutches {
    pub c1: ClutchState,
    pub c2: ClutchState,
    pub command: [CapacityCommand; 2],
    pub flow: PowerFlow,
    /// When the last shift began (`-inf` before the first).
    pub last_shift_s: f64,
    /// When a shift whose synchronous point came within the hold-off of the last shift
    /// starts (the hold-off's end), unless the clutch crosses back first (see
    /// `events::start_shift`).
    pub pending_shift_s: Option<f64>,
}

impl Clutches {
    /// The TC-CVT at rest (MODEL.md §13): slot 0 is its lock-up clutch, open; slot 1 its
    /// forward clutch (the D/N/R set), a fixed locked link that is never evaluated.
    pub const TC_OPEN: Clutches = Clutches {
        c1: ClutchState::Slipping(Direction::Forward),
        c2: ClutchState::Locked,
        command: [CapacityCommand::Zero, CapacityCommand::Full],
        flow: PowerFlow::High,
        last_shift_s: f64::NEG_INFINITY,
        pending_shift_s: None,
    };

    /// Low mode at rest: C1 locked at full capacity, C2 open.
    pub const LOW: Clutches = Clutches {
        c1: ClutchState::Locked,
        c2: ClutchState::Slipping(Direction::Forward),
        command: [CapacityCommand::Full, CapacityCommand::Zero],
        flow: PowerFlow::Low,
        last_shift_s: f64::NEG_INFINITY,
        pending_shift_s: None,
    };

    /// Hold the present mode's shift back to the hold-off's end after the last shift (at
    /// `te_s` if that has passed): it starts then, at the `Handover` guard, unless its
    /// clutch crosses back first (see `events::start_shift`).
    pub fn pend_shift(&mut self, te_s: f64, hold_off_s: f64) {
        self.pending_shift_s = Some((self.last_shift_s + hold_off_s).max(te_s));
    }

    pub fn drive(&self) -> Option<DriveState> {
        match (self.c1, self.c2) {
            (ClutchState::Locked, ClutchState::Locked) => Some(DriveState::Overlap),
            (ClutchState::Locked, ClutchState::Slipping(_)) => Some(DriveState::Low),
            (ClutchState::Slipping(_), ClutchState::Locked) => Some(DriveState::High),
            // Both slipping leaves the massless sun's speed undetermined; the shift
            // strategy never gets there and the integrator refuses it.
            (ClutchState::Slipping(_), ClutchState::Slipping(_)) => None,
        }
    }

    pub fn state(&self, i: usize) -> ClutchState {
        if i == 0 { self.c1 } else { self.c2 }
    }

    pub fn set_state(&mut self, i: usize, s: ClutchState) {
        if i == 0 {
            self.c1 = s;
        } else {
            self.c2 = s;
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    pub motion: Motion,
    pub ratio: RatioStop,
    pub clutches: Clutches,
}

impl Mode {
    /// The driveline state (Low where the clutches give none; the integrator has refused
    /// such a mode before it is evaluated).
    #[inline]
    pub fn drive(&self) -> DriveState {
        self.clutches.drive().unwrap_or(DriveState::Low)
    }
}
