//! Time step (eqs. 9–11) plus the viscous limit.

/// dt = min(CFL·min(dt_f, dt_cv), dt_ν), with
/// dt_f = √(h/|f|max) (eq. 10) and dt_cv = h/(c0 + max μ) (eq. 11), where
/// μ = max over pairs of |h vᵢⱼ·rᵢⱼ/(rᵢⱼ²+η²)|. The viscous limit binds in
/// these slow, viscous-dominated flows. `visc_limit` is dt_ν (see
/// [`viscous_limit`]).
pub fn dt(cfl: f64, h: f64, c0: f64, visc_limit: f64, max_force: f64, max_mu: f64) -> f64 {
    let dt_f = if max_force > 0.0 {
        (h / max_force).sqrt()
    } else {
        f64::INFINITY
    };
    let dt_cv = h / (c0 + max_mu);
    (cfl * dt_f.min(dt_cv)).min(visc_limit)
}

/// The viscous step limit. Symplectic: 0.125 h²/ν. Verlet's leapfrog
/// (v^{n+1} = v^{n−1} + 2dt·F) amplifies its parasitic mode by ≈ e^{λ·dt} a
/// step for a viscous decay rate λ, and only the full step every N steps
/// damps it, so it needs N·dt·ν/h² = O(1): measured on the 2D plates
/// (20 across, N = 40), 0.58 ran clean and 1.15 blew up, so the limit is
/// 0.5 h²/(νN), never above the symplectic one.
pub fn viscous_limit(h: f64, nu: f64, verlet_full_every: Option<usize>) -> f64 {
    let symplectic = 0.125 * h * h / nu;
    match verlet_full_every {
        None => symplectic,
        Some(n) => symplectic.min(0.5 * h * h / (nu * n as f64)),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn viscous_limit_binds_for_slow_viscous_flow() {
        let h = 2.83e-5;
        let lim = super::viscous_limit(h, 1e-6, None);
        let d = super::dt(0.2, h, 0.05, lim, 1e-3, 0.0);
        assert!((d - 0.125 * h * h / 1e-6).abs() < 1e-15);
        // A fast sound speed makes the acoustic limit bind instead.
        let d = super::dt(0.2, h, 50.0, lim, 1e-3, 0.0);
        assert!((d - 0.2 * h / 50.0).abs() < 1e-15);
        // Verlet with a full step every 40 needs a tenth of the symplectic step.
        let v = super::viscous_limit(h, 1e-6, Some(40));
        assert!((v / lim - 0.1).abs() < 1e-12);
    }
}
