//! `docs/validation.md`: per case, the paper's figures, the reference,
//! chan's value and error, the run's size and times, and the figures.

use super::manifest::{Entry, Manifest, Quantity, Target};
use super::measure::{self, Measured};
use super::{figures, EntryRuns, Options, Run};
use crate::io::atomic::write_atomic;
use crate::io::format::{figure as num, mm as length};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn pct(e: f64) -> String {
    format!("{:+.2}%", e * 100.0)
}

fn quantity_name(q: Quantity, at: Option<f64>) -> String {
    let at = at
        .map(|x| format!(" at x = {}", length(x)))
        .unwrap_or_default();
    match q {
        Quantity::FlowRate => "flow rate Q (mean over stations)".into(),
        Quantity::StationFlowRate => format!("flow rate Q{at}"),
        Quantity::MeanVelocity => format!("mean velocity V̄ = Q/A{at}"),
        Quantity::StationSpread => "spread of Q over the stations, (max − min)/mean".into(),
        Quantity::WallShear => "velocity derivative at the wall, du/dn".into(),
        Quantity::FRe => "f·Re, least-squares fit f = C/Re".into(),
        Quantity::Linearity => "Q/g against the first force's, worst station".into(),
        Quantity::Lubrication | Quantity::Continuum => "flow rate Q (mean over stations)".into(),
    }
}

fn value(v: f64, unit: &str) -> String {
    value_unit(&num(v), unit)
}

/// A time mean with the standard deviation of its samples beside it.
fn value_sd(v: f64, sd: f64, unit: &str) -> String {
    value_unit(&format!("{} ± {}", num(v), num(sd)), unit)
}

fn value_unit(v: &str, unit: &str) -> String {
    if unit.is_empty() {
        v.to_string()
    } else {
        format!("{v} {unit}")
    }
}

/// "met", "missed" or "—" for a target's error.
fn verdict(t: &Target, m: Option<&Measured>) -> &'static str {
    match (t.within, m.and_then(|m| m.error)) {
        (Some(w), Some(e)) if e.abs() <= w => "met",
        (Some(_), Some(_)) => "**missed**",
        (Some(_), None) => "not run",
        (None, _) => "—",
    }
}

/// Whether every targeted quantity of the entry was measured and met.
fn all_met(e: &EntryRuns) -> Option<bool> {
    let mut any = false;
    for t in e.entry.target.iter().filter(|t| t.within.is_some()) {
        any = true;
        let m = measure::measure(e, t.quantity, t.at);
        if verdict(t, m.as_ref()) != "met" {
            return Some(false);
        }
    }
    any.then_some(true)
}

fn paper_value(entry: &Entry, q: Quantity, at: Option<f64>) -> Option<String> {
    let fraction = matches!(q, Quantity::StationSpread | Quantity::Linearity);
    entry
        .paper_value
        .iter()
        .find(|p| p.quantity == q && p.at.zip(at).is_none_or(|(a, b)| (a - b).abs() < 1e-12))
        .map(|p| {
            let v = if fraction {
                format!("{:.1}%", p.value * 100.0)
            } else {
                value(p.value, &p.unit)
            };
            format!("{v}, {}", p.source)
        })
}

/// Across the narrowest section of a run, in particles.
fn across(run: &Run) -> usize {
    run.job
        .set
        .domain
        .segments
        .iter()
        .map(|s| {
            let (a, b) = s.across();
            if run.job.case.dim == 2 {
                a
            } else {
                a.min(b)
            }
        })
        .min()
        .unwrap_or(0)
}

fn minutes(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.1} s")
    } else {
        format!("{:.1} min", s / 60.0)
    }
}

/// The start of the entry's first run, in a word, and how a chained sweep's
/// later points started.
fn start(e: &EntryRuns, initial: &str) -> String {
    let word = if initial.starts_with("from") {
        "another run's last frame"
    } else {
        initial.split(' ').next().unwrap_or(initial)
    };
    if e.chained && e.points.len() > 1 {
        format!("{word}; each later point from the one before")
    } else if e.entry.sweep_independent && e.points.len() > 1 {
        format!("{word}, every point")
    } else {
        word.to_string()
    }
}

/// Wall time and threads of every run of the entry, summed.
fn wall(e: &EntryRuns) -> Option<f64> {
    let runs: Vec<&Run> = e.runs().collect();
    if runs.iter().any(|r| r.report.is_none()) {
        return None;
    }
    Some(
        runs.iter()
            .filter_map(|r| r.report.as_ref())
            .map(|r| r.wall_seconds)
            .sum(),
    )
}

/// The union of intervals `(start, end)`, s: how long at least one ran.
fn union_length(mut spans: Vec<(f64, f64)>) -> f64 {
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut total = 0.0;
    let mut open: Option<(f64, f64)> = None;
    for (a, b) in spans {
        open = match open {
            Some((s, e)) if a <= e => Some((s, e.max(b))),
            Some((s, e)) => {
                total += e - s;
                Some((a, b))
            }
            None => Some((a, b)),
        };
    }
    total + open.map_or(0.0, |(s, e)| e - s)
}

