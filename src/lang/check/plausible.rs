//! Plausibility: values each of which the checker accepts on its own, but
//! whose physics makes the run pointless or impossible (a time step of
//! 1e-35 s, Mach 1e5, a kernel that reaches no neighbour, an outlet pressure
//! the equation of state cannot hold, ...). Each diagnostic says what is
//! wrong with the physics and gives, computed for this case, a value that
//! would pass. The thresholds are stated in docs/language.md
//! ("Plausibility").
//!
//! The sound speed and the time step come from the engine's own functions
//! ([`crate::numerics::sound_speed`], [`crate::physics::timestep::dt`]), so what is checked here is what the
//! run will use.

use crate::case::{Case, SoundSpeed, Span, XBoundary};
use crate::estimate::{self, StepLimit};
use crate::io::format::num;
use crate::lang::diagnostic::Diagnostic;

/// Where the items this module judges were written; None where the case
/// left them at their default.
#[derive(Debug, Clone, Default)]
pub struct Spans {
    pub force: Option<Span>,
    pub velocity: Option<Span>,
    pub sound: Option<Span>,
    pub smoothing: Option<Span>,
    pub pressure: Option<Span>,
    pub inlet_buffer: Option<Span>,
    pub outlet_buffer: Option<Span>,
    /// The `steady` keyword, its tolerance and its window.
    pub steady: Option<Span>,
    pub steady_tol: Option<Span>,
    pub steady_window: Option<Span>,
    pub vtk: Option<Span>,
    /// Fallback for what has no span of its own: the `time` block's head.
    pub time: Span,
}

/// A run longer than this many steps is refused where the sound speed (or
/// the force) is what makes the step short: ~1e7 steps is days of CPU time
/// for the smallest cases. Where the viscous limit binds the same count is
/// only warned of (`chan::many_steps`, src/check/feasible.rs).
pub const MAX_STEPS: f64 = estimate::MANY_STEPS;
/// Weakly compressible SPH keeps density variations ~Mach² below 1% only at
/// Mach ≤ 0.1 (the automatic sound speed's own rule).
pub const MAX_MACH: f64 = 0.1;
/// Kernel support in dp: at or below 1 no neighbour lies inside 2h (a
/// particle's sums hold only itself); below 2 only the first ring does.
pub const SUPPORT_NONE: f64 = 1.0;
pub const SUPPORT_FEW: f64 = 2.0;
/// Above this many dp the kernel smooths over several particles' worth of
/// the profile and every step costs (2h/dp)^dim pair evaluations a particle.
pub const SUPPORT_WIDE: f64 = 6.0;
/// The smoothing coefficient a case gets when it gives none.
pub const DEFAULT_SMOOTHING: f64 = 1.0;
/// Density held within this fraction of ρ0 at the outlet: a warning above
/// 1%, an error above 10%.
pub const OUTLET_DENSITY_WARN: f64 = 0.01;
pub const OUTLET_DENSITY_ERROR: f64 = 0.1;
/// A steady tolerance (relative change over the window) at or above 1 passes
/// at the first window whatever the flow does; above 1% it stops a flow that
/// is still changing.
pub const STEADY_TOL_ERROR: f64 = 1.0;
pub const STEADY_TOL_WARN: f64 = 0.01;
/// The tolerance the examples use.
pub const STEADY_TOL_USUAL: f64 = 1e-4;

/// Everything implausible in `case`.
pub fn check(case: &Case, spans: &Spans) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let support = 2.0 * case.smoothing_length() / case.particles.spacing;
    smoothing(case, spans, support, &mut out);
    // A kernel that reaches no neighbour makes every estimate below moot.
    if support > SUPPORT_NONE {
        steps(case, spans, &mut out);
        mach(case, spans, &mut out);
        outlet(case, spans, &mut out);
        vtk(case, spans, &mut out);
    }
    steady(case, spans, &mut out);
    buffers(case, spans, &mut out);
    out
}

/// The time step the run starts with ([`estimate::start_step`]: the
/// engine's own parameters and step rule).
pub fn expected_dt(case: &Case) -> f64 {
    estimate::start_step(case).0
}

/// Steps to the end time.
pub fn expected_steps(case: &Case) -> f64 {
    case.time.end / expected_dt(case)
}

fn binding_limit(case: &Case) -> StepLimit {
    estimate::start_step(case).1
}

