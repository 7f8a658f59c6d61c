//! Shift dynamics (MODEL.md §4): an Ide-type semi-empirical model,
//! `dr_G/dt = k_r |w_pri| (F_pri - kappa(r_G) F_sec)`, stopped at the ratio limits.

/// Ide-type shift model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftModel {
    /// `k_r` (1/(N rad)).
    pub gain_per_n_rad: f64,
    /// `c` in the equilibrium thrust ratio `kappa(r_G) = 1 + c ln(r_G)`.
    pub kappa_log_coefficient: f64,
}

impl ShiftModel {
    /// Equilibrium thrust ratio `kappa(r_G) = F_pri / F_sec` at which the ratio holds.
    #[inline]
    pub fn kappa(&self, ratio_geometric: f64) -> f64 {
        1.0 + self.kappa_log_coefficient * ratio_geometric.ln()
    }

    /// Unconstrained shift rate (positive towards OD).
    #[inline]
    pub fn ratio_rate_per_s(
        &self,
        ratio_geometric: f64,
        omega_pri_rad_s: f64,
        force_pri_n: f64,
        force_sec_n: f64,
    ) -> f64 {
        self.rate_with_kappa_per_s(
            self.kappa(ratio_geometric),
            omega_pri_rad_s,
            force_pri_n,
            force_sec_n,
        )
    }

    /// The same with `kappa(r_G)` already known (the right-hand side needs it twice).
    #[inline]
    pub fn rate_with_kappa_per_s(
        &self,
        kappa: f64,
        omega_pri_rad_s: f64,
        force_pri_n: f64,
        force_sec_n: f64,
    ) -> f64 {
        self.gain_per_n_rad * omega_pri_rad_s.abs() * (force_pri_n - kappa * force_sec_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equilibrium_and_direction() {
        let m = ShiftModel {
            gain_per_n_rad: 1.5e-7,
            kappa_log_coefficient: 0.25,
        };
        assert_eq!(m.kappa(1.0), 1.0);
        assert!((m.kappa(0.4) - (1.0 + 0.25 * 0.4f64.ln())).abs() < 1e-15);
        let f_sec = 10_000.0;
        let f_pri_eq = m.kappa(0.6) * f_sec;
        assert!(m.ratio_rate_per_s(0.6, 300.0, f_pri_eq, f_sec).abs() < 1e-12);
        // More primary thrust shifts towards OD, whatever the direction of rotation.
        assert!(m.ratio_rate_per_s(0.6, 300.0, f_pri_eq + 1000.0, f_sec) > 0.0);
        let r = m.ratio_rate_per_s(0.6, -300.0, f_pri_eq + 1000.0, f_sec);
        assert!((r - 1.5e-7 * 300.0 * 1000.0).abs() < 1e-9);
    }
}
