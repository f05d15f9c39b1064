//! The short human summary `chan check` prints for a clean case.

use crate::case::*;
use std::fmt::Write;

fn mm(x: f64) -> String {
    format!("{} mm", trim(x * 1e3))
}

fn trim(x: f64) -> String {
    crate::io::format::num(x)
}

fn section(s: &Section) -> String {
    match *s {
        Section::Gap(h) => format!("gap {}", mm(h)),
        Section::Rect { width, height } if width == height => format!("square {}", mm(width)),
        Section::Rect { width, height } => format!("{} × {}", mm(width), mm(height)),
    }
}

pub fn case_summary(case: &Case) -> String {
    let mut o = String::new();
    let dp = case.particles.spacing;
    let h = case.smoothing_length();
    let _ = writeln!(o, "case {} ({}D)", case.name, case.dim);
    let _ = writeln!(
        o,
        "  fluid      {}: ρ0 = {} kg/m3, ν = {} m2/s",
        case.fluid.name,
        trim(case.fluid.density),
        trim(case.fluid.viscosity)
    );
    let ranges = case.segment_ranges();
    let _ = writeln!(
        o,
        "  channel    x = {} .. {} ({}), align {}",
        mm(case.channel.start),
        mm(case.x_end()),
        mm(case.length()),
        match case.channel.align {
            Align::Centre => "centre",
            Align::Bottom => "bottom",
        }
    );
    let mut prev: Option<&Section> = None;
    for (seg, (a, b)) in case.channel.segments.iter().zip(&ranges) {
        let change = match prev {
            Some(p) if p.area() < seg.section.area() => "  (sudden expansion)",
            Some(p) if p.area() > seg.section.area() => "  (sudden contraction)",
            _ => "",
        };
        let across = (seg.section.narrowest() / dp).round();
        let _ = writeln!(
            o,
            "    {:<12} x = {} .. {}  {}, {} particles across{}",
            seg.name,
            mm(*a),
            mm(*b),
            section(&seg.section),
            across,
            change
        );
        prev = Some(&seg.section);
    }
    let _ = writeln!(
        o,
        "  particles  dp = {} m, h = {} × √{} × dp = {} m (2h = {:.3} dp), {} across the narrowest section",
        trim(dp),
        trim(case.particles.smoothing),
        case.dim,
        trim(h),
        2.0 * h / dp,
        case.particles_across()
    );
    let _ = writeln!(o, "  accuracy   {}", crate::accuracy::expected_text(case));
    let _ = writeln!(
        o,
        "  walls      {} layers given, {} needed (layers·dp ≥ 2h)",
        case.channel.wall_layers,
        case.wall_layers_needed()
    );
    let bc = match &case.x_boundary {
        XBoundary::Periodic => "periodic in x".to_string(),
        XBoundary::InletOutlet { inlet, outlet } => format!(
            "inlet {} m/s ({} buffer layers), outlet {} Pa ({} buffer layers)",
            trim(inlet.velocity),
            inlet.buffer_layers,
            trim(outlet.pressure),
            outlet.buffer_layers
        ),
    };
    let _ = writeln!(o, "  x bounds   {bc}");
    if case.body_force != 0.0 {
        let _ = writeln!(o, "  force      gx = {} m/s2", trim(case.body_force));
    }
    let ph = &case.physics;
    let _ = writeln!(
        o,
        "  physics    viscosity {}, pressure {}, continuity {}, walls {}, sound {}, diffusion {}, shifting {}",
        match ph.viscosity {
            ViscosityModel::Laminar => "laminar".to_string(),
            ViscosityModel::LaminarTensor =>
                "laminar, renormalised by its fourth moments (tensor)".to_string(),
            ViscosityModel::Artificial { alpha } => format!("artificial α = {alpha}"),
        },
        match ph.pressure {
            PressureGradient::Plain => "plain",
            PressureGradient::Corrected => "corrected by its second moment",
        },
        match ph.continuity {
            ContinuityForm::Plain => "plain",
            ContinuityForm::Corrected => "corrected by the second moment",
        },
        match ph.wall {
            WallModel::NoSlip => "noslip",
            WallModel::Dbc => "dbc",
        },
        match ph.sound {
            SoundSpeed::Auto => "auto".to_string(),
            SoundSpeed::Fixed(c) => format!("{} m/s", trim(c)),
        },
        match ph.diffusion {
            None => "off".to_string(),
            Some(d) => format!("δ = {}", trim(d)),
        },
        match (case.relaxes_density(), ph.shifting.is_some()) {
            (true, true) => "on",
            (false, true) => "off",
            (true, false) => "on (the default with an inlet)",
            (false, false) => "off (the default when periodic)",
        }
    );
    let t = &case.time;
    let _ = writeln!(
        o,
        "  time       {}, CFL {}, end {} s{}",
        match t.integrator {
            Integrator::Verlet { full_step_every } =>
                format!("verlet (full step every {full_step_every})"),
            Integrator::Symplectic => "symplectic".to_string(),
        },
        trim(t.cfl),
        trim(t.end),
        match t.steady {
            Some(s) => format!(", stop when steady to {}", trim(s.tolerance)),
            None => String::new(),
        }
    );
    let _ = writeln!(o, "  start      {}", start(case));
    let _ = writeln!(
        o,
        "  output     {} ({} probes{})",
        case.output.dir.display(),
        case.output.probes.len(),
        match case.output.vtk_every {
            Some(dt) => format!(", VTK every {} s", trim(dt)),
            None => ", no VTK".to_string(),
        }
    );
    match &case.sweep {
        None => size_and_cost(&mut o, case, "  "),
        Some(sw) => {
            let name = sw.param.name();
            let how = if case.points_chain(sw) {
                "one after another, each from the last frame of the one before, scaled"
            } else {
                "side by side, each from its own start"
            };
            let _ = writeln!(
                o,
                "  sweep      {name} over {} values, {how}",
                sw.values.len()
            );
            for (k, &v) in sw.values.iter().enumerate() {
                let pc = crate::geometry::sweep_point(case, sw.param, v).0;
                let unit = match sw.param {
                    SweepParam::Force => " m/s2",
                    SweepParam::Velocity | SweepParam::Sound => " m/s",
                    SweepParam::Spacing => " m",
                    SweepParam::Viscosity => " m2/s",
                    SweepParam::Smoothing => "",
                };
                let _ = writeln!(o, "    point {} ({name} = {}{unit})", k + 1, trim(v));
                size_and_cost(&mut o, &pc, "      ");
            }
        }
    }
    o
}

