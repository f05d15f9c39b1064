//! A continuum reference computed by chan: the steady Stokes flow of the
//! channel as built (its walls where the particles' walls are, the
//! segments' sections as filled), for the cases no exact solution covers.
//! 2D for now (the 3D ducts' references are eq. (15a)'s series).
//!
//! Taylor–Hood elements on a graded mesh ([`mesh`], [`stokes`]), solved at
//! three meshes each twice as fine as the one before, so every figure comes
//! with its mesh convergence: the observed order and the finest's error
//! estimated by Richardson extrapolation.

pub mod mesh;
pub mod stokes;

use crate::case::{Case, XBoundary};
use mesh::{Box2, Mesh};
use stokes::{Problem, Solution};

/// Cells across the narrowest section of the coarsest mesh; the next two
/// are 2× and 4× finer.
pub const COARSEST: usize = 4;
/// How much finer than elsewhere the mesh is at a step's corner.
pub const GRADE: f64 = 16.0;

/// One mesh's answers.
#[derive(Debug, Clone)]
pub struct Level {
    pub across: usize,
    pub unknowns: usize,
    /// Flow rate at each station (m²/s), in the case's station order.
    pub stations: Vec<f64>,
    /// The module's or channel's mean flow rate, ∫u dA over its length.
    pub mean: f64,
    /// Pressure drop from the first station to the last (Pa), along the
    /// centre of the sections there.
    pub drop: Option<f64>,
    /// At each profile station (`Reference::profiles`): the velocity at the
    /// centre of the section, and the flow rate through it (m²/s).
    pub centres: Vec<(f64, f64)>,
}

/// A figure and how well the meshes agree on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Converged {
    /// The finest mesh's value.
    pub value: f64,
    /// Its estimated error (Richardson, from the three meshes).
    pub error: f64,
    /// The observed order between the meshes (None where they agree to
    /// rounding).
    pub order: Option<f64>,
}

/// Richardson's estimate from values on meshes h, h/2, h/4.
pub fn converged(v: [f64; 3]) -> Converged {
    let (d1, d2) = (v[1] - v[0], v[2] - v[1]);
    let tiny = 1e-13 * v[2].abs().max(f64::MIN_POSITIVE);
    if d2.abs() <= tiny {
        return Converged {
            value: v[2],
            error: d2.abs().max(tiny),
            order: None,
        };
    }
    let order = (d1 / d2).abs().log2();
    // A ratio below 2 (order < 1) is not yet asymptotic: bound the error by
    // the last difference itself.
    let error = if order > 1.0 {
        d2.abs() / (2f64.powf(order) - 1.0)
    } else {
        d2.abs()
    };
    Converged {
        value: v[2],
        error,
        order: Some(order),
    }
}

/// The reference of a case.
#[derive(Debug, Clone)]
pub struct Reference {
    pub stations: Vec<f64>,
    /// The x of each profile probe, and its section's height.
    pub profiles: Vec<(f64, f64)>,
    pub levels: Vec<Level>,
}

impl Reference {
    /// Each station's flow rate with its mesh convergence.
    pub fn flow_rates(&self) -> Vec<Converged> {
        (0..self.stations.len())
            .map(|k| converged(self.three(|l| l.stations[k])))
            .collect()
    }
    pub fn mean(&self) -> Converged {
        converged(self.three(|l| l.mean))
    }
    /// At each profile station: the velocity at the section's centre, and
    /// its ratio to the developed plane Poiseuille maximum 1.5·Q/H for the
    /// flow rate through that section, each with its mesh convergence.
    pub fn centres(&self) -> Vec<(Converged, Converged)> {
        (0..self.profiles.len())
            .map(|k| {
                let h = self.profiles[k].1;
                (
                    converged(self.three(|l| l.centres[k].0)),
                    converged(self.three(|l| l.centres[k].0 / (1.5 * l.centres[k].1 / h))),
                )
            })
            .collect()
    }
    pub fn drop(&self) -> Option<Converged> {
        let v = self
            .levels
            .iter()
            .map(|l| l.drop)
            .collect::<Option<Vec<_>>>()?;
        Some(converged([v[0], v[1], v[2]]))
    }
    fn three(&self, f: impl Fn(&Level) -> f64) -> [f64; 3] {
        let n = self.levels.len();
        [
            f(&self.levels[n - 3]),
            f(&self.levels[n - 2]),
            f(&self.levels[n - 1]),
        ]
    }
}

