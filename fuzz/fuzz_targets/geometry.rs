//! Cases that check clean: building their particles (and each sweep point's)
//! must not panic or abort, must give a set whose counts, ids and positions
//! hold together, or a geometry error that points inside the text.
//!
//! The work is capped: a case whose particle count, bounded from the case
//! alone, exceeds `MAX_PARTICLES` is not built, so an iteration stays in the
//! milliseconds. (A case that big is what the size estimate of `chan check`
//! is for; this target is about the geometry of small ones.)
#![no_main]

use chan::case::{Case, XBoundary};
use libfuzzer_sys::fuzz_target;

const MAX_PARTICLES: f64 = 1e5;

/// An upper bound on the particles `geometry::build` makes: the lattice of
/// the channel's bounding box with its wall layers on every side and its
/// buffers, counted in f64 so that no size overflows.
fn particle_bound(case: &Case) -> f64 {
    let dp = case.particles.spacing;
    let walls = case.channel.wall_layers as f64;
    let buffers = match &case.x_boundary {
        XBoundary::InletOutlet { inlet, outlet } => {
            (inlet.buffer_layers + outlet.buffer_layers) as f64
        }
        XBoundary::Periodic => 0.0,
    };
    let (w, h) = case.envelope();
    let nx = (case.length() / dp).ceil() + buffers + 2.0 * walls + 2.0;
    let ny = (w / dp).ceil() + 2.0 * walls + 2.0;
    let nz = if case.dim == 3 {
        (h / dp).ceil() + 2.0 * walls + 2.0
    } else {
        1.0
    };
    nx * ny * nz
}

fn build(case: &Case, text_len: usize) {
    let _ = chan::app::summary::case_summary(case);
    let steps = chan::lang::check::plausible::expected_steps(case);
    assert!(!steps.is_nan(), "the step estimate is NaN");
    let bound = particle_bound(case);
    if !(bound <= MAX_PARTICLES) {
        return;
    }
    let _ = chan::geometry::runnable(case);
    // The plan (what `chan check` counts without building) and the build
    // must agree: on success the counts per kind, on failure the refusal.
    let planned = chan::geometry::plan(case);
    match chan::geometry::build(case) {
        Ok(set) => {
            let n = set.len();
            assert!(n as f64 <= bound, "{n} particles, bound {bound}");
            assert_eq!(set.counts().total(), n);
            let plan = planned.expect("the build succeeded where the plan refused");
            assert_eq!(plan.counts, set.counts(), "plan and build counts differ");
            assert_eq!(set.vel.len(), n);
            assert_eq!(set.density.len(), n);
            assert_eq!(set.mass.len(), n);
            assert_eq!(set.id.len(), n);
            assert_eq!(set.segment.len(), n);
            let mut ids = set.id.clone();
            ids.sort_unstable();
            ids.dedup();
            assert_eq!(ids.len(), n, "ids repeat");
            for p in &set.pos {
                assert!(p.iter().all(|x| x.is_finite()), "position {p:?}");
            }
            assert!(set.mass.iter().all(|m| m.is_finite() && *m > 0.0));
            let _ = set.summary();
        }
        Err(e) => {
            assert!(planned.is_err(), "the build refused what the plan passed: {}", e.message);
            if let Some((a, b)) = e.span {
                assert!(a <= b && b <= text_len, "geometry span {a}..{b}");
            }
            assert!(!e.message.is_empty());
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let (text, checked) = chan::lang::check::check_bytes(data);
    let Some(case) = checked.case else {
        return;
    };
    build(&case, text.len());
    if let Some(sweep) = &case.sweep {
        for &v in &sweep.values {
            build(&chan::geometry::sweep_point(&case, sweep.param, v).0, text.len());
        }
    }
});
