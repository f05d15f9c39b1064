//! Fill rate of the geometry compiler on the paper's 3D periodic
//! expansion/contraction case (dp = 2.98e-5 m, 5 wall layers).
//!
//! Run: `cargo bench --bench fill`. Prints particles/second, best of several
//! builds, for the 12 mm module and for two modules back to back (the size of
//! the paper's 897,334-particle run), and for comparison the rate of one parry
//! `contains_point` per lattice site, the cost a per-site inside test would add.

#[path = "../tests/support/mod.rs"]
mod support;

use chan::geometry::{build, parry_point};
use parry3d::math::Isometry;
use parry3d::query::PointQuery;
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// (best, first) time of `runs` calls, and the last result. The first call
/// pays the page faults of fresh memory; later ones reuse freed pages.
fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, Duration, T) {
    let mut best = Duration::MAX;
    let mut first = None;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let out = std::hint::black_box(f());
        let dt = t.elapsed();
        best = best.min(dt);
        first.get_or_insert(dt);
        last = Some(out);
    }
    (best, first.unwrap_or(best), last.expect("at least one run"))
}

fn main() {
    println!("rayon threads: {}", rayon::current_num_threads());
    for modules in [1, 2] {
        let case = support::expansion_contraction_3d(modules);
        let (t, first, set) = best_of(7, || build(&case).expect("the paper case builds"));
        let k = set.counts();
        let rate = |t: Duration| k.total() as f64 / t.as_secs_f64() / 1e6;
        println!(
            "{modules} module(s): {} particles ({} fluid, {} wall): best {:.1} ms = {:.2} M particles/s \
             (first run {:.1} ms = {:.2} M/s)",
            k.total(),
            k.fluid,
            k.wall,
            t.as_secs_f64() * 1e3,
            rate(t),
            first.as_secs_f64() * 1e3,
            rate(first)
        );
        if modules == 1 {
            let shape = set.domain.fluid_shape(true);
            let id = Isometry::identity();
            let (t, _, inside) = best_of(3, || {
                set.pos
                    .par_iter()
                    .filter(|&&p| shape.contains_point(&id, &parry_point(p)))
                    .count()
            });
            assert_eq!(inside, k.fluid, "parry agrees with the fill");
            println!(
                "  parry contains_point on every particle: {:.1} ms ({:.2} M queries/s)",
                t.as_secs_f64() * 1e3,
                set.len() as f64 / t.as_secs_f64() / 1e6
            );
        }
    }
}
