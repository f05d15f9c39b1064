//! Measurements on the particle state: velocity profiles, flow rates and wall
//! shear at stations along x.
//!
//! Profiles: weighted slab averages. A profile weighs the fluid particles by
//! the hat function w(Δx) = max(0, 1 − |Δx|/dp) of their distance to the
//! station (the minimum image in a periodic domain), bins them by their
//! coordinate across the channel in bins one dp wide, centred on the lattice
//! rows, and takes the weighted mean of u in each bin (in 3D also weighted by
//! the hat of the distance to the line's other coordinate). Slab averages,
//! unlike SPH interpolation, have no kernel truncation bias next to the
//! walls, which is where the wall shear is read.
//!
//! Flow rates: the mass flux through the station over ρ0, Σ uᵢmᵢ g(Δxᵢ)/ρ0,
//! with g a smooth filter of unit integral along x (`geometry::FLUX_SIGMA`,
//! `FLUX_TAPER`, `FLUX_REACH`). Its time mean over an interval is the mass
//! that crossed the station in it, each particle counted by how far its
//! filtered position moved: a whole particle once it has passed the filter,
//! a part while inside it. A hat one dp wide counts that part exactly only
//! while the particles keep a spacing of dp along x; where the flow stretches
//! the packing (a contraction, a step) it is off by up to a fraction of a
//! particle per row (29% of the row's flux at some phases on rows 1.3 dp
//! apart). The filter is a Gaussian (σ = 1.7 dp) tapered to zero at 5.5 dp
//! and averaged over one dp: the average makes its sum over rows one dp
//! apart exactly 1 at every phase (it telescopes), as the hat's was, and the
//! Gaussian, whose transform at the packing's wavelength is small, reads
//! rows of any spacing from 0.8 to 1.6 dp to 2e-7 of a particle at every
//! phase, so what is left is the flow's own unsteadiness. (A Gaussian of
//! σ = 1.5 dp less a parabola at 6 dp, this filter's predecessor, read rows
//! one dp apart 4e-6 off and stretched ones 2e-5.) In a steady
//! incompressible flow Q is the same at every x, so the filter's width does
//! not bias the mean, even across a step.
//!
//! Every probe is accumulated over many samples and averaged over the output
//! interval.

use crate::case::Axis;
use crate::engine::State;
use crate::geometry::{Domain, Kind, FLUX_REACH, FLUX_SIGMA, FLUX_TAPER};

fn axis_index(a: Axis) -> usize {
    match a {
        Axis::Y => 1,
        Axis::Z => 2,
    }
}

/// The hat weight of a distance, in units of dp.
#[inline]
fn hat(d: f64, dp: f64) -> f64 {
    (1.0 - d.abs() / dp).max(0.0)
}

/// Signed x-distance from the station, minimum image when periodic.
fn dx(domain: &Domain, x: f64, station: f64) -> f64 {
    let mut d = x - station;
    if let Some((a, b)) = domain.periodic_x {
        let l = b - a;
        d -= l * (d / l).round();
    }
    d
}

/// A velocity profile line: station x, along an axis, through a fixed
/// position of the other axis in 3D.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ProfileProbe {
    pub x: f64,
    pub along: Axis,
    pub through: Option<(Axis, f64)>,
    /// Bin k covers [k·dp, (k+1)·dp) along the axis.
    nbins: usize,
    sum_u: Vec<f64>,
    /// Σ w·coordinate: a bin's profile point is where its samples were.
    sum_c: Vec<f64>,
    sum_w: Vec<f64>,
    count: Vec<u64>,
    /// Closed sampling windows since the last take: (end time, Σu, Σc, Σw,
    /// count), so that a run that turns steady can average over its steady
    /// window alone.
    closed: Vec<ClosedWindow>,
}

/// A closed sampling window: its end time and the sums of its samples.
type ClosedWindow = (f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<u64>);

/// An averaged profile: per bin, the weighted mean coordinate of its
/// samples (m; the bin centre while particles keep their lattice rows, off
/// it where they do not, as after an inlet), mean u (m/s) and samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The bin of each point (bin k covers [k·dp, (k+1)·dp) along the line).
    pub bins: Vec<usize>,
    pub coord: Vec<f64>,
    pub u: Vec<f64>,
    pub samples: Vec<u64>,
}

