//! Geometry compiler and VTK output: counts from formulas, lattice
//! invariants (spacing, no holes in the wall band, seam), agreement with a
//! brute-force reference built on parry's inside test, error spans, and the
//! VTK/PVD round trip.

mod support;

use chan::case::{Align, Axis, Case, Probe};
use chan::geometry::{build, parry_point, Kind, ParticleSet};
use parry3d::math::Isometry;
use parry3d::query::PointQuery;
use std::collections::{HashMap, HashSet};
use support::*;

const MM: f64 = 1e-3;

fn built(c: &Case) -> ParticleSet {
    build(c).unwrap_or_else(|e| panic!("build failed: {e} ({})", e.help))
}

/// Lattice indices of every particle, checking each sits exactly on a site.
fn indices(set: &ParticleSet) -> Vec<[i32; 3]> {
    let lat = &set.domain.lattice;
    set.pos
        .iter()
        .map(|&p| {
            let ix = lat.nearest(p);
            let q = lat.site(ix[0], ix[1], ix[2]);
            for a in 0..3 {
                assert!(
                    (p[a] - q[a]).abs() <= 1e-9 * lat.dp,
                    "particle {p:?} is off the lattice"
                );
            }
            ix
        })
        .collect()
}

/// Occupied sites → kind.
fn occupancy(set: &ParticleSet) -> HashMap<[i32; 3], Kind> {
    let mut m = HashMap::new();
    for (ix, &k) in indices(set).into_iter().zip(&set.kind) {
        assert!(m.insert(ix, k).is_none(), "two particles on site {ix:?}");
    }
    m
}

/// Wraps (periodic) or rejects (open ends) a column index.
fn column(set: &ParticleSet, i: i32) -> Option<i32> {
    let (lo, hi) = set.domain.lattice.i;
    if set.domain.periodic_x.is_some() {
        Some(lo + (i - lo).rem_euclid(hi - lo))
    } else {
        (lo..hi).contains(&i).then_some(i)
    }
}

fn count_where(set: &ParticleSet, kind: Kind, f: impl Fn([f64; 3]) -> bool) -> usize {
    set.pos
        .iter()
        .zip(&set.kind)
        .filter(|(p, &k)| k == kind && f(**p))
        .count()
}

// ---------------------------------------------------------------- counts

#[test]
fn plates_2d_periodic_counts_are_columns_times_rows() {
    // The paper's 2D Poiseuille case: gap 0.985 mm at dp = 2e-5 m is 49.25 dp.
    let c = case(
        2,
        2e-5,
        &[seg(4.0 * MM, 0.985 * MM, 0.0)],
        Align::Centre,
        3,
        periodic(),
    );
    let s = built(&c);
    let k = s.counts();
    assert_eq!(k.fluid, 200 * 49);
    assert_eq!(k.wall, 200 * 2 * 3);
    assert_eq!(k.inlet_buffer + k.outlet_buffer, 0);
    assert_eq!(s.len(), k.total());
    assert_eq!(s.domain.segments[0].across(), (49, 1));
    // Fluid between y = 0 and 49 dp, walls below and above, z = 0 in 2D.
    assert!(s.pos.iter().all(|p| p[2] == 0.0));
    let dp = 2e-5;
    assert_eq!(
        count_where(&s, Kind::Fluid, |p| p[1] > 0.0 && p[1] < 49.0 * dp),
        k.fluid
    );
    assert_eq!(count_where(&s, Kind::Wall, |p| p[1] < 0.0), 600);
    assert_eq!(count_where(&s, Kind::Wall, |p| p[1] > 49.0 * dp), 600);
    assert!(
        s.notes.iter().any(|n| n.contains("49.25 dp")),
        "{:?}",
        s.notes
    );
    assert_eq!(s.domain.periodic_x, Some((0.0, 200.0 * dp)));
    assert_eq!(s.domain.inlet_x, None);
}

#[test]
fn plates_2d_inlet_outlet_counts_buffers_and_velocity() {
    let dp = 2e-5;
    let u = 8.075e-5;
    let c = case(
        2,
        dp,
        &[seg(3.6 * MM, 0.985 * MM, 0.0)],
        Align::Centre,
        4,
        inlet_outlet(u, 4, 5),
    );
    let s = built(&c);
    let k = s.counts();
    assert_eq!(k.fluid, 180 * 49);
    assert_eq!(k.inlet_buffer, 4 * 49);
    assert_eq!(k.outlet_buffer, 5 * 49);
    // Walls run along buffers too, with no caps at the open ends.
    assert_eq!(k.wall, (180 + 4 + 5) * 2 * 4);
    let d = &s.domain;
    assert_eq!(d.periodic_x, None);
    assert_eq!(d.inlet_x, Some(0.0));
    assert!((d.outlet_x.unwrap() - 3.6 * MM).abs() < 1e-12);
    for (i, &kind) in s.kind.iter().enumerate() {
        let (p, v) = (s.pos[i], s.vel[i]);
        match kind {
            Kind::InletBuffer => {
                assert!(p[0] < 0.0 && p[0] > -4.0 * dp);
                assert_eq!(v, [u, 0.0, 0.0]);
            }
            Kind::OutletBuffer => {
                assert!(p[0] > 3.6 * MM && p[0] < 3.6 * MM + 5.0 * dp);
                assert_eq!(v, [0.0; 3]);
            }
            Kind::Fluid => {
                assert!(p[0] > 0.0 && p[0] < 3.6 * MM);
                assert_eq!(v, [0.0; 3]);
            }
            Kind::Wall => {
                assert!(p[0] > -4.0 * dp && p[0] < 3.6 * MM + 5.0 * dp);
                assert_eq!(v, [0.0; 3]);
            }
        }
        assert_eq!(s.density[i], 1000.0);
        assert!((s.mass[i] - 1000.0 * dp * dp).abs() < 1e-20);
    }
}

