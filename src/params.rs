//! The parameter set: MODEL.md's defaults in SI with units in the names, serde
//! (de)serialisable, with partial overrides (every field defaults) and no unknown fields.
//!
//! A [`Parameters`] value may hold nonsense; [`crate::model::Model`]'s `TryFrom<&Parameters>`
//! is the only way to turn it into something the simulator runs, and it validates every
//! field on the way.

use serde::{Deserialize, Serialize};

use crate::variator::loss::{LossTableSpec, LossTruth};
use crate::variator::traction::{TractionTableSpec, TractionTruth};

pub const RAD_S_PER_RPM: f64 = std::f64::consts::PI / 30.0;

/// The full parameter set of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Parameters {
    pub transmission: TransmissionParams,
    pub variator: VariatorParams,
    pub engine: EngineParams,
    pub vehicle: VehicleParams,
    pub controller: ControllerParams,
    pub sensor: SensorParams,
    pub solver: SolverParams,
    pub clutches: ClutchParams,
    pub mode_shift: ModeShiftParams,
    pub operating_line: OperatingLineParams,
    pub fuel: FuelParams,
    pub driver: DriverParams,
    pub driveline: DrivelineParams,
    pub torque_converter: TorqueConverterParams,
    pub tc_cvt_control: TcCvtControlParams,
}

/// Which driveline runs (MODEL.md §13).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum DrivelineKind {
    /// The geared-neutral CVT under slip control (the paper's, with High mode).
    #[default]
    GnCvt,
    /// The baseline: torque converter with lock-up, then the same variator and final drive.
    TcCvt,
}

impl DrivelineKind {
    pub const ALL: [DrivelineKind; 2] = [DrivelineKind::GnCvt, DrivelineKind::TcCvt];

    pub fn name(self) -> &'static str {
        match self {
            DrivelineKind::GnCvt => "gn_cvt",
            DrivelineKind::TcCvt => "tc_cvt",
        }
    }

    /// The parameters (sections, or fields of a section) this driveline never reads: the
    /// other one's parts. Both drivelines validate every field, so that a comparison never
    /// fails on one half; a run reports what it was sent here
    /// ([`Parameters::without_effect_on`]), so nothing a user set goes without a word.
    ///
    /// The TC-CVT has no epicyclic gear, no mode clutches and no slip control: it clamps by
    /// a safety factor (`tc_cvt_control`), holds the engine with its torque control and
    /// idle governor instead of the speed PI, and its operating line has no run-up reserve
    /// or power cap. It shares the rest: the variator and its limits
    /// (`controller.clamp_force_max_n`), the zero-demand threshold its torque PI fades
    /// over, the clutch lag of its lock-up, the engine, vehicle, driver, fuel and solver.
    /// `tests/sim_tc.rs` checks both lists by changing every field on them at once.
    pub const fn unread_parameters(self) -> &'static [&'static str] {
        match self {
            DrivelineKind::GnCvt => &["torque_converter", "tc_cvt_control"],
            DrivelineKind::TcCvt => &[
                "transmission",
                "engine.speed_kp_nm_s_per_rad",
                "engine.speed_ki_nm_per_rad",
                "controller.slip_setpoint",
                "controller.slip_setpoint_high",
                "controller.slip_gain_n",
                "controller.clamp_force_min_n",
                "controller.coordinated_control",
                "controller.ratio_feedforward_low",
                "controller.ratio_feedforward_high",
                "controller.engine_rate_shift_share",
                "controller.ratio_feedforward_engine_band_rad_s",
                "controller.engine_torque_slip_margin",
                "controller.engine_torque_slip_band",
                "sensor",
                "clutches.capacity_c1_nm",
                "clutches.capacity_c2_nm",
                "mode_shift",
                "operating_line.power_cap_fraction",
                "operating_line.run_up_time_s",
                "operating_line.run_up_reserve_max_share",
            ],
        }
    }

    /// Whether this driveline reads the parameter at `path` (dotted, under `parameters`):
    /// false at or below one of [`Self::unread_parameters`].
    pub fn reads(self, path: &str) -> bool {
        !self
            .unread_parameters()
            .iter()
            .any(|u| at_or_below(path, u))
    }
}

/// Whether the dotted `path` is `section` or lies below it (`engine.inertia_kg_m2` is below
/// `engine`, `engine_x` is not).
pub fn at_or_below(path: &str, section: &str) -> bool {
    path.strip_prefix(section)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with('.'))
}

impl Parameters {
    /// The fields set away from their defaults that driveline `kind` does not read, as
    /// request paths (`parameters.controller.slip_gain_n`), sorted.
    /// A value equal to its default is not listed: the run is the same with or without it.
    pub fn without_effect_on(&self, kind: DrivelineKind) -> Vec<String> {
        self.set_among(kind.unread_parameters())
    }