impl ProfileProbe {
    pub fn new(domain: &Domain, x: f64, along: Axis, through: Option<(Axis, f64)>) -> Self {
        let a = axis_index(along);
        let extent = domain
            .regions()
            .map(|r| if a == 1 { r.y.1 } else { r.z.1 })
            .fold(0.0, f64::max);
        let nbins = (extent / domain.dp).ceil() as usize + 1;
        ProfileProbe {
            x,
            along,
            through,
            nbins,
            sum_u: vec![0.0; nbins],
            sum_c: vec![0.0; nbins],
            sum_w: vec![0.0; nbins],
            count: vec![0; nbins],
            closed: Vec::new(),
        }
    }

    /// End the sampling window at time t (its sums are kept apart).
    pub fn close_window(&mut self, t: f64) {
        let n = self.nbins;
        self.closed.push((
            t,
            std::mem::replace(&mut self.sum_u, vec![0.0; n]),
            std::mem::replace(&mut self.sum_c, vec![0.0; n]),
            std::mem::replace(&mut self.sum_w, vec![0.0; n]),
            std::mem::replace(&mut self.count, vec![0; n]),
        ));
    }

    /// Add the state with a weight (the run uses the step's dt, so the
    /// profile is a time average).
    pub fn sample(&mut self, domain: &Domain, s: &State, weight: f64) {
        let dp = domain.dp;
        let a = axis_index(self.along);
        for i in 0..s.len() {
            if s.kind[i] != Kind::Fluid {
                continue;
            }
            let p = s.pos[i];
            let mut w = weight * hat(dx(domain, p[0], self.x), dp);
            if let Some((b, at)) = self.through {
                w *= hat(p[axis_index(b)] - at, dp);
            }
            if w <= 0.0 {
                continue;
            }
            let k = (p[a] / dp).floor();
            if k >= 0.0 && (k as usize) < self.nbins {
                self.sum_u[k as usize] += w * s.vel[i][0];
                self.sum_c[k as usize] += w * p[a];
                self.sum_w[k as usize] += w;
                self.count[k as usize] += 1;
            }
        }
    }

    /// The average since the last `take`, then reset.
    pub fn take(&mut self, domain: &Domain) -> Profile {
        self.take_since(domain, f64::NEG_INFINITY)
    }

    /// The average over the windows that closed after `t0` and the open
    /// one, then reset.
    pub fn take_since(&mut self, _domain: &Domain, t0: f64) -> Profile {
        for (t, u, c, w, n) in std::mem::take(&mut self.closed) {
            if t > t0 {
                for k in 0..self.nbins {
                    self.sum_u[k] += u[k];
                    self.sum_c[k] += c[k];
                    self.sum_w[k] += w[k];
                    self.count[k] += n[k];
                }
            }
        }
        let mut out = Profile {
            bins: Vec::new(),
            coord: Vec::new(),
            u: Vec::new(),
            samples: Vec::new(),
        };
        for k in 0..self.nbins {
            if self.sum_w[k] > 0.0 {
                out.bins.push(k);
                out.coord.push(self.sum_c[k] / self.sum_w[k]);
                out.u.push(self.sum_u[k] / self.sum_w[k]);
                out.samples.push(self.count[k]);
            }
        }
        self.sum_u.iter_mut().for_each(|v| *v = 0.0);
        self.sum_c.iter_mut().for_each(|v| *v = 0.0);
        self.sum_w.iter_mut().for_each(|v| *v = 0.0);
        self.count.iter_mut().for_each(|v| *v = 0);
        out
    }
}

/// The flow-rate filter at distance u (in spacings) from the station, per
/// spacing: the window's mean over the one-dp interval around u,
/// F(u + ½) − F(u − ½) with F the window's normalized running integral. On
/// rows one dp apart the sum over the rows telescopes to F(∞) − F(−∞) = 1 at
/// every phase, as the hat's did; the window's smoothness is what reads
/// stretched rows.
fn flux_filter(u: f64) -> f64 {
    if u.abs() >= FLUX_REACH {
        return 0.0;
    }
    let f = flux_cdf();
    f.at(u + 0.5) - f.at(u - 0.5)
}

/// Half-width of the window in spacings: the filter's reach less the half
/// spacing the mean over one dp adds.
const WINDOW_HALF_WIDTH: f64 = FLUX_REACH - 0.5;