#[test]
fn square_duct_has_n_squared_fluid_per_column() {
    // The paper's 3D duct: 0.985 mm square (33.05 dp) at dp = 2.98e-5 m,
    // 2 wall layers, periodic over 121 dp.
    let dp = 2.98e-5;
    let c = case(
        3,
        dp,
        &[seg(121.0 * dp, 0.985 * MM, 0.985 * MM)],
        Align::Centre,
        2,
        periodic(),
    );
    let s = built(&c);
    let n = 33usize;
    let mut fluid = vec![0usize; 121];
    let mut wall = vec![0usize; 121];
    for (ix, &k) in indices(&s).iter().zip(&s.kind) {
        let per = if k == Kind::Fluid {
            &mut fluid
        } else {
            &mut wall
        };
        per[ix[0] as usize] += 1;
    }
    assert!(fluid.iter().all(|&f| f == n * n), "{fluid:?}");
    assert!(
        wall.iter().all(|&w| w == (n + 4) * (n + 4) - n * n),
        "{wall:?}"
    );
    assert_eq!(s.counts().inlet_buffer, 0);
    assert_eq!(s.domain.segments[0].across(), (33, 33));
}

#[test]
fn backward_facing_step_2d_wall_count_formula() {
    // Bottom-aligned 2D expansion 10 → 20 layers; the step face above the
    // narrow part gets N columns of wall reaching up to the wide top wall.
    let dp = 1e-5;
    let (n1, n2, c1, c2, b_in, b_out, nw) =
        (10usize, 20usize, 50usize, 60usize, 3usize, 4usize, 3usize);
    let c = case(
        2,
        dp,
        &[
            seg(c1 as f64 * dp, n1 as f64 * dp, 0.0),
            seg(c2 as f64 * dp, n2 as f64 * dp, 0.0),
        ],
        Align::Bottom,
        nw,
        inlet_outlet(1e-5, b_in, b_out),
    );
    let s = built(&c);
    let k = s.counts();
    assert_eq!(k.fluid, c1 * n1 + c2 * n2);
    assert_eq!(k.inlet_buffer, b_in * n1);
    assert_eq!(k.outlet_buffer, b_out * n2);
    let bottom = (b_in + c1 + c2 + b_out) * nw;
    let top = (b_in + c1 - nw) * nw + nw * (n2 - n1 + nw) + (c2 + b_out) * nw;
    assert_eq!(k.wall, bottom + top);
    // Whole-dp sizes: nothing snapped (the only note is the thin wall band).
    assert!(
        !s.notes.iter().any(|n| n.contains("built")),
        "{:?}",
        s.notes
    );
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("3 wall layers are fewer than the 4")),
        "{:?}",
        s.notes
    );
}

#[test]
fn expansion_contraction_3d_wall_count_formula() {
    // Centred periodic module: 8×8 narrow, 16×16 wide, 30 columns each.
    let dp = 1e-5;
    let (n1, n2, c1, c2, nw) = (8usize, 16usize, 30usize, 30usize, 3usize);
    let c = case(
        3,
        dp,
        &[
            seg(c1 as f64 * dp, n1 as f64 * dp, n1 as f64 * dp),
            seg(c2 as f64 * dp, n2 as f64 * dp, n2 as f64 * dp),
        ],
        Align::Centre,
        nw,
        periodic(),
    );
    let s = built(&c);
    let k = s.counts();
    let sq = |a: usize| a * a;
    assert_eq!(k.fluid, c1 * sq(n1) + c2 * sq(n2));
    // Narrow columns within N of either junction (one is across the seam)
    // carry the step faces; the others only their own shell.
    let expected = (c1 - 2 * nw) * (sq(n1 + 2 * nw) - sq(n1))
        + 2 * nw * (sq(n2 + 2 * nw) - sq(n1))
        + c2 * (sq(n2 + 2 * nw) - sq(n2));
    assert_eq!(k.wall, expected);
}

// ------------------------------------------- reference and lattice checks