    /// The fields set away from their defaults at or below `unread` (dotted paths under
    /// `parameters`), as request paths, sorted.
    pub fn set_among(&self, unread: &[&str]) -> Vec<String> {
        fn differing(
            path: String,
            set: &serde_json::Value,
            default: &serde_json::Value,
            out: &mut Vec<String>,
        ) {
            match (set, default) {
                (serde_json::Value::Object(s), serde_json::Value::Object(d)) => {
                    for (k, v) in s {
                        let below = format!("{path}.{k}");
                        match d.get(k) {
                            Some(dv) => differing(below, v, dv, out),
                            None => out.push(below),
                        }
                    }
                }
                _ if set != default => out.push(path),
                _ => {}
            }
        }
        static DEFAULT: std::sync::LazyLock<Parameters> =
            std::sync::LazyLock::new(Parameters::default);
        let mut out = Vec::new();
        for unread in unread {
            let (section, rest) = unread.split_once('.').unwrap_or((unread, ""));
            // A section at its default (every run that leaves it alone) costs a comparison;
            // only one the request changed is written out to find the fields.
            let Some((set, default)) = self.section_if_changed(&DEFAULT, section) else {
                continue;
            };
            let at = |v: &serde_json::Value| {
                rest.split('.')
                    .filter(|k| !k.is_empty())
                    .try_fold(v, |v, k| v.get(k))
                    .cloned()
                    .unwrap_or(serde_json::Value::Null)
            };
            differing(
                format!("parameters.{unread}"),
                &at(&set),
                &at(&default),
                &mut out,
            );
        }
        out.sort();
        out
    }

    /// Section `name` of this set and of `default` as JSON, unless they are equal.
    fn section_if_changed(
        &self,
        default: &Parameters,
        name: &str,
    ) -> Option<(serde_json::Value, serde_json::Value)> {
        fn pair<T: Serialize + PartialEq>(
            a: &T,
            b: &T,
        ) -> Option<(serde_json::Value, serde_json::Value)> {
            if a == b {
                return None;
            }
            Some((serde_json::to_value(a).ok()?, serde_json::to_value(b).ok()?))
        }
        let d = default;
        match name {
            "transmission" => pair(&self.transmission, &d.transmission),
            "variator" => pair(&self.variator, &d.variator),
            "engine" => pair(&self.engine, &d.engine),
            "vehicle" => pair(&self.vehicle, &d.vehicle),
            "controller" => pair(&self.controller, &d.controller),
            "sensor" => pair(&self.sensor, &d.sensor),
            "solver" => pair(&self.solver, &d.solver),
            "clutches" => pair(&self.clutches, &d.clutches),
            "mode_shift" => pair(&self.mode_shift, &d.mode_shift),
            "operating_line" => pair(&self.operating_line, &d.operating_line),
            "fuel" => pair(&self.fuel, &d.fuel),
            "driver" => pair(&self.driver, &d.driver),
            "driveline" => pair(&self.driveline, &d.driveline),
            "torque_converter" => pair(&self.torque_converter, &d.torque_converter),
            "tc_cvt_control" => pair(&self.tc_cvt_control, &d.tc_cvt_control),
            _ => None,
        }
    }
}

/// The driveline choice.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DrivelineParams {
    pub kind: DrivelineKind,
}

/// The TC-CVT's torque converter and lock-up clutch (MODEL.md §13). `k_factor` is
/// `K = w_p / sqrt(T_p)` ((rad/s)/sqrt(N m)) and `torque_ratio` is `T_t / T_p`, both over
/// `speed_ratio` `SR = w_t / w_p` (linear between points, held beyond the last; the
/// capacity factor `C = 1/K^2` then falls linearly to 0 at `SR = 1`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TorqueConverterParams {
    pub speed_ratio: Vec<f64>,
    pub k_factor_rad_s_per_sqrt_nm: Vec<f64>,
    pub torque_ratio: Vec<f64>,
    /// Turbine-side inertia (turbine, primary pulley and input shaft).
    pub turbine_inertia_kg_m2: f64,
    /// Full capacity of the lock-up clutch; 0 is a converter without lock-up.
    pub lockup_capacity_nm: f64,
    /// Lock-up engages above this vehicle speed with the speed ratio above
    /// `lockup_speed_ratio`...
    pub lockup_engage_speed_m_s: f64,
    pub lockup_speed_ratio: f64,
    /// ...and releases below this vehicle speed.
    pub lockup_release_speed_m_s: f64,
    /// Time over which the lock-up capacity command ramps up to full.
    pub lockup_ramp_s: f64,
    /// While the lock-up is on, the ratio control keeps the engine at least this fast...
    pub lockup_engine_speed_min_rad_s: f64,
    /// ...and the lock-up releases when the engine falls below this (a locked converter
    /// would otherwise drag the engine below idle on a deceleration, with the idle governor
    /// driving the car against the driver's brake). Above the engine's idle, or the TC-CVT
    /// run is refused.
    pub lockup_release_engine_speed_rad_s: f64,
}

