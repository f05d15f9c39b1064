//! Analytic references: plane Poiseuille flow and its start-up (Morris et al.
//! 1997), rectangular ducts (the paper's eqs. 15a/15b), and a lubrication
//! estimate for channels made of several segments.

use crate::case::{Case, Section, XBoundary};
use std::f64::consts::PI;

/// Plane Poiseuille flow between walls a gap `gap` apart, driven by a body
/// force g (or −(1/ρ)dp/dx).
#[derive(Debug, Clone, Copy)]
pub struct Plates {
    pub gap: f64,
    pub g: f64,
    pub nu: f64,
}

impl Plates {
    /// u at distance `y` from one wall (0 ≤ y ≤ gap), steady.
    pub fn u(&self, y: f64) -> f64 {
        self.g / (2.0 * self.nu) * y * (self.gap - y)
    }
    pub fn u_max(&self) -> f64 {
        self.g * self.gap * self.gap / (8.0 * self.nu)
    }
    pub fn mean(&self) -> f64 {
        2.0 / 3.0 * self.u_max()
    }
    /// Flow rate per unit depth, m²/s.
    pub fn flow_rate(&self) -> f64 {
        self.mean() * self.gap
    }
    /// |du/dy| at the wall.
    pub fn wall_shear_rate(&self) -> f64 {
        self.g * self.gap / (2.0 * self.nu)
    }
    /// The start-up from rest (Morris, Fox & Zhu 1997), series to `terms`.
    pub fn u_startup(&self, y: f64, t: f64) -> f64 {
        let (h, g, nu) = (self.gap, self.g, self.nu);
        let mut u = self.u(y);
        for n in 0..200 {
            let k = (2 * n + 1) as f64;
            let term = 4.0 * g * h * h / (nu * PI.powi(3) * k.powi(3))
                * (k * PI * y / h).sin()
                * (-k * k * PI * PI * nu * t / (h * h)).exp();
            u -= term;
            if term.abs() < 1e-18 * u.abs().max(1e-300) {
                break;
            }
        }
        u
    }
}

/// Fully developed laminar flow in a rectangular duct (eqs. 15a, 15b), driven
/// by a body force g. `width` along y, `height` along z.
#[derive(Debug, Clone, Copy)]
pub struct Duct {
    pub width: f64,
    pub height: f64,
    pub g: f64,
    pub nu: f64,
}

impl Duct {
    /// Half-sizes (a along y, b along z), as in eq. (15).
    fn ab(&self) -> (f64, f64) {
        (self.width / 2.0, self.height / 2.0)
    }
    /// Eq. (15a): u at (y, z) measured from the duct's axis. The series runs
    /// in cos(iπy/2a) and converges fast only for a ≤ b, so a wide duct is
    /// evaluated turned by 90° (the solution is symmetric under y ↔ z).
    pub fn u(&self, y: f64, z: f64) -> f64 {
        let (a, b) = self.ab();
        let (a, b, y, z) = if a > b { (b, a, z, y) } else { (a, b, y, z) };
        let mut s = 0.0;
        for n in 0..200 {
            let i = (2 * n + 1) as f64;
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            // 1 − cosh(iπz/2a)/cosh(iπb/2a), written with exponentials so
            // that large arguments do not overflow.
            let ratio = ((i * PI * (z.abs() - b) / (2.0 * a)).exp()
                * (1.0 + (-i * PI * z.abs() / a).exp()))
                / (1.0 + (-i * PI * b / a).exp());
            s += sign * (1.0 - ratio) * (i * PI * y / (2.0 * a)).cos() / i.powi(3);
        }
        // −∂P/∂x / μ = g/ν for a body force.
        16.0 * a * a / PI.powi(3) * self.g / self.nu * s
    }
    /// Eq. (15b): the flow rate, m³/s (turned so that a ≤ b, as in `u`).
    pub fn flow_rate(&self) -> f64 {
        let (a, b) = self.ab();
        let (a, b) = (a.min(b), a.max(b));
        let mut s = 0.0;
        for n in 0..200 {
            let i = (2 * n + 1) as f64;
            s += (i * PI * b / (2.0 * a)).tanh() / i.powi(5);
        }
        4.0 * b * a.powi(3) / 3.0 * self.g / self.nu * (1.0 - 192.0 * a / (PI.powi(5) * b) * s)
    }
    pub fn mean(&self) -> f64 {
        self.flow_rate() / (self.width * self.height)
    }
    pub fn hydraulic_diameter(&self) -> f64 {
        2.0 * self.width * self.height / (self.width + self.height)
    }
    /// f·Re = 2 g D_h² / (V̄ ν) (eq. 14); 56.908 for a square.
    pub fn f_re(&self) -> f64 {
        let dh = self.hydraulic_diameter();
        2.0 * self.g * dh * dh / (self.mean() * self.nu)
    }
}

/// f·Re of a section: 96 for plates, eq. (15b) for a rectangle.
pub fn f_re(section: &Section) -> f64 {
    match *section {
        Section::Gap(_) => 96.0,
        Section::Rect { width, height } => Duct {
            width,
            height,
            g: 1.0,
            nu: 1.0,
        }
        .f_re(),
    }
}