/// The fluid boxes of the case as built (the fill's lattice planes: where
/// its walls are).
pub fn boxes(case: &Case) -> Result<Vec<Box2>, String> {
    let plan = crate::geometry::plan(case).map_err(|e| e.to_string())?;
    Ok(plan
        .domain
        .segments
        .iter()
        .map(|r| Box2 { x: r.x, y: r.y })
        .collect())
}

/// Solve the case on the mesh `across` cells across its narrowest section.
pub fn solve(case: &Case, across: usize) -> Result<Solution, String> {
    if case.dim != 2 {
        return Err("the continuum reference is 2D only so far".into());
    }
    let boxes = boxes(case)?;
    let periodic = case.is_periodic();
    let mesh = Mesh::channel(&boxes, across, GRADE, periodic)?;
    let inflow = match &case.x_boundary {
        XBoundary::InletOutlet { inlet, .. } => Some(inlet.velocity),
        _ => None,
    };
    let problem = Problem {
        nu: case.fluid.viscosity,
        g: case.body_force,
        inflow,
    };
    let mut sol = stokes::solve(mesh, &problem)?;
    if let XBoundary::InletOutlet { outlet, .. } = &case.x_boundary {
        let shift = outlet.pressure / case.fluid.density;
        for p in &mut sol.p {
            *p += shift;
        }
    }
    Ok(sol)
}

/// The reference: the case solved on three meshes, COARSEST, 2× and 4× as
/// fine.
pub fn compute(case: &Case) -> Result<Reference, String> {
    let stations = case.flow_rate_stations();
    let boxes = boxes(case)?;
    let (x0, x1) = (boxes[0].x.0, boxes[boxes.len() - 1].x.1);
    let section = |x: f64| boxes.iter().find(|b| x >= b.x.0 && x <= b.x.1);
    let centre = |x: f64| section(x).map(|b| 0.5 * (b.y.0 + b.y.1));
    // The 2D profile probes (along y) inside the channel.
    let profiles: Vec<(f64, f64)> = case
        .output
        .probes
        .iter()
        .filter_map(|p| match p {
            crate::case::Probe::Profile { x, .. } => section(*x).map(|b| (*x, b.y.1 - b.y.0)),
            _ => None,
        })
        .collect();
    let mut levels = Vec::new();
    for k in 0..3 {
        let across = COARSEST << k;
        let sol = solve(case, across)?;
        let drop = match (stations.first(), stations.last()) {
            (Some(&a), Some(&b)) if stations.len() > 1 => {
                let pa = centre(a).and_then(|y| sol.pressure(a, y));
                let pb = centre(b).and_then(|y| sol.pressure(b, y));
                pa.zip(pb).map(|(pa, pb)| (pa - pb) * case.fluid.density)
            }
            _ => None,
        };
        levels.push(Level {
            across,
            unknowns: sol.unknowns,
            stations: stations.iter().map(|&x| sol.flow_rate(x)).collect(),
            mean: sol.volume_flux() / (x1 - x0),
            drop,
            centres: profiles
                .iter()
                .map(|&(x, _)| {
                    let u = centre(x)
                        .and_then(|y| sol.velocity(x, y))
                        .map_or(0.0, |u| u[0]);
                    (u, sol.flow_rate(x))
                })
                .collect(),
        });
    }
    Ok(Reference {
        stations,
        profiles,
        levels,
    })
}

/// "1.2345e-8 ± 3e-13 (order 3.1)".
fn figure(c: &Converged) -> String {
    use crate::io::format::sig;
    format!(
        "{} ± {:.1e}{}",
        sig(c.value, 8),
        c.error,
        c.order
            .map(|p| format!(" (observed order {p:.2})"))
            .unwrap_or_else(|| " (the meshes agree to rounding)".into())
    )
}

