//! Traction (MODEL.md §4, Eq. 12–13): belt torque from clamping force and slip through the
//! effective friction coefficient `mu_eff(r_G, s)`.
//!
//! The simulator runs on a look-up table over `(r_G, |s|)`; oddness in `s` is built in
//! (`mu_eff(r_G, -s) = -mu_eff(r_G, s)`), so a table cannot make the belt push against its
//! own slip and `P_slip >= 0` holds by construction. The default table is sampled from
//! [`TractionTruth`], the analytic curve the synthetic bench data are generated from.

use serde::{Deserialize, Serialize};

use crate::table::{Table2, TableError};

/// Eq. 13: secondary belt torque `T_sec = 2 F_sec mu_eff R_sec / cos(beta)`.
#[inline]
pub fn torque_sec_nm(force_sec_n: f64, mu_eff: f64, radius_sec_m: f64, cos_beta: f64) -> f64 {
    2.0 * force_sec_n * mu_eff * radius_sec_m / cos_beta
}

/// Eq. 12: effective friction coefficient `mu_eff = T_sec cos(beta) / (2 F_sec R_sec)`.
#[inline]
pub fn mu_eff_from_torque(
    torque_sec_nm: f64,
    force_sec_n: f64,
    radius_sec_m: f64,
    cos_beta: f64,
) -> f64 {
    torque_sec_nm * cos_beta / (2.0 * force_sec_n * radius_sec_m)
}

/// Eq. 11 with `r_w0 = r_G`: signed speed slip `s = 1 - r_w / r_G`.
#[inline]
pub fn slip(ratio_speed: f64, ratio_geometric: f64) -> f64 {
    1.0 - ratio_speed / ratio_geometric
}

/// Rate of the slip of Eq. 11, `s = 1 - r_w / r_G`, as the speed ratio and the geometric
/// ratio move: `ds/dt = (r_w (dr_G/dt) / r_G - dr_w/dt) / r_G`.
#[inline]
pub fn slip_rate_per_s(
    ratio_speed: f64,
    ratio_speed_rate_per_s: f64,
    ratio_geometric: f64,
    ratio_geometric_rate_per_s: f64,
) -> f64 {
    (ratio_speed * ratio_geometric_rate_per_s / ratio_geometric - ratio_speed_rate_per_s)
        / ratio_geometric
}

/// The belt torque with the micro-slip relaxation (product extension; MODEL.md §4 assumes
/// an infinitely stiff variator, `s` algebraic in the shaft speeds).
///
/// The slip moves as `ds/dt = a + b T_sec` (the shafts' accelerations are affine in the
/// belt torque; `b < 0`: the torque slows the faster side), and the traction curve gives
/// `T_sec = K mu_eff(s)`. Where the curve is steep (micro-slip, `K dmu/ds` up to
/// 10^5 N m per unit slip) the slip settles on its quasi-static value at a rate
/// `lambda = b K dmu/ds` of several hundred to thousands per second: a stiff mode that held
/// the explicit integrator to millisecond steps on every drive cycle (BENCHMARKS.md) and is
/// far faster than anything a driveline simulation resolves — a real belt's compliance
/// does not follow it either. Here the slip relaxes towards the curve at most at
/// `1 / tau`: with the rigid torque `T_r = T - (ds/dt)(T) / b` (the torque that keeps the
/// slip where it is) the belt carries `T_r + phi (T - T_r)` with `phi = 1 / (tau |lambda|)`,
/// so `ds/dt = phi b (T - T_r)` decays at exactly `1 / tau`. Where `|lambda| <= 1 / tau`
/// (the intermediate and macro slip of a slip-controlled belt, the curve's plateau) the
/// torque is the curve's own, and `tau = 0` is the paper's rigid model everywhere.
///
/// The torque lags its quasi-static value by about `tau`; energy is conserved for any
/// belt torque (the slip power is computed from the shaft speeds, MODEL.md §3). The torque
/// stays within the belt's capacity `K mu_max` and never opposes the slip, so
/// `P_slip >= 0` holds: when the rigid torque has the other sign the belt carries nothing
/// until the slip has crossed zero.
///
/// `slip_rate` is `(ds/dt at T, d(ds/dt)/dT)`.
#[inline]
pub fn relaxed_torque_sec_nm(
    torque_sec_nm: f64,
    torque_per_slip_nm: f64,
    capacity_nm: f64,
    slip: f64,
    (slip_rate_per_s, slip_rate_per_nm_s): (f64, f64),
    time_constant_s: f64,
) -> f64 {
    let lambda_per_s = slip_rate_per_nm_s * torque_per_slip_nm;
    // `!(...)` also keeps the curve's torque for a NaN trial stage.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(lambda_per_s * time_constant_s < -1.0) {
        return torque_sec_nm;
    }
    let phi = -1.0 / (time_constant_s * lambda_per_s);
    let relaxed = torque_sec_nm - (1.0 - phi) * slip_rate_per_s / slip_rate_per_nm_s;
    if relaxed.is_nan() {
        // A trial stage far off the solution: its NaN reaches the error test.
        return relaxed;
    }
    let cap = capacity_nm.abs().max(torque_sec_nm.abs());
    if slip > 0.0 {
        relaxed.max(0.0).min(cap)
    } else if slip < 0.0 {
        relaxed.max(-cap).min(0.0)
    } else {
        relaxed.max(-cap).min(cap)
    }
}