/// The pressure gradient −dp/dx a fully developed flow needs per unit flow
/// rate through `section` (Pa·s/m⁴ in 3D): ρ ν fRe / (2 D_h² A), the
/// per-length term of [`lubrication`]'s resistance.
pub fn resistance(section: &Section, rho: f64, nu: f64) -> f64 {
    let dh = section.hydraulic_diameter();
    rho * nu * f_re(section) / (2.0 * dh * dh * section.area())
}

/// The fully developed velocity through `section` at flow rate `q` (per
/// unit depth in 2D), at (y, z) from the section's lower corner: plane
/// Poiseuille ([`Plates`]) in 2D, eq. (15a) ([`Duct`]) in 3D.
pub fn developed_u(section: &Section, q: f64, nu: f64, y: f64, z: f64) -> f64 {
    match *section {
        Section::Gap(gap) => {
            // The body force that drives q: Q = g h³/(12ν).
            let g = 12.0 * nu * q / gap.powi(3);
            Plates { gap, g, nu }.u(y)
        }
        Section::Rect { width, height } => {
            let unit = Duct {
                width,
                height,
                g: 1.0,
                nu,
            };
            unit.u(y - width / 2.0, z - height / 2.0) * q / unit.flow_rate()
        }
    }
}

/// Lubrication estimate: the channel as a series of fully developed
/// segments. Returns the flow rate (m²/s in 2D, m³/s in 3D) and the viscous
/// pressure drop over the whole channel (Pa). A periodic case is driven by its
/// body force over the module length; an inlet case carries the inlet's flow.
pub fn lubrication(case: &Case) -> (f64, f64) {
    let nu = case.fluid.viscosity;
    let rho = case.fluid.density;
    // Per unit flow rate, segment i needs a pressure gradient
    // ρ ν fRe / (2 D_h² A) (from f = 2 (−dp/dx/ρ) D_h / V̄², Re = V̄ D_h/ν).
    let resistance: f64 = case
        .channel
        .segments
        .iter()
        .map(|s| {
            let dh = s.section.hydraulic_diameter();
            s.length * rho * nu * f_re(&s.section) / (2.0 * dh * dh * s.section.area())
        })
        .sum();
    match &case.x_boundary {
        XBoundary::Periodic => {
            let dp = rho * case.body_force.abs() * case.length();
            (dp / resistance, dp)
        }
        XBoundary::InletOutlet { inlet, .. } => {
            let q = inlet.velocity * case.channel.segments[0].section.area();
            (q, q * resistance)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_numbers() {
        // DESIGN.md: the 0.985 mm plates at g = 0.001 m/s².
        let p = Plates {
            gap: 0.985e-3,
            g: 1e-3,
            nu: 1e-6,
        };
        assert!((p.u_max() - 1.2128e-4).abs() < 1e-8);
        assert!((p.wall_shear_rate() - 0.4925).abs() < 1e-12);
        // The square duct: Q = 3.308e-11 m³/s, mean 3.410e-5 m/s, fRe 56.908.
        let d = Duct {
            width: 0.985e-3,
            height: 0.985e-3,
            g: 1e-3,
            nu: 1e-6,
        };
        assert!(
            (d.flow_rate() / 3.308e-11 - 1.0).abs() < 5e-4,
            "{}",
            d.flow_rate()
        );
        assert!((d.mean() / 3.410e-5 - 1.0).abs() < 5e-4, "{}", d.mean());
        assert!((d.f_re() - 56.908).abs() < 1e-3, "{}", d.f_re());
    }

    #[test]
    fn duct_velocity_integrates_to_flow_rate_and_vanishes_on_walls() {
        let d = Duct {
            width: 1e-3,
            height: 0.5e-3,
            g: 1e-3,
            nu: 1e-6,
        };
        let n = 200;
        let (a, b) = (0.5e-3, 0.25e-3);
        let mut q = 0.0;
        for i in 0..n {
            for j in 0..n {
                let y = -a + (i as f64 + 0.5) * 2.0 * a / n as f64;
                let z = -b + (j as f64 + 0.5) * 2.0 * b / n as f64;
                q += d.u(y, z) * (2.0 * a / n as f64) * (2.0 * b / n as f64);
            }
        }
        assert!(
            (q / d.flow_rate() - 1.0).abs() < 1e-3,
            "{q} vs {}",
            d.flow_rate()
        );
        assert!(d.u(a, 0.0).abs() < 1e-12 * d.u(0.0, 0.0));
        assert!(d.u(0.0, b).abs() < 1e-9 * d.u(0.0, 0.0));
        // A very wide duct tends to plane Poiseuille flow in its middle.
        let wide = Duct {
            width: 100e-3,
            height: 1e-3,
            g: 1e-3,
            nu: 1e-6,
        };
        let plates = Plates {
            gap: 1e-3,
            g: 1e-3,
            nu: 1e-6,
        };
        assert!((wide.u(0.0, 0.0) / plates.u_max() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn startup_goes_from_rest_to_steady() {
        let p = Plates {
            gap: 1e-3,
            g: 1e-3,
            nu: 1e-6,
        };
        assert!(p.u_startup(0.5e-3, 0.0).abs() < 1e-3 * p.u_max());
        assert!((p.u_startup(0.5e-3, 10.0) - p.u_max()).abs() < 1e-12);
    }
}
