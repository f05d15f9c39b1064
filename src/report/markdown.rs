//! `report.md`: the report in words, from [`Report`].

use super::model::Report;
use crate::case::Section;
use crate::io::format::mm as length;
use crate::io::format::num;
use std::fmt::Write as _;

pub(super) fn markdown(r: &Report) -> String {
    let c = &r.case;
    let mut s = format!("# Report: {}\n\n", c.name);
    let sections: Vec<String> = c.sections.iter().map(|s| section(*s)).collect();
    let _ = writeln!(
        s,
        "{}D, {} segment{} ({}), {}; dp = {} m, h = {} m; {}{}; \
         wall model `{}`, density diffusion {}; body force {} m/s², ν = {} m²/s.\n",
        c.dim,
        c.sections.len(),
        if c.sections.len() == 1 { "" } else { "s" },
        sections.join(", "),
        if c.periodic {
            "periodic"
        } else {
            "inlet/outlet"
        },
        num(c.dp),
        num(c.h),
        crate::io::format::particle_counts(c.particles, c.fluid, c.walls, c.buffer),
        match c.particles_final {
            Some(n) if n != c.particles => format!(" at the start, {n} at the end"),
            _ => String::new(),
        },
        c.wall_model,
        c.diffusion
            .map_or("off".to_string(), |d| format!("δ = {}", num(d))),
        num(c.body_force),
        num(c.viscosity),
    );
    let _ = writeln!(s, "**Started from** {}.\n", c.initial);
    let _ = writeln!(s, "**Stopped because** {}.\n", r.stopped_because);
    s.push_str("## Measured vs analytic\n\n");
    if r.comparisons.is_empty() {
        s.push_str("Nothing was measured.\n\n");
    } else {
        s.push_str("| quantity | measured | analytic | unit | error |\n|---|---:|---:|---|---:|\n");
        for cmp in &r.comparisons {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                cmp.name.replace('|', "\\|"),
                cmp.measured_text(),
                cmp.analytic.map(num).unwrap_or_else(|| "—".into()),
                cmp.unit,
                cmp.rel_error.map(percent).unwrap_or_else(|| "—".into()),
            );
        }
        s.push('\n');
    }
    for n in &r.notes {
        let _ = writeln!(s, "- {n}");
    }
    if !r.notes.is_empty() {
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "## Sound speed\n\nc0 = {} m/s: {}\n",
        num(r.sound_speed),
        r.sound_reason
    );
    if let Some(p) = &r.provenance {
        let _ = writeln!(
            s,
            "## Provenance\n\nchan {}{}; `{}`; {} ({} thread(s) asked for, 0: every core); \
             {} to {} (UTC){}{}.\n",
            p.chan_version,
            p.git_describe
                .as_ref()
                .map(|d| format!(" ({d})"))
                .unwrap_or_default(),
            p.command_line.join(" "),
            p.backend,
            p.threads_requested,
            p.started_utc,
            p.finished_utc,
            match (&p.input, &p.input_copy) {
                (Some(i), Some(c)) => format!("; input {i}, copied as [{c}]({c})"),
                (Some(i), None) => format!("; input {i}"),
                _ => String::new(),
            },
            match p.overrides.as_slice() {
                [] => String::new(),
                o => format!("; overridden with `--set {}`", o.join("` `--set ")),
            }
        );
    }
    let _ = writeln!(
        s,
        "## Performance\n\n{} steps to t = {} s (last dt = {} s) in {} s of wall time on {}: {} particle-steps/s.\n",
        r.steps,
        num(r.simulated_time),
        num(r.last_dt),
        num(r.wall_seconds),
        r.backend,
        num(r.particle_steps_per_second),
    );
    if !r.plots.is_empty() {
        s.push_str("## Plots\n\n");
        for p in &r.plots {
            let _ = writeln!(s, "[{p}]({p})\n\n![{p}]({p})\n");
        }
    }
    s
}

/// A signed percentage; one that rounds to zero shows without a sign.
fn percent(e: f64) -> String {
    if (100.0 * e).abs() < 5e-4 {
        "0.000 %".into()
    } else {
        format!("{:+.3} %", 100.0 * e)
    }
}

fn section(s: Section) -> String {
    match s {
        Section::Gap(h) => format!("gap {}", length(h)),
        Section::Rect { width, height } => format!("{} × {}", length(width), length(height)),
    }
}