/// Small cases covering steps up and down, both alignments, 2D and 3D,
/// periodic and open, segments shorter than the wall band.
fn reference_cases() -> Vec<(&'static str, Case)> {
    let dp = 1e-5;
    let d = |n: f64| n * dp;
    vec![
        (
            "2d bottom step, inlet/outlet",
            case(
                2,
                dp,
                &[seg(d(12.0), d(6.0), 0.0), seg(d(15.0), d(11.0), 0.0)],
                Align::Bottom,
                3,
                inlet_outlet(1e-5, 4, 2),
            ),
        ),
        (
            "2d centred expansion/contraction, periodic",
            case(
                2,
                dp,
                &[
                    seg(d(10.0), d(5.0), 0.0),
                    seg(d(9.0), d(13.0), 0.0),
                    seg(d(6.0), d(5.0), 0.0),
                ],
                Align::Centre,
                4,
                periodic(),
            ),
        ),
        (
            "2d contraction with a 2-column segment",
            case(
                2,
                dp,
                &[
                    seg(d(8.0), d(12.0), 0.0),
                    seg(d(2.0), d(4.0), 0.0),
                    seg(d(8.0), d(8.0), 0.0),
                ],
                Align::Centre,
                3,
                inlet_outlet(0.0, 3, 3),
            ),
        ),
        (
            "3d bottom-aligned expansion, inlet/outlet",
            case(
                3,
                dp,
                &[seg(d(9.0), d(4.0), d(4.0)), seg(d(10.0), d(8.0), d(10.0))],
                Align::Bottom,
                3,
                inlet_outlet(2e-5, 3, 3),
            ),
        ),
        (
            "3d centred narrow/wide/medium, periodic",
            case(
                3,
                dp,
                &[
                    seg(d(7.0), d(4.0), d(6.0)),
                    seg(d(2.0), d(12.0), d(12.0)),
                    seg(d(8.0), d(8.0), d(4.0)),
                ],
                Align::Centre,
                3,
                periodic(),
            ),
        ),
        (
            "3d periodic module shorter than the wall band",
            case(
                3,
                dp,
                &[seg(d(2.0), d(3.0), d(3.0)), seg(d(3.0), d(7.0), d(5.0))],
                Align::Centre,
                4,
                periodic(),
            ),
        ),
    ]
}

/// `geometry::plan` counts walls per run of equal columns (one inner column
/// stands for the run); the fill counts them column by column. On cases with
/// runs shorter and longer than the wall band, periodic and open, they agree.
#[test]
fn plan_counts_agree_with_the_fill() {
    for (name, c) in reference_cases() {
        for layers in [1, 2, 5, 9] {
            let mut c = c.clone();
            c.channel.wall_layers = layers;
            let plan = chan::geometry::plan(&c).unwrap();
            let set = built(&c);
            assert_eq!(plan.counts, set.counts(), "{name}, {layers} layers");
            assert_eq!(plan.domain, set.domain, "{name}, {layers} layers");
        }
    }
}

/// Every lattice site of the bounding box, classified from first principles:
/// mobile if parry's compound of the domain's boxes contains it (kind from
/// the box), wall if it is within N lattice steps (Chebyshev, x wrapped when
/// periodic) of a mobile site, empty otherwise. The build must match exactly.
#[test]
fn fill_matches_parry_reference_on_every_site() {
    for (name, c) in reference_cases() {
        let s = built(&c);
        let d = &s.domain;
        let lat = &d.lattice;
        let n = d.wall_layers as i32;
        let shape = d.fluid_shape(true);
        let id = Isometry::identity();
        let (i0, i1) = lat.i;
        // A margin beyond the built bounds in y and z, where nothing may be.
        let (j0, j1) = (lat.j.0 - 2, lat.j.1 + 2);
        let (k0, k1) = if d.dim == 2 {
            (0, 1)
        } else {
            (lat.k.0 - 2, lat.k.1 + 2)
        };
        let mut mobile: HashMap<[i32; 3], Kind> = HashMap::new();
        for i in i0..i1 {
            for j in j0..j1 {
                for k in k0..k1 {
                    let p = lat.site(i, j, k);
                    let inside = shape.contains_point(&id, &parry_point(p));
                    assert_eq!(
                        inside,
                        d.in_fluid(p),
                        "{name}: in_fluid disagrees with parry at {p:?}"
                    );
                    if inside {
                        let r = d.region_at(p[0]).unwrap();
                        mobile.insert([i, j, k], r.kind);
                    }
                }
            }
        }
        let got = occupancy(&s);
        let nk = if d.dim == 2 { 0 } else { n };
        let mut expected_walls = 0;
        for i in i0..i1 {
            for j in j0..j1 {
                for k in k0..k1 {
                    let site = [i, j, k];
                    let want = mobile.get(&site).copied().or_else(|| {
                        let near = (-n..=n).any(|di| {
                            column(&s, i + di).is_some_and(|ii| {
                                (-n..=n).any(|dj| {
                                    (-nk..=nk).any(|dk| mobile.contains_key(&[ii, j + dj, k + dk]))
                                })
                            })
                        });
                        near.then_some(Kind::Wall)
                    });
                    expected_walls += usize::from(want == Some(Kind::Wall));
                    assert_eq!(got.get(&site).copied(), want, "{name}: site {site:?}");
                }
            }
        }
        assert_eq!(got.len(), s.len(), "{name}");
        assert_eq!(s.counts().wall, expected_walls, "{name}");
        // Segment tags: the segment whose columns hold the particle, clamped.
        for (ix, &seg) in indices(&s).iter().zip(&s.segment) {
            let i = ix[0].clamp(0, d.segments.last().unwrap().columns.1 - 1);
            let want = d
                .segments
                .iter()
                .position(|r| i >= r.columns.0 && i < r.columns.1)
                .unwrap();
            assert_eq!(seg as usize, want, "{name}: segment of site {ix:?}");
        }
        // ids are the order, walls come first.
        assert!(
            s.id.iter().enumerate().all(|(i, &id)| id as usize == i),
            "{name}"
        );
        let first_mobile = s.kind.iter().position(|&k| k != Kind::Wall).unwrap();
        assert!(
            s.kind[first_mobile..].iter().all(|&k| k != Kind::Wall),
            "{name}"
        );
    }
}

