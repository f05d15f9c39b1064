//! The report against synthetic run results whose answers are known: an exact
//! profile and flow rate must give the analytic values, and a perturbed one
//! must show up as the right error.

mod support;
use chan::analytic::{Duct, Plates};
use chan::case::Case;
use chan::report::{comparisons, write_report, Comparison};
use chan::run::probes::{wall_shear_rate, Profile};
use chan::run::{
    FlowRates, Outcome, Packing, ProfileSeries, RunResult, SeriesProfile, ShearResult,
};
use support::checked_case as case;

const PLATES: &str = "case plates_test
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel {
    segment plates { length 0.4 mm  gap 1 mm }
    walls 4 layers
}
periodic
force 0.001 m/s2
particles { spacing 2e-5 m  smoothing 1.0 }
physics   { viscosity laminar  boundary noslip  sound auto  diffusion off }
time      { integrator verlet every 40  cfl 0.2  end 1 s  steady 1e-4 over 0.1 s }
output \"out/plates_test\" {
    profile at x = 0.2 mm along y
    flowrate at x = 0.1 mm, 0.3 mm
    shear at x = 0.2 mm
}
";

const DUCT: &str = "case duct_test
dimensions 3
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel {
    segment duct { length 0.6 mm  square 1 mm }
    walls 4 layers
}
periodic
force 0.001 m/s2
particles { spacing 5e-5 m  smoothing 1.0 }
physics   { viscosity laminar  boundary noslip  sound auto  diffusion off }
time      { integrator symplectic  cfl 0.2  end 1 s }
output \"out/duct_test\" {
    profile at x = 0.25 mm along z at y = 0.5 mm
    flowrate at x = 0.25 mm
    shear at x = 0.25 mm
}
";

fn result(
    name: &str,
    stations: Vec<f64>,
    q: f64,
    profiles: Vec<ProfileSeries>,
    shear: Vec<ShearResult>,
) -> RunResult {
    let n = stations.len();
    RunResult {
        case: name.into(),
        backend: "synthetic".into(),
        sound_speed: 0.05,
        sound_reason: "chosen for the test".into(),
        particles: 1000,
        fluid: 800,
        walls: 200,
        buffer: 0,
        particles_final: 1000,
        steps: 500,
        time: 0.5,
        last_dt: 1e-3,
        wall_seconds: 2.0,
        outcome: Outcome::Steady {
            tolerance: 1e-4,
            window: 0.1,
        },
        signal: None,
        started_utc: "2026-12-18T09:00:00Z".into(),
        finished_utc: "2026-12-18T09:01:00Z".into(),
        resumed_utc: None,
        // A start-up ramp, then the exact value.
        flow_rates: FlowRates {
            stations,
            times: vec![0.1, 0.2, 0.3, 0.4, 0.5],
            values: [0.4, 0.7, 0.9, 0.98, 1.0]
                .iter()
                .map(|f| vec![f * q; n])
                .collect(),
            final_mean: None,
            final_std: None,
            final_window: 0.0,
        },
        profiles,
        shear,
        frames: vec![],
        packing: vec![],
        exchange: None,
        fluid_final: 800,
        inflow: None,
    }
}

fn bins(n: usize, dp: f64) -> Vec<f64> {
    (0..n).map(|k| (k as f64 + 0.5) * dp).collect()
}

fn find<'a>(c: &'a [Comparison], prefix: &str) -> &'a Comparison {
    c.iter()
        .find(|c| c.name.starts_with(prefix))
        .unwrap_or_else(|| panic!("no `{prefix}` in {c:#?}"))
}

