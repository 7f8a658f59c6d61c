//! Variator torque loss (MODEL.md §4, Eq. 9): `T_pri = r_G T_sec + T_loss`, with
//! `T_loss(r_G, F_sec) >= 0` a drag on the primary, almost independent of slip.

use serde::{Deserialize, Serialize};

use crate::table::{Table2, TableError};

/// The torque-loss map as it travels in requests and fit documents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LossTableSpec {
    /// Geometric ratios of the rows, increasing.
    pub ratio_geometric: Vec<f64>,
    /// Secondary clamping forces of the columns, increasing.
    pub force_sec_n: Vec<f64>,
    /// `torque_loss_nm[i][j]` at `(ratio_geometric[i], force_sec_n[j])`, >= 0.
    pub torque_loss_nm: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LossError {
    #[error("{0}")]
    Table(#[from] TableError),
    #[error("torque_loss_nm must be >= 0 (row {row}, column {col})")]
    Negative { row: usize, col: usize },
    #[error("ratio_geometric must be > 0")]
    RatioNotPositive,
    #[error("force_sec_n must be >= 0")]
    ForceNegative,
}

impl LossError {
    /// Where in the table the fault lies and what is wrong there (see
    /// [`TableError::location`]).
    pub fn location(&self) -> (String, String) {
        match self {
            LossError::Table(t) => t.location("torque_loss_nm"),
            LossError::Negative { row, col } => (
                format!("torque_loss_nm[{row}][{col}]"),
                "must be >= 0".into(),
            ),
            LossError::RatioNotPositive => (
                "ratio_geometric[0]".into(),
                super::RATIO_AXIS_NOT_POSITIVE.into(),
            ),
            LossError::ForceNegative => (
                "force_sec_n[0]".into(),
                "must be >= 0: a clamping force pushes the sheaves together".into(),
            ),
        }
    }
}

/// Validated torque-loss map.
#[derive(Debug, Clone)]
pub struct LossMap {
    table: Table2,
}

impl LossMap {
    /// The table over `(ratio_geometric, force_sec_n)`.
    pub fn table(&self) -> &Table2 {
        &self.table
    }

    pub fn new(spec: &LossTableSpec) -> Result<Self, LossError> {
        let table = Table2::new(
            "ratio_geometric",
            spec.ratio_geometric.clone(),
            "force_sec_n",
            spec.force_sec_n.clone(),
            &spec.torque_loss_nm,
        )?;
        // The axes increase (the table checks it): their first points bound them. A negative
        // ratio or force was accepted, and the map was then read off its edges only.
        if spec.ratio_geometric[0] <= 0.0 {
            return Err(LossError::RatioNotPositive);
        }
        if spec.force_sec_n[0] < 0.0 {
            return Err(LossError::ForceNegative);
        }
        for (row, values) in spec.torque_loss_nm.iter().enumerate() {
            if let Some(col) = values.iter().position(|&t| t < 0.0) {
                return Err(LossError::Negative { row, col });
            }
        }
        Ok(Self { table })
    }

    /// `T_loss(r_G, F_sec)`, the magnitude of the drag on the primary.
    #[inline]
    pub fn torque_loss_nm(&self, ratio_geometric: f64, force_sec_n: f64) -> f64 {
        self.table.eval(ratio_geometric, force_sec_n)
    }
}

/// Eq. 9: primary torque from secondary torque, `T_pri = r_G T_sec + T_loss sign(w_pri)`
/// (the loss always opposes the primary's rotation).
#[inline]
pub fn torque_pri_nm(
    ratio_geometric: f64,
    torque_sec_nm: f64,
    torque_loss_nm: f64,
    omega_pri_rad_s: f64,
) -> f64 {
    ratio_geometric * torque_sec_nm + torque_loss_nm.copysign(omega_pri_rad_s)
}

/// Efficiency for positive power flow (primary drives), MODEL.md §4:
/// `eta_var+ = T_sec w_sec / (T_pri w_pri) = (1 - s) r_G T_sec / (r_G T_sec + T_loss)`.
pub fn efficiency_positive(
    slip: f64,
    ratio_geometric: f64,
    torque_sec_nm: f64,
    torque_loss_nm: f64,
) -> f64 {
    (1.0 - slip) * ratio_geometric * torque_sec_nm
        / (ratio_geometric * torque_sec_nm + torque_loss_nm)
}

/// The analytic torque-loss truth of the default variator:
/// `T_loss = (1.0 N m + 0.35 N m/kN F_sec) (0.8 + 0.4 / r_G)` — a few N m, growing with the
/// clamping force and towards Low where the belt runs on the small primary radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossTruth;

impl LossTruth {
    pub fn torque_loss_nm(ratio_geometric: f64, force_sec_n: f64) -> f64 {
        (1.0 + 0.35e-3 * force_sec_n) * (0.8 + 0.4 / ratio_geometric)
    }

    /// The default map, sampled over the whole clamp-force range.
    pub fn table() -> LossTableSpec {
        let ratio_geometric = vec![0.38, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2, 1.5, 1.9, 2.3];
        let force_sec_n: Vec<f64> = (0..=10).map(|k| k as f64 * 5_000.0).collect();
        let torque_loss_nm = ratio_geometric
            .iter()
            .map(|&r| {
                force_sec_n
                    .iter()
                    .map(|&f| Self::torque_loss_nm(r, f))
                    .collect()
            })
            .collect();
        LossTableSpec {
            ratio_geometric,
            force_sec_n,
            torque_loss_nm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq9_and_efficiency() {
        let (r, t_sec, t_loss) = (1.0, 100.0, 4.0);
        let t_pri = torque_pri_nm(r, t_sec, t_loss, 200.0);
        assert_eq!(t_pri, 104.0);
        // Loss opposes rotation either way.
        assert_eq!(torque_pri_nm(r, t_sec, t_loss, -200.0), 96.0);
        // eta = T_sec w_sec / (T_pri w_pri) with w_sec = (1-s) r_G w_pri.
        let s = 0.01;
        let eta = efficiency_positive(s, r, t_sec, t_loss);
        assert!((eta - t_sec * (1.0 - s) * r / t_pri).abs() < 1e-15);
    }

    #[test]
    fn map_reproduces_truth_and_rejects_negative() {
        let map = LossMap::new(&LossTruth::table()).unwrap();
        let (r, f) = (1.35, 17_000.0);
        let rel = map.torque_loss_nm(r, f) / LossTruth::torque_loss_nm(r, f) - 1.0;
        assert!(rel.abs() < 0.01, "{rel}");
        let mut spec = LossTruth::table();
        spec.torque_loss_nm[0][1] = -1.0;
        assert_eq!(
            LossMap::new(&spec).unwrap_err(),
            LossError::Negative { row: 0, col: 1 }
        );
    }
}
