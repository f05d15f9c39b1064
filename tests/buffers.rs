//! Inlet/outlet buffer zones (first cut): what is exact by construction is
//! asserted exactly; the accuracy targets of the buffers' issue come with it.

use chan::engine::{cpu::CpuBackend, Backend, Params, State};
use chan::geometry::{self, Kind};

fn developing() -> chan::case::Case {
    let src = "case dev
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 1.2 mm  gap 0.3 mm }  walls 4 layers }
inlet  { velocity 2e-4 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
time { end 1 s }
";
    let c = chan::lang::check::check_source(src);
    assert!(!c.has_errors(), "{:#?}", c.diagnostics);
    c.case.unwrap()
}

/// Particles enter at exactly ρ0·V·A, every one is accounted for, the fluid
/// count stays put, and the density next to the inlet stays within 0.5%
/// (measured: 0.43%, at the wall corners where the plug inflow meets the
/// no-slip wall; 0.41% without the shifting, which would drain the channel).
#[test]
fn buffers_conserve_particles_and_keep_the_inlet_density() {
    let case = developing();
    let set = geometry::build(&case).unwrap();
    let n_fluid = set.count(Kind::Fluid);
    let d = set.domain.clone();
    let mut b = CpuBackend::new(
        Params::new(&case, &set.domain),
        d.clone(),
        State::from_particles(&set),
        0,
    );
    let inlet_x = d.inlet_x.unwrap();
    let mut worst_inlet_density = 0.0f64;
    while b.state().time < 0.6 {
        b.step().unwrap_or_else(|f| panic!("{f}"));
        let s = b.state();
        if s.time > 0.1 {
            for i in 0..s.len() {
                if s.kind[i] == Kind::Fluid && (s.pos[i][0] - inlet_x).abs() < 2.0 * d.dp {
                    let dev = (s.drho[i] / d.rho0).abs();
                    worst_inlet_density = worst_inlet_density.max(dev);
                }
            }
        }
    }
    let e = b.exchange().unwrap();
    let s = b.state();
    let fluid = s.kind.iter().filter(|&&k| k == Kind::Fluid).count();
    // 15 rows enter at V/dp each: the inflow is exact to a layer.
    let rows = 15.0;
    let expected = rows * 2e-4 * s.time / d.dp;
    assert!(
        (e.entered as f64 - expected).abs() <= rows,
        "entered {} vs {expected}",
        e.entered
    );
    assert_eq!(
        e.created, e.entered,
        "each particle that enters is replaced"
    );
    assert_eq!(
        e.entered as i64 - e.left as i64,
        fluid as i64 - n_fluid as i64,
        "mass balance in particle counts"
    );
    assert!(
        (fluid as f64 / n_fluid as f64 - 1.0).abs() < 0.005,
        "fluid {n_fluid} → {fluid}"
    );
    eprintln!("worst density within 2 dp of the inlet: {worst_inlet_density:.5}");
    assert!(
        worst_inlet_density < 0.005,
        "density next to the inlet off by {worst_inlet_density}"
    );
    // Ids stay unique.
    let mut ids = s.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), s.len());
}

/// The summation density's reference is right: on the initial lattice every
/// fluid particle's kernel sum, walls and buffers included, equals the
/// perfect-lattice sum the relaxation normalises by, so a particle at rest
/// on the lattice relaxes toward ρ0 exactly, also next to walls and planes.
#[test]
fn the_initial_lattice_is_at_the_summation_reference() {
    let case = developing();
    let set = geometry::build(&case).unwrap();
    let p = Params::new(&case, &set.domain);
    let lattice = p.lattice_sum;
    let mut b = CpuBackend::new(p, set.domain.clone(), State::from_particles(&set), 0);
    let r = b.evaluate_rates();
    let s = b.state();
    let mut worst = 0.0f64;
    let mut fluid = 0;
    for k in 0..s.len() {
        if s.kind[k] == Kind::Fluid {
            fluid += 1;
            worst = worst.max((r.shift[k][3] / lattice - 1.0).abs());
        }
    }
    assert!(fluid > 0);
    assert!(worst < 1e-9, "kernel sums off the lattice's by {worst:e}");
}
