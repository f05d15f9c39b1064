//! Inlet/outlet accuracy at CI-sized resolutions: developing flow and sudden
//! expansions in 2D and 3D, and the particle count over a long run.
//!
//! Averages are taken over whole column passages (dp/V: the time the inlet
//! takes to feed one lattice layer), the period at which the inflow arrives.

mod support;
use chan::case::Axis;
use chan::engine::{cpu::CpuBackend, Backend, Params, State};
use chan::geometry::{self, Domain, Kind};
use chan::run::probes::{flow_rate, Profile, ProfileProbe};
use support::checked_case as case;

struct Sim {
    b: CpuBackend,
    d: Domain,
    /// Inflow V·A of the built inlet section.
    q_in: f64,
    /// Time one lattice layer takes to enter.
    period: f64,
    /// The deepest a fluid particle's centre went past a wall surface:
    /// (depth, id, position).
    deepest: (f64, u32, [f64; 3]),
}

/// How far p is outside the fluid region (0 inside): the distance to the
/// nearest fluid box.
fn depth_in_wall(d: &Domain, p: [f64; 3]) -> f64 {
    d.regions()
        .map(|r| {
            let out = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
            let dx = out(p[0], r.x.0, r.x.1);
            let dy = out(p[1], r.y.0, r.y.1);
            let dz = if d.dim == 3 {
                out(p[2], r.z.0, r.z.1)
            } else {
                0.0
            };
            (dx * dx + dy * dy + dz * dz).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The odd-even (checkerboard) part of a 2D pressure field: the rms over
/// fluid particles of p minus the mean of its four lattice neighbours
/// (found by rounding positions to the dp lattice; particles without all
/// four are skipped), over the rms of p about its mean. A smooth field
/// gives ~0; a checkerboard of amplitude a on a smooth field gives ~2a/sd.
fn odd_even(s: &State, dp: f64) -> f64 {
    use std::collections::HashMap;
    let fluid: Vec<usize> = (0..s.len()).filter(|&i| s.kind[i] == Kind::Fluid).collect();
    let key = |i: usize| {
        (
            (s.pos[i][0] / dp).round() as i64,
            (s.pos[i][1] / dp).round() as i64,
        )
    };
    let at: HashMap<(i64, i64), usize> = fluid.iter().map(|&i| (key(i), i)).collect();
    let (mut sum2, mut n) = (0.0, 0usize);
    for &i in &fluid {
        let (x, y) = key(i);
        let nb: Vec<f64> = [(x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)]
            .iter()
            .filter_map(|k| at.get(k).map(|&j| s.pressure[j]))
            .collect();
        if nb.len() == 4 {
            let d = s.pressure[i] - nb.iter().sum::<f64>() / 4.0;
            sum2 += d * d;
            n += 1;
        }
    }
    let mean = fluid.iter().map(|&i| s.pressure[i]).sum::<f64>() / fluid.len() as f64;
    let var = fluid
        .iter()
        .map(|&i| (s.pressure[i] - mean).powi(2))
        .sum::<f64>()
        / fluid.len() as f64;
    (sum2 / n as f64).sqrt() / var.sqrt()
}

/// What a window of the run measured.
struct Window {
    /// Mean flow rate per station.
    q: Vec<f64>,
    profiles: Vec<Profile>,
}

impl Sim {
    fn new(src: &str) -> Sim {
        let c = case(src);
        let set = geometry::build(&c).unwrap();
        let d = set.domain.clone();
        let p = Params::new(&c, &set.domain);
        let v = p.inflow.unwrap();
        let inlet = d.segments.first().unwrap();
        let area = if d.dim == 2 {
            inlet.y.1 - inlet.y.0
        } else {
            (inlet.y.1 - inlet.y.0) * (inlet.z.1 - inlet.z.0)
        };
        Sim {
            q_in: v * area,
            period: d.dp / v,
            deepest: (0.0, 0, [0.0; 3]),
            b: CpuBackend::new(p, d.clone(), State::from_particles(&set), 0),
            d,
        }
    }

    /// Step to `t0`, then average over `periods` column passages; every
    /// tenth step, record how deep any fluid particle is inside a wall.
    fn run(
        &mut self,
        t0: f64,
        periods: f64,
        stations: &[f64],
        lines: &mut [ProfileProbe],
    ) -> Window {
        let t1 = t0 + periods * self.period;
        let mut q = vec![0.0; stations.len()];
        let mut w = 0.0;
        while self.b.state().time < t1 {
            let dt = self.b.step().unwrap_or_else(|f| panic!("{f}")).dt;
            let s = self.b.state();
            if s.step.is_multiple_of(10) {
                for i in 0..s.len() {
                    if s.kind[i] == Kind::Fluid {
                        let depth = depth_in_wall(&self.d, s.pos[i]);
                        if depth > self.deepest.0 {
                            self.deepest = (depth, s.id[i], s.pos[i]);
                        }
                    }
                }
            }
            if s.time > t0 {
                for (k, &x) in stations.iter().enumerate() {
                    q[k] += dt * flow_rate(&self.d, s, x);
                }
                w += dt;
                for l in lines.iter_mut() {
                    l.sample(&self.d, s, dt);
                }
            }
        }
        Window {
            q: q.iter().map(|v| v / w).collect(),
            profiles: lines.iter_mut().map(|l| l.take(&self.d)).collect(),
        }
    }
}

/// Developing flow between plates, 20 particles across, Re = 2: past the
/// entrance length (~0.7 gap) the profile is Poiseuille's for the inflow, and
/// every station carries the inflow. Measured: stations −0.07/−0.08/−0.08%
/// (+0.32/+0.15/+0.03% while the shift still carried fluid downstream of
/// the inlet); profile within 0.48% of u_max at 1.5 gaps from the inlet,
/// 0.43% at 2 gaps, where it is asserted (1.6/1.4% without the shifting:
/// the near-wall rows were disordered where the plug inflow met the wall).
#[test]
fn developing_plates_reach_poiseuille_and_carry_the_inflow() {
    let mut sim = Sim::new(
        "case dev
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 1.2 mm  gap 0.4 mm }  walls 4 layers }
inlet  { velocity 5e-3 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
time { end 1 s }
",
    );
    let stations = [0.4e-3, 0.6e-3, 0.8e-3];
    let mut lines = [
        ProfileProbe::new(&sim.d, 0.6e-3, Axis::Y, None),
        ProfileProbe::new(&sim.d, 0.8e-3, Axis::Y, None),
    ];
    let win = sim.run(0.1, 25.0, &stations, &mut lines);
    let mut errors = Vec::new();
    for (x, q) in stations.iter().zip(&win.q) {
        let e = q / sim.q_in - 1.0;
        eprintln!("Q at x = {x:e}: {:+.3}%", 100.0 * e);
        errors.push(e);
    }
    let seg = &sim.d.segments[0];
    let gap = seg.y.1 - seg.y.0;
    let u_max = 1.5 * sim.q_in / gap;
    // Each bin's u against Poiseuille at the bin's mean position.
    let off = |p: &Profile| {
        p.coord
            .iter()
            .zip(&p.u)
            .map(|(y, u)| {
                let s = (y - seg.y.0) / gap;
                (u - 4.0 * u_max * s * (1.0 - s)).abs() / u_max
            })
            .fold(0.0f64, f64::max)
    };
    let (near, worst) = (off(&win.profiles[0]), off(&win.profiles[1]));
    eprintln!(
        "profile off Poiseuille by {:.3}% of u_max at x = 0.6 mm, {:.3}% at 0.8 mm",
        100.0 * near,
        100.0 * worst
    );
    for (x, e) in stations.iter().zip(&errors) {
        assert!(e.abs() < 0.01, "flow rate at x = {x} off by {e}");
    }
    assert!(worst < 0.02, "profile off Poiseuille by {worst} of u_max");
}

/// Sudden expansion 1:2 (gap 0.2 mm → 0.4 mm, centred), Re = 2 in the
/// narrow part: the flow rate is the same before and after the step, the
/// corners behind the step recirculate, and no fluid enters a wall (checked
/// every 10 steps by `Sim::run`). With the examples' density diffusion
/// (δ = 0.1) the pressure carries no odd-even pattern. Measured: stations
/// −0.005/+0.030/+0.068%, odd-even part 0.043 of the pressure's rms (the
/// run stops when the stations are steady, so the filter sets the frame it
/// ends on: 0.046 measured earlier; the hat's stations read
/// +0.009/+0.016/+0.041%); without
/// diffusion, hat, +0.06/+0.13/+0.21% and 0.51 (the checkerboard of
/// docs/physics.md, "Density diffusion"); no fluid particle went past a
/// wall surface. The sound speed keeps the viscous drop at 1% of ρ0c²
/// (auto: 0.2%, 2.2× more steps); conservation does not depend on it.
#[test]
fn sudden_expansion_2d_conserves_the_flow_and_recirculates() {
    let mut sim = Sim::new(
        "case exp2
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel {
  segment narrow { length 0.4 mm  gap 0.2 mm }
  segment wide   { length 1.0 mm  gap 0.4 mm }
  align centre
  walls 4 layers
}
inlet  { velocity 1e-2 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
physics { sound 0.5 m/s  diffusion 0.1 }
time { end 1 s }
",
    );
    let stations = [0.2e-3, 0.8e-3, 1.1e-3];
    // Half a spacing behind the step: the hat spans the first column.
    let mut lines = [ProfileProbe::new(&sim.d, 0.41e-3, Axis::Y, None)];
    let win = sim.run(0.05, 50.0, &stations, &mut lines);
    let mut errors = Vec::new();
    for (x, q) in stations.iter().zip(&win.q) {
        let e = q / sim.q_in - 1.0;
        eprintln!("Q at x = {x:e}: {:+.3}%", 100.0 * e);
        errors.push(e);
    }
    let p = &win.profiles[0];
    let narrow = &sim.d.segments[0];
    for (y, u) in p.coord.iter().zip(&p.u) {
        eprintln!("  behind the step y = {y:.3e}: u = {u:.3e}");
    }
    // No fluid particle reaches the walls' first layer (half a spacing
    // behind the surface), where it would sit among the wall particles.
    let (depth, id, at) = sim.deepest;
    eprintln!(
        "deepest into a wall: {:.3} dp (particle {id} at {at:?})",
        depth / sim.d.dp
    );
    assert!(
        depth < 0.5 * sim.d.dp,
        "particle {id} {depth:e} m into a wall at {at:?}"
    );
    // The bins next to each wall of the wide part, behind the step.
    let first = p.u[0];
    let last = *p.u.last().unwrap();
    assert!(p.coord[0] < narrow.y.0 && *p.coord.last().unwrap() > narrow.y.1);
    for (x, e) in stations.iter().zip(&errors) {
        assert!(e.abs() < 0.01, "flow rate at x = {x} off by {e}");
    }
    assert!(
        first < 0.0 && last < 0.0,
        "no recirculation behind the step: u = {first:e}, {last:e} next to the walls"
    );
    let oe = odd_even(sim.b.state(), sim.d.dp);
    eprintln!("odd-even pressure: {oe:.3} of its rms");
    assert!(
        oe < 0.15,
        "odd-even pressure noise {oe:.3} of the pressure's rms"
    );
}

/// A developing square duct, 10 particles across, Re = 2: the mean velocity
/// in the developed part (0.25, 0.35 mm) is the inlet's within 1.5%, and
/// within 1% at 0.12–0.15 mm, where the packing still changes along x. This
/// is the cross section of the 3D expansion's narrow part (whose own test
/// is a validation run): there a shift with a streamwise mean carried the
/// particles upstream of u, and stations at 0.05–0.15 mm read
/// +1.45/+1.41/+1.33% (+1.05/+0.81% further on). Measured with the
/// tapered Gaussian filter: +0.04/+0.15% and +0.66/+0.86% (the first
/// Gaussian: +0.06/+0.16%; with the hat, at
/// 0.05/0.1/0.15 mm: −0.09/−0.51/−0.07% and +0.63/+0.77%; mass flux, the SPH
/// volumes read ~0.3% less, the density being above ρ0 there).
#[test]
fn developing_duct_3d_keeps_the_mean_velocity() {
    let mut sim = Sim::new(
        "case dev3
dimensions 3
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.5 mm  square 0.2 mm }  walls 4 layers }
inlet  { velocity 1e-2 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
physics { sound 0.5 m/s }
time { end 1 s }
",
    );
    // The first station is the flow-rate filter's reach (6 dp) from the
    // inlet: nearer, the filter would count the buffer's missing fluid.
    let stations = [0.12e-3, 0.15e-3, 0.25e-3, 0.35e-3];
    let win = sim.run(0.01, 10.0, &stations, &mut []);
    for (x, q) in stations.iter().zip(&win.q) {
        let e = q / sim.q_in - 1.0;
        eprintln!("mean velocity at x = {x:e}: {:+.3}%", 100.0 * e);
        let tol = if *x < 0.2e-3 { 0.01 } else { 0.015 };
        assert!(e.abs() < tol, "mean velocity at x = {x} off by {e}");
    }
}

/// A sudden expansion of a square duct (0.2 mm → 0.4 mm, 10 → 20 across):
/// the flow rates before and after the step are equal.
///
/// Measured over 10 column passages after 0.06 s: −0.31% before and +0.19%
/// after the step (of the inflow), after/before +0.49%. Before the shift's
/// streamwise mean was removed per slab (physics/shifting.rs) it carried
/// the particles upstream in the narrow part (they ran 1–2% slower than u)
/// and this read −0.96% (+3.3% without any shifting). The run takes ~18 min
/// on 2 cores: at the coarsest resolution `chan check` accepts (10 across)
/// it does not fit the suite's budget, so it is a validation run outside
/// the default one. Run it with
/// `cargo test --release --test inflow -- --ignored`.
#[test]
#[ignore = "~18 min on 2 cores (a validation run): +0.49% against 1%"]
fn sudden_expansion_3d_conserves_the_flow() {
    let mut sim = Sim::new(
        "case exp3
dimensions 3
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel {
  segment narrow { length 0.2 mm  square 0.2 mm }
  segment wide   { length 0.4 mm  square 0.4 mm }
  align centre
  walls 4 layers
}
inlet  { velocity 1e-2 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
physics { sound 0.5 m/s }
time { end 1 s }
",
    );
    let stations = [0.1e-3, 0.45e-3];
    let win = sim.run(0.06, 10.0, &stations, &mut []);
    let e = win.q[1] / win.q[0] - 1.0;
    eprintln!(
        "Q before/after the step: {:+.3}% / {:+.3}% of the inflow; after/before − 1 = {:+.3}%",
        100.0 * (win.q[0] / sim.q_in - 1.0),
        100.0 * (win.q[1] / sim.q_in - 1.0),
        100.0 * e
    );
    assert!(
        e.abs() < 0.01,
        "flow rates before and after the step differ by {e}"
    );
}

/// A run of ten times the time the steady monitor needed keeps the fluid
/// count at its initial value within 0.5%: no draining, no piling up, and
/// the stations carry the inflow, with the examples' density diffusion.
/// Measured: steady at 1.2 s (0.81 s under the single-sample steady test
/// before the window means), and to 12 s the count per passage stays
/// within 0.224% of 600 (0.255% at an earlier commit; 0.25% without diffusion; without the shifting of
/// physics/shifting.rs it drained by 3.3%: a void next to the walls just
/// downstream of the inlet, where the plug inflow meets the no-slip wall;
/// before that shifting, δ = 0.1 piled the fluid up there instead).
/// The count is averaged over
/// each column passage, since a whole inlet layer enters at once (a
/// sawtooth of one layer, 20 of 600 particles here). The steady tolerance
/// (1%) is above the flow rate's scatter over the monitor's chunks (which a
/// tighter one would wait on by chance). The stations read +0.144/+0.005/
/// +0.056% over the run after steady (+0.094/+0.023/+0.050% with the hat
/// filter; +0.03/+0.01/+0.07% without diffusion, hat, measured to 8.1 s).
/// ~4 min on 2 cores.
#[test]
fn ten_times_the_time_to_steady_keeps_the_particle_count() {
    use chan::run::Outcome;
    let c = case(
        "case long
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.6 mm  gap 0.4 mm }  walls 4 layers }
inlet  { velocity 1e-4 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
physics { diffusion 0.1 }
time { end 5 s  steady 1e-2 }
output { flowrate at x = 0.3 mm }
",
    );
    let set = geometry::build(&c).unwrap();
    let n0 = set.count(Kind::Fluid);
    let dir = tempfile::tempdir().unwrap();
    let (mut b, r) = support::run_on_cpu(&c, &set, dir.path());
    let params = Params::new(&c, &set.domain);
    let period = set.domain.dp / params.inflow.unwrap();
    assert!(
        matches!(r.outcome, Outcome::Steady { .. }),
        "{:?}",
        r.outcome
    );
    let t_steady = r.time;
    let (mut sum, mut w, mut next) = (0.0, 0.0, b.state().time + period);
    let mut worst = 0.0f64;
    let stations = [0.1e-3, 0.3e-3, 0.5e-3];
    let (mut q, mut qw) = ([0.0; 3], 0.0);
    while b.state().time < 10.0 * t_steady {
        let dt = b.step().unwrap_or_else(|f| panic!("{f}")).dt;
        let s = b.state();
        for (k, &x) in stations.iter().enumerate() {
            q[k] += dt * flow_rate(&set.domain, s, x);
        }
        qw += dt;
        let fluid = s.kind.iter().filter(|&&k| k == Kind::Fluid).count();
        sum += fluid as f64 * dt;
        w += dt;
        if s.time >= next {
            next += period;
            worst = worst.max((sum / w / n0 as f64 - 1.0).abs());
            sum = 0.0;
            w = 0.0;
        }
    }
    eprintln!(
        "steady at t = {t_steady:.4} s; to {:.4} s the fluid count (per passage) stayed within {:.3}% of {n0}",
        b.state().time,
        100.0 * worst
    );
    assert!(worst < 0.005, "fluid count drifted by {worst} of {n0}");
    // In so slow a flow (c0 ≈ 470 V) an unchecked streamwise shift is
    // large against u: the stations read +2.4 / +1.5 / +0.3% before its
    // mean over each slab was removed (physics/shifting.rs).
    let inlet = set.domain.segments.first().unwrap();
    let q_in = params.inflow.unwrap() * (inlet.y.1 - inlet.y.0);
    for (x, q) in stations.iter().zip(q) {
        let e = q / qw / q_in - 1.0;
        eprintln!(
            "Q at x = {x:e} over the run after steady: {:+.3}%",
            100.0 * e
        );
        assert!(e.abs() < 0.01, "flow rate at x = {x} off by {e}");
    }
}