/// The traction table as it travels in requests and fit documents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TractionTableSpec {
    /// Geometric ratios of the rows, increasing.
    pub ratio_geometric: Vec<f64>,
    /// Slip magnitudes of the columns, increasing from 0.
    pub slip: Vec<f64>,
    /// `mu_eff[i][j]` at `(ratio_geometric[i], slip[j])`, >= 0, zero at zero slip.
    pub mu_eff: Vec<Vec<f64>>,
}

/// Why a traction table is unusable (the field is relative to the table).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TractionError {
    #[error("{0}")]
    Table(#[from] TableError),
    #[error("slip must start at 0")]
    SlipStart,
    #[error("mu_eff must be >= 0 (row {row}, column {col})")]
    Negative { row: usize, col: usize },
    #[error("mu_eff must be 0 at zero slip (row {row})")]
    NonZeroAtZeroSlip { row: usize },
    #[error("mu_eff must be positive somewhere in every row (row {row})")]
    NoTraction { row: usize },
    #[error("ratio_geometric must be > 0")]
    RatioNotPositive,
}

impl TractionError {
    /// Where in the table the fault lies and what is wrong there (see
    /// [`TableError::location`]).
    pub fn location(&self) -> (String, String) {
        match self {
            TractionError::Table(t) => t.location("mu_eff"),
            TractionError::SlipStart => (
                "slip[0]".into(),
                "must be 0: the first column is zero slip".into(),
            ),
            TractionError::Negative { row, col } => {
                (format!("mu_eff[{row}][{col}]"), "must be >= 0".into())
            }
            TractionError::NonZeroAtZeroSlip { row } => (
                format!("mu_eff[{row}][0]"),
                "must be 0: the belt carries no torque at zero slip".into(),
            ),
            TractionError::RatioNotPositive => (
                "ratio_geometric[0]".into(),
                super::RATIO_AXIS_NOT_POSITIVE.into(),
            ),
            TractionError::NoTraction { row } => (
                format!("mu_eff[{row}]"),
                "must be positive somewhere: a belt without traction at this ratio carries nothing"
                    .into(),
            ),
        }
    }
}

/// Validated traction table with each row's plateau `mu_max`.
#[derive(Debug, Clone)]
pub struct TractionMap {
    table: Table2,
    mu_max: Vec<f64>,
}

impl TractionMap {
    /// The table over `(ratio_geometric, slip)`.
    pub fn table(&self) -> &Table2 {
        &self.table
    }

