//! The packing's health: how close the fluid particles have come to each
//! other, measured at every output.
//!
//! Why: without a force that keeps them isotropic, particles follow the
//! flow's strain. Where a sudden expansion decelerates its jet fourfold the
//! rows are pressed together along x and pulled apart across it (measured
//! in the 3D periodic expansion/contraction: the nearest neighbours' mean
//! squared offset along x fell from a third of dp² to a quarter), until the
//! arrangement buckles; in the low-pressure part of a module it then
//! clumps (the closest pair 0.26 dp) and the flow there surges (docs/physics.md,
//! "Packing"). A report that shows the flow rates and not the packing hides
//! that; this makes it a number beside them.

use crate::engine::State;
use crate::geometry::{Domain, Kind};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The series' file in a run's directory.
pub const CSV: &str = "packing.csv";

/// A neighbour closer than this (in dp) makes a particle "close".
pub const CLOSE: f64 = 0.8;

/// The closest pair below this (in dp) is a collapsed packing: the report
/// warns.
pub const COLLAPSED: f64 = 0.5;

/// The packing at one time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Packing {
    pub time: f64,
    /// Distance of the closest pair of fluid particles, in dp (capped at 1:
    /// a lattice or anything sparser reads 1).
    pub closest: f64,
    /// Where that pair is: its midpoint, m.
    pub at: [f64; 3],
    /// Fraction of the fluid particles with a fluid neighbour closer than
    /// [`CLOSE`] dp.
    pub close_fraction: f64,
}

impl Packing {
    /// "0.78 dp apart (at x = 4.2 mm)", or "none closer than 1 dp" where no
    /// pair is.
    pub fn closest_text(&self) -> String {
        if self.at[0].is_finite() {
            format!(
                "{:.2} dp apart (at x = {} mm)",
                self.closest,
                crate::io::format::num(self.at[0] * 1e3)
            )
        } else {
            "none closer than 1 dp".into()
        }
    }
}

/// The sample with the closest pair of a series (the first of equals).
pub fn closest(series: &[Packing]) -> Option<&Packing> {
    series.iter().min_by(|a, b| a.closest.total_cmp(&b.closest))
}

/// The packing of the fluid in `s` (None without fluid). Periodic in x
/// where the domain is; a cell list of cells at least dp wide, so every pair
/// closer than dp is found.
pub fn measure(s: &State, domain: &Domain) -> Option<Packing> {
    measure_in(s, domain.dp, domain.dim, domain.periodic_x)
}

/// [`measure`] for spacing `dp`, dimension `dim` and a periodic x-range.
fn measure_in(s: &State, dp: f64, dim: usize, periodic_x: Option<(f64, f64)>) -> Option<Packing> {
    let fluid: Vec<[f64; 3]> = s
        .pos
        .iter()
        .zip(&s.kind)
        .filter(|(_, &k)| k == Kind::Fluid)
        .map(|(p, _)| *p)
        .collect();
    if fluid.is_empty() {
        return None;
    }
    let period = periodic_x.map(|(a, b)| (a, b - a));
    let wrap = |x: f64| match period {
        Some((a, l)) => a + (x - a).rem_euclid(l),
        None => x,
    };
    // Along a periodic x the cells must tile the period: n whole cells.
    let (x0, wx, nx) = match period {
        Some((a, l)) => {
            let n = ((l / dp).floor() as i64).max(1);
            (a, l / n as f64, Some(n))
        }
        None => (0.0, dp, None),
    };
    let cell = |p: &[f64; 3]| -> [i64; 3] {
        let x = wrap(p[0]);
        let mut i = ((x - x0) / wx).floor() as i64;
        if let Some(n) = nx {
            i = i.rem_euclid(n);
        }
        [i, (p[1] / dp).floor() as i64, (p[2] / dp).floor() as i64]
    };
    let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, p) in fluid.iter().enumerate() {
        cells.entry(cell(p)).or_default().push(i as u32);
    }
    let separation = |a: &[f64; 3], b: &[f64; 3]| -> [f64; 3] {
        let mut dx = a[0] - b[0];
        if let Some((_, l)) = period {
            dx -= l * (dx / l).round();
        }
        [dx, a[1] - b[1], a[2] - b[2]]
    };
    let zs: &[i64] = if dim == 2 { &[0] } else { &[-1, 0, 1] };
    let mut nearest = vec![dp * dp; fluid.len()];
    let (mut best, mut pair) = (dp * dp, None);
    for (c, members) in &cells {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &dz in zs {
                    let mut o = [c[0] + dx, c[1] + dy, c[2] + dz];
                    if let Some(n) = nx {
                        o[0] = o[0].rem_euclid(n);
                    }
                    let Some(others) = cells.get(&o) else {
                        continue;
                    };
                    for &i in members {
                        for &j in others {
                            // Each unordered pair once (a one-cell period
                            // may list a cell as its own neighbour: j > i
                            // still visits each pair once per offset).
                            if j <= i {
                                continue;
                            }
                            let d = separation(&fluid[i as usize], &fluid[j as usize]);
                            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                            let (i, j) = (i as usize, j as usize);
                            nearest[i] = nearest[i].min(r2);
                            nearest[j] = nearest[j].min(r2);
                            // Ties to the lowest indices: the cells' order
                            // is a hash map's, the answer must not be.
                            let first = pair.is_none_or(|(a, b, _)| (i, j) < (a, b));
                            if r2 < best || (r2 == best && first) {
                                best = r2;
                                pair = Some((i, j, d));
                            }
                        }
                    }
                }
            }
        }
    }
    let close = nearest
        .iter()
        .filter(|&&r2| r2 < (CLOSE * dp).powi(2))
        .count();
    let at = match pair {
        Some((_, j, d)) => {
            let b = fluid[j];
            [
                wrap(b[0] + 0.5 * d[0]),
                b[1] + 0.5 * d[1],
                b[2] + 0.5 * d[2],
            ]
        }
        None => [f64::NAN; 3],
    };
    Some(Packing {
        time: s.time,
        closest: best.sqrt() / dp,
        at,
        close_fraction: close as f64 / fluid.len() as f64,
    })
}