/// The initial state in words; a developed start with the estimate's flow
/// rate and pressure drop (sections as built).
fn start(case: &Case) -> String {
    let what = case.initial.describe();
    if case.initial != Initial::Developed {
        return what;
    }
    let Ok(plan) = crate::geometry::plan(case) else {
        return what;
    };
    let e = crate::initial::estimate(case, &plan.domain);
    let unit = if case.dim == 2 { "m2/s" } else { "m3/s" };
    // Each segment's pressure is linear: its extremes are at its ends.
    let ends: Vec<f64> = e
        .ranges
        .iter()
        .zip(e.p0.iter().zip(&e.gradient))
        .flat_map(|((a, b), (p0, g))| [*p0, p0 + g * (b - a)])
        .collect();
    if case.is_periodic() {
        // The module's net drop is zero: the body force drives it.
        let (lo, hi) = ends
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(*p), h.max(*p))
            });
        return format!(
            "{what}: Q = {} {unit}, pressure from {} to {} Pa about a zero mean",
            trim(e.q),
            trim(lo),
            trim(hi)
        );
    }
    format!(
        "{what}: Q = {} {unit}, pressure {} Pa at the upstream end, {} Pa drop over the channel",
        trim(e.q),
        trim(ends[0]),
        trim(ends[0] - ends[ends.len() - 1])
    )
}

/// The particle total, the memory a CPU run needs, the expected steps and
/// frames: from the lattice plan, without building.
fn size_and_cost(o: &mut String, case: &Case, indent: &str) {
    let Ok(plan) = crate::geometry::plan(case) else {
        return;
    };
    let e = crate::estimate::estimate(case, &plan);
    let c = e.particles;
    let buffers = c.inlet_buffer + c.outlet_buffer;
    let _ = writeln!(
        o,
        "{indent}size       {} particles ({} fluid, {} wall{}), about {} of memory to run on the CPU",
        c.total(),
        c.fluid,
        c.wall,
        if buffers > 0 {
            format!(", {buffers} buffer")
        } else {
            String::new()
        },
        crate::estimate::bytes(e.bytes)
    );
    let _ = writeln!(
        o,
        "{indent}cost       about {} steps of dt ≈ {} s to t = {} s, {}",
        crate::io::format::sig(e.steps, 3),
        crate::io::format::sig(e.dt, 3),
        trim(case.time.end),
        match e.frames {
            Some(f) => format!("{} VTK frames", trim(f)),
            None => "no VTK frames".into(),
        }
    );
}