    pub fn new(spec: &TractionTableSpec) -> Result<Self, TractionError> {
        let table = Table2::new(
            "ratio_geometric",
            spec.ratio_geometric.clone(),
            "slip",
            spec.slip.clone(),
            &spec.mu_eff,
        )?;
        if spec.slip[0] != 0.0 {
            return Err(TractionError::SlipStart);
        }
        // The axis increases (the table checks it): a negative ratio was accepted.
        if spec.ratio_geometric[0] <= 0.0 {
            return Err(TractionError::RatioNotPositive);
        }
        let mut mu_max = Vec::with_capacity(spec.mu_eff.len());
        for (row, values) in spec.mu_eff.iter().enumerate() {
            if let Some(col) = values.iter().position(|&m| m < 0.0) {
                return Err(TractionError::Negative { row, col });
            }
            if values[0] != 0.0 {
                return Err(TractionError::NonZeroAtZeroSlip { row });
            }
            let max = values.iter().cloned().fold(0.0, f64::max);
            if max <= 0.0 {
                return Err(TractionError::NoTraction { row });
            }
            mu_max.push(max);
        }
        Ok(Self { table, mu_max })
    }

    /// `mu_eff(r_G, s)`, odd in `s`.
    #[inline]
    pub fn mu_eff(&self, ratio_geometric: f64, slip: f64) -> f64 {
        // Row values at zero slip are validated to be 0, so copysign is exact there.
        self.table.eval(ratio_geometric, slip.abs()).copysign(slip)
    }

    /// Plateau of the traction curve at `r_G` (row maxima interpolated in `r_G`), the
    /// value the clamp-force feedforward designs with.
    #[inline]
    pub fn mu_max(&self, ratio_geometric: f64) -> f64 {
        self.mu_max_in_cell(self.table.locate_x(ratio_geometric))
    }

    #[inline]
    fn mu_max_in_cell(&self, (i, f): (usize, f64)) -> f64 {
        self.mu_max[i] + f * (self.mu_max[i + 1] - self.mu_max[i])
    }

    /// `(mu_eff(r_G, s), dmu_eff/ds, mu_max(r_G))` with one look-up of the ratio (the
    /// slope is even in `s`, 0 beyond the table's last slip).
    #[inline]
    pub fn mu_eff_slope_and_max(&self, ratio_geometric: f64, slip: f64) -> (f64, f64, f64) {
        let cell = self.table.locate_x(ratio_geometric);
        let (mu, slope) = self.table.eval_and_slope_y_in_row_cell(cell, slip.abs());
        (mu.copysign(slip), slope, self.mu_max_in_cell(cell))
    }

    /// The slip magnitude at which the traction curve at `r_G` first carries `share` of
    /// what it carries at slip `slip_abs` (`share` in `[0, 1]`): the curve's exact inverse
    /// (linear in the slip between the table's knots), at most `slip_abs`.
    #[inline]
    pub fn slip_at_share(&self, ratio_geometric: f64, slip_abs: f64, share: f64) -> f64 {
        let cell = self.table.locate_x(ratio_geometric);
        let target = share * self.table.eval_in_row_cell(cell, slip_abs);
        self.table.inverse_y_in_row_cell(cell, target, slip_abs)
    }

    /// `(mu_eff(r_G, s), mu_max(r_G))` with one look-up of the ratio (the right-hand side
    /// needs both).
    #[inline]
    pub fn mu_eff_and_max(&self, ratio_geometric: f64, slip: f64) -> (f64, f64) {
        let cell = self.table.locate_x(ratio_geometric);
        let mu = self.table.eval_in_row_cell(cell, slip.abs()).copysign(slip);
        (mu, self.mu_max_in_cell(cell))
    }
}

/// The analytic traction "truth" of the default variator: `mu = mu_max(r_G) tanh(s / s0(r_G))`.
///
/// `mu_max` rises linearly in `ln r_G` from 0.090 in Low (0.4) to 0.105 in OD (2.3); the
/// saturation slip (95 % of the plateau, `s0 atanh 0.95`) is 2.5 % in Low falling
/// quadratically in `ln r_G` to 1.0 % at Medium and above — the shape of the paper's bench
/// curves (MODEL.md §4). The same model generates the synthetic bench dataset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TractionTruth;

