//! The exact references of a single periodic segment driven by the body
//! force (plane Poiseuille flow in 2D, eqs. 15a/15b in 3D), in the section
//! as built, and the analytic velocity along a probe's line through it.

use crate::analytic::{self, Duct, Plates};
use crate::case::{Case, Section};
use crate::geometry::Domain;
use crate::io::format::mm as length;
use crate::run::{ProfileSeries, RunResult};

/// An exact reference for a single periodic segment, in the built section.
#[derive(Debug, Clone, Copy)]
pub(super) enum Reference {
    /// `low`: the y of the lower wall.
    Plates { p: Plates, low: f64 },
    /// (y0, z0): the duct's lower corner.
    Duct { d: Duct, y0: f64, z0: f64 },
}

impl Reference {
    pub(super) fn flow_rate(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => p.flow_rate(),
            Reference::Duct { d, .. } => d.flow_rate(),
        }
    }
    pub(super) fn area(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => p.gap,
            Reference::Duct { d, .. } => d.width * d.height,
        }
    }
    pub(super) fn hydraulic_diameter(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => 2.0 * p.gap,
            Reference::Duct { d, .. } => d.hydraulic_diameter(),
        }
    }
    pub(super) fn f_re(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => analytic::f_re(&Section::Gap(p.gap)),
            Reference::Duct { d, .. } => d.f_re(),
        }
    }
    pub(super) fn label(&self) -> &'static str {
        match self {
            Reference::Plates { .. } => "plane Poiseuille",
            Reference::Duct { .. } => "eq. (15)",
        }
    }

    /// The analytic u along a probe's line as a function of its coordinate,
    /// with the line's extent (walls) and centre; None where the line has no
    /// reference (a 3D line without a fixed other coordinate).
    pub(super) fn line(&self, ser: &ProfileSeries) -> Option<Line> {
        match *self {
            Reference::Plates { p, low } => (ser.along == "y").then_some(Line {
                r: *self,
                along_y: true,
                other: 0.0,
                lo: low,
                hi: low + p.gap,
            }),
            Reference::Duct { d, y0, z0 } => {
                let (axis, at) = ser.through.as_ref()?;
                match (ser.along.as_str(), axis.as_str()) {
                    ("y", "z") => Some(Line {
                        r: *self,
                        along_y: true,
                        other: *at - (z0 + d.height / 2.0),
                        lo: y0,
                        hi: y0 + d.width,
                    }),
                    ("z", "y") => Some(Line {
                        r: *self,
                        along_y: false,
                        other: *at - (y0 + d.width / 2.0),
                        lo: z0,
                        hi: z0 + d.height,
                    }),
                    _ => None,
                }
            }
        }
    }
}

/// A line through the reference section.
pub(super) struct Line {
    r: Reference,
    along_y: bool,
    /// The other coordinate, from the duct's axis.
    other: f64,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Line {
    pub(super) fn u(&self, c: f64) -> f64 {
        match self.r {
            Reference::Plates { p, low } => p.u(c - low),
            Reference::Duct { d, .. } => {
                let s = c - 0.5 * (self.lo + self.hi);
                if self.along_y {
                    d.u(s, self.other)
                } else {
                    d.u(self.other, s)
                }
            }
        }
    }
    pub(super) fn centre(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
    /// The y of the line's middle point (the section's centre along a y
    /// line, the line's y along a z line).
    pub(super) fn point_y(&self) -> f64 {
        self.point(true)
    }
    pub(super) fn point_z(&self) -> f64 {
        self.point(false)
    }
    fn point(&self, y: bool) -> f64 {
        match self.r {
            Reference::Plates { .. } => 0.0,
            Reference::Duct { d, y0, z0 } => match (self.along_y, y) {
                (true, true) | (false, false) => self.centre(),
                (true, false) => z0 + d.height / 2.0 + self.other,
                (false, true) => y0 + d.width / 2.0 + self.other,
            },
        }
    }
}

/// |du/dz| at the middle-ish of a z-wall (z = ±h/2), at `y` from the axis:
/// eq. (15a) differentiated, 8a/π² · g/ν · |Σ (−1)ⁿ tanh(iπb/2a) cos(iπy/2a) / i²|.
/// The y-walls follow by swapping the duct's sides.
pub(super) fn duct_wall_shear_z(d: &Duct, y: f64) -> f64 {
    let (a, b) = (d.width / 2.0, d.height / 2.0);
    let pi = std::f64::consts::PI;
    let mut s = 0.0;
    // Terms fall as 1/i² with alternating sign: 20,000 terms leave ~1e-9.
    for n in 0..20_000 {
        let i = (2 * n + 1) as f64;
        let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
        s += sign * (i * pi * b / (2.0 * a)).tanh() * (i * pi * y / (2.0 * a)).cos() / (i * i);
    }
    (8.0 * a / (pi * pi) * d.g / d.nu * s).abs()
}

/// The walls of the first probe line along `axis`, as the run measured them.
fn measured_walls(result: &RunResult, axis: &str) -> Option<(f64, f64)> {
    result
        .profiles
        .iter()
        .filter(|s| s.along == axis)
        .find_map(|s| s.walls)
}

/// The exact reference of a single periodic segment driven by the body
/// force, in its section as built: the walls the run measured, else the
/// segment's region in the domain. A note says where that differs from the
/// nominal section.
pub(super) fn reference(
    case: &Case,
    domain: &Domain,
    result: &RunResult,
    notes: &mut Vec<String>,
) -> Option<Reference> {
    if case.channel.segments.len() != 1 || !case.is_periodic() || case.body_force == 0.0 {
        return None;
    }
    let g = case.body_force;
    let nu = case.fluid.viscosity;
    let region = &domain.segments[0];
    let mut built = |axis: &str, nominal: f64| -> (f64, f64) {
        let walls = if axis == "y" { region.y } else { region.z };
        let (lo, hi) = measured_walls(result, axis).unwrap_or(walls);
        let size = hi - lo;
        if (size / nominal - 1.0).abs() > 1e-9 {
            notes.push(format!(
                "the analytic values use the section as built: {axis} extent {} (nominal {}, {:+.2}%)",
                length(size),
                length(nominal),
                100.0 * (size / nominal - 1.0)
            ));
        }
        (lo, size)
    };
    Some(match case.channel.segments[0].section {
        Section::Gap(h) => {
            let (low, gap) = built("y", h);
            Reference::Plates {
                p: Plates { gap, g, nu },
                low,
            }
        }
        Section::Rect { width, height } => {
            let (y0, width) = built("y", width);
            let (z0, height) = built("z", height);
            Reference::Duct {
                d: Duct {
                    width,
                    height,
                    g,
                    nu,
                },
                y0,
                z0,
            }
        }
    })
}