impl Default for TorqueConverterParams {
    fn default() -> Self {
        Self {
            speed_ratio: vec![0.0, 0.25, 0.5, 0.75, 0.9],
            k_factor_rad_s_per_sqrt_nm: vec![15.0, 15.0, 15.0, 16.0, 18.0],
            torque_ratio: vec![2.0, 1.8, 1.5, 1.15, 1.0],
            turbine_inertia_kg_m2: 0.05,
            lockup_capacity_nm: 1500.0,
            lockup_engage_speed_m_s: 20.0 / 3.6,
            lockup_speed_ratio: 0.85,
            lockup_release_speed_m_s: 15.0 / 3.6,
            lockup_ramp_s: 0.5,
            lockup_engine_speed_min_rad_s: 1000.0 * RAD_S_PER_RPM,
            lockup_release_engine_speed_rad_s: 900.0 * RAD_S_PER_RPM,
        }
    }
}

/// The TC-CVT's control (MODEL.md §13): torque-controlled engine with a PI correction on
/// the output torque and an idle governor, ratio control on the operating line, clamping by
/// a safety factor on the turbine torque.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TcCvtControlParams {
    /// Clamping `F_sec = S_f |T_t| cos(beta) / (2 mu_max R_pri)`...
    pub safety_factor: f64,
    /// ...and never below this.
    pub clamp_force_min_n: f64,
    /// Shift force per unit of ratio error `r_d - r_G` (N).
    pub ratio_gain_n: f64,
    /// Variator efficiency assumed by the engine-torque feedforward.
    pub variator_efficiency: f64,
    /// PI on the output-torque error, referred to the engine by the feedforward's map:
    /// proportional gain (N m per N m)...
    pub torque_kp: f64,
    /// ...and integral gain (1/s).
    pub torque_ki_per_s: f64,
    /// Idle governor: PI on `w_idle - w_e`.
    pub idle_kp_nm_s_per_rad: f64,
    pub idle_ki_nm_per_rad: f64,
    /// The variator slip at rest is regularised,
    /// `s = (r_G w_pri - w_sec) / max(r_G |w_pri|, this)`: the traction fades within it of
    /// standstill instead of jumping with the slip's sign.
    pub slip_regularisation_speed_rad_s: f64,
    /// The belt's protection (product extension; false is MODEL.md §13 as written, the
    /// engine's command and the ratio's thrust whatever the belt can carry): the engine
    /// torque command is limited so that the belt's traction (the torque into the primary
    /// with an upshift's primary inertia, less the variator's torque loss) stays within a
    /// budget `B`, and an upshift's thrust so that the slowing primary side's inertia torque
    /// stays within what `B` leaves beside the present traction...
    pub belt_protection: bool,
    /// ...this share of the belt's capacity at the maximum clamping,
    /// `2 mu_max R_pri F_max / cos(beta)` with `F_max = controller.clamp_force_max_n`...
    pub belt_capacity_share: f64,
    /// ...by the limit `(g B - (g - 1) T + T_loss) / TR` with this gain `g`, for the belt's
    /// present traction `T`, its torque loss and the converter's torque ratio `TR` (1 once
    /// locked): `g = 1` is the steady limit alone, which also holds back the engine's
    /// run-up; a larger gain lifts the limit while the belt is below its budget.
    pub belt_protection_gain: f64,
    /// A downshift's thrust is held so that the primary side's run-up (the engine and
    /// turbine brought up to the lower ratio's speed) takes at most this share of the torque
    /// the converter and the lock-up bring into the primary, less the torque loss (product
    /// extension; MODEL.md §13 shifts at the ratio gain whatever the run-up takes, and a
    /// kickdown's run-up then drew it from the car: US06 at 115 km/h -132 N m at the output
    /// for 290 N m demanded; above 1 the output may reverse).
    pub downshift_torque_share: f64,
}