impl TractionTruth {
    pub const MU_MAX_LOW: f64 = 0.090;
    pub const MU_MAX_OD: f64 = 0.105;
    pub const RATIO_LOW: f64 = 0.4;
    pub const RATIO_OD: f64 = 2.3;

    pub fn mu_max(ratio_geometric: f64) -> f64 {
        let (l0, l1) = (Self::RATIO_LOW.ln(), Self::RATIO_OD.ln());
        let f = ((ratio_geometric.ln() - l0) / (l1 - l0)).clamp(0.0, 1.0);
        Self::MU_MAX_LOW + f * (Self::MU_MAX_OD - Self::MU_MAX_LOW)
    }

    /// Slip at which mu reaches 95 % of its plateau.
    pub fn slip_saturation(ratio_geometric: f64) -> f64 {
        let f = if ratio_geometric < 1.0 {
            (ratio_geometric.ln() / Self::RATIO_LOW.ln())
                .min(1.0)
                .powi(2)
        } else {
            0.0
        };
        0.010 + 0.015 * f
    }

    /// The tanh slip scale `s0`.
    pub fn slip_scale(ratio_geometric: f64) -> f64 {
        Self::slip_saturation(ratio_geometric) / 0.95f64.atanh()
    }

    pub fn mu_eff(ratio_geometric: f64, slip: f64) -> f64 {
        Self::mu_max(ratio_geometric) * (slip / Self::slip_scale(ratio_geometric)).tanh()
    }