/// The largest x in (0, hi] with ok(x), for ok true at small x and false at
/// hi; bisected in log space, then rounded down to one significant digit
/// (so that it reads as typed and still passes).
fn largest(hi: f64, ok: impl Fn(f64) -> bool) -> Option<f64> {
    let (mut lo, mut hi) = ((hi.ln() - 700.0).max(-690.0), hi.ln());
    if !ok(lo.exp()) {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if ok(mid.exp()) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = lo.exp();
    let scale = 10f64.powf(v.log10().floor());
    let rounded = (v / scale).floor() * scale;
    Some(if rounded > 0.0 && ok(rounded) {
        rounded
    } else {
        v
    })
}

fn steps_text(n: f64) -> String {
    crate::io::format::sig(n, 2)
}

/// What drives the flow: its name, unit, value, span, and how to set it.
type Drive<'a> = (&'a str, &'a str, f64, Option<Span>, fn(&mut Case, f64));

/// A run whose step the sound speed (or the force) makes so short that it
/// needs more than [`MAX_STEPS`] steps. Where the viscous limit binds, the
/// spacing and the end time decide the count, and that is a matter of
/// resolution, not of an absurd value.
fn steps(case: &Case, spans: &Spans, out: &mut Vec<Diagnostic>) {
    let n = expected_steps(case);
    if n.is_nan() || n <= MAX_STEPS {
        return;
    }
    let limit = binding_limit(case);
    if limit == StepLimit::Viscous {
        return;
    }
    let p = crate::numerics::sound_speed(case);
    let dt = expected_dt(case);
    let end = case.time.end;
    let facts = format!(
        "dt ≈ {} s, so {} steps to the end time {} s (more than {} steps never finishes)",
        num(dt),
        steps_text(n),
        num(end),
        steps_text(MAX_STEPS)
    );
    let passes = |c: &Case| expected_steps(c) <= MAX_STEPS;
    match (case.physics.sound, limit) {
        (SoundSpeed::Fixed(c0), StepLimit::Acoustic) => {
            let mut auto = case.clone();
            auto.physics.sound = SoundSpeed::Auto;
            let help = if passes(&auto) {
                format!(
                    "write `sound auto` (c0 = {} m/s for this case, {} steps)",
                    num(crate::numerics::sound_speed(&auto).c0),
                    steps_text(expected_steps(&auto))
                )
            } else {
                let best = largest(c0, |c| {
                    let mut k = case.clone();
                    k.physics.sound = SoundSpeed::Fixed(c);
                    passes(&k)
                });
                match best {
                    Some(c) => format!(
                        "a sound speed of at most {} m/s keeps the run under {} steps",
                        num(c),
                        steps_text(MAX_STEPS)
                    ),
                    None => {
                        "no sound speed brings this run under the step limit: shorten the end time"
                            .into()
                    }
                }
            };
            out.push(
                Diagnostic::error(
                    "chan::too_many_steps",
                    format!(
                        "the sound speed {} m/s makes the time step too short: {facts}",
                        num(c0)
                    ),
                    spans.sound.unwrap_or(spans.time),
                )
                .label(format!("{} steps", steps_text(n)))
                .help(help),
            );
        }
        _ => {
            // The automatic sound speed follows the flow (Mach 0.1 at the
            // expected velocity), and the force limit follows the force: a
            // smaller drive is what gives a longer step.
            let (what, unit, value, at, set): Drive = match &case.x_boundary {
                XBoundary::InletOutlet { inlet, .. } if case.body_force == 0.0 => (
                    "inlet velocity",
                    "m/s",
                    inlet.velocity,
                    spans.velocity,
                    |k, v| {
                        if let XBoundary::InletOutlet { inlet, .. } = &mut k.x_boundary {
                            inlet.velocity = v;
                        }
                    },
                ),
                _ => (
                    "body force",
                    "m/s2",
                    case.body_force.abs(),
                    spans.force,
                    |k, v| k.body_force = v.copysign(k.body_force),
                ),
            };
            let why = match limit {
                StepLimit::Acoustic => format!(
                    "with `sound auto` the sound speed follows the flow: c0 = {} m/s for an expected peak velocity of {} m/s",
                    num(p.c0),
                    num(p.u_ref)
                ),
                _ => format!("the force limit √(h/|g|) of the step binds (expected peak velocity {} m/s)", num(p.u_ref)),
            };
            let best = largest(value, |v| {
                let mut k = case.clone();
                set(&mut k, v);
                passes(&k)
            });
            let help = match best {
                Some(v) => format!(
                    "check the unit: a {what} of at most {} {unit} keeps the run under {} steps",
                    num(v),
                    steps_text(MAX_STEPS)
                ),
                None => "shorten the end time".into(),
            };
            out.push(
                Diagnostic::error(
                    "chan::too_many_steps",
                    format!(
                        "this {what} ({} {unit}) makes the time step too short: {why}; {facts}",
                        num(value)
                    ),
                    at.or(spans.sound).unwrap_or(spans.time),
                )
                .label(format!("{} steps", steps_text(n)))
                .help(help),
            );
        }
    }
}

/// A given sound speed too slow for the expected flow.
fn mach(case: &Case, spans: &Spans, out: &mut Vec<Diagnostic>) {
    let SoundSpeed::Fixed(c0) = case.physics.sound else {
        return;
    };
    let p = crate::numerics::sound_speed(case);
    let mach = p.u_ref / c0;
    // (NaN, from no expected flow, is not judged.)
    if mach.is_nan() || mach <= MAX_MACH {
        return;
    }
    let mut auto = case.clone();
    auto.physics.sound = SoundSpeed::Auto;
    let c_auto = crate::numerics::sound_speed(&auto).c0;
    out.push(
        Diagnostic::warning(
            "chan::mach",
            format!(
                "the sound speed {} m/s is Mach {} at the expected peak velocity {} m/s: weakly compressible SPH needs Mach ≤ {} (density errors ~Mach²)",
                num(c0),
                crate::io::format::sig(mach, 3),
                num(p.u_ref),
                num(MAX_MACH)
            ),
            spans.sound.unwrap_or(spans.time),
        )
        .label(format!("Mach {}", crate::io::format::sig(mach, 3)))
        .help(format!(
            "write `sound auto` (c0 = {} m/s here), or at least `sound {} m/s`",
            num(c_auto),
            num(p.u_ref / MAX_MACH)
        )),
    );
}

/// Lattice neighbours within the support (2h/dp, in dp) of a particle, in
/// `dim` dimensions; counted exactly up to a support of 12 dp, estimated by
/// the volume of the support beyond.
pub fn neighbours(support: f64, dim: usize) -> f64 {
    if support > 12.0 {
        return estimate::support_cells(support, dim);
    }
    let n = support.floor() as i64;
    let r2 = support * support;
    let mut count = 0u64;
    let zs = if dim == 2 { 0..=0 } else { -n..=n };
    for k in zs {
        for j in -n..=n {
            for i in -n..=n {
                let d2 = (i * i + j * j + k * k) as f64;
                if d2 > 0.0 && d2 < r2 {
                    count += 1;
                }
            }
        }
    }
    count as f64
}

fn smoothing(case: &Case, spans: &Spans, support: f64, out: &mut Vec<Diagnostic>) {
    let dim = case.dim;
    let coef = case.particles.smoothing;
    let at = spans.smoothing.unwrap_or(spans.time);
    let root = (dim as f64).sqrt();
    // The support in dp is 2·coef·√dim: the coefficient that gives `s` dp.
    let coef_for = |s: f64| s / (2.0 * root);
    let usual = format!(
        "`smoothing {}` (2h = {} dp, {} neighbours)",
        num(DEFAULT_SMOOTHING),
        crate::io::format::sig(2.0 * DEFAULT_SMOOTHING * root, 3),
        neighbours(2.0 * DEFAULT_SMOOTHING * root, dim)
    );
    let count = neighbours(support, dim);
    if support <= SUPPORT_NONE {
        out.push(
            Diagnostic::error(
                "chan::smoothing_range",
                format!(
                    "smoothing {} gives a kernel support 2h = {} dp: no neighbour lies within it, so every SPH sum holds only the particle itself",
                    num(coef),
                    crate::io::format::sig(support, 3)
                ),
                at,
            )
            .label("no neighbours")
            .help(format!(
                "the support must exceed {} dp (smoothing > {}); the usual is {usual}",
                num(SUPPORT_NONE),
                num(coef_for(SUPPORT_NONE))
            )),
        );
    } else if support < SUPPORT_FEW {
        out.push(
            Diagnostic::warning(
                "chan::smoothing_range",
                format!(
                    "smoothing {} gives 2h = {} dp: only {count} neighbours, too few for the kernel sums to approximate the fluid",
                    num(coef),
                    crate::io::format::sig(support, 3)
                ),
                at,
            )
            .label(format!("{count} neighbours"))
            .help(format!(
                "a support of at least {} dp needs smoothing ≥ {}; the usual is {usual}",
                num(SUPPORT_FEW),
                crate::io::format::sig(coef_for(SUPPORT_FEW), 3)
            )),
        );
    }
    let h2 = case.support();
    let half = case.narrowest_section() / 2.0;
    // The largest support that fits the channel and is not flagged as wide.
    let fits = (half / case.particles.spacing).min(SUPPORT_WIDE);
    if h2 > half {
        out.push(
            Diagnostic::error(
                "chan::smoothing_range",
                format!(
                    "the kernel support 2h = {} is wider than half the narrowest section ({}): every particle's sums reach across the channel and the velocity profile is smoothed away",
                    crate::io::format::mm(h2),
                    crate::io::format::mm(half)
                ),
                at,
            )
            .label(format!("2h = {} dp", crate::io::format::sig(support, 3)))
            .help(format!(
                "smoothing at most {} fits this channel (2h ≤ {} dp); the usual is {usual}",
                crate::io::format::sig(coef_for(fits), 3),
                crate::io::format::sig(fits, 3)
            )),
        );
    } else if support > SUPPORT_WIDE {
        out.push(
            Diagnostic::warning(
                "chan::smoothing_range",
                format!(
                    "smoothing {} gives 2h = {} dp and {count} neighbours: each step costs that many pair evaluations a particle, and the kernel smooths the profile over {} dp",
                    num(coef),
                    crate::io::format::sig(support, 3),
                    crate::io::format::sig(support, 3)
                ),
                at,
            )
            .label(format!("{count} neighbours"))
            .help(format!(
                "a support of at most {} dp needs smoothing ≤ {}; the usual is {usual}",
                num(SUPPORT_WIDE),
                crate::io::format::sig(coef_for(SUPPORT_WIDE), 3)
            )),
        );
    }
}

/// The outlet pressure is a gauge pressure against ρ0: the buffer's density
/// is set from it through the equation of state, so it must be one the
/// fluid can hold near ρ0.
fn outlet(case: &Case, spans: &Spans, out: &mut Vec<Diagnostic>) {
    let XBoundary::InletOutlet { outlet, .. } = &case.x_boundary else {
        return;
    };
    let p = outlet.pressure;
    if p == 0.0 {
        return;
    }
    let eos = crate::numerics::eos(case);
    // The largest |p| that keeps the density within the warning band, on
    // either side (tension is the tighter one).
    let band = eos
        .pressure(OUTLET_DENSITY_WARN * eos.rho0)
        .min(-eos.pressure(-OUTLET_DENSITY_WARN * eos.rho0));
    let help = format!(
        "only pressure differences drive the flow: write `pressure 0 Pa`, or keep |p| ≤ {} Pa (density within {}% of ρ0 at c0 = {} m/s)",
        crate::io::format::sig(band, 2),
        num(OUTLET_DENSITY_WARN * 100.0),
        num(eos.c0)
    );
    let at = spans.pressure.unwrap_or(spans.time);
    if p <= -eos.b {
        out.push(
            Diagnostic::error(
                "chan::outlet_pressure",
                format!(
                    "an outlet pressure of {} Pa is a tension beyond −B = −ρ0c0²/7 = {} Pa: the equation of state has no density for it",
                    num(p),
                    num(-eos.b)
                ),
                at,
            )
            .label("no density for this pressure")
            .help(help),
        );
        return;
    }
    let change = eos.drho(p) / eos.rho0;
    if change.abs() > OUTLET_DENSITY_WARN {
        let d = if change.abs() > OUTLET_DENSITY_ERROR {
            Diagnostic::error
        } else {
            Diagnostic::warning
        };
        out.push(
            d(
                "chan::outlet_pressure",
                format!(
                    "an outlet pressure of {} Pa changes the density by {}% at c0 = {} m/s: the fluid is no longer nearly incompressible",
                    num(p),
                    crate::io::format::sig(change * 100.0, 3),
                    num(eos.c0)
                ),
                at,
            )
            .label(format!("ρ/ρ0 = {}", crate::io::format::sig(1.0 + change, 4)))
            .help(help),
        );
    }
}

/// A frame interval shorter than a step writes a frame every step.
fn vtk(case: &Case, spans: &Spans, out: &mut Vec<Diagnostic>) {
    let (Some(every), Some(at)) = (case.output.vtk_every, spans.vtk) else {
        return;
    };
    let dt = expected_dt(case);
    if every >= dt {
        return;
    }
    let end = case.time.end;
    out.push(
        Diagnostic::error(
            "chan::vtk_interval",
            format!(
                "a frame every {} s is shorter than the time step (≈ {} s): the run would write a frame at every step, {} frames",
                num(every),
                num(dt),
                steps_text(expected_steps(case))
            ),
            at,
        )
        .label("shorter than one step")
        .help(format!(
            "write `vtk every {} s` (20 frames, the default), or `vtk off`",
            num(end / 20.0)
        )),
    );
}

fn steady(case: &Case, spans: &Spans, out: &mut Vec<Diagnostic>) {
    let Some(st) = case.time.steady else {
        return;
    };
    let end = case.time.end;
    let tol_at = spans.steady_tol.or(spans.steady).unwrap_or(spans.time);
    if st.tolerance >= STEADY_TOL_ERROR || st.tolerance > STEADY_TOL_WARN {
        let d = if st.tolerance >= STEADY_TOL_ERROR {
            Diagnostic::error
        } else {
            Diagnostic::warning
        };
        out.push(
            d(
                "chan::steady_range",
                format!(
                    "a steady-state tolerance of {} allows a relative change of {}% over the window: {}",
                    num(st.tolerance),
                    crate::io::format::sig(st.tolerance * 100.0, 3),
                    if st.tolerance >= STEADY_TOL_ERROR {
                        "the test passes at the first window, whatever the flow does"
                    } else {
                        "the run stops while the flow is still developing"
                    }
                ),
                tol_at,
            )
            .label("a relative tolerance")
            .help(format!(
                "the tolerance is a fraction, not a percentage: write e.g. `steady {}`",
                num(STEADY_TOL_USUAL)
            )),
        );
    }
    // The window the run uses: the given one, or the automatic one.
    let given = st.window.is_some();
    let window = case.steady_window().map_or(f64::INFINITY, |(_, w)| w);
    if window >= end {
        let at = if given {
            spans.steady_window.or(spans.steady)
        } else {
            spans.steady
        }
        .unwrap_or(spans.time);
        out.push(
            Diagnostic::error(
                "chan::steady_range",
                format!(
                    "the steady-state window{} {} s is not shorter than the end time {} s: the test can never complete before the run ends",
                    if given { "" } else { " (the viscous time H²/(π²ν), as none is given)" },
                    num(window),
                    num(end)
                ),
                at,
            )
            .label("longer than the run")
            .help(format!(
                "write `steady {} over {} s` (a tenth of the end time), or a later `end`",
                num(if st.tolerance > STEADY_TOL_WARN {
                    STEADY_TOL_USUAL
                } else {
                    st.tolerance
                }),
                num(end / 10.0)
            )),
        );
    }
}

/// A buffer zone longer than the channel it feeds.
fn buffers(case: &Case, spans: &Spans, out: &mut Vec<Diagnostic>) {
    let XBoundary::InletOutlet { inlet, outlet } = &case.x_boundary else {
        return;
    };
    let dp = case.particles.spacing;
    let length = case.length();
    let needed = case.wall_layers_needed();
    for (which, layers, at) in [
        ("inlet", inlet.buffer_layers, spans.inlet_buffer),
        ("outlet", outlet.buffer_layers, spans.outlet_buffer),
    ] {
        let long = layers as f64 * dp;
        if long > length {
            out.push(
                Diagnostic::error(
                    "chan::buffer_length",
                    format!(
                        "the {which} buffer ({layers} layers = {}) is longer than the channel ({})",
                        crate::io::format::mm(long),
                        crate::io::format::mm(length)
                    ),
                    at.unwrap_or(spans.time),
                )
                .label("longer than the channel")
                .help(format!(
                    "a buffer needs to cover the kernel support only: write `buffer {needed} layers` ({}), or lengthen the channel",
                    crate::io::format::mm(needed as f64 * dp)
                )),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbour_counts_on_the_lattice() {
        // 2h = 2.83 dp in 2D (smoothing 1): the 5×5 block less its corners
        // and the centre, plus the four points at distance 2 along the axes.
        assert_eq!(neighbours(2.0 * 2f64.sqrt(), 2), 24.0);
        assert_eq!(neighbours(2.0 * 3f64.sqrt(), 3), 170.0);
        assert_eq!(neighbours(0.5, 2), 0.0);
        assert_eq!(neighbours(1.01, 3), 6.0);
        // The volume estimate joins the count within a few percent.
        let exact = neighbours(12.0, 3);
        let est = 4.0 / 3.0 * std::f64::consts::PI * 12f64.powi(3);
        assert!((exact / est - 1.0).abs() < 0.05, "{exact} vs {est}");
    }

    #[test]
    fn largest_finds_the_bound_and_rounds_down() {
        let v = largest(1e30, |x| x <= 3.7e-2).unwrap();
        assert_eq!(v, 3e-2);
        assert!(largest(1.0, |_| false).is_none());
    }
}