fn plates_result(case: &Case, q_factor: f64) -> RunResult {
    let (gap, dp) = (1e-3, 2e-5);
    let p = Plates {
        gap,
        g: case.body_force,
        nu: case.fluid.viscosity,
    };
    let coord = bins(50, dp);
    let u: Vec<f64> = coord.iter().map(|&y| p.u(y)).collect();
    let prof = Profile {
        bins: (0..50).collect(),
        coord: coord.clone(),
        u: u.clone(),
        samples: vec![1; 50],
    };
    let series = ProfileSeries {
        x: 2e-4,
        along: "y".into(),
        through: None,
        walls: Some((0.0, gap)),
        rows: (0..50).zip(coord.iter().copied()).collect(),
        times: vec![0.5],
        profiles: vec![SeriesProfile {
            bins: (0..50).collect(),
            coord,
            u,
        }],
    };
    let shear = ShearResult {
        x: 2e-4,
        rate: wall_shear_rate(&prof, (0.0, gap)),
    };
    result(
        &case.name,
        vec![1e-4, 3e-4],
        p.flow_rate() * q_factor,
        // The shear probe reads the profile probe's line: one profile.
        vec![series],
        vec![shear],
    )
}

#[test]
fn plates_exact_and_perturbed() {
    let case = case(PLATES);
    let exact = comparisons(&case, &plates_result(&case, 1.0));
    let fre = find(&exact, "f·Re");
    assert_eq!(fre.analytic, Some(96.0));
    assert!((fre.measured - 96.0).abs() < 1e-9, "{fre:?}");
    let err = find(&exact, "profile error");
    assert!(err.measured.abs() < 1e-12, "{err:?}");
    let umax = find(&exact, "u_max");
    // 50 bins: the two middle ones sit dp/2 off the centre, in both.
    assert!(umax.rel_error.unwrap().abs() < 1e-12, "{umax:?}");
    let shear = find(&exact, "wall shear");
    assert!((shear.analytic.unwrap() - 0.5).abs() < 1e-12, "{shear:?}");
    assert!(shear.rel_error.unwrap().abs() < 1e-9, "{shear:?}");
    for c in exact
        .iter()
        .filter(|c| c.name.starts_with("flow rate Q at"))
    {
        assert!(c.rel_error.unwrap().abs() < 1e-12, "{c:?}");
    }
    assert!(find(&exact, "spread").measured.abs() < 1e-15);

    // +1% flow rate: f·Re ∝ 1/V̄ drops by ~1%, f ∝ 1/V̄² by ~2%.
    let off = comparisons(&case, &plates_result(&case, 1.01));
    let q = find(&off, "flow rate Q, mean");
    assert!((q.rel_error.unwrap() - 0.01).abs() < 1e-9, "{q:?}");
    let fre = find(&off, "f·Re");
    assert!((fre.measured / 96.0 - 1.0 / 1.01).abs() < 1e-9, "{fre:?}");
    assert!((fre.rel_error.unwrap() + 0.0099).abs() < 1e-4, "{fre:?}");
    let f = find(&off, "friction factor");
    assert!((f.rel_error.unwrap() + 0.0197).abs() < 1e-4, "{f:?}");
    let re = find(&off, "Reynolds");
    assert!((re.rel_error.unwrap() - 0.01).abs() < 1e-9, "{re:?}");
}

#[test]
fn plates_reference_uses_the_built_gap() {
    // 0.985 mm at dp = 2e-5 m builds 49 layers = 0.98 mm.
    let case = case(&PLATES.replace("gap 1 mm", "gap 0.985 mm"));
    let built = Plates {
        gap: 0.98e-3,
        g: 1e-3,
        nu: 1e-6,
    };
    let mut r = plates_result(&case, 1.0);
    r.profiles[0].walls = Some((0.0, 0.98e-3));
    r.flow_rates
        .values
        .last_mut()
        .unwrap()
        .fill(built.flow_rate());
    let c = comparisons(&case, &r);
    assert!(
        (find(&c, "flow rate Q, mean").analytic.unwrap() / built.flow_rate() - 1.0).abs() < 1e-12
    );
    assert!((find(&c, "f·Re").measured - 96.0).abs() < 1e-9);
}

/// The DUCT case's square section of side `side` as eq. (15a) sees it.
fn square_duct(case: &Case, side: f64) -> Duct {
    Duct {
        width: side,
        height: side,
        g: case.body_force,
        nu: case.fluid.viscosity,
    }
}