    /// The default table: the truth sampled on a grid fine enough that bilinear
    /// interpolation stays within 0.5 % of it in the intermediate region.
    pub fn table() -> TractionTableSpec {
        let ratio_geometric = vec![
            0.38, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.9, 2.3,
        ];
        let mut slip = vec![0.0];
        // 0.05 % steps to 1 %, 0.1 % to 3 %, then coarser: dense where the curve bends.
        slip.extend((1..=20).map(|k| k as f64 * 0.0005));
        slip.extend((11..=30).map(|k| k as f64 * 0.001));
        slip.extend([0.035, 0.04, 0.05, 0.06, 0.08, 0.10, 0.15, 0.20]);
        let mu_eff = ratio_geometric
            .iter()
            .map(|&r| slip.iter().map(|&s| Self::mu_eff(r, s)).collect())
            .collect();
        TractionTableSpec {
            ratio_geometric,
            slip,
            mu_eff,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq12_inverts_eq13() {
        let cb = 11f64.to_radians().cos();
        let t = torque_sec_nm(10_000.0, 0.09, 0.05, cb);
        assert!((t - 2.0 * 10_000.0 * 0.09 * 0.05 / cb).abs() < 1e-12);
        assert!((mu_eff_from_torque(t, 10_000.0, 0.05, cb) - 0.09).abs() < 1e-15);
    }

    #[test]
    fn slip_at_share_inverts_the_curve() {
        let map = TractionMap::new(&TractionTruth::table()).unwrap();
        for r_g in [0.45, 1.0, 2.0] {
            for s in [0.005, 0.015, 0.035] {
                assert_eq!(map.slip_at_share(r_g, s, 1.0), s);
                assert_eq!(map.slip_at_share(r_g, s, 0.0), 0.0);
                for share in [0.1, 0.5, 0.9] {
                    let back = map.slip_at_share(r_g, s, share);
                    assert!(back > 0.0 && back < s);
                    let want = share * map.mu_eff(r_g, s);
                    assert!((map.mu_eff(r_g, back) - want).abs() < 1e-12 * want.max(1.0));
                    // On the analytic curve, s0 atanh(share tanh(s / s0)), to the table's
                    // interpolation.
                    let s0 = TractionTruth::slip_scale(r_g);
                    let exact = s0 * (share * (s / s0).tanh()).atanh();
                    assert!((back - exact).abs() < 0.05 * exact, "{r_g} {s} {share}");
                }
            }
        }
    }

    #[test]
    fn slip_rate_matches_a_finite_difference() {
        // r_w(t) = 0.98 + 0.3 t, r_G(t) = 1.0 - 0.2 t around t = 0.
        let s_at = |t: f64| slip(0.98 + 0.3 * t, 1.0 - 0.2 * t);
        let h = 1e-6;
        let fd = (s_at(h) - s_at(-h)) / (2.0 * h);
        assert!((slip_rate_per_s(0.98, 0.3, 1.0, -0.2) - fd).abs() < 1e-8);
    }

    #[test]
    fn relaxation_slows_the_slip_to_its_time_constant() {
        // ds/dt = a + b T with b = -0.05 1/(N m s); the curve T = K mu(s) has a slope of
        // 2e4 N m per unit slip: lambda = -1000 1/s, faster than 1/tau = 100 1/s.
        let (b, k_slope, tau) = (-0.05, 2.0e4, 0.01);
        let (s0, t_curve) = (0.004, 80.0);
        let t_rigid = 60.0; // the torque that holds the slip: a = -b T_rigid
        let a = -b * t_rigid;
        let rate = |t: f64| a + b * t;
        let t = relaxed_torque_sec_nm(t_curve, k_slope, 500.0, s0, (rate(t_curve), b), tau);
        // The relaxed torque lies between the rigid and the curve's, and the slip's rate
        // with it is (T_curve - T_rigid) b phi with phi = 1 / (tau |lambda|).
        assert!(t > t_rigid && t < t_curve);
        let phi = 1.0 / (tau * (b * k_slope).abs());
        assert!((rate(t) - phi * b * (t_curve - t_rigid)).abs() < 1e-12);
        // Linearised, s relaxes at exactly 1/tau: ds/dt = -(s - s*) / tau.
        let s_star = s0 - (t_curve - t_rigid) / k_slope;
        assert!((rate(t) + (s0 - s_star) / tau).abs() < 1e-12);
    }

    #[test]
    fn relaxation_keeps_the_curve_where_it_is_slow_and_never_opposes_the_slip() {
        let b = -0.05;
        // Plateau (slope 100 N m per unit slip: lambda = -5 1/s): the curve's torque.
        assert_eq!(
            relaxed_torque_sec_nm(80.0, 100.0, 500.0, 0.03, (1.0, b), 0.01),
            80.0
        );
        // tau = 0: the rigid belt.
        assert_eq!(
            relaxed_torque_sec_nm(80.0, 2e4, 500.0, 0.004, (1.0, b), 0.0),
            80.0
        );
        // A NaN trial stage passes through.
        assert!(relaxed_torque_sec_nm(f64::NAN, 2e4, 500.0, 0.004, (1.0, b), 0.01).is_nan());
        // The rigid torque has the other sign: the belt carries nothing (P_slip >= 0).
        let rigid = -40.0;
        let t = relaxed_torque_sec_nm(10.0, 2e4, 500.0, 0.0005, (-b * rigid + b * 10.0, b), 0.01);
        assert_eq!(t, 0.0);
        // ... and never more than its capacity.
        let rigid = 900.0;
        let t = relaxed_torque_sec_nm(100.0, 2e4, 500.0, 0.004, (-b * rigid + b * 100.0, b), 0.01);
        assert_eq!(t, 500.0);
        let t = relaxed_torque_sec_nm(
            -100.0,
            2e4,
            500.0,
            -0.004,
            (b * rigid + b * -100.0, b),
            0.01,
        );
        assert_eq!(t, -500.0);
    }

    #[test]
    fn the_map_slope_is_the_tables_continuous_and_zero_beyond_it() {
        let spec = TractionTruth::table();
        let map = TractionMap::new(&spec).unwrap();
        let slip_rate = |r: f64, a: f64, b: f64| (map.mu_eff(r, b) - map.mu_eff(r, a)) / (b - a);
        for r in [0.45, 1.3, 2.2] {
            for (k, w) in spec.slip.windows(2).enumerate() {
                let mid = 0.5 * (w[0] + w[1]);
                let (mu, slope, mu_max) = map.mu_eff_slope_and_max(r, mid);
                assert_eq!((mu, mu_max), map.mu_eff_and_max(r, mid));
                // At a cell's middle: the interpolant's slope there (the cell's).
                let fd = slip_rate(r, w[0] + 1e-9, w[1] - 1e-9);
                assert!(
                    (slope - fd).abs() < 1e-6 * fd.abs().max(1.0),
                    "{r} cell {k}: {slope} {fd}"
                );
                // Across a knot: continuous, between the two cells' slopes.
                if k + 2 < spec.slip.len() {
                    let knot = w[1];
                    let lo = map.mu_eff_slope_and_max(r, knot - 1e-12).1;
                    let hi = map.mu_eff_slope_and_max(r, knot + 1e-12).1;
                    assert!(
                        (lo - hi).abs() < 1e-6 * lo.abs().max(1.0),
                        "{r} {knot}: {lo} {hi}"
                    );
                    let next = slip_rate(r, knot + 1e-9, spec.slip[k + 2] - 1e-9);
                    assert!((hi - 0.5 * (fd + next)).abs() < 1e-6 * hi.abs().max(1.0));
                }
                // Even in the slip.
                assert_eq!(map.mu_eff_slope_and_max(r, -mid).1, slope);
            }
        }
        let last = *spec.slip.last().unwrap();
        assert_eq!(map.mu_eff_slope_and_max(1.0, last + 0.1).1, 0.0);
    }

    #[test]
    fn eq11_slip_sign() {
        // Secondary slower than the no-slip ratio: primary drives, s > 0.
        assert!(slip(0.98, 1.0) > 0.0);
        assert!((slip(1.4, 1.4 / 1.035) + 0.035).abs() < 1e-12);
    }

    #[test]
    fn truth_has_the_papers_shape() {
        assert!((TractionTruth::mu_max(0.4) - 0.090).abs() < 1e-12);
        assert!((TractionTruth::mu_max(2.3) - 0.105).abs() < 1e-12);
        for &(r, s_sat) in &[(0.4, 0.025), (1.0, 0.010), (2.3, 0.010)] {
            let mu = TractionTruth::mu_eff(r, s_sat);
            assert!((mu / TractionTruth::mu_max(r) - 0.95).abs() < 1e-12);
        }
    }

    #[test]
    fn map_is_odd_and_close_to_truth() {
        let map = TractionMap::new(&TractionTruth::table()).unwrap();
        for &r in &[0.4, 0.65, 1.0, 1.35, 2.0, 2.3] {
            for &s in &[0.001, 0.0042, 0.012, 0.035, 0.07] {
                let truth = TractionTruth::mu_eff(r, s);
                let m = map.mu_eff(r, s);
                assert!(
                    ((m - truth) / truth).abs() < 0.03,
                    "r={r} s={s}: {m} vs {truth}"
                );
                assert_eq!(map.mu_eff(r, -s), -m);
            }
            assert_eq!(map.mu_eff(r, 0.0), 0.0);
            assert!(map.mu_eff(r, -0.0).abs() == 0.0);
            let mm = map.mu_max(r);
            assert!(((mm - TractionTruth::mu_max(r)) / mm).abs() < 0.005);
        }
        // Intermediate region: interpolation well within 0.5 %.
        let (r, s) = (1.35, 0.035);
        assert!((map.mu_eff(r, s) / TractionTruth::mu_eff(r, s) - 1.0).abs() < 0.005);
    }

    #[test]
    fn map_rejects_unphysical_tables() {
        let mut spec = TractionTruth::table();
        spec.mu_eff[2][3] = -0.01;
        assert_eq!(
            TractionMap::new(&spec).unwrap_err(),
            TractionError::Negative { row: 2, col: 3 }
        );
        let mut spec = TractionTruth::table();
        spec.mu_eff[1][0] = 0.01;
        assert_eq!(
            TractionMap::new(&spec).unwrap_err(),
            TractionError::NonZeroAtZeroSlip { row: 1 }
        );
        let mut spec = TractionTruth::table();
        spec.slip[0] = 0.001;
        assert!(TractionMap::new(&spec).is_err());
    }
}