impl Default for TcCvtControlParams {
    fn default() -> Self {
        Self {
            safety_factor: 1.3,
            clamp_force_min_n: 2_000.0,
            ratio_gain_n: 2.0e5,
            variator_efficiency: 0.92,
            torque_kp: 0.3,
            torque_ki_per_s: 3.0,
            idle_kp_nm_s_per_rad: 2.0,
            idle_ki_nm_per_rad: 4.0,
            slip_regularisation_speed_rad_s: 1.0,
            belt_protection: true,
            belt_capacity_share: 0.97,
            belt_protection_gain: 2.0,
            downshift_torque_share: 0.5,
        }
    }
}

/// Fixed gearing of the Low mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TransmissionParams {
    /// `rho`, annulus radius / sun radius.
    pub planetary_ratio: f64,
    /// `r_F`, carrier speed / engine speed.
    pub chain_ratio: f64,
}

impl Default for TransmissionParams {
    fn default() -> Self {
        Self {
            planetary_ratio: 2.5,
            chain_ratio: 0.4,
        }
    }
}

/// The push-belt variator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VariatorParams {
    pub ratio_min: f64,
    pub ratio_max: f64,
    pub center_distance_m: f64,
    pub belt_length_m: f64,
    pub sheave_half_angle_rad: f64,
    /// `mu_eff(r_G, |s|)`.
    pub traction: TractionTableSpec,
    /// `T_loss(r_G, F_sec)`.
    pub torque_loss: LossTableSpec,
    pub area_pri_m2: f64,
    pub area_sec_m2: f64,
    pub centrifugal_pri_n_s2: f64,
    pub centrifugal_sec_n_s2: f64,
    pub spring_pri_n: f64,
    pub spring_sec_n: f64,
    pub pressure_min_pa: f64,
    pub pressure_max_pa: f64,
    pub hydraulic_time_constant_s: f64,
    /// `k_r` of the Ide-type shift model (1/(N rad)).
    pub shift_gain_per_n_rad: f64,
    /// `c` in `kappa(r_G) = 1 + c ln(r_G)`.
    pub kappa_log_coefficient: f64,
    /// The micro-slip relaxation time (s): where the traction curve is steep the slip
    /// settles on it at most this fast instead of instantly, which removes a stiff mode
    /// of a few milliseconds; 0 is the rigid belt of MODEL.md §4 (product extension,
    /// README "Micro-slip relaxation").
    pub slip_relaxation_time_s: f64,
    /// Slip magnitude beyond which the belt is in macro slip, where damage is expected: the
    /// summary's `time_macro_slip_s` is the time above it (MODEL.md §4: about 6 %).
    pub macro_slip_threshold: f64,
}

impl Default for VariatorParams {
    fn default() -> Self {
        Self {
            ratio_min: 0.38,
            ratio_max: 2.30,
            center_distance_m: 0.155,
            belt_length_m: 0.661,
            sheave_half_angle_rad: 11f64.to_radians(),
            traction: TractionTruth::table(),
            torque_loss: LossTruth::table(),
            area_pri_m2: 0.0100,
            area_sec_m2: 0.0100,
            centrifugal_pri_n_s2: 0.0040,
            centrifugal_sec_n_s2: 0.0040,
            spring_pri_n: 0.0,
            spring_sec_n: 800.0,
            pressure_min_pa: 0.5e5,
            pressure_max_pa: 50e5,
            hydraulic_time_constant_s: 0.030,
            shift_gain_per_n_rad: 1.5e-7,
            kappa_log_coefficient: 0.25,
            slip_relaxation_time_s: 0.01,
            macro_slip_threshold: 0.06,
        }
    }
}

/// The engine and its speed controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EngineParams {
    /// Engine, primary and chain side.
    pub inertia_kg_m2: f64,
    /// Full-load curve: speeds (increasing) and torques; held beyond the ends.
    pub full_load_speed_rad_s: Vec<f64>,
    pub full_load_torque_nm: Vec<f64>,
    /// Friction torque `T_fric = c0 + c1 w + c2 w²` (MODEL.md §5, §12): the drag
    /// (motoring) torque at closed throttle is `-T_fric`, and the fuel model's indicated
    /// torque is `T_eng + T_fric`.
    pub friction_torque_nm: f64,
    pub friction_torque_per_rad_s: f64,
    pub friction_torque_per_rad2_s2: f64,
    pub torque_time_constant_s: f64,
    pub idle_speed_rad_s: f64,
    /// Largest speed setpoint accepted.
    pub speed_max_rad_s: f64,
    pub speed_kp_nm_s_per_rad: f64,
    pub speed_ki_nm_per_rad: f64,
    /// Anti-windup (s): the integral's share of the command (load feedforward plus
    /// integrator) is pulled back into the torque limits at `excess / T_t`; past a limit the
    /// error is no longer integrated (`SpeedController::control_with_feedforward`).
    pub speed_tracking_time_constant_s: f64,
}