fn duct_result(case: &Case, q_factor: f64) -> (RunResult, Duct) {
    let (side, dp) = (1e-3, 5e-5);
    let d = square_duct(case, side);
    let coord = bins(20, dp);
    // The line along z through y = 0.5 mm, the duct's axis.
    let u: Vec<f64> = coord.iter().map(|&z| d.u(0.0, z - side / 2.0)).collect();
    let series = ProfileSeries {
        x: 2.5e-4,
        along: "z".into(),
        through: Some(("y".into(), side / 2.0)),
        walls: Some((0.0, side)),
        rows: (0..20).zip(coord.iter().copied()).collect(),
        times: vec![0.5],
        profiles: vec![SeriesProfile {
            bins: (0..20).collect(),
            coord,
            u,
        }],
    };
    // The measured wall shear: a second-order one-sided difference of eq. (15a).
    let e = 1e-3 * side;
    let b = side / 2.0;
    let fd = (4.0 * d.u(0.0, b - e) - d.u(0.0, b - 2.0 * e)) / (2.0 * e);
    let shear = ShearResult {
        x: 2.5e-4,
        rate: Some((fd, fd)),
    };
    let r = result(
        &case.name,
        vec![2.5e-4],
        d.flow_rate() * q_factor,
        vec![series],
        vec![shear],
    );
    (r, d)
}

#[test]
fn square_duct_exact_and_perturbed() {
    let case = case(DUCT);
    let (r, d) = duct_result(&case, 1.0);
    let exact = comparisons(&case, &r);
    let fre = find(&exact, "f·Re");
    assert!((fre.analytic.unwrap() - 56.908).abs() < 1e-3, "{fre:?}");
    assert!((fre.measured - 56.908).abs() < 1e-3, "{fre:?}");
    let q = find(&exact, "flow rate Q");
    assert!((q.analytic.unwrap() / d.flow_rate() - 1.0).abs() < 1e-12);
    assert!(find(&exact, "profile error").measured.abs() < 1e-12);
    assert!(find(&exact, "centre-line u").rel_error.unwrap().abs() < 1e-12);
    // The differentiated series against a finite difference of eq. (15a).
    let shear = find(&exact, "wall shear");
    assert!(shear.rel_error.unwrap().abs() < 1e-5, "{shear:?}");
    // No spread with a single station.
    assert!(exact.iter().all(|c| !c.name.starts_with("spread")));

    let (r, _) = duct_result(&case, 1.01);
    let off = comparisons(&case, &r);
    let fre = find(&off, "f·Re");
    assert!((fre.rel_error.unwrap() + 0.0099).abs() < 1e-4, "{fre:?}");
    let v = find(&off, "mean velocity");
    assert!((v.rel_error.unwrap() - 0.01).abs() < 1e-9, "{v:?}");
}

/// The centre-line u of a duct is the value at the centre, from a fit, once
/// per point: two probes crossing at the axis (along y and along z) give one
/// comparison, and a uniform 1% excess reads +1% whichever way they cross
/// (the bins next to the centre sit at different distances from it along
/// the two lines).
#[test]
fn the_centre_line_value_is_fitted_once_per_point() {
    let case = case(DUCT);
    let (side, dp) = (1e-3, 5e-5);
    let d = square_duct(&case, side);
    // Along y the bins straddle the centre; along z one bin sits on it.
    let along = |axis: &str, coord: Vec<f64>| {
        let u: Vec<f64> = coord
            .iter()
            .map(|&c| {
                let s = c - side / 2.0;
                1.01 * if axis == "y" {
                    d.u(s, 0.0)
                } else {
                    d.u(0.0, s)
                }
            })
            .collect();
        ProfileSeries {
            x: 2.5e-4,
            along: axis.into(),
            through: Some((if axis == "y" { "z" } else { "y" }.into(), side / 2.0)),
            walls: Some((0.0, side)),
            rows: (0..coord.len()).zip(coord.iter().copied()).collect(),
            times: vec![0.5],
            profiles: vec![SeriesProfile {
                bins: (0..coord.len()).collect(),
                coord,
                u,
            }],
        }
    };
    let z: Vec<f64> = (0..21).map(|k| k as f64 * dp).collect();
    let r = result(
        &case.name,
        vec![2.5e-4],
        d.flow_rate(),
        vec![along("y", bins(20, dp)), along("z", z)],
        vec![],
    );
    let c = comparisons(&case, &r);
    let centre: Vec<&Comparison> = c
        .iter()
        .filter(|c| c.name.starts_with("centre-line u"))
        .collect();
    assert_eq!(centre.len(), 1, "{centre:#?}");
    assert!(
        centre[0].name.contains("2 profile(s)"),
        "{}",
        centre[0].name
    );
    let e = centre[0].rel_error.unwrap();
    assert!((e - 0.01).abs() < 1e-12, "{e}");
    assert!(
        (centre[0].analytic.unwrap() / d.u(0.0, 0.0) - 1.0).abs() < 1e-3,
        "{:?} against {}",
        centre[0].analytic,
        d.u(0.0, 0.0)
    );
}