/// The CSV text of a packing series.
pub fn csv(series: &[Packing]) -> String {
    let mut s = format!("t_s,closest_pair_dp,x_m,y_m,z_m,fraction_closer_than_{CLOSE}dp\n");
    for p in series {
        s.push_str(&format!(
            "{:e},{:e},{:e},{:e},{:e},{:e}\n",
            p.time, p.closest, p.at[0], p.at[1], p.at[2], p.close_fraction
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measure(s: &State, dim: usize, periodic_x: Option<(f64, f64)>) -> Option<Packing> {
        measure_in(s, 1.0, dim, periodic_x)
    }

    fn state(pos: Vec<[f64; 3]>) -> State {
        let n = pos.len();
        State {
            pos,
            vel: vec![[0.0; 3]; n],
            drho: vec![0.0; n],
            mass: vec![1.0; n],
            kind: vec![Kind::Fluid; n],
            id: (0..n as u32).collect(),
            pressure: vec![0.0; n],
            time: 0.5,
            step: 0,
        }
    }

    fn lattice(n: usize) -> Vec<[f64; 3]> {
        let mut p = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    p.push([i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5]);
                }
            }
        }
        p
    }

    #[test]
    fn a_lattice_reads_one_spacing_and_none_close() {
        let p = measure(&state(lattice(6)), 3, None).unwrap();
        assert!((p.closest - 1.0).abs() < 1e-12, "{p:?}");
        assert_eq!(p.close_fraction, 0.0);
        // Twice as sparse: no pair within a spacing, and the text says so.
        let sparse: Vec<[f64; 3]> = lattice(4).iter().map(|q| q.map(|c| 2.0 * c)).collect();
        let q = measure(&state(sparse), 3, None).unwrap();
        assert_eq!((q.closest, q.close_fraction), (1.0, 0.0));
        assert_eq!(q.closest_text(), "none closer than 1 dp");
        assert!(
            p.closest_text().starts_with("1.00 dp apart (at x = "),
            "{}",
            p.closest_text()
        );
    }

    #[test]
    fn the_closest_pair_is_found_and_located() {
        let mut pos = lattice(6);
        // A particle 0.65 from its +y neighbour, and one added 0.3 below
        // the site (2.5, 2.5, 2.5) and so 0.7 above (2.5, 2.5, 1.5).
        pos[40][1] += 0.35;
        pos.push([2.5, 2.5, 2.2]);
        let p = measure(&state(pos.clone()), 3, None).unwrap();
        assert!((p.closest - 0.3).abs() < 1e-12, "{p:?}");
        assert!(
            (p.at[2] - 2.35).abs() < 1e-12 && (p.at[0] - 2.5).abs() < 1e-12,
            "{p:?}"
        );
        // Close: the shifted particle and its neighbour, the added one and
        // both sites around it.
        assert!(
            (p.close_fraction - 5.0 / pos.len() as f64).abs() < 1e-15,
            "{p:?}"
        );
    }

    #[test]
    fn pairs_across_the_periodic_seam_count() {
        // A 6-long period in x: x = 0.1 and x = 5.8 are 0.3 apart.
        let mut pos = lattice(6);
        pos.retain(|q| q[0] > 1.0 && q[0] < 5.0);
        pos.push([0.1, 3.0, 3.0]);
        pos.push([5.8, 3.0, 3.0]);
        let p = measure(&state(pos.clone()), 3, Some((0.0, 6.0))).unwrap();
        assert!((p.closest - 0.3).abs() < 1e-12, "{p:?}");
        assert!(p.at[0] < 0.0 + 1e-12 || p.at[0] > 5.9, "{p:?}");
        // Without the period they are far apart.
        let q = measure(&state(pos), 3, None).unwrap();
        assert!(q.closest > 0.99, "{q:?}");
    }

    #[test]
    fn in_2d_only_the_plane_counts() {
        let pos: Vec<[f64; 3]> = (0..25)
            .map(|i| [(i % 5) as f64, (i / 5) as f64, 0.0])
            .collect();
        let mut close = pos.clone();
        close[12][0] += 0.4;
        let p = measure(&state(close), 2, None).unwrap();
        assert!((p.closest - 0.6).abs() < 1e-12, "{p:?}");
        assert!((p.close_fraction - 2.0 / 25.0).abs() < 1e-15, "{p:?}");
    }
}