/// Every site within N lattice steps of a fluid or buffer particle is
/// occupied: no hole in the wall band a particle could leak through.
fn assert_no_holes(name: &str, s: &ParticleSet) {
    let occ = occupancy(s);
    let n = s.domain.wall_layers as i32;
    let nk = if s.domain.dim == 2 { 0 } else { n };
    for (&[i, j, k], &kind) in &occ {
        if kind == Kind::Wall {
            continue;
        }
        for di in -n..=n {
            let Some(ii) = column(s, i + di) else {
                continue;
            };
            for dj in -n..=n {
                for dk in -nk..=nk {
                    let site = [ii, j + dj, k + dk];
                    assert!(
                        occ.contains_key(&site),
                        "{name}: hole at {site:?} near {:?}",
                        [i, j, k]
                    );
                }
            }
        }
    }
}

#[test]
fn wall_band_has_no_holes_around_step_corners() {
    for (name, c) in reference_cases() {
        assert_no_holes(name, &built(&c));
    }
    // The paper's 2D sudden expansion (bottom step at 4 mm), checked site by
    // site at the step: the N columns upstream of the junction are wall from
    // the narrow top (row n1) up to the wide top wall (row n2 + N).
    let dp = 2.98e-5;
    let nw = 5;
    let c = case(
        2,
        dp,
        &[
            seg(134.0 * dp, 0.4925 * MM, 0.0),
            seg(100.0 * dp, 0.985 * MM, 0.0),
        ],
        Align::Bottom,
        nw,
        inlet_outlet(3.125e-5, 4, 4),
    );
    let s = built(&c);
    assert_no_holes("2d paper expansion", &s);
    let occ = occupancy(&s);
    let (n1, n2) = (
        s.domain.segments[0].across().0 as i32,
        s.domain.segments[1].across().0 as i32,
    );
    assert_eq!((n1, n2), (17, 33));
    let nw = nw as i32;
    for i in 134 - nw..134 {
        for j in n1..n2 + nw {
            assert_eq!(
                occ.get(&[i, j, 0]),
                Some(&Kind::Wall),
                "step face site {:?}",
                [i, j]
            );
        }
    }
    // Just upstream of the step face's band the narrow top wall is N thick.
    assert_eq!(occ.get(&[134 - nw - 1, n1 + nw - 1, 0]), Some(&Kind::Wall));
    assert_eq!(occ.get(&[134 - nw - 1, n1 + nw, 0]), None);
    // Convex corner of the step (outside both fluids): the N×N block.
    for di in 0..nw {
        for dj in 0..nw {
            assert_eq!(occ.get(&[134 - 1 - di, n2 + dj, 0]), Some(&Kind::Wall));
        }
    }
    // 3D centred step: every site of the step face ring is wall.
    let c3 = case(
        3,
        dp,
        &[
            seg(20.0 * dp, 0.4925 * MM, 0.4925 * MM),
            seg(20.0 * dp, 0.985 * MM, 0.985 * MM),
        ],
        Align::Centre,
        5,
        periodic(),
    );
    let s3 = built(&c3);
    assert_no_holes("3d paper module", &s3);
    let occ3 = occupancy(&s3);
    let (nar, wide) = (&s3.domain.segments[0], &s3.domain.segments[1]);
    for i in 20 - nw..20 {
        for j in wide.rows.0 - nw..wide.rows.1 + nw {
            for k in wide.layers.0 - nw..wide.layers.1 + nw {
                let in_narrow = (nar.rows.0..nar.rows.1).contains(&j)
                    && (nar.layers.0..nar.layers.1).contains(&k);
                let want = if in_narrow { Kind::Fluid } else { Kind::Wall };
                assert_eq!(
                    occ3.get(&[i, j, k]),
                    Some(&want),
                    "3d step site {:?}",
                    [i, j, k]
                );
            }
        }
    }
}

/// Minimum distance between particles via a cell grid of size dp, the x
/// distance wrapped in a periodic domain.
fn min_distance(s: &ParticleSet) -> f64 {
    let dp = s.domain.dp;
    let period = s.domain.periodic_x.map(|(a, b)| b - a);
    let (lo, _) = s.domain.bounds;
    let ncell_x = period.map(|p| (p / dp).round() as i64);
    let cell = |p: [f64; 3]| {
        let c = |a: usize| ((p[a] - lo[a]) / dp).floor() as i64;
        [c(0), c(1), c(2)]
    };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, &p) in s.pos.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    let mut best = f64::INFINITY;
    for (i, &p) in s.pos.iter().enumerate() {
        let c = cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let mut cx = c[0] + dx;
                    if let Some(n) = ncell_x {
                        cx = cx.rem_euclid(n);
                    }
                    let Some(list) = grid.get(&[cx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &q in list {
                        if q == i {
                            continue;
                        }
                        let mut d = [0.0; 3];
                        for a in 0..3 {
                            d[a] = s.pos[q][a] - p[a];
                        }
                        if let Some(per) = period {
                            d[0] -= per * (d[0] / per).round();
                        }
                        best = best.min((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
                    }
                }
            }
        }
    }
    best
}