/// A centred 2D step whose layer difference is odd: 21 layers wide, 10
/// narrow. fit_axis builds the narrow part 11 layers (centring needs an
/// even difference); a plain round() of 1 mm / 0.1 mm says 10.
const ODD_STEP: &str = "case odd_step
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel {
    segment wide   { length 1 mm  gap 2.1 mm }
    segment narrow { length 1 mm  gap 1 mm }
    align centre
    walls 4 layers
}
periodic
force 0.001 m/s2
particles { spacing 1e-4 m  smoothing 1.0 }
physics   { viscosity laminar  boundary noslip  sound auto  diffusion off }
time      { integrator symplectic  cfl 0.2  end 1 s }
output \"out/odd_step\" {
    flowrate at x = 0.5 mm, 1.5 mm
}
";

#[test]
fn lubrication_estimate_describes_the_section_fit_axis_built() {
    let case = case(ODD_STEP);
    let plan = chan::geometry::plan(&case).unwrap();
    let dp = case.particles.spacing;
    let rows: Vec<usize> = plan.domain.segments.iter().map(|r| r.across().0).collect();
    assert_eq!(rows, [21, 11], "{:?}", plan.notes);
    // The sections as the fill laid them, from the particles' rows.
    let mut built = case.clone();
    for (seg, n) in built.channel.segments.iter_mut().zip(&rows) {
        seg.section = chan::case::Section::Gap(*n as f64 * dp);
    }
    let (q_built, _) = chan::analytic::lubrication(&built);
    // What rounding each gap alone gives (10 layers narrow): 22% less.
    let mut rounded = case.clone();
    rounded.channel.segments[1].section = chan::case::Section::Gap(10.0 * dp);
    let (q_rounded, _) = chan::analytic::lubrication(&rounded);
    assert!(q_built / q_rounded > 1.2, "{q_built} {q_rounded}");

    let r = result(&case.name, vec![5e-4, 1.5e-3], q_built, vec![], vec![]);
    let c = comparisons(&case, &r);
    let at = find(&c, "flow rate Q at x = 1.5 mm");
    assert!(at.name.contains("lubrication estimate"), "{at:?}");
    assert_eq!(at.analytic, Some(q_built), "{at:?}");
    assert!(at.rel_error.unwrap().abs() < 1e-12, "{at:?}");
}

#[test]
fn several_segments_get_the_lubrication_estimate() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/expansion_contraction2d.chan"
    ))
    .unwrap();
    let case = case(&src);
    // The estimate is for the sections as built: 0.4925 mm is 16.5 dp,
    // built as 17 layers, and Q goes as its cube.
    let (q_lub, _) = chan::analytic::lubrication(&chan::geometry::as_built(&case).unwrap());
    let (q_nominal, _) = chan::analytic::lubrication(&case);
    assert!(q_lub / q_nominal > 1.08, "{q_lub} {q_nominal}");
    let mut r = result(&case.name, vec![-2e-3, 2e-3, 6e-3], q_lub, vec![], vec![]);
    r.flow_rates.values.last_mut().unwrap()[1] *= 1.02;
    let c = comparisons(&case, &r);
    let at = find(&c, "flow rate Q at x = 2 mm");
    assert!(at.name.contains("lubrication estimate"), "{at:?}");
    assert!((at.rel_error.unwrap() - 0.02).abs() < 1e-9);
    let spread = find(&c, "spread");
    assert!(
        (spread.measured - 0.02 / (1.0 + 0.02 / 3.0)).abs() < 1e-9,
        "{spread:?}"
    );
    assert!(c.iter().all(|c| !c.name.starts_with("f·Re")));
}