/// The window: a Gaussian of σ = `FLUX_SIGMA` dp times (1 − s²/r²)^taper,
/// r = `WINDOW_HALF_WIDTH`, which ends at r with its first `FLUX_TAPER` − 1
/// derivatives zero (a bare cut would alias into a lattice's sum).
fn window(s: f64) -> f64 {
    if s.abs() >= WINDOW_HALF_WIDTH {
        return 0.0;
    }
    let t = 1.0 - (s / WINDOW_HALF_WIDTH).powi(2);
    (-s * s / (2.0 * FLUX_SIGMA * FLUX_SIGMA)).exp() * t.powi(FLUX_TAPER)
}

/// The window's running integral from the centre, normalized so that
/// F(t) = ½ ± it, tabulated once (the probes sample every step) and read by
/// cubic Hermite interpolation with the window itself as the slope: on 2048
/// intervals it reads the integral to 3e-14 (`tests`, against Simpson's rule).
struct FluxCdf {
    step: f64,
    half: Vec<f64>,
    slope: Vec<f64>,
}

impl FluxCdf {
    const INTERVALS: usize = 2048;

    fn tabulate() -> Self {
        // Four-point Gauss–Legendre per interval: exact to rounding for
        // this smooth a window on intervals 0.003 dp long.
        const NODES: [(f64, f64); 4] = [
            (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
            (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
        ];
        let n = Self::INTERVALS;
        let step = WINDOW_HALF_WIDTH / n as f64;
        let mut half = Vec::with_capacity(n + 1);
        let mut sum = 0.0;
        half.push(0.0);
        for k in 0..n {
            let mid = (k as f64 + 0.5) * step;
            sum += NODES
                .iter()
                .map(|&(x, w)| w * window(mid + 0.5 * step * x))
                .sum::<f64>()
                * 0.5
                * step;
            half.push(sum);
        }
        // ∫ over the whole window is 2·sum: F runs from 0 to 1.
        let total = 2.0 * sum;
        half.iter_mut().for_each(|v| *v /= total);
        let slope = (0..=n).map(|k| window(k as f64 * step) / total).collect();
        FluxCdf { step, half, slope }
    }

    /// F(t): 0 below −r, 1 above r.
    fn at(&self, t: f64) -> f64 {
        let a = t.abs();
        let h = if a >= WINDOW_HALF_WIDTH {
            0.5
        } else {
            let k = ((a / self.step) as usize).min(Self::INTERVALS - 1);
            let s = a / self.step - k as f64;
            let (y0, y1) = (self.half[k], self.half[k + 1]);
            let (m0, m1) = (self.slope[k] * self.step, self.slope[k + 1] * self.step);
            let (s2, s3) = (s * s, s * s * s);
            (2.0 * s3 - 3.0 * s2 + 1.0) * y0
                + (s3 - 2.0 * s2 + s) * m0
                + (-2.0 * s3 + 3.0 * s2) * y1
                + (s3 - s2) * m1
        };
        0.5 + h.copysign(t)
    }
}

fn flux_cdf() -> &'static FluxCdf {
    static CDF: std::sync::OnceLock<FluxCdf> = std::sync::OnceLock::new();
    CDF.get_or_init(FluxCdf::tabulate)
}

/// The flow-rate filter in words, for the report.
pub fn flow_filter() -> String {
    format!(
        "Gaussian along x, σ = {FLUX_SIGMA} dp, tapered to zero at {WINDOW_HALF_WIDTH} dp and \
         averaged over one dp (reach {FLUX_REACH} dp; exact on rows one dp apart)"
    )
}

/// Flow rate through the section at x: the mass flux over ρ0,
/// Σ uᵢmᵢ g(Δxᵢ) / ρ0 (g the filter of the module's doc, per metre), the
/// volume rate of the incompressible fluid the weakly compressible one
/// stands for. Mass is what the particles conserve exactly (the inlet feeds
/// ρ0·V·A); the SPH volumes mᵢ/ρᵢ carry the compressibility instead: where
/// the pressure drop raises ρ by 0.5%, Σ uᵢVᵢ reads 0.5% low though the same
/// mass passes. A periodic module shorter than the filter wraps it onto
/// itself (every image counted).
pub fn flow_rate(domain: &Domain, s: &State, x: f64) -> f64 {
    let dp = domain.dp;
    // |Δx| ≤ L/2 after the minimum image, so the images k with
    // |Δx + kL| < reach are |k| ≤ reach/L + ½: none but the nearest in a
    // module longer than the filter.
    let images = match domain.periodic_x {
        Some((a, b)) => (FLUX_REACH * dp / (b - a) + 0.5).floor() as i64,
        None => 0,
    };
    let period = domain.periodic_x.map_or(0.0, |(a, b)| b - a);
    let mut q = 0.0;
    for i in 0..s.len() {
        if s.kind[i] != Kind::Fluid {
            continue;
        }
        let d = dx(domain, s.pos[i][0], x);
        let w: f64 = (-images..=images)
            .map(|k| flux_filter((d + k as f64 * period) / dp))
            .sum();
        if w > 0.0 {
            q += w * s.vel[i][0] * s.mass[i];
        }
    }
    q / (domain.rho0 * dp)
}

/// The walls bounding the profile's line at its station: (low, high) along
/// its axis.
pub fn walls_at(domain: &Domain, x: f64, along: Axis) -> Option<(f64, f64)> {
    let r = domain.region_at(x)?;
    Some(match along {
        Axis::Y => r.y,
        Axis::Z => r.z,
    })
}

/// |du/dn| at each wall of a profile, from a least-squares fit
/// u = c1·η + c2·η² (η = distance from the wall, u = 0 on it) over the bins
/// within a quarter of the gap. For a parabolic profile this is exact.
/// Returns (low wall, high wall).
pub fn wall_shear_rate(p: &Profile, walls: (f64, f64)) -> Option<(f64, f64)> {
    let gap = walls.1 - walls.0;
    let fit = |etas: Vec<(f64, f64)>| -> Option<f64> {
        if etas.len() < 3 {
            return None;
        }
        // Normal equations for [c1, c2] with basis (η, η²).
        let (mut s11, mut s12, mut s22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (e, u) in etas {
            s11 += e * e;
            s12 += e * e * e;
            s22 += e * e * e * e;
            b1 += e * u;
            b2 += e * e * u;
        }
        let det = s11 * s22 - s12 * s12;
        (det != 0.0).then(|| (b1 * s22 - b2 * s12) / det)
    };
    let near = |from_low: bool| {
        p.coord
            .iter()
            .zip(&p.u)
            .filter_map(|(&c, &u)| {
                let eta = if from_low { c - walls.0 } else { walls.1 - c };
                (eta > 0.0 && eta <= 0.25 * gap).then_some((eta, u))
            })
            .collect::<Vec<_>>()
    };
    Some((fit(near(true))?.abs(), fit(near(false))?.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_shear_of_a_parabola_is_exact() {
        let gap = 1e-3;
        let g = 1e-3 / 1e-6;
        let coord: Vec<f64> = (0..50).map(|k| (k as f64 + 0.5) * gap / 50.0).collect();
        let u: Vec<f64> = coord.iter().map(|y| 0.5 * g * y * (gap - y)).collect();
        let n = coord.len();
        let p = Profile {
            bins: (0..n).collect(),
            coord,
            u,
            samples: vec![1; n],
        };
        let (lo, hi) = wall_shear_rate(&p, (0.0, gap)).unwrap();
        let exact = 0.5 * g * gap;
        assert!((lo / exact - 1.0).abs() < 1e-9, "{lo} vs {exact}");
        assert!((hi / exact - 1.0).abs() < 1e-9);
    }

    /// The tabulated running integral against Simpson's rule on 40,000
    /// intervals of the window itself, at points between the table's nodes.
    #[test]
    fn flux_cdf_table_matches_the_window_integral() {
        let r = WINDOW_HALF_WIDTH;
        let simpson = |a: f64, b: f64| {
            let n = 40_000;
            let h = (b - a) / n as f64;
            let s: f64 = (0..=n)
                .map(|k| {
                    let w = if k == 0 || k == n {
                        1.0
                    } else {
                        [2.0, 4.0][k % 2]
                    };
                    w * window(a + k as f64 * h)
                })
                .sum();
            s * h / 3.0
        };
        let total = simpson(-r, r);
        let f = flux_cdf();
        let mut worst: f64 = 0.0;
        for t in [
            -5.49, -3.3331, -1.7, -0.41, 0.0, 0.123_456, 1.0, 2.71, 4.9, 5.499,
        ] {
            worst = worst.max((f.at(t) - simpson(-r, t) / total).abs());
        }
        eprintln!("table vs quadrature: {worst:.1e}");
        assert!(worst < 1e-12, "{worst}");
        assert_eq!(f.at(-r), 0.0);
        assert_eq!(f.at(r), 1.0);
    }
}