#[test]
fn no_two_particles_closer_than_dp() {
    for (name, c) in reference_cases() {
        let s = built(&c);
        let m = min_distance(&s);
        assert!(m >= 0.999 * s.domain.dp, "{name}: min distance {m}");
        assert!(
            m <= 1.001 * s.domain.dp,
            "{name}: lattice neighbours should be dp apart, got {m}"
        );
    }
    let s = built(&expansion_contraction_3d(1));
    let m = min_distance(&s);
    assert!(
        m >= 0.999 * s.domain.dp,
        "paper 3d module: min distance {m}"
    );
}

#[test]
fn lattice_spacing_across_the_periodic_seam_is_dp() {
    let dp = 2.98e-5;
    // The paper's 2D expansion/contraction starts at x = -2 mm-ish; any start works.
    let mut c = case(
        2,
        dp,
        &[
            seg(60.0 * dp, 0.4925 * MM, 0.0),
            seg(121.0 * dp, 0.985 * MM, 0.0),
        ],
        Align::Centre,
        5,
        periodic(),
    );
    c.channel.start = -60.0 * dp;
    let s = built(&c);
    let (a, b) = s.domain.periodic_x.unwrap();
    assert!((b - a - 181.0 * dp).abs() < 1e-15);
    for kind in [Kind::Fluid, Kind::Wall] {
        let mut xs: Vec<f64> = s
            .pos
            .iter()
            .zip(&s.kind)
            .filter(|(_, &k)| k == kind)
            .map(|(p, _)| p[0])
            .collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        assert_eq!(xs.len(), 181, "{kind:?}: one x per column");
        for w in xs.windows(2) {
            assert!((w[1] - w[0] - dp).abs() < 1e-9 * dp);
        }
        // Across the seam: the first column's image one period on.
        let seam = xs[0] + (b - a) - xs[xs.len() - 1];
        assert!(
            (seam - dp).abs() < 1e-9 * dp,
            "{kind:?}: seam spacing {seam}"
        );
        assert!((xs[0] - a - dp / 2.0).abs() < 1e-9 * dp);
    }
    // And the periodic min distance (wrapping x) is still dp.
    assert!(min_distance(&s) >= 0.999 * dp);
}

#[test]
fn fill_is_deterministic_across_thread_counts() {
    let c = reference_cases().swap_remove(4).1;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let four = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let a = one.install(|| built(&c));
    let b = four.install(|| built(&c));
    assert_eq!(a, b);
    assert_eq!(a, built(&c));
}

// ---------------------------------------------------------- gap rounding

#[test]
fn paper_sections_snap_to_one_lattice_and_report_it() {
    // 0.4925 mm = 16.53 dp → 17 layers, 0.985 mm = 33.05 dp → 33; both odd,
    // so the narrow duct centres in the wide one 8 layers in from each side.
    let s = built(&expansion_contraction_3d(1));
    let d = &s.domain;
    assert_eq!(d.segments[0].across(), (17, 17));
    assert_eq!(d.segments[1].across(), (33, 33));
    assert_eq!(d.segments[0].rows, (8, 25));
    assert_eq!(d.segments[0].layers, (8, 25));
    assert_eq!(d.segments[1].rows, (0, 33));
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("16.53 dp") && n.contains("17 layers")),
        "{:?}",
        s.notes
    );
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("33.05 dp") && n.contains("33 layers")),
        "{:?}",
        s.notes
    );
}

#[test]
fn centred_section_of_wrong_parity_takes_nearest_centrable_count() {
    let dp = 1e-5;
    // 9.3 dp would round to 9, an odd difference from the 20-layer envelope:
    // 10 is nearer than 8.
    let c = case(
        2,
        dp,
        &[
            seg(10.0 * dp, 9.3 * dp, 0.0),
            seg(10.0 * dp, 20.0 * dp, 0.0),
        ],
        Align::Centre,
        3,
        periodic(),
    );
    let s = built(&c);
    assert_eq!(s.domain.segments[0].rows, (5, 15));
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("s0") && n.contains("centre")),
        "{:?}",
        s.notes
    );
    // Bottom-aligned, nothing to centre: plain rounding.
    let mut b = c.clone();
    b.channel.align = Align::Bottom;
    assert_eq!(built(&b).domain.segments[0].rows, (0, 9));
    // 19.2 dp → 19 next to 20: growing to 20 would erase the step, so 18.
    let c = case(
        2,
        dp,
        &[
            seg(10.0 * dp, 19.2 * dp, 0.0),
            seg(10.0 * dp, 20.0 * dp, 0.0),
        ],
        Align::Centre,
        3,
        periodic(),
    );
    assert_eq!(built(&c).domain.segments[0].rows, (1, 19));
}

#[test]
fn junctions_snap_to_lattice_planes() {
    let dp = 1e-5;
    let c = case(
        2,
        dp,
        &[
            seg(10.4 * dp, 6.0 * dp, 0.0),
            seg(10.4 * dp, 12.0 * dp, 0.0),
        ],
        Align::Centre,
        2,
        inlet_outlet(0.0, 2, 2),
    );
    let s = built(&c);
    assert_eq!(s.domain.segments[0].columns, (0, 10));
    assert_eq!(s.domain.segments[1].columns, (10, 21));
    let snapped: Vec<_> = s.notes.iter().filter(|n| n.contains("built at")).collect();
    assert_eq!(snapped.len(), 2, "{:?}", s.notes);
    assert!(
        snapped[0].contains("10.40 dp") && snapped[1].contains("20.80 dp"),
        "{snapped:?}"
    );
}

