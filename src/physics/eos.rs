//! Tait equation of state (eq. 6), γ = 7, B = c²ρ0/γ.
//!
//! Densities are carried as the deviation ρ − ρ0: at these flows it is ~1e-4
//! of ρ0, and (ρ/ρ0)^7 − 1 computed directly would cancel most of its digits
//! (fatally so in f32 on the GPU). expm1/ln1p keep them.

pub const GAMMA: f64 = 7.0;

#[derive(Debug, Clone, Copy)]
pub struct Eos {
    pub rho0: f64,
    pub c0: f64,
    /// B = c0² ρ0 / γ.
    pub b: f64,
}

impl Eos {
    pub fn new(rho0: f64, c0: f64) -> Self {
        Eos {
            rho0,
            c0,
            b: c0 * c0 * rho0 / GAMMA,
        }
    }

    /// Pressure from the density deviation ρ − ρ0.
    #[inline]
    pub fn pressure(&self, drho: f64) -> f64 {
        self.b * (GAMMA * (drho / self.rho0).ln_1p()).exp_m1()
    }

    /// Density deviation ρ − ρ0 for a pressure (the inverse of `pressure`).
    #[inline]
    pub fn drho(&self, p: f64) -> f64 {
        // A tensile pressure below −B has no density; clamp just above it.
        let x = (p / self.b).max(-1.0 + 1e-12);
        self.rho0 * (x.ln_1p() / GAMMA).exp_m1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_deviation_keeps_its_digits() {
        let e = Eos::new(1000.0, 0.05);
        let drho = 1e-7; // 1e-10 of ρ0
        let p = e.pressure(drho);
        // Linearised: p ≈ c² δρ.
        let lin = 0.05 * 0.05 * drho;
        assert!((p - lin).abs() < 1e-9 * lin, "{p} vs {lin}");
    }

    #[test]
    fn inverse_round_trips() {
        let e = Eos::new(1000.0, 0.5);
        for drho in [-3.0, -1e-6, 0.0, 1e-9, 0.2, 10.0] {
            let back = e.drho(e.pressure(drho));
            assert!(
                (back - drho).abs() <= 1e-9 * drho.abs().max(1e-6),
                "{drho} → {back}"
            );
        }
    }

    #[test]
    fn matches_direct_formula_for_large_deviation() {
        let e = Eos::new(1000.0, 1.0);
        let rho: f64 = 1030.0;
        let direct = e.b * ((rho / 1000.0).powi(7) - 1.0);
        assert!((e.pressure(30.0) - direct).abs() < 1e-9 * direct);
    }
}