/// What `chan reference` prints.
pub fn summary(case: &Case, r: &Reference, lubrication: f64) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let unit = if case.dim == 2 { "m²/s" } else { "m³/s" };
    let _ = writeln!(
        o,
        "reference  {}: steady Stokes flow of the channel as built, Taylor–Hood (P2 velocity, \
         P1 pressure), meshes graded {GRADE}× toward the steps' corners",
        case.name
    );
    for l in &r.levels {
        let _ = writeln!(
            o,
            "  mesh       {} cells across the narrowest section, {} unknowns",
            l.across, l.unknowns
        );
    }
    for (x, c) in r.stations.iter().zip(r.flow_rates()) {
        let _ = writeln!(
            o,
            "  Q          at x = {} mm: {} {unit}",
            crate::io::format::num(x * 1e3),
            figure(&c)
        );
    }
    let mean = r.mean();
    let _ = writeln!(
        o,
        "  Q          mean over the channel (∫u dA / length): {} {unit}",
        figure(&mean)
    );
    let _ = writeln!(
        o,
        "  estimate   lubrication (fully developed segments in series): {} {unit}, {:+.3}% from the mean above",
        crate::io::format::sig(lubrication, 6),
        100.0 * (lubrication / mean.value - 1.0)
    );
    for ((x, _), (u, ratio)) in r.profiles.iter().zip(r.centres()) {
        let _ = writeln!(
            o,
            "  u_centre   at x = {} mm: {} m/s, {:+.3}% ± {:.1e}% from the developed 1.5·Q/H",
            crate::io::format::num(x * 1e3),
            figure(&u),
            100.0 * (ratio.value - 1.0),
            100.0 * ratio.error
        );
    }
    // A straight periodic channel's stations differ by nothing to show.
    let drop = r
        .drop()
        .filter(|_| case.channel.segments.len() > 1 || !case.is_periodic());
    if let Some(d) = drop {
        let (a, b) = (r.stations[0], r.stations[r.stations.len() - 1]);
        let _ = writeln!(
            o,
            "  Δp         x = {} mm → {} mm, on the sections' centres: {} Pa",
            crate::io::format::num(a * 1e3),
            crate::io::format::num(b * 1e3),
            figure(&d)
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plane Poiseuille is quadratic across: P2 holds it exactly, so the
    /// mesh's only error is the solver's rounding.
    #[test]
    fn periodic_plates_are_plane_poiseuille_to_rounding() {
        let (gap, nu, g) = (0.985e-3, 1e-6, 1e-3);
        let boxes = [Box2 {
            x: (0.0, 1e-3),
            y: (0.0, gap),
        }];
        for n in [4, 8] {
            let mesh = Mesh::channel(&boxes, n, GRADE, true).unwrap();
            let sol = stokes::solve(
                mesh,
                &Problem {
                    nu,
                    g,
                    inflow: None,
                },
            )
            .unwrap();
            let exact = g * gap.powi(3) / (12.0 * nu);
            for x in [0.0, 0.3e-3, 1e-3] {
                let q = sol.flow_rate(x);
                assert!(
                    (q / exact - 1.0).abs() < 1e-9,
                    "n = {n}, x = {x}: {q} against {exact}"
                );
            }
            assert!((sol.volume_flux() / 1e-3 / exact - 1.0).abs() < 1e-9);
            let y = 0.3 * gap;
            let u = sol.velocity(0.5e-3, y).unwrap();
            let want = g / (2.0 * nu) * y * (gap - y);
            assert!(
                (u[0] / want - 1.0).abs() < 1e-9 && u[1].abs() < 1e-9 * want,
                "{u:?}"
            );
            // A body force's pressure is uniform: zero.
            assert!(
                sol.p.iter().all(|p| p.abs() < 1e-9 * g * gap),
                "{:?}",
                &sol.p[..4]
            );
        }
    }

    /// Pressure-driven plates from a uniform inflow: downstream of the
    /// entrance the profile is Poiseuille's with the inflow's flow rate, and
    /// the pressure gradient is 12νQ/H³.
    #[test]
    fn an_inflow_develops_into_poiseuille() {
        let (gap, nu, u0) = (1e-3, 1e-6, 1e-4);
        let len = 8e-3;
        let boxes = [Box2 {
            x: (0.0, len),
            y: (0.0, gap),
        }];
        let mesh = Mesh::channel(&boxes, 16, GRADE, false).unwrap();
        let sol = stokes::solve(
            mesh,
            &Problem {
                nu,
                g: 0.0,
                inflow: Some(u0),
            },
        )
        .unwrap();
        let q = u0 * gap;
        for x in [1e-3, 4e-3, 7e-3] {
            assert!(
                (sol.flow_rate(x) / q - 1.0).abs() < 1e-6,
                "x = {x}: {}",
                sol.flow_rate(x)
            );
        }
        let y = 0.25 * gap;
        let u = sol.velocity(4e-3, y).unwrap()[0];
        let want = 6.0 * q / gap.powi(3) * y * (gap - y);
        assert!((u / want - 1.0).abs() < 1e-6, "{u} against {want}");
        let dpdx = (sol.pressure(5e-3, 0.5 * gap).unwrap()
            - sol.pressure(3e-3, 0.5 * gap).unwrap())
            / 2e-3;
        let want = -12.0 * nu * q / gap.powi(3);
        assert!((dpdx / want - 1.0).abs() < 1e-6, "{dpdx} against {want}");
        // Traction-free outlet: its pressure is about zero.
        assert!(sol.pressure(len, 0.5 * gap).unwrap().abs() < 1e-3 * want.abs() * len);
    }

    /// A 2:1 expansion/contraction module: the meshes converge, every
    /// section carries the same flow, and the flow is below the lubrication
    /// estimate, which ignores the steps' losses: by several percent for
    /// parts this short (four narrow gaps; 5.7% as solved), a bound on the
    /// sign and size only.
    #[test]
    fn a_periodic_step_module_converges_below_the_lubrication_estimate() {
        let (h, nu, g) = (0.2e-3, 1e-6, 1e-3);
        let boxes = [
            Box2 {
                x: (0.0, 0.8e-3),
                y: (0.5 * h, 1.5 * h),
            },
            Box2 {
                x: (0.8e-3, 1.6e-3),
                y: (0.0, 2.0 * h),
            },
            Box2 {
                x: (1.6e-3, 2.4e-3),
                y: (0.5 * h, 1.5 * h),
            },
        ];
        let len = 2.4e-3;
        let levels: Vec<Solution> = [4, 8, 16]
            .map(|n| {
                let mesh = Mesh::channel(&boxes, n, GRADE, true).unwrap();
                stokes::solve(
                    mesh,
                    &Problem {
                        nu,
                        g,
                        inflow: None,
                    },
                )
                .unwrap()
            })
            .into();
        let mean = converged([0, 1, 2].map(|k| levels[k].volume_flux() / len));
        let order = mean.order.unwrap();
        assert!(order > 0.5 && order < 4.0, "{mean:?}");
        assert!(mean.error < 1e-4 * mean.value, "{mean:?}");
        for x in [0.4e-3, 1.2e-3, 2.0e-3] {
            let q = levels[2].flow_rate(x);
            assert!(
                (q / mean.value - 1.0).abs() < 1e-4,
                "x = {x}: {q} against {}",
                mean.value
            );
        }
        let resistance: f64 = [(0.8e-3, h), (0.8e-3, 2.0 * h), (0.8e-3, h)]
            .iter()
            .map(|(l, gap)| 12.0 * nu * l / gap.powi(3))
            .sum();
        let lubrication = g * len / resistance;
        let below = 1.0 - mean.value / lubrication;
        assert!(below > 0.01 && below < 0.1, "{below}");
    }

    #[test]
    fn richardson_recovers_the_order_of_a_power_law() {
        let v = [1.0 + 0.08, 1.0 + 0.02, 1.0 + 0.005];
        let c = converged(v);
        assert!((c.order.unwrap() - 2.0).abs() < 1e-9);
        assert!((c.error - 0.005).abs() < 1e-12, "{c:?}");
    }
}