// ---------------------------------------------------------------- errors

fn err(c: &Case) -> chan::geometry::GeometryError {
    match build(c) {
        Ok(_) => panic!("expected a geometry error"),
        Err(e) => e,
    }
}

#[test]
fn section_narrower_than_two_particles_points_at_the_segment() {
    let dp = 2.98e-5;
    let c = case(
        3,
        dp,
        &[
            seg(40.0 * dp, 0.985 * MM, 0.985 * MM),
            seg(40.0 * dp, 0.985 * MM, 0.04 * MM),
        ],
        Align::Centre,
        2,
        periodic(),
    );
    let e = err(&c);
    assert_eq!(e.span, Some(seg_span(1)));
    assert!(
        e.message.contains("`s1`") && e.message.contains("at least 2"),
        "{}",
        e.message
    );
    assert!(e.help.contains("spacing"), "{}", e.help);
}

#[test]
fn periodic_length_off_the_lattice_is_an_error_with_a_fix() {
    // 12 mm at dp = 2.98e-5 m is 402.68 dp.
    let dp = 2.98e-5;
    let c = case(
        3,
        dp,
        &[
            seg(6.0 * MM, 0.4925 * MM, 0.4925 * MM),
            seg(6.0 * MM, 0.985 * MM, 0.985 * MM),
        ],
        Align::Centre,
        5,
        periodic(),
    );
    let e = err(&c);
    assert_eq!(e.span, Some(seg_span(1)));
    assert!(e.message.contains("402.685 dp"), "{}", e.message);
    assert!(
        e.help.contains("402 dp") && e.help.contains("403 dp"),
        "{}",
        e.help
    );
    // The same channel with inlet/outlet is fine: the end snaps.
    let mut open = c.clone();
    open.x_boundary = inlet_outlet(0.0, 4, 4);
    assert!(build(&open).is_ok());
}

#[test]
fn segment_shorter_than_dp_is_an_error() {
    let dp = 1e-5;
    let c = case(
        2,
        dp,
        &[
            seg(10.0 * dp, 6.0 * dp, 0.0),
            seg(0.3 * dp, 12.0 * dp, 0.0),
            seg(10.0 * dp, 6.0 * dp, 0.0),
        ],
        Align::Centre,
        2,
        inlet_outlet(0.0, 2, 2),
    );
    let e = err(&c);
    assert_eq!(e.span, Some(seg_span(1)));
}

#[test]
fn impossible_centring_is_an_error_at_the_narrow_segment() {
    let dp = 1e-5;
    // 2 layers cannot centre in 3: 1 is too narrow, 3 is the envelope.
    let c = case(
        2,
        dp,
        &[seg(10.0 * dp, 3.0 * dp, 0.0), seg(10.0 * dp, 2.0 * dp, 0.0)],
        Align::Centre,
        2,
        periodic(),
    );
    let e = err(&c);
    assert_eq!(e.span, Some(seg_span(1)));
    assert!(e.message.contains("centred"), "{}", e.message);
    assert!(
        e.help.contains("spacing") && e.help.contains("bottom"),
        "{}",
        e.help
    );
    let mut b = c.clone();
    b.channel.align = Align::Bottom;
    assert!(build(&b).is_ok());
}

#[test]
fn probes_must_measure_inside_the_fluid() {
    let base = expansion_contraction_3d(1);
    let span = (7, 19);
    let x_narrow = 2.0 * MM;
    let x_wide = 6.0 * MM;
    let profile = |x: f64, along: Axis, through: Option<(Axis, f64)>| Probe::Profile {
        x,
        along,
        through,
        span,
    };
    let with = |p: Probe| {
        let mut c = base.clone();
        c.output.probes = vec![
            Probe::FlowRate {
                stations: vec![x_narrow, x_wide],
                span: (1, 2),
            },
            profile(x_wide, Axis::Z, Some((Axis::Y, 0.4925 * MM))),
            p,
        ];
        c
    };
    // Through the narrow duct's centre line: fine.
    assert!(build(&with(profile(
        x_narrow,
        Axis::Z,
        Some((Axis::Y, 0.49 * MM))
    )))
    .is_ok());
    // y = 0.2 mm is inside the narrow duct's wall (its fluid spans 0.24–0.75 mm).
    let e = err(&with(profile(x_narrow, Axis::Z, Some((Axis::Y, 0.2 * MM)))));
    assert_eq!(e.span, Some(span));
    assert!(
        e.message.contains("`s0`") && e.message.contains("wall"),
        "{}",
        e.message
    );
    assert!(e.help.contains("between"), "{}", e.help);
    // Outside the envelope in z.
    let e = err(&with(profile(x_wide, Axis::Y, Some((Axis::Z, 1.2 * MM)))));
    assert_eq!(e.span, Some(span));
    // A station beyond the channel's end.
    let e = err(&with(Probe::WallShear { x: 13.0 * MM, span }));
    assert_eq!(e.span, Some(span));
    assert!(e.message.contains("outside the channel"), "{}", e.message);
    let e = err(&with(Probe::FlowRate {
        stations: vec![1.0 * MM, -0.5 * MM],
        span,
    }));
    assert_eq!(e.span, Some(span));
}