impl Default for EngineParams {
    fn default() -> Self {
        // 2.0 L gasoline engine; the 7000 rpm point is the fuel cut.
        let rpm = [800.0, 1500.0, 2500.0, 4000.0, 5500.0, 6500.0, 7000.0];
        Self {
            inertia_kg_m2: 0.20,
            full_load_speed_rad_s: rpm.iter().map(|n| n * RAD_S_PER_RPM).collect(),
            full_load_torque_nm: vec![140.0, 165.0, 180.0, 190.0, 175.0, 150.0, 0.0],
            friction_torque_nm: 16.0,
            friction_torque_per_rad_s: 0.02,
            friction_torque_per_rad2_s2: 3e-5,
            torque_time_constant_s: 0.050,
            idle_speed_rad_s: 800.0 * RAD_S_PER_RPM,
            speed_max_rad_s: 6500.0 * RAD_S_PER_RPM,
            speed_kp_nm_s_per_rad: 2.0,
            speed_ki_nm_per_rad: 4.0,
            speed_tracking_time_constant_s: 0.1,
        }
    }
}

/// The vehicle, referred to the wheels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    pub mass_kg: f64,
    pub wheel_radius_m: f64,
    pub final_drive_ratio: f64,
    pub rolling_resistance_coefficient: f64,
    pub drag_area_m2: f64,
    pub air_density_kg_m3: f64,
    pub wheel_inertia_kg_m2: f64,
    pub brake_torque_capacity_wheel_nm: f64,
    /// Road grade angle, positive uphill.
    pub grade_rad: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass_kg: 1500.0,
            wheel_radius_m: 0.30,
            final_drive_ratio: 4.0,
            rolling_resistance_coefficient: 0.012,
            drag_area_m2: 0.70,
            air_density_kg_m3: 1.2,
            wheel_inertia_kg_m2: 2.0,
            brake_torque_capacity_wheel_nm: 6000.0,
            grade_rad: 0.0,
        }
    }
}

/// The variator controller of Fig. 7.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerParams {
    /// Slip magnitude to hold in Low mode unless a scenario sets another.
    pub slip_setpoint: f64,
    /// Slip magnitude to hold in High mode (the efficiency optimum in Medium and OD).
    pub slip_setpoint_high: f64,
    /// Below this output-torque demand magnitude the transmission is in neutral: the slip
    /// target is 0, so the belt carries no torque.
    pub zero_demand_threshold_nm: f64,
    /// Slip P-gain (N per unit slip).
    pub slip_gain_n: f64,
    pub clamp_force_min_n: f64,
    pub clamp_force_max_n: f64,
    /// The product's coordinated driving control (with the operating line's engine speed
    /// or automatic modes; the paper's runs, explicit speed and Low only, keep Fig. 7's
    /// controller): a ratio-rate feedforward in the slip controller, a load feedforward in
    /// the engine's speed controller and an engine torque window the variator can follow.
    /// Without them the variator shifts only as fast as a slip error drives it, and on
    /// drive cycles the belt slipped grossly (|s| > 6 %) for 44 s of WLTC (MODEL.md §12).
    pub coordinated_control: bool,
    /// Share of the ratio-rate feedforward in Low mode: the shift thrust that makes the
    /// geometric ratio follow the speed ratio's present rate of change at the slip target
    /// (`dr_G/dt = (dr_w/dt) / (1 - s*)` through `dr_G/dt = k_r |w_pri| dF`), added to
    /// the slip P-control.
    pub ratio_feedforward_low: f64,
    /// The same in High mode.
    pub ratio_feedforward_high: f64,
    /// Share of the variator's largest shift rate (full pressure on one pulley, the
    /// clamping force on the other) the engine's run-up or run-down may ask of it: the
    /// engine's torque command stays within what lets the ratio follow; the rest is the
    /// slip controller's margin.
    pub engine_rate_shift_share: f64,
    /// Engine speed error (rad/s) over which the engine-acceleration part of the ratio-rate
    /// feedforward fades in: in full beyond it (a run-up or run-down to a new operating
    /// point), in proportion to the error within it, and none at the setpoint, where the
    /// speed controller's regulation reaches the ratio through the slip control alone. In
    /// full at the setpoint (0 here), its loop through the engine torque's lag and the
    /// hydraulics held a steady 50 km/h cruise in a 1.1 Hz limit cycle (the primary force
    /// swinging between 3.3 and 5.4 kN; BENCHMARKS.md).
    pub ratio_feedforward_engine_band_rad_s: f64,
    /// The coordinated engine control's load while the belt slips past its target: the
    /// engine's torque window rests on the larger of the shaft's present torque and its
    /// torque at the demand (so the engine can load a belt that carries less than the
    /// demand), and on the smaller once the measured slip's magnitude exceeds the target's
    /// by this margin plus `engine_torque_slip_band`, linearly in between: where the belt
    /// carries more than the demand because it slips (a run-up from idle whose clamping
    /// follows the capped demand while the engine's torque and the shift lag behind), the
    /// engine no longer pushes it further. As a transmission controller's torque
    /// intervention.
    pub engine_torque_slip_margin: f64,
    /// The slip band (unit slip) of that blend, beyond `engine_torque_slip_margin`.
    pub engine_torque_slip_band: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            slip_setpoint: 0.035,
            slip_setpoint_high: 0.015,
            zero_demand_threshold_nm: 5.0,
            slip_gain_n: 4.0e5,
            clamp_force_min_n: 2_000.0,
            clamp_force_max_n: 45_000.0,
            coordinated_control: true,
            ratio_feedforward_low: 1.0,
            ratio_feedforward_high: 1.0,
            engine_rate_shift_share: 0.8,
            ratio_feedforward_engine_band_rad_s: 5.0,
            engine_torque_slip_margin: 0.005,
            engine_torque_slip_band: 0.01,
        }
    }
}

