//! Clamping force from pressure (MODEL.md §4): `F = p A + c_cf w² + F_spring`, with the
//! pulley pressure following its setpoint through a first-order lag within `[p_min, p_max]`.

/// One pulley's hydraulic cylinder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulleyCylinder {
    pub area_m2: f64,
    /// Centrifugal oil-pressure coefficient `c_cf` (N s²).
    pub centrifugal_n_s2: f64,
    pub spring_n: f64,
}

impl PulleyCylinder {
    /// Axial clamping force at pressure `p` and pulley speed `w`.
    #[inline]
    pub fn force_n(&self, pressure_pa: f64, omega_rad_s: f64) -> f64 {
        pressure_pa * self.area_m2
            + self.centrifugal_n_s2 * omega_rad_s * omega_rad_s
            + self.spring_n
    }

    /// Pressure that gives `force` at speed `w` (unclamped; may be negative when the
    /// centrifugal and spring forces alone exceed the request).
    #[inline]
    pub fn pressure_for_pa(&self, force_n: f64, omega_rad_s: f64) -> f64 {
        (force_n - self.centrifugal_n_s2 * omega_rad_s * omega_rad_s - self.spring_n) / self.area_m2
    }
}

/// First-order pressure response `dp/dt = (p_ref - p) / tau` of a servo valve.
#[inline]
pub fn pressure_rate_pa_s(pressure_pa: f64, pressure_ref_pa: f64, time_constant_s: f64) -> f64 {
    (pressure_ref_pa - pressure_pa) / time_constant_s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_and_pressure_invert() {
        let c = PulleyCylinder {
            area_m2: 0.01,
            centrifugal_n_s2: 0.004,
            spring_n: 800.0,
        };
        let w = 300.0;
        let f = c.force_n(20e5, w);
        assert!((f - (20e5 * 0.01 + 0.004 * 9e4 + 800.0)).abs() < 1e-9);
        assert!((c.pressure_for_pa(f, w) - 20e5).abs() < 1e-6);
    }

    #[test]
    fn lag_converges_to_setpoint() {
        assert_eq!(pressure_rate_pa_s(1e5, 3e5, 0.03), 2e5 / 0.03);
        assert_eq!(pressure_rate_pa_s(3e5, 3e5, 0.03), 0.0);
    }
}