#[test]
fn summary_lists_counts_and_sections() {
    let s = built(&expansion_contraction_3d(1));
    let k = s.counts();
    let text = s.summary();
    assert!(text.contains(&format!("{} particles", k.total())), "{text}");
    assert!(text.contains(&format!("{} wall", k.wall)), "{text}");
    assert!(
        text.contains("17 × 17 across") && text.contains("33 × 33 across"),
        "{text}"
    );
}

// ------------------------------------------------------------------- VTK

#[test]
fn vtp_round_trip_keeps_every_array() {
    let dp = 2e-5;
    let c = case(
        3,
        dp,
        &[
            seg(12.0 * dp, 6.0 * dp, 5.0 * dp),
            seg(7.0 * dp, 10.0 * dp, 9.0 * dp),
        ],
        Align::Bottom,
        2,
        inlet_outlet(3.4e-5, 3, 2),
    );
    let s = built(&c);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("particles.vtp");
    chan::io::vtk::write_particles(&path, &s).unwrap();
    let r = chan::io::vtk::read_particles(&path).unwrap();
    assert_eq!(r.pos, s.pos);
    assert_eq!(r.vel, s.vel);
    assert_eq!(r.density, s.density);
    assert_eq!(r.mass, s.mass);
    assert_eq!(r.kind, s.kind);
    assert_eq!(r.id, s.id);
    assert_eq!(r.segment, s.segment);
    assert!(r.kind.contains(&Kind::InletBuffer) && r.kind.contains(&Kind::OutletBuffer));
    // Atomic write: only the target is left in the directory.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("particles.vtp")]);
}

#[test]
fn frame_writer_takes_extra_arrays_and_rejects_bad_lengths() {
    use chan::io::vtk::{read_points, write_points, PointArray, Values};
    let s = built(&reference_cases().swap_remove(0).1);
    let pressure: Vec<f64> = (0..s.len()).map(|i| i as f64 * 0.25 - 3.0).collect();
    let force: Vec<[f64; 3]> = (0..s.len()).map(|i| [i as f64, -1e-9, 0.5]).collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame_0001.vtp");
    let mut arrays = chan::io::vtk::particle_arrays(&s);
    arrays.push(PointArray::new("pressure", Values::F64(&pressure)));
    arrays.push(PointArray::new("force", Values::Vec3(&force)));
    write_points(&path, &s.pos, &arrays).unwrap();
    let f = read_points(&path).unwrap();
    assert_eq!(f.points, s.pos);
    let names: Vec<&str> = f.arrays.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(
        names,
        ["kind", "velocity", "density", "mass", "id", "segment", "pressure", "force"]
    );
    assert_eq!(
        f.array("pressure")
            .unwrap()
            .data
            .cast_into::<f64>()
            .unwrap(),
        pressure
    );
    let fa = f.array("force").unwrap();
    assert_eq!(fa.num_comp, 3);
    assert_eq!(
        fa.data.cast_into::<f64>().unwrap(),
        force.iter().flatten().copied().collect::<Vec<_>>()
    );
    // A short array is refused and the existing file is left intact.
    let short = [1.0f64; 3];
    let bad = [PointArray::new("pressure", Values::F64(&short))];
    assert!(write_points(&path, &s.pos, &bad).is_err());
    assert_eq!(read_points(&path).unwrap(), f);
}

#[test]
fn pvd_collection_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let pvd = dir.path().join("run.pvd");
    let mut col = chan::io::vtk::Collection::new(&pvd);
    let times = [0.0, 0.1, 1.0 / 3.0, 2.5e-4];
    for (n, &t) in times.iter().enumerate() {
        col.push(t, &dir.path().join(format!("frame_{n:04}.vtp")))
            .unwrap();
        // Valid after every push.
        assert_eq!(chan::io::vtk::read_pvd(&pvd).unwrap().len(), n + 1);
    }
    let back = chan::io::vtk::read_pvd(&pvd).unwrap();
    assert_eq!(back, col.entries());
    assert_eq!(back[2], (1.0 / 3.0, "frame_0002.vtp".to_string()));
    let weird = [(1.5, "a&b \"c\".vtp".to_string())];
    chan::io::vtk::write_pvd(&pvd, &weird).unwrap();
    assert_eq!(chan::io::vtk::read_pvd(&pvd).unwrap(), weird);
    let text = std::fs::read_to_string(&pvd).unwrap();
    assert!(text.contains("type=\"Collection\""));
}

// -------------------------------------------------------- sanity of sets

#[test]
fn buffers_and_walls_get_segment_tags_clamped() {
    let dp = 1e-5;
    let c = case(
        2,
        dp,
        &[
            seg(10.0 * dp, 6.0 * dp, 0.0),
            seg(10.0 * dp, 10.0 * dp, 0.0),
        ],
        Align::Bottom,
        2,
        inlet_outlet(1e-5, 3, 3),
    );
    let s = built(&c);
    let tags: HashSet<(Kind, u16)> = s
        .kind
        .iter()
        .copied()
        .zip(s.segment.iter().copied())
        .collect();
    assert!(tags.contains(&(Kind::InletBuffer, 0)) && !tags.contains(&(Kind::InletBuffer, 1)));
    assert!(tags.contains(&(Kind::OutletBuffer, 1)) && !tags.contains(&(Kind::OutletBuffer, 0)));
    for (p, (&k, &sg)) in s.pos.iter().zip(s.kind.iter().zip(&s.segment)) {
        if k == Kind::Wall {
            let want = if p[0] < 10.0 * dp { 0 } else { 1 };
            assert_eq!(sg, want, "wall at {p:?}");
        }
    }
}