#[test]
fn write_report_writes_json_markdown_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let case = case(PLATES);
    let r = plates_result(&case, 1.0);
    let report = write_report(dir.path(), &case, &r, None).unwrap();
    assert_eq!(report.comparisons, comparisons(&case, &r));
    assert_eq!(report.plots, ["profile_1.svg", "flowrate.svg"]);

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(json["case"]["name"], "plates_test");
    assert_eq!(json["outcome"]["kind"], "steady");
    let fre = json["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "f·Re")
        .unwrap();
    assert!((fre["measured"].as_f64().unwrap() - 96.0).abs() < 1e-9);
    assert_eq!(
        json["final_flow_rates"]["values"].as_array().unwrap().len(),
        2
    );
    assert_eq!(json["final_profiles"][0]["u"].as_array().unwrap().len(), 50);

    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(
        md.contains("**Stopped because** the flow was steady at t = 0.5 s"),
        "{md}"
    );
    assert!(md.contains("| f·Re | 96 | 96 |  | 0.000 % |"), "{md}");
    assert!(md.contains("](flowrate.svg)") && md.contains("](profile_1.svg)"));
    assert!(md.contains("chosen for the test"));
    // Names with |…| must not split table cells: 5 columns, 6 bars a row.
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| ")).collect();
    assert_eq!(rows.len(), report.comparisons.len() + 1);
    for row in rows {
        assert_eq!(row.replace("\\|", "").matches('|').count(), 6, "{row}");
    }

    for name in &report.plots {
        let svg = std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{name}"
        );
        assert!(svg.contains("<text"), "{name} has no labels");
    }
    let prof = std::fs::read_to_string(dir.path().join("profile_1.svg")).unwrap();
    assert!(prof.contains("u (10⁻⁶ m/s)") && prof.contains("y (mm)") && prof.contains("analytic"));
    let flow = std::fs::read_to_string(dir.path().join("flowrate.svg")).unwrap();
    assert!(flow.contains("t (s)") && flow.contains("x = 0.1 mm") && flow.contains("analytic"));
}

#[test]
fn a_blown_up_run_still_gets_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let case = case(PLATES);
    let mut r = plates_result(&case, 1.0);
    r.outcome = Outcome::BlewUp {
        message: "density out of range".into(),
        step: 17,
        id: 42,
    };
    r.flow_rates.values.last_mut().unwrap()[0] = f64::NAN;
    r.profiles[0].profiles[0].u[3] = f64::INFINITY;
    let report = write_report(dir.path(), &case, &r, None).unwrap();
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(
        md.contains("blew up at step 17 (particle 42): density out of range"),
        "{md}"
    );
    assert_eq!(report.plots.len(), 2);
    // NaN becomes null in JSON rather than failing.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert!(json["final_flow_rates"]["values"][0].is_null());
}