/// The mode clutches C1 (chain to carrier, Low) and C2 (sun to annulus, High), MODEL.md §11.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ClutchParams {
    /// Full torque capacity of C1.
    pub capacity_c1_nm: f64,
    /// Full torque capacity of C2.
    pub capacity_c2_nm: f64,
    /// First-order lag of the capacity behind its command.
    pub time_constant_s: f64,
}

impl Default for ClutchParams {
    fn default() -> Self {
        Self {
            capacity_c1_nm: 1500.0,
            capacity_c2_nm: 1500.0,
            time_constant_s: 0.050,
        }
    }
}

/// The synchronous mode shift (MODEL.md §11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ModeShiftParams {
    /// Time over which the off-going clutch's capacity ramps to zero once the on-coming
    /// one has locked.
    pub handover_s: f64,
    /// No new shift within this time of the last one.
    pub hold_off_s: f64,
    /// A shift's overlap that ends while the car accelerates against it by more than this
    /// (into High braking, into Low speeding up) leaves past the synchronous point: the
    /// shift back is pending, started at the hold-off's end.
    pub shift_back_accel_m_s2: f64,
    /// In a shift's overlap both clutches tie the engine to the car: under a driving demand
    /// the engine's command is held at least where the output carries this share of the
    /// demand, so the output dips to it and no lower (0, the default, keeps it from
    /// reversing; more shortens a launch's dip but keeps the engine pulling through a long
    /// overlap: README, "no engine run-up in the overlap").
    pub overlap_torque_share: f64,
}

impl Default for ModeShiftParams {
    fn default() -> Self {
        Self {
            handover_s: 0.20,
            hold_off_s: 1.0,
            shift_back_accel_m_s2: 1.0,
            overlap_torque_share: 0.0,
        }
    }
}

/// Engine speed from an operating line, the shift-rate floor and the power cap
/// (`engine_speed_setpoint_rad_s = "auto"`, MODEL.md §12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct OperatingLineParams {
    /// The operating line runs where this fraction of the full-load torque delivers the
    /// demanded power.
    pub full_load_fraction: f64,
    /// Driveline efficiency assumed for the demanded power, `P_d = T_out,d w_out / eta`.
    pub driveline_efficiency: f64,
    /// The torque demand is capped to this fraction of the power the engine can give.
    pub power_cap_fraction: f64,
    /// Time the engine is given to run up to its setpoint (the cap's run-up reserve).
    pub run_up_time_s: f64,
    /// The run-up reserve takes at most this share of the engine's full-load torque, so
    /// the cap always leaves the rest to drive with (the engine then runs up more slowly).
    pub run_up_reserve_max_share: f64,
}

impl Default for OperatingLineParams {
    fn default() -> Self {
        Self {
            full_load_fraction: 0.85,
            driveline_efficiency: 0.9,
            power_cap_fraction: 0.9,
            run_up_time_s: 0.3,
            run_up_reserve_max_share: 0.5,
        }
    }
}