/// The wall-clock intervals a run ran in, s since 1970 (from its
/// report's provenance): the wall time ending at its finish, or, for one
/// resumed from a checkpoint, from its start until it stopped and from
/// the resumption to the finish. None without the times.
fn run_spans(r: &crate::report::Report) -> Option<Vec<(f64, f64)>> {
    use crate::io::provenance::parse_rfc3339;
    let p = r.provenance.as_ref()?;
    let end = parse_rfc3339(&p.finished_utc)? as f64;
    let resumed = p.resumed_utc.as_deref().and_then(parse_rfc3339);
    let start = parse_rfc3339(&p.started_utc).map(|t| t as f64);
    Some(match (resumed, start) {
        (Some(again), Some(start)) => {
            let again = again as f64;
            let before = (r.wall_seconds - (end - again)).max(0.0);
            vec![(start, start + before), (again, end)]
        }
        _ => vec![(end - r.wall_seconds, end)],
    })
}

/// How long the machine took for the runs on the page: the time during
/// which at least one of them ran (`run_spans`), so runs side by side
/// count once, and the invocations they came from. Only when one
/// `chan validate` without `--reuse` or `--only` ran them all (continued
/// with `--resume` if it was stopped) is it the time to rebuild the page
/// from scratch.
fn machine_time(entries: &[EntryRuns]) -> Option<String> {
    let mut spans = Vec::new();
    let mut commands: Vec<(String, usize)> = Vec::new();
    let (mut all, mut counted) = (0, 0);
    for e in entries.iter().filter(|e| e.entry.skip.is_none()) {
        for run in e.runs() {
            all += 1;
            let Some(r) = &run.report else { continue };
            let (Some(p), Some(s)) = (&r.provenance, run_spans(r)) else {
                continue;
            };
            counted += 1;
            spans.extend(s);
            // The program's path says where it was built, not what ran.
            let cmd = std::iter::once("chan")
                .chain(p.command_line.iter().skip(1).map(String::as_str))
                .collect::<Vec<_>>()
                .join(" ");
            match commands.iter_mut().find(|c| c.0 == cmd) {
                Some(c) => c.1 += 1,
                None => commands.push((cmd, 1)),
            }
        }
    }
    let first = spans.iter().map(|s| s.0).reduce(f64::min)?;
    let last = spans.iter().map(|s| s.1).reduce(f64::max)?;
    let when = |t: f64| {
        crate::io::provenance::rfc3339(
            std::time::UNIX_EPOCH + std::time::Duration::from_secs(t.max(0.0) as u64),
        )
    };
    let secs = union_length(spans);
    let took = format!("{:.2} h ({})", secs / 3600.0, minutes(secs));
    // The invocation each run came from, less `--resume`: one for a
    // validation that was stopped and continued.
    let bases: Vec<String> = commands
        .iter()
        .map(|(c, _)| {
            c.split(' ')
                .filter(|w| *w != "--resume")
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    let from_scratch = counted == all
        && bases.iter().all(|b| *b == bases[0])
        && bases[0].split(' ').nth(1) == Some("validate")
        && !bases[0]
            .split(' ')
            .any(|w| w == "--reuse" || w.starts_with("--only"));
    let list = |cmds: &[(String, usize)]| -> String {
        cmds.iter()
            .map(|(c, n)| format!("`{c}` ({n} run{})", if *n == 1 { "" } else { "s" }))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let span = format!("{} to {} (UTC)", when(first), when(last));
    let resumed = commands
        .iter()
        .any(|(c, _)| c.split(' ').any(|w| w == "--resume"));
    Some(if from_scratch && !resumed {
        format!(
            "Machine time to rebuild this page from scratch, measured: {took}. Every run \
             above came from one `{}`, {span}, side by side as it scheduled them; this is \
             the time during which at least one of them ran (each run's wall time, ending at \
             its finish).",
            commands[0].0
        )
    } else if from_scratch {
        format!(
            "Machine time to rebuild this page from scratch, measured: {took}. Every run \
             above came from one `{}`, stopped and continued with `--resume`: {}, {span}; this \
             is the time during which at least one of them ran (a resumed run's wall time \
             before it stopped counts from its start, the rest up to its finish), not the \
             pause.",
            bases[0],
            list(&commands)
        )
    } else {
        format!(
            "Machine time of the runs above: {took} during which at least one of them ran \
             (each run's wall time, ending at its finish; {counted} of {all} runs with a \
             finish time), {span}, from {}. No single `chan validate` without `--reuse` or \
             `--only` ran them all, so this is not the time to rebuild the page from scratch.",
            list(&commands)
        )
    })
}

/// Write the document and its figures; returns the document's path.
pub fn write(m: &Manifest, entries: &[EntryRuns], opts: &Options) -> Result<PathBuf, String> {
    let fig_dir = opts.docs.join("validation");
    std::fs::create_dir_all(&fig_dir)
        .map_err(|e| format!("cannot create {}: {e}", fig_dir.display()))?;
    let mut s = String::new();
    let manifest = opts.manifest.display();
    let _ = writeln!(
        s,
        "# Validation against the paper\n\n\
         <!-- Written by `chan validate {manifest}`: edit that file (the paper's figures and \
         the targets) or src/validate/, not this page. -->\n\n\
         {}, reproduced case by case. The paper's numbers and the targets (its errors \
         divided by three) are in [`{manifest}`](../{manifest}); each case runs the example \
         named, at the paper's spacing unless a coarser one is stated with its reason (the \
         finest that runs in about 20 minutes on 2 CPU cores). The paper's GPU times are on \
         {}; chan's wall times are for the machine and threads each run names, as measured, with \
         whatever else shared the machine at the time.\n\n\
         A particle method's flow rates fluctuate, so the targets are judged on time means \
         over each run's steady window, with the samples' standard deviation beside each: \
         the window the run's steady test passed on where it stopped steady, and its second \
         half where it went to its end time (each such section shows how much that half \
         still drifts). A station's flow rate is the mass flux through it, the particles \
         weighed by a smooth filter along x (`run::probes`; each section names the filter \
         its record used).\n\n\
         Rebuild this page: `cargo run --release -- validate {manifest} --reuse` writes it \
         from the runs' results, which are kept in [`{record}`](validation/runs) (each run's report, \
         station flow rates, wall shear rates, packing and profile series and, for a cross-section map, the binned velocities); \
         `--only NAME` reruns one case into `{}` and replaces its record; without `--reuse` \
         every case runs again (hours on 2 cores), and a run of it that was stopped continues \
         with `--resume` (the runs it finished kept, the stopped ones from their checkpoints).\n",
        m.paper,
        m.paper_hardware,
        opts.work.display(),
        record = super::record::dir(&opts.docs).display(),
    );
    let _ = writeln!(
        s,
        "Not covered here: the tests' own accuracy checks at CI resolutions \
         ([test-accuracy.md](test-accuracy.md)) and how the particle counts compare with \
         the paper's N_p ([particle-counts.md](particle-counts.md)).\n"
    );

    // Summary table.
    let _ = writeln!(
        s,
        "## Summary\n\n\
         | case | chan's particles | paper's N_p (2D: fluid; 3D: all) | across | start | simulated (paper's end) | wall time (paper's GPU time) | targets |\n\
         |---|---:|---:|---:|---|---:|---:|---|"
    );
    for e in entries {
        let base = e.baseline();
        let r = base.and_then(|b| b.report.as_ref());
        let parts = match r {
            Some(r) => {
                let runs = e.runs().count();
                let t = match &r.outcome {
                    crate::run::Outcome::Steady { .. } => {
                        format!("{} s, steady", num(r.simulated_time))
                    }
                    _ => format!("{} s, end time", num(r.simulated_time)),
                };
                [
                    format!(
                        "{} ({} fluid) | {}",
                        r.case.particles,
                        r.case.fluid,
                        e.entry.paper_np.map(|n| n.to_string()).unwrap_or_default()
                    ),
                    format!(
                        "{} | {}",
                        base.map(|b| across(b).to_string()).unwrap_or_default(),
                        start(e, &r.case.initial)
                    ),
                    format!(
                        "{t}{}",
                        e.entry
                            .paper_end_time
                            .map(|t| format!(" ({} s)", num(t)))
                            .unwrap_or_default()
                    ),
                    format!(
                        "{} on {}{}{}",
                        minutes(r.wall_seconds),
                        r.backend.trim_start_matches("CPU, "),
                        if runs > 1 {
                            format!(
                                "; {runs} runs, {} summed",
                                wall(e).map(minutes).unwrap_or("—".into())
                            )
                        } else {
                            String::new()
                        },
                        e.entry
                            .paper_gpu_minutes
                            .map(|g| format!(" ({} min)", num(g)))
                            .unwrap_or_default()
                    ),
                ]
            }
            None if e.entry.skip.is_some() => [
                format!(
                    "not run (see below) | {}",
                    e.entry.paper_np.map(|n| n.to_string()).unwrap_or_default()
                ),
                " | ".into(),
                String::new(),
                String::new(),
            ],
            None => [
                format!(
                    "not run | {}",
                    e.entry.paper_np.map(|n| n.to_string()).unwrap_or_default()
                ),
                " | ".into(),
                String::new(),
                String::new(),
            ],
        };
        let targets = match (r, all_met(e)) {
            (None, _) => "—",
            (_, Some(true)) => "all met",
            (_, Some(false)) => "**not all met**",
            (_, None) => "—",
        };
        let _ = writeln!(
            s,
            "| [{}](#{}) | {} | {} | {} | {} | {targets} |",
            e.entry.title, e.entry.name, parts[0], parts[1], parts[2], parts[3]
        );
    }
    let _ = writeln!(s);
    // Cases whose runs all finished: (their wall time, their run count).
    let done: Vec<(f64, usize)> = entries
        .iter()
        .filter_map(|e| wall(e).map(|w| (w, e.runs().count())))
        .collect();
    if !done.is_empty() {
        let total: f64 = done.iter().map(|d| d.0).sum();
        let runs: usize = done.iter().map(|d| d.1).sum();
        let _ = writeln!(
            s,
            "Wall time of every run above, summed: {:.2} h ({runs} runs of {} cases, each on the \
             threads its row says).\n",
            total / 3600.0,
            done.len()
        );
    }

    if let Some(t) = machine_time(entries) {
        let _ = writeln!(s, "{t}\n");
    }

    for e in entries {
        section(&mut s, e, &fig_dir)?;
    }
    let path = opts.docs.join("validation.md");
    write_atomic(&path, s.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

fn section(s: &mut String, e: &EntryRuns, fig_dir: &Path) -> Result<(), String> {
    let en = &e.entry;
    let _ = writeln!(
        s,
        "<a id=\"{}\"></a>\n## {}\n\nPaper: {}. Example: [`{}`](../{}).",
        en.name,
        en.title,
        en.source,
        e.example_path.display(),
        e.example_path.display()
    );
    if !e.changes.is_empty() {
        let whys: Vec<&str> = [&en.spacing_why, &en.end_why]
            .into_iter()
            .flatten()
            .map(|w| w.as_str())
            .collect();
        let _ = writeln!(
            s,
            "Run with {}{}.",
            e.changes.join("; "),
            if whys.is_empty() {
                String::new()
            } else {
                format!(". Why: {}", whys.join("; "))
            }
        );
    }
    let _ = writeln!(s);
    let Some(base) = e.baseline() else {
        return Ok(());
    };
    let Some(r) = base.report.as_ref() else {
        match &en.skip {
            Some(why) => {
                let _ = writeln!(s, "Not run: {}\n", why.trim().replace('\n', " "));
            }
            None => {
                let _ = writeln!(
                    s,
                    "Not run yet: `chan validate --only {}` runs it.\n",
                    en.name
                );
            }
        }
        return Ok(());
    };
    let _ = writeln!(
        s,
        "{} particles ({} fluid, {} wall), dp = {} m, {} across the narrowest section; \
         {}{}; {} wall on {} ({:.2e} particle-steps/s).\n",
        r.case.particles,
        r.case.fluid,
        r.case.walls,
        num(r.case.dp),
        across(base),
        r.stopped_because,
        en.paper_end_time
            .map(|t| format!(" (the paper ran {} s)", num(t)))
            .unwrap_or_default(),
        minutes(r.wall_seconds),
        r.backend,
        r.particle_steps_per_second
    );
    if !e.points.is_empty() {
        let _ = writeln!(
            s,
            "The run figures below are for the first of {} runs ({} = {}); a fit or linearity over the runs uses all of them.\n",
            e.points.len(),
            e.sweep.map(crate::case::SweepParam::name).unwrap_or(""),
            e.points
                .iter()
                .map(|(v, _)| num(*v))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if e.chained || e.entry.sweep_independent {
        chain(s, e);
    }
    packing(s, e);

    let _ = writeln!(
        s,
        "| quantity | chan | reference | error | paper | paper's error | target | |\n\
         |---|---:|---:|---:|---|---:|---:|---|"
    );
    for t in &en.target {
        let m = measure::measure(e, t.quantity, t.at);
        // Spreads and deviations are fractions: shown as percentages.
        let fraction = matches!(t.quantity, Quantity::StationSpread | Quantity::Linearity);
        let (v, rf, err) = match &m {
            Some(m) if fraction => (
                format!("{:.3}%", m.value * 100.0),
                m.reference_is.clone(),
                m.error.map(pct).unwrap_or_default(),
            ),
            Some(m) => (
                match m.sd {
                    Some(sd) => value_sd(m.value, sd, &m.unit),
                    None => value(m.value, &m.unit),
                },
                m.reference
                    .map(|r| format!("{} ({})", value(r, &m.unit), m.reference_is))
                    .unwrap_or_default(),
                m.error.map(pct).unwrap_or_default(),
            ),
            None => ("—".into(), String::new(), String::new()),
        };
        let _ = writeln!(
            s,
            "| {} | {v} | {rf} | {err} | {} | {} | {} | {} |",
            quantity_name(t.quantity, t.at),
            paper_value(en, t.quantity, t.at).unwrap_or_default(),
            t.paper_error
                .map(|p| format!("{:.2}%", p * 100.0))
                .unwrap_or_default(),
            t.within
                .map(|w| format!("{:.1}%", w * 100.0))
                .unwrap_or("shown".into()),
            verdict(t, m.as_ref())
        );
    }
    let _ = writeln!(s);
    judged_on_half(s, en, base);
    if by_station(en) {
        second_half(s, base);
    }
    if let (Some(o), Some(other)) = (&en.other_start, &e.other_start) {
        starts(s, base, other, o);
    }

    let mut figs = Vec::new();
    let mut draw = |name: String, svg: Result<Option<String>, String>| -> Result<(), String> {
        match svg {
            Ok(Some(svg)) => {
                let path = fig_dir.join(&name);
                write_atomic(&path, svg.as_bytes())
                    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
                figs.push(name);
            }
            Ok(None) => {}
            Err(err) => eprintln!("warning: {name} not drawn: {err}"),
        }
        Ok(())
    };
    draw(
        format!("{}_profiles.svg", en.name),
        figures::profiles(base, &en.title),
    )?;
    if let Some((c, exact, pts)) = measure::f_re(e) {
        draw(
            format!("{}_f_re.svg", en.name),
            figures::f_re(&pts, c, exact, &en.title).map(Some),
        )?;
    }
    if by_station(en) {
        draw(
            format!("{}_stations.svg", en.name),
            figures::stations(e, &en.title),
        )?;
    }
    for (k, &x) in en.cross_section.iter().enumerate() {
        let fig = match super::record::slab(base, x)? {
            Some(slab) => figures::cross_section(base, &slab, &en.title),
            None => Ok(None),
        };
        // One map keeps its old name; several are numbered in the list's order.
        let name = match en.cross_section.len() {
            1 => format!("{}_cross_section.svg", en.name),
            _ => format!("{}_cross_section_{}.svg", en.name, k + 1),
        };
        draw(name, fig)?;
    }
    if !e.convergence.is_empty() {
        convergence(s, e);
        draw(
            format!("{}_convergence.svg", en.name),
            figures::convergence(&convergence_rows(e), &en.title),
        )?;
    }
    for f in &figs {
        let _ = writeln!(s, "![{f}](validation/{f})\n");
    }
    if let Some(d) = &en.discussion {
        let _ = writeln!(s, "{}\n", d.trim().replace('\n', " "));
    }
    Ok(())
}

/// A chained or independent sweep's points: the start each ran from and
/// the simulated time it took.
fn chain(s: &mut String, e: &EntryRuns) {
    let name = e.sweep.map(crate::case::SweepParam::name).unwrap_or("");
    let how = if e.chained {
        format!(
            "one after another, each from the last frame of the one before, its velocities \
             and pressures scaled by the ratio of the {name}s (Stokes flow is linear in its drive)"
        )
    } else {
        "side by side, each from the example's own start, none from another point (the \
         manifest's `sweep_independent`: a chain would pass on the packing's history as well \
         as the flow)"
            .to_string()
    };
    let distance = if e.entry.sweep_same_distance {
        " Each ran to the same distance moved, its end time the first's times the first force \
         over its own (the manifest's `sweep_same_distance`): the packing's fluctuation between \
         stations goes with the distance the fluid has moved, so the points are compared at the \
         same packing age."
    } else {
        ""
    };
    let _ = writeln!(
        s,
        "The runs went {how}.{distance}\n\n| {name} | started from | simulated | stopped |\n|---:|---|---:|---|"
    );
    for (v, run) in &e.points {
        let (start, t, why) = match &run.report {
            Some(r) => (
                r.case.initial.replace('|', "\\|"),
                format!("{} s", num(r.simulated_time)),
                match r.outcome {
                    crate::run::Outcome::Steady { .. } => "steady",
                    crate::run::Outcome::EndTime => "end time",
                    _ => "did not finish",
                },
            ),
            None => (run.job.case.initial.describe(), "not run".into(), ""),
        };
        let _ = writeln!(s, "| {} | {start} | {t} | {why} |", num(*v));
    }
    let _ = writeln!(s);
}

/// How the packing held in the main run or each sweep point, from their
/// reports' packing notes (`report::analyse`); nothing for a record from
/// before the packing was measured.
fn packing(s: &mut String, e: &EntryRuns) {
    use crate::report::COLLAPSE_NOTE;
    let head = crate::report::packing_note_head();
    let said = |run: &Run| -> Option<String> {
        let notes = &run.report.as_ref()?.notes;
        let mut text = notes
            .iter()
            .find_map(|n| n.strip_prefix(&head))?
            .to_string();
        if let Some(w) = notes.iter().find_map(|n| n.strip_prefix(COLLAPSE_NOTE)) {
            text = format!("{text}; **the packing collapsed**: {w}");
        }
        Some(text)
    };
    let name = e.sweep.map(crate::case::SweepParam::name).unwrap_or("");
    let lines: Vec<String> = match &e.main {
        Some(run) => said(run).into_iter().collect(),
        None => e
            .points
            .iter()
            .filter_map(|(v, run)| Some(format!("{name} {}: {}", num(*v), said(run)?)))
            .collect(),
    };
    if lines.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "Packing (`{}`, the closest pair of fluid particles at the start, every frame and the \
         end): {}.\n",
        crate::run::packing::CSV,
        lines.join("; ")
    );
}

/// Whether the entry's targets are about the stations' flow rates.
fn by_station(en: &Entry) -> bool {
    en.target.iter().any(|t| {
        matches!(
            t.quantity,
            Quantity::StationFlowRate
                | Quantity::StationSpread
                | Quantity::Linearity
                | Quantity::Lubrication
                | Quantity::Continuum
        )
    })
}

/// " (1.1 s)", or nothing where the record predates the window's length.
fn window(w: f64) -> String {
    if w > 0.0 {
        format!(" ({} s)", num(w))
    } else {
        String::new()
    }
}

/// Which of the flow rate and the wall's velocity derivative above an
/// end-time run's second half gave (measure::measure_run), and over what.
fn judged_on_half(s: &mut String, en: &Entry, run: &Run) {
    let Some(r) = run.report.as_ref() else {
        return;
    };
    if r.outcome != crate::run::Outcome::EndTime {
        return;
    }
    let t_end = measure::series(run)
        .and_then(|(_, rows)| rows.last().map(|row| row[0]))
        .unwrap_or(r.simulated_time);
    let mut what = Vec::new();
    for t in &en.target {
        let Some(m) = measure::measure_run(run, t.quantity, t.at) else {
            continue;
        };
        match t.quantity {
            Quantity::FlowRate if m.sd.is_some() => {
                what.push("the flow rate (the stations' mean, from `flowrate.csv`)")
            }
            Quantity::WallShear if m.sd.is_some() => what.push(
                "the velocity derivative at the wall (each output interval's profile fitted, \
                 from `shear.csv`)",
            ),
            _ => {}
        }
    }
    if what.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "The run went to its end time, so {} above {} its mean over the second half, \
         t ≥ {} s, ± the standard deviation of its samples there.\n",
        what.join(" and "),
        if what.len() > 1 { "are each" } else { "is" },
        num(0.5 * t_end)
    );
}

/// The stations over the second half of the run against the last window,
/// and how much the second half still drifts (its last quarter's mean
/// against its third quarter's).
fn second_half(s: &mut String, run: &Run) {
    let (Some(r), Some((stations, series))) = (run.report.as_ref(), measure::series(run)) else {
        return;
    };
    let Some(rows) = crate::timemean::second_half_of(&stations, &series) else {
        return;
    };
    // Where the series has a second half, an end-time run is judged on it
    // (measure::station_means).
    let judged_on_half = r.outcome == crate::run::Outcome::EndTime;
    let Some(fr) = r.final_flow_rates.as_ref() else {
        return;
    };
    let reference = measure::station_reference(run).map(|r| r.0);
    let t_end = series.last().map_or(r.simulated_time, |row| row[0]);
    let quarter = |k: usize, from: f64, to: f64| {
        let v: Vec<f64> = series
            .iter()
            .filter(|row| row[0] >= from && row[0] < to)
            .map(|row| row[k + 1])
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let intro = if judged_on_half {
        format!(
            "The run went to its end time, so its steady window is its second half: the \
             targets above are each station's mean over t ≥ {} s ({} samples from \
             `flowrate.csv`) ± the samples' standard deviation. Beside them, the report's last \
             window{}, and the drift: the second half's last quarter's mean against its third \
             quarter's.",
            num(0.5 * t_end),
            rows.first().map_or(0, |r| r.samples),
            window(fr.window),
        )
    } else {
        format!(
            "The targets above are the report's means over the window its steady test passed \
             on{}. Over the second half of the run (t ≥ {} s, {} samples from \
             `flowrate.csv`), and the drift: the second half's last quarter's mean against its \
             third quarter's.",
            window(fr.window),
            num(0.5 * t_end),
            rows.first().map_or(0, |r| r.samples),
        )
    };
    let filter = if fr.filter.is_empty() {
        "a hat one spacing wide (a record from before the Gaussian; the hat counts a particle \
         inside it exactly only on rows one spacing apart)"
            .to_string()
    } else {
        fr.filter.clone()
    };
    let _ = writeln!(
        s,
        "{intro} Station filter: {filter}.\n\n\
         | station | last window | mean, second half | standard deviation | drift | reference |\n\
         |---:|---:|---:|---:|---:|---|"
    );
    for (k, h) in rows.iter().enumerate() {
        let (x, mean, sd) = (&h.x, &h.mean, &h.sd);
        let rel = |v: f64| match reference {
            Some(q) if q != 0.0 => format!(" ({})", pct(v / q - 1.0)),
            _ => String::new(),
        };
        let sd_rel = match reference {
            Some(q) if q != 0.0 => format!(" ({:.2}%)", sd / q.abs() * 100.0),
            _ => String::new(),
        };
        let drift = match (
            quarter(k, 0.5 * t_end, 0.75 * t_end),
            quarter(k, 0.75 * t_end, f64::INFINITY),
        ) {
            (Some(a), Some(b)) if a != 0.0 => pct(b / a - 1.0),
            _ => "—".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {}{} | {}{} | {}{sd_rel} | {drift} | {} |",
            length(*x),
            num(fr.values[k]),
            rel(fr.values[k]),
            num(*mean),
            rel(*mean),
            num(*sd),
            reference.map(num).unwrap_or("—".into())
        );
    }
    let _ = writeln!(s);
}

/// The entry's run against the same case from its `other_start`.
fn starts(s: &mut String, own: &Run, other: &Run, o: &super::manifest::OtherStart) {
    let word = |r: &Run| {
        let d = r.job.case.initial.describe();
        d.split(' ').next().unwrap_or_default().to_string()
    };
    let Some(c) = super::starts::compare(own, other) else {
        let _ = writeln!(
            s,
            "From {} as well: not run yet ({}).\n",
            word(other),
            o.why.trim().replace('\n', " ")
        );
        return;
    };
    let settled = |t: Option<super::starts::Settled>, end: f64| match t {
        Some(t) if t.from_first => format!("inside from its first sample (t = {} s)", num(t.t)),
        Some(t) => format!("{} s", num(t.t)),
        None => format!("not within {} s", num(end)),
    };
    let _ = writeln!(
        s,
        "### From {} and from {}\n\n{}\n\nThe same case from both starts, each station's mean over \
         the second half of each run ± its standard deviation. Time to settle: the first sample \
         from which every later sample of every station lies within the steady flow's own \
         scatter (per station, the largest deviation of a sample from the mean over the second \
         half of the longer run). A difference smaller than twice its standard error (from \
         the means of {} consecutive batches of each second half, since neighbouring samples \
         are correlated) cannot be told from zero with these runs.\n\n\
         | station | from {} | from {} | twice the standard error | difference |\n\
         |---:|---:|---:|---:|---:|",
        word(own),
        word(other),
        o.why.trim().replace('\n', " "),
        crate::timemean::BATCHES,
        word(own),
        word(other),
    );
    for ((x, a, b), se) in c.stations.iter().zip(&c.difference_se) {
        let _ = writeln!(
            s,
            "| {} | {} ± {} | {} ± {} | {} | {} |",
            length(*x),
            num(a.0),
            num(a.1),
            num(b.0),
            num(b.1),
            se.map_or("—".into(), |se| format!("{:.2}%", 200.0 * se)),
            pct(b.0 / a.0 - 1.0)
        );
    }
    let ratio = match c.settled {
        // Settled by its first sample: the rule resolves no better.
        (Some(a), Some(b)) if !a.from_first && b.from_first => {
            format!(" (at least {:.1}× less)", a.t / b.t)
        }
        (Some(a), Some(b)) if !a.from_first && !b.from_first => match a.t / b.t {
            // Within 5% of each other: neither start settles faster.
            r if (r - 1.0).abs() < 0.05 => " (the same)".to_string(),
            r if r > 1.0 => format!(" ({r:.1}× less)"),
            r => format!(" ({:.1}× more)", 1.0 / r),
        },
        _ => String::new(),
    };
    let _ = write!(
        s,
        "\nTime to settle: from {} {} (of {} s); from {} {} (of {} s){ratio}.",
        word(own),
        settled(c.settled.0, c.simulated.0),
        num(c.simulated.0),
        word(other),
        settled(c.settled.1, c.simulated.1),
        num(c.simulated.1),
    );
    if let Some(w) = c.worst_station() {
        let _ = write!(
            s,
            " Largest difference of the station means: {:.3}%{}.",
            w * 100.0,
            c.worst_resolved().map_or(String::new(), |r| format!(
                " (twice its standard error: {:.2}%{})",
                100.0 * r,
                if w < r { ", so not resolved" } else { "" }
            ))
        );
    }
    match c.profiles {
        Some((p, true)) => {
            let _ = write!(
                s,
                " Profiles, each run's mean over its second half: largest difference {:.2}% of \
                 u_max.",
                p * 100.0
            );
        }
        Some((p, false)) => {
            let _ = write!(
                s,
                " The last profiles the two runs recorded (one run kept no profile series): \
                 largest difference {:.2}% of u_max.",
                p * 100.0
            );
        }
        None => {}
    }
    let _ = writeln!(s, "\n");
}

/// (dp, across, quantity, error) for each run of a convergence study,
/// coarsest first; the quantities are the entry's targets that have an
/// error against a reference.
pub fn convergence_rows(e: &EntryRuns) -> Vec<(f64, usize, Quantity, f64)> {
    let mut runs: Vec<(f64, &Run)> = e.convergence.iter().map(|(dp, r)| (*dp, r)).collect();
    if let Some(b) = e.baseline() {
        runs.push((b.job.case.particles.spacing, b));
    }
    runs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut rows = Vec::new();
    for t in &e.entry.target {
        for (dp, run) in &runs {
            if let Some(err) = measure::measure_run(run, t.quantity, t.at).and_then(|m| m.error) {
                rows.push((*dp, across(run), t.quantity, err));
            }
        }
    }
    rows
}

fn convergence(s: &mut String, e: &EntryRuns) {
    let rows = convergence_rows(e);
    let _ = writeln!(
        s,
        "Convergence (the same case at {} spacings; observed order p = ln(e₁/e₂)/ln(dp₁/dp₂) \
         between neighbours):\n\n| quantity | dp (m) | across | error | observed order |\n|---|---:|---:|---:|---:|",
        rows.iter()
            .map(|r| r.0.to_bits())
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    );
    const ROUNDING: f64 = 1e-12;
    let mut prev: Option<(f64, Quantity, f64)> = None;
    for &(dp, n, q, err) in &rows {
        let order = match prev {
            // Errors at rounding level (a spread of stations the filter
            // sees as one) have no order: their ratio is noise.
            Some((dp0, q0, e0)) if q0 == q && e0.abs() > ROUNDING && err.abs() > ROUNDING => {
                format!("{:.2}", (e0.abs() / err.abs()).ln() / (dp0 / dp).ln())
            }
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {n} | {} | {order} |",
            quantity_name(q, None),
            num(dp),
            pct(err)
        );
        prev = Some((dp, q, err));
    }
    let mut quantities: Vec<Quantity> = Vec::new();
    for r in &rows {
        if !quantities.contains(&r.2) {
            quantities.push(r.2);
        }
    }
    let fits: Vec<String> = quantities
        .iter()
        .filter_map(|&q| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.2 == q)
                .map(|r| (r.0, r.3))
                .collect();
            let (p, e_inf) = extrapolate(&pts)?;
            let name = quantity_name(q, None);
            Some(if ASYMPTOTIC.contains(&p) {
                format!("{name}: p = {p:.2}, e∞ = {}", pct(e_inf))
            } else {
                format!(
                    "{name}: p = {p:.2}, outside {}…{}, so not extrapolated (the three are not in \
                     the asymptotic range, or their differences are within the runs' fluctuation)",
                    ASYMPTOTIC.start(),
                    ASYMPTOTIC.end()
                )
            })
        })
        .collect();
    if !fits.is_empty() {
        let _ = writeln!(
            s,
            "\nExtrapolated from the three finest (e = e∞ + C·dpᵖ through all three; e∞ is \
             the error that refining the particles alone does not remove): {}.",
            fits.join("; ")
        );
    }
    let _ = writeln!(s);
}

/// The orders a convergence study's three finest may show and still be
/// extrapolated: the scheme is second order in the bulk and first order at
/// its walls, so an observed order far outside that says the errors'
/// differences are pre-asymptotic or the fluctuation of single steady
/// windows (a 0.03% wobble between three errors 0.1% apart moves a fitted
/// e∞ by more than itself).
const ASYMPTOTIC: std::ops::RangeInclusive<f64> = 1.0..=4.0;

/// (p, e∞) of e = e∞ + C·dpᵖ through the three finest of `points` (dp,
/// error), coarsest first; None where they do not converge monotonically
/// (successive differences of opposite signs, or too small to be more than
/// rounding) or the order falls outside 0.25…8.
pub fn extrapolate(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let [(h1, e1), (h2, e2), (h3, e3)] = points.get(points.len().checked_sub(3)?..)? else {
        return None;
    };
    let (d12, d23) = (e1 - e2, e2 - e3);
    if d12 * d23 <= 0.0 || d23.abs() < 1e-9 {
        return None;
    }
    // (h1ᵖ − h2ᵖ)/(h2ᵖ − h3ᵖ) grows with p (h1 > h2 > h3): bisect for the
    // measured ratio.
    let ratio = d12 / d23;
    let f = |p: f64| (h1.powf(p) - h2.powf(p)) / (h2.powf(p) - h3.powf(p)) - ratio;
    let (mut lo, mut hi) = (0.25, 8.0);
    if f(lo) > 0.0 || f(hi) < 0.0 {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let p = 0.5 * (lo + hi);
    let c = d23 / (h2.powf(p) - h3.powf(p));
    Some((p, e3 - c * h3.powf(p)))
}

#[cfg(test)]
mod tests {
    use super::extrapolate;

    #[test]
    fn extrapolation_recovers_an_offset_and_its_order() {
        // e = 0.0017 + 3e5·dp² at the plates' three spacings.
        let pts: Vec<(f64, f64)> = [4e-5, 2.8e-5, 2e-5]
            .iter()
            .map(|&h: &f64| (h, 0.0017 + 3e5 * h * h))
            .collect();
        let (p, e) = extrapolate(&pts).unwrap();
        assert!(
            (p - 2.0).abs() < 1e-9 && (e - 0.0017).abs() < 1e-12,
            "{p} {e}"
        );
        // Converging to zero at first order.
        let pts: Vec<(f64, f64)> = [4e-5, 2.8e-5, 2e-5]
            .iter()
            .map(|&h| (h, 150.0 * h))
            .collect();
        let (p, e) = extrapolate(&pts).unwrap();
        assert!((p - 1.0).abs() < 1e-9 && e.abs() < 1e-12, "{p} {e}");
        // Not monotone, or too few points: none.
        assert_eq!(
            extrapolate(&[(4e-5, 0.01), (2.8e-5, 0.003), (2e-5, 0.005)]),
            None
        );
        assert_eq!(extrapolate(&[(4e-5, 0.01), (2e-5, 0.005)]), None);
    }
}