/// The packing series becomes a note (the end and the closest over the
/// run); a collapse below half a spacing is a warning that says when and
/// where.
#[test]
fn the_report_says_how_the_packing_held_and_warns_when_it_collapsed() {
    let dir = tempfile::tempdir().unwrap();
    let case = case(PLATES);
    let mut r = plates_result(&case, 1.0);
    let at = |time: f64, closest: f64, x: f64, close_fraction: f64| Packing {
        time,
        closest,
        at: [x, 5e-4, 0.0],
        close_fraction,
    };
    r.packing = vec![
        at(0.0, 1.0, 1e-4, 0.0),
        at(0.25, 0.83, 2e-4, 0.001),
        at(0.5, 0.78, 3e-4, 0.012),
    ];
    let report = write_report(dir.path(), &case, &r, None).unwrap();
    let note = report
        .notes
        .iter()
        .find(|n| n.starts_with("packing (packing.csv)"))
        .unwrap_or_else(|| panic!("{:#?}", report.notes));
    assert!(
        note.contains("closest fluid pair 0.78 dp apart (at x = 0.3 mm), and 1.20% of the fluid")
            && note.contains("the closest over the run, 0.78 dp, at t = 0.5 s"),
        "{note}"
    );
    assert!(
        !report.notes.iter().any(|n| n.starts_with("warning:")),
        "{:#?}",
        report.notes
    );

    // It collapses at 0.25 s and recovers a little by the end.
    r.packing = vec![
        at(0.0, 1.0, 1e-4, 0.0),
        at(0.25, 0.31, 2e-4, 0.03),
        at(0.5, 0.42, 3e-4, 0.05),
    ];
    let report = write_report(dir.path(), &case, &r, None).unwrap();
    let warning = report
        .notes
        .iter()
        .find(|n| n.starts_with("warning: the packing collapsed"))
        .unwrap_or_else(|| panic!("{:#?}", report.notes));
    assert!(
        warning.contains("by t = 0.25 s two fluid particles were 0.31 dp apart (at x = 0.2 mm)"),
        "{warning}"
    );
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(md.contains("warning: the packing collapsed"), "{md}");
}

/// The counts name the buffer particles (console and report alike), and the
/// report records how it was made.
#[test]
fn report_names_buffer_particles_and_records_provenance() {
    let dir = tempfile::tempdir().unwrap();
    let case = case(PLATES);
    let mut r = plates_result(&case, 1.0);
    (r.particles, r.fluid, r.walls, r.buffer, r.particles_final) = (6464, 4800, 1424, 240, 6452);
    let p = chan::io::provenance::Provenance {
        chan_version: "0.1.0".into(),
        git_describe: Some("v0.1.0-3-gabcdef".into()),
        command_line: vec!["chan".into(), "run".into(), "c.chan".into()],
        backend: "CPU, 2 thread(s)".into(),
        threads_requested: 0,
        started_utc: r.started_utc.clone(),
        finished_utc: r.finished_utc.clone(),
        resumed_utc: None,
        input: Some("c.chan".into()),
        input_copy: Some("input.chan".into()),
        overrides: Vec::new(),
    };
    let report = write_report(dir.path(), &case, &r, Some(&p)).unwrap();
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(
        md.contains(
            "6464 particles (4800 fluid, 1424 wall, 240 buffer) at the start, 6452 at the end"
        ),
        "{md}"
    );
    assert_eq!(
        chan::io::format::particle_counts(6464, 4800, 1424, 240),
        "6464 particles (4800 fluid, 1424 wall, 240 buffer)"
    );
    assert!(
        md.contains("chan 0.1.0 (v0.1.0-3-gabcdef); `chan run c.chan`"),
        "{md}"
    );
    assert!(
        md.contains("2026-12-18T09:00:00Z to 2026-12-18T09:01:00Z"),
        "{md}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(json["case"]["buffer"], 240);
    assert_eq!(json["provenance"]["input_copy"], "input.chan");
    let back: chan::report::Report =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(back.provenance, report.provenance);
}

/// A report.json written before the buffer count and the provenance were
/// recorded still reads back (`chan validate --reuse`, the runs' record).
#[test]
fn older_reports_still_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let case = case(PLATES);
    let r = plates_result(&case, 1.0);
    write_report(dir.path(), &case, &r, None).unwrap();
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    let o = json.as_object_mut().unwrap();
    o.remove("provenance");
    o.remove("interrupted_by");
    let c = o["case"].as_object_mut().unwrap();
    c.remove("buffer");
    c.remove("particles_final");
    let back: chan::report::Report = serde_json::from_value(json).unwrap();
    assert_eq!(back.case.buffer, 0);
    assert!(back.provenance.is_none());
}