/// The driver model that follows a speed trace (MODEL.md §12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DriverParams {
    /// Proportional gain on the speed error (N per m/s).
    pub kp_n_s_per_m: f64,
    /// Integral gain (N per m of accumulated speed error).
    pub ki_n_per_m: f64,
    /// The integral term's clamp (N).
    pub integral_max_n: f64,
    /// Back-calculation time constant of the integral's anti-windup.
    pub tracking_time_constant_s: f64,
    /// Deceleration the driver brakes a car still rolling to rest at when the trace has
    /// stopped (m/s²; the brake force is the effective mass times it). Once at rest the brake
    /// holds the car fully. The default is WLTC's own largest deceleration.
    pub stop_decel_m_s2: f64,
    /// The summary's `trace_time_off_s` is the time with `|v - v_ref|` above this (MODEL.md
    /// §12: 2 km/h).
    pub trace_off_speed_m_s: f64,
}

impl Default for DriverParams {
    fn default() -> Self {
        Self {
            kp_n_s_per_m: 1500.0,
            ki_n_per_m: 150.0,
            integral_max_n: 3000.0,
            tracking_time_constant_s: 1.0,
            stop_decel_m_s2: 1.5,
            trace_off_speed_m_s: 2.0 / 3.6,
        }
    }
}

/// Fuel: a Willans line (default) or a user's fuel-rate table (MODEL.md §12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FuelParams {
    /// Indicated efficiency `e` of the Willans line.
    pub indicated_efficiency: f64,
    /// Lower heating value `H_l` (J/kg).
    pub lower_heating_value_j_kg: f64,
    pub density_kg_l: f64,
    /// Instead of the Willans line: fuel rate over engine speed and torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fuel_rate_g_s: Option<FuelTableSpec>,
}

impl Default for FuelParams {
    fn default() -> Self {
        Self {
            indicated_efficiency: 0.38,
            lower_heating_value_j_kg: 43.0e6,
            density_kg_l: 0.745,
            fuel_rate_g_s: None,
        }
    }
}

/// A fuel-rate map `fuel_rate_g_s[i][j]` at `(speed_rad_s[i], torque_nm[j])`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FuelTableSpec {
    pub speed_rad_s: Vec<f64>,
    pub torque_nm: Vec<f64>,
    pub fuel_rate_g_s: Vec<Vec<f64>>,
}

/// The slip measurement the controller sees: `s_meas = s + offset + noise`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SensorParams {
    pub slip_offset: f64,
    /// Standard deviation of the slip noise; 0 turns it off.
    pub slip_noise_std: f64,
    /// The noise is band-limited: independent normal values this far apart, linearly
    /// interpolated in between (so the right-hand side stays continuous in time).
    pub slip_noise_interval_s: f64,
    /// A whole number, also when written as a float (`1e3`, `7.0`: JSON Schema's `integer`
    /// admits them, and a batch's `linspace` makes its values floats).
    #[serde(deserialize_with = "whole_u64")]
    pub seed: u64,
}

/// A `u64` from any JSON number with no fractional part within `[0, 2^64)`.
fn whole_u64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    struct Whole;
    impl serde::de::Visitor<'_> for Whole {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a whole number in [0, 18446744073709551615]")
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<u64, E> {
            // 2^64 is the first float past u64::MAX; every whole float below it is exact.
            if v.fract() == 0.0 && (0.0..18_446_744_073_709_551_616.0).contains(&v) {
                Ok(v as u64)
            } else {
                Err(E::invalid_value(serde::de::Unexpected::Float(v), &self))
            }
        }
    }
    d.deserialize_any(Whole)
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            slip_offset: 0.0,
            slip_noise_std: 0.0,
            slip_noise_interval_s: 0.005,
            seed: 1,
        }
    }
}

/// Integration methods offered (all adaptive, with dense output): four explicit Runge–Kutta
/// pairs and two implicit methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Dormand–Prince 5(4).
    Dopri5,
    /// Dormand–Prince 8(5,3).
    Dop853,
    /// Runge–Kutta–Fehlberg 4(5): the default, chosen by measurement (BENCHMARKS.md): on the
    /// fig-8 run it is both faster and closer to the reference than Dormand–Prince at equal
    /// tolerance, because half the run is stability-limited (micro-slip at the Low stop) and
    /// it spends fewer evaluations per step there.
    #[default]
    Rkf45,
    /// Cash–Karp 4(5).
    #[serde(rename = "cash_karp")]
    CashKarp,
    /// Radau IIA 5 (implicit, L-stable; finite-difference Jacobian).
    Radau5,
    /// Variable-order BDF 1–5 (implicit; finite-difference Jacobian, kept across steps until
    /// the Newton iteration needs a new one). Runs every shipped scenario, drive cycles too,
    /// where radau5 stops at a table kink; 1.5–3x slower than rkf45 there (BENCHMARKS.md).
    Bdf,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Dopri5 => "dopri5",
            Method::Dop853 => "dop853",
            Method::Rkf45 => "rkf45",
            Method::CashKarp => "cash_karp",
            Method::Radau5 => "radau5",
            Method::Bdf => "bdf",
        }
    }
}