// -------------------------------------------------------------- examples

/// Each example against its paper N_p (Tables 1 and 3), read as
/// docs/particle-counts.md finds it: 2D counts fluid particles
/// only, 3D counts every particle (fluid, walls and buffers).
#[test]
fn example_counts_are_within_10_percent_of_the_papers_n_p() {
    let table = [
        ("plates2d_periodic", 10_000, false),
        ("plates2d_developing", 10_060, false),
        ("expansion2d", 10_340, false),
        ("expansion_contraction2d", 15_300, false),
        ("duct3d_periodic", 216_480, true),
        ("duct3d_developing", 308_788, true),
        ("expansion3d", 581_040, true),
        ("expansion_contraction3d", 897_334, true),
    ];
    let mut bad = Vec::new();
    for (name, n_p, all) in table {
        // The paper's 12 mm module holds about half its stated N_p under any
        // reading (docs/particle-counts.md); the example keeps
        // the stated geometry, so only its building is checked here.
        let exempt = name == "expansion_contraction3d";
        let path = format!("{}/examples/{name}.chan", env!("CARGO_MANIFEST_DIR"));
        let case = match chan::lang::check::load_case(&path) {
            Ok(c) => c,
            Err(e) => {
                bad.push(format!("{name}: does not load: {e}"));
                continue;
            }
        };
        let set = match build(&case) {
            Ok(s) => s,
            Err(e) => {
                bad.push(format!(
                    "{name}: does not build: {} ({})",
                    e.message, e.help
                ));
                continue;
            }
        };
        let k = set.counts();
        let n = if all { k.total() } else { k.fluid };
        let rel = n as f64 / n_p as f64 - 1.0;
        if rel.abs() > 0.10 && !exempt {
            bad.push(format!(
                "{name}: {n} {} vs the paper's {n_p} ({:+.1}%)",
                if all { "particles" } else { "fluid particles" },
                rel * 100.0
            ));
        }
    }
    assert!(bad.is_empty(), "\n{}", bad.join("\n"));
}

// ------------------------------------------------------------ as built

#[test]
fn sections_as_built_are_the_layers_the_fill_laid() {
    // 3D widths are always centred: 21 layers and 10 differ by an odd
    // number, so the narrow segment is built 11 wide (a plain round() of
    // 1 mm / 0.1 mm would say 10); the heights, 10 and 10, stay.
    let dp = 1e-4;
    let c = case(
        3,
        dp,
        &[
            seg(1.0 * MM, 2.1 * MM, 1.0 * MM),
            seg(1.0 * MM, 1.0 * MM, 1.0 * MM),
        ],
        Align::Centre,
        3,
        periodic(),
    );
    let s = built(&c);
    let rows: HashSet<u64> = s
        .pos
        .iter()
        .zip(&s.kind)
        .zip(&s.segment)
        .filter(|((_, &k), &seg)| k == Kind::Fluid && seg == 1)
        .map(|((p, _), _)| p[1].to_bits())
        .collect();
    assert_eq!(rows.len(), 11);
    let narrow = chan::case::Section::Rect {
        width: 11.0 * dp,
        height: 10.0 * dp,
    };
    assert_eq!(s.domain.section(1), narrow);
    let as_built = chan::geometry::as_built(&c).unwrap();
    assert_eq!(as_built.channel.segments[1].section, narrow);
    assert_eq!(as_built.channel.segments[0].section, s.domain.section(0));
    assert!(
        s.notes.iter().any(|n| n.contains("would not centre")),
        "{:?}",
        s.notes
    );
}

/// A flow-rate station averages the fluid within the filter's reach either
/// side of it: with an inlet or outlet, a station nearer an end than that
/// would read the buffer's missing fluid as a low flow rate, so it is
/// refused with the range that works.
#[test]
fn flow_rate_stations_keep_a_filter_reach_from_open_ends() {
    let dp = 2e-5;
    let mut c = case(
        2,
        dp,
        &[seg(60.0 * dp, 10.0 * dp, 10.0 * dp)],
        Align::Bottom,
        2,
        inlet_outlet(3.4e-5, 3, 3),
    );
    let span = (3, 9);
    let reach = chan::geometry::FLUX_REACH * dp;
    let with = |x: f64| {
        let mut c = c.clone();
        c.output.probes = vec![Probe::FlowRate {
            stations: vec![30.0 * dp, x],
            span,
        }];
        c
    };
    let (x0, x1) = built(&with(30.0 * dp)).domain.channel_x();
    assert!(build(&with(x0 + reach + 0.1 * dp)).is_ok());
    assert!(build(&with(x1 - reach - 0.1 * dp)).is_ok());
    for x in [x0 + 0.5 * dp, x1 - reach + 0.1 * dp] {
        let e = err(&with(x));
        assert_eq!(e.span, Some(span));
        assert!(e.message.contains("of the channel's end"), "{}", e.message);
        assert!(e.help.contains("between"), "{}", e.help);
    }
    // Periodic: no end, any station inside the module.
    c.x_boundary = periodic();
    c.body_force = 1e-3;
    c.output.probes = vec![Probe::FlowRate {
        stations: vec![0.5 * dp],
        span,
    }];
    assert!(build(&c).is_ok());
}