/// Integration settings. A tolerance left unset takes the default of the kind of run: a
/// scripted run's, or a speed trace's (looser, at the same cycle figures); a result's
/// parameter set states the values that ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SolverParams {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atol: Option<f64>,
    pub method: Method,
    /// How many times the run's tolerances the actuator lags (pulley pressures, engine
    /// torque, clutch capacities) and the controllers' integrators are integrated at,
    /// against the speeds, the ratio and the energy, fuel and distance quadratures (the
    /// default 1: one tolerance for all). A faster setting for sweeps that read totals: at
    /// 10 a GN-CVT drive cycle takes about a quarter fewer evaluations, its energies, fuel
    /// and trace error as close to a tight run's as at 1, its peaks up to twice as far off
    /// and its signals 2–5 times (`SolverConfig::tolerances`, BENCHMARKS.md).
    pub lag_tolerance_factor: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            rtol: None,
            atol: None,
            method: Method::default(),
            lag_tolerance_factor: 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_may_be_written_as_a_whole_float() {
        let seed = |json: &str| {
            serde_json::from_str::<SensorParams>(&format!(r#"{{"seed": {json}}}"#))
                .map(|s| s.seed)
                .map_err(|e| e.to_string())
        };
        assert_eq!(seed("1e3"), Ok(1000));
        assert_eq!(seed("7.0"), Ok(7));
        assert_eq!(seed("18446744073709551615"), Ok(u64::MAX));
        assert_eq!(
            seed("1.8446744073709550e19"),
            Ok(18_446_744_073_709_549_568)
        );
        for bad in ["1.5", "-1", "-1.0", "1.8446744073709552e19", "1e300"] {
            let e = seed(bad).unwrap_err();
            assert!(
                e.contains("a whole number in [0, 18446744073709551615]"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn partial_override_keeps_other_defaults() {
        let p: Parameters = serde_json::from_str(r#"{"vehicle": {"mass_kg": 1200}}"#).unwrap();
        assert_eq!(p.vehicle.mass_kg, 1200.0);
        assert_eq!(p.vehicle.wheel_radius_m, 0.30);
        assert_eq!(p.engine, EngineParams::default());
    }

    #[test]
    fn a_run_names_what_it_was_sent_for_the_other_driveline() {
        use DrivelineKind::{GnCvt, TcCvt};
        let p = Parameters::default();
        assert!(p.without_effect_on(GnCvt).is_empty() && p.without_effect_on(TcCvt).is_empty());
        let p: Parameters = serde_json::from_str(
            r#"{"controller": {"slip_gain_n": 5e5, "clamp_force_max_n": 40000, "slip_setpoint": 0.035},
                "sensor": {"seed": 7},
                "torque_converter": {"speed_ratio": [0, 0.3, 0.5, 0.75, 0.9], "lockup_ramp_s": 0.4},
                "vehicle": {"mass_kg": 1200}}"#,
        )
        .unwrap();
        // The shared clamping limit and the mass are read by both; a value at its default
        // (the slip setpoint) changes nothing and is not listed; a table is one entry.
        assert_eq!(
            p.without_effect_on(TcCvt),
            [
                "parameters.controller.slip_gain_n",
                "parameters.sensor.seed"
            ]
        );
        assert_eq!(
            p.without_effect_on(GnCvt),
            [
                "parameters.torque_converter.lockup_ramp_s",
                "parameters.torque_converter.speed_ratio"
            ]
        );
    }

    #[test]
    fn an_unread_entry_covers_its_fields_and_no_namesake() {
        use DrivelineKind::{GnCvt, TcCvt};
        assert!(!TcCvt.reads("mode_shift.handover_s") && !TcCvt.reads("mode_shift"));
        assert!(!TcCvt.reads("controller.slip_setpoint_high"));
        assert!(TcCvt.reads("controller.clamp_force_max_n") && TcCvt.reads("controller"));
        assert!(TcCvt.reads("clutches.time_constant_s") && TcCvt.reads("torque_converter"));
        assert!(!GnCvt.reads("tc_cvt_control.safety_factor") && GnCvt.reads("transmission"));
        assert!(GnCvt.reads("torque_converter_x"));
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let e = serde_json::from_str::<Parameters>(r#"{"vehicle": {"mass": 1200}}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `mass`"), "{e}");
    }

    #[test]
    fn round_trips() {
        let p = Parameters::default();
        let back: Parameters = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert!(back == p, "parameters changed in a JSON round trip");
    }
}
