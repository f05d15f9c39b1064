//! GPU building blocks against CPU references, on whatever adapter wgpu
//! finds (CI: lavapipe, installed by `.ci/run`, which sets
//! CHAN_REQUIRE_GPU=1 so a missing adapter fails there instead of skipping).

use chan::gpu::{scan::Scan, sort::CountingSort, Gpu};
use proptest::prelude::*;
use std::sync::OnceLock;

fn gpu() -> Option<&'static Gpu> {
    static GPU: OnceLock<Option<Gpu>> = OnceLock::new();
    GPU.get_or_init(|| match Gpu::new() {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.describe());
            Some(g)
        }
        Err(e) if std::env::var_os("CHAN_REQUIRE_GPU").is_some() => panic!("{e}"),
        Err(e) => {
            eprintln!("GPU tests skipped: {e}");
            None
        }
    })
    .as_ref()
}

/// A small deterministic generator (xorshift), so large inputs are cheap.
fn values(n: usize, seed: u64, below: u32) -> Vec<u32> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % below as u64) as u32
        })
        .collect()
}

fn cpu_exclusive(v: &[u32]) -> Vec<u32> {
    let mut acc = 0u32;
    v.iter()
        .map(|&x| {
            let out = acc;
            acc = acc.wrapping_add(x);
            out
        })
        .collect()
}

/// Sizes around the workgroup (256), multi-level ones, and one above
/// 65,535 workgroups (the dispatch's per-dimension limit).
#[test]
fn prefix_sum_matches_the_cpu() {
    let Some(g) = gpu() else { return };
    let scan = Scan::new(g);
    for (k, &n) in [
        1usize,
        7,
        255,
        256,
        257,
        1000,
        65_536 + 3,
        256 * 65_535 + 1_000,
    ]
    .iter()
    .enumerate()
    {
        let v = values(n, 11 + k as u64, 16);
        assert_eq!(scan.exclusive(g, &v).unwrap(), cpu_exclusive(&v), "n = {n}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn prefix_sum_random(v in prop::collection::vec(0u32..1000, 0..5000)) {
        if let Some(g) = gpu() {
            prop_assert_eq!(Scan::new(g).exclusive(g, &v).unwrap(), cpu_exclusive(&v));
        }
    }
}

/// The sort gives the CPU's stable order by cell, and each cell's end.
#[test]
fn counting_sort_matches_a_stable_cpu_sort() {
    let Some(g) = gpu() else { return };
    let sort = CountingSort::new(g);
    for (k, &(n, cells)) in [
        (1usize, 1u32),
        (100, 7),
        (257, 1000),
        (100_000, 4_096),
        (1_000_003, 70_001),
    ]
    .iter()
    .enumerate()
    {
        let keys = values(n, 101 + k as u64, cells);
        let got = sort.sort(g, &keys, cells).unwrap();
        let mut expect: Vec<u32> = (0..n as u32).collect();
        expect.sort_by_key(|&i| keys[i as usize]);
        assert_eq!(got.order, expect, "n = {n}, cells = {cells}");
        let mut end = 0u32;
        for c in 0..cells {
            end += keys.iter().filter(|&&key| key == c).count() as u32;
            if c % 997 == 0 || c + 1 == cells {
                assert_eq!(got.ends[c as usize], end, "cell {c}");
            }
        }
    }
}

/// A read-back the device refuses (here: a buffer that cannot be mapped)
/// is an error that says what was being read, not a panic.
#[test]
fn a_refused_read_back_is_an_error() {
    let Some(g) = gpu() else { return };
    let buf = g.upload("not mappable", &[1u32, 2, 3]);
    let e = g
        .read_mapped::<u32>(&buf, "reading a test buffer")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("the GPU failed while reading a test buffer: "),
        "{e}"
    );
}

/// A buffer larger than the device allows is a message with the numbers.
#[test]
fn too_big_is_a_message() {
    let Some(g) = gpu() else { return };
    let e = g
        .check_size("the particles", u64::MAX)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the particles needs") && e.contains("this GPU allows"),
        "{e}"
    );
}

// ---- The SPH shader: its uniform block, and each physics term against
// its Rust twin in `chan::physics`.

use chan::engine::grid::Grid;
use chan::engine::Params;
use chan::gpu::shaders;
use chan::gpu::uniforms::{Counts, Uniforms};
use chan::physics::{
    boundary::MirrorFit, continuity, diffusion, diffusion::GradientSum, kernel::Kernel, momentum,
    momentum::GradientMoments, shifting, timestep, viscosity, viscosity::LaplacianMoments,
};
use wgpu::naga;

/// The whole SPH shader parsed and validated by naga (what wgpu does before
/// it builds a pipeline), so a broken shader fails here without an adapter.
fn parse_and_validate(source: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
    module
}

/// Rust's `repr(C)` offsets are where WGSL's uniform layout puts each
/// field (naga's layout of the generated declaration, in the real shader),
/// and the block is as long as WGSL's struct.
#[test]
fn uniform_block_layout_matches_wgsl() {
    let module = parse_and_validate(&shaders::sph());
    let (members, span) = module
        .types
        .iter()
        .find_map(|(_, t)| match (&t.name, &t.inner) {
            (Some(n), naga::TypeInner::Struct { members, span }) if n == Uniforms::WGSL_NAME => {
                Some((members.clone(), *span))
            }
            _ => None,
        })
        .expect("the uniform struct in the shader");
    assert_eq!(members.len(), Uniforms::FIELDS.len());
    for (m, f) in members.iter().zip(Uniforms::FIELDS) {
        assert_eq!(m.name.as_deref(), Some(f.name));
        assert_eq!(m.offset as usize, f.offset, "offset of {}", f.name);
    }
    assert_eq!(span as usize, std::mem::size_of::<Uniforms>());
}

/// Functions of the physics shader and the public functions of
/// `src/physics`, as `<module or type>_<function>` in snake case.
fn physics_names() -> (Vec<String>, Vec<String>) {
    let src = format!(
        "{}@group(0) @binding(0) var<uniform> P: Params;\n{}",
        Uniforms::wgsl(),
        shaders::PHYSICS
    );
    let wgsl: Vec<String> = parse_and_validate(&src)
        .functions
        .iter()
        .filter_map(|(_, f)| f.name.clone())
        .collect();
    let snake = |s: &str| {
        let mut o = String::new();
        for (i, c) in s.chars().enumerate() {
            if c.is_uppercase() && i > 0 {
                o.push('_');
            }
            o.push(c.to_ascii_lowercase());
        }
        o
    };
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/src/physics");
    let mut rust = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let module = path.file_stem().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut owner = module.clone();
        for line in text.lines() {
            if let Some(rest) = line.strip_prefix("impl") {
                // `impl X`, `impl<T: Real> X<T>`: the type after the generics.
                let rest = match rest.strip_prefix('<') {
                    Some(g) => g.split_once("> ").map_or("", |(_, r)| r),
                    None => rest.trim_start(),
                };
                owner = snake(rest.split([' ', '<']).next().unwrap());
            } else if line == "}" {
                owner = module.clone();
            } else if line.starts_with("mod tests") || line.starts_with("#[cfg(test)]") {
                break;
            }
            if let Some(rest) = line.trim_start().strip_prefix("pub fn ") {
                let name = rest.split(['(', '<']).next().unwrap();
                rust.push(format!("{owner}_{name}"));
            }
        }
    }
    (wgsl, rust)
}

/// Formulas of `src/physics` the GPU does not evaluate, and why.
const CPU_ONLY: &[(&str, &str)] = &[
    (
        "kernel_new",
        "constructor: its constants go into the uniform block",
    ),
    ("kernel_support", "constant: the uniform block holds (2h)²"),
    (
        "kernel_cell_size",
        "the neighbour grid is set up on the CPU",
    ),
    ("eos_new", "constructor: ρ0 and B go into the uniform block"),
    (
        "momentum_pressure",
        "the direct form; both backends take pressure_split",
    ),
    (
        "shifting_lattice_sum",
        "a constant of the run, in the uniform block",
    ),
    (
        "shifting_spaced_lattice_sum",
        "the lattice sum's own loop, for the developed start's packing (before the engine)",
    ),
    (
        "shifting_compression_gain",
        "the developed start lays its packing with it, before the engine",
    ),
    (
        "shifting_rate",
        "a constant of the run (per second), in the uniform block",
    ),
    ("slabs_new", "the slabs are laid out on the CPU"),
    (
        "slabs_remove_mean",
        "a reduction: the slab_sum and slab_remove entry points",
    ),
    (
        "cholesky_factor",
        "the shader's solves are written out in mirror_fit_solve, laplacian_moments_finish and gradient_moments_adjugate",
    ),
    (
        "cholesky_solve",
        "the shader's solves are written out in mirror_fit_solve, laplacian_moments_finish and gradient_moments_adjugate",
    ),
    (
        "f64x4_from_fn",
        "the CPU pair loop's packed lanes (physics::real); WGSL has vectors of its own",
    ),
    (
        "mirror_fit_add_fields",
        "MirrorFit::add with the neighbour's (p, u, v, w) already packed (the CPU's fit source packs them once per evaluation); the shader's mirror_fit_add makes the same sums",
    ),
    (
        "gradient_sum_add_g",
        "GradientSum::add's gradient sums alone, for the CPU's packed loop over a cluster (in passes of six sums); the shader's gradient_sum_add makes the same sums",
    ),
    (
        "gradient_sum_add_m_row",
        "GradientSum::add's matrix row alone, for the CPU's packed loop over a cluster (in passes of six sums); the shader's gradient_sum_add makes the same sums",
    ),
    ("f64x4_abs", "a lane-wise abs of the CPU's packed lanes"),
    ("f64x4_sqrt", "a lane-wise square root of the CPU's packed lanes"),
    (
        "kernel_inside",
        "the support test of kernel_w and kernel_grad_factor, apart for the CPU's clusters of four, whose lanes are masked",
    ),
    (
        "kernel_w_inside",
        "kernel_w past its support test (the CPU's clusters of four mask their lanes instead)",
    ),
    (
        "kernel_grad_factor_inside",
        "kernel_grad_factor past its support test (the CPU's clusters of four mask their lanes instead)",
    ),
    (
        "gradient_sum_lane",
        "one lane of the CPU's packed gradient sums (the clusters of four)",
    ),
    (
        "laplacian_moments_lane",
        "one lane of the CPU's packed tensor moments (the clusters of four)",
    ),
    (
        "gradient_moments_lane",
        "one lane of the CPU's packed pressure moments (the clusters of four)",
    ),
    (
        "gradient_moments_correct_rows",
        "GradientMoments::correct for several vectors at one factorisation; the shader's velocity_moments_rate inverts M by its adjugate once",
    ),
    (
        "velocity_moments_lane",
        "one lane of the CPU's packed velocity moments (the clusters of four)",
    ),
    ("f64x4_max", "a lane-wise max of the CPU's packed lanes"),
    (
        "timestep_viscous_limit",
        "a constant of the run, in the uniform block",
    ),
];

/// Shader helpers with no Rust function of their own, and why.
const WGSL_ONLY: &[(&str, &str)] = &[
    ("ln_1p", "f64::ln_1p, which Eos calls; WGSL has none"),
    ("exp_m1", "f64::exp_m1, which Eos calls; WGSL has none"),
    (
        "mirror_fit_solve",
        "the solve inside MirrorFit::finish (physics::cholesky there)",
    ),
    (
        "gradient_moments_adjugate",
        "M's inverse times its determinant, which GradientMoments::correct and VelocityMoments::rate take by Cholesky (physics::cholesky)",
    ),
    (
        "laplacian_pairs",
        "the index pairs' products, inline in LaplacianMoments::add",
    ),
];

/// Every formula lives once in `src/physics` and the shader has a function
/// of the same name for each (docs/ARCHITECTURE.md's invariant), so a new
/// term on one side only fails here.
#[test]
fn every_physics_formula_has_its_wgsl_twin() {
    let (wgsl, rust) = physics_names();
    let listed = |l: &[(&str, &str)], n: &str| l.iter().any(|(k, _)| *k == n);
    for n in &rust {
        assert!(
            wgsl.contains(n) || listed(CPU_ONLY, n),
            "src/physics has `{n}`: add its twin to src/gpu/shaders/physics.wgsl, or say in CPU_ONLY why the GPU needs none"
        );
    }
    for n in &wgsl {
        assert!(
            rust.contains(n) || listed(WGSL_ONLY, n),
            "physics.wgsl has `{n}` with no Rust twin in src/physics"
        );
    }
    for (n, _) in CPU_ONLY {
        assert!(rust.contains(&n.to_string()), "CPU_ONLY names `{n}`, gone");
    }
}

/// The harness: each entry point evaluates one term per workgroup, item i
/// reading its arguments from inp[3i..3i + 3] (a, b, c) and writing out[i];
/// the fits read one neighbourhood from inp (see `fit_inputs`).
const TERMS: &str = r#"
@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> inp: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> out: array<vec4<f32>>;

fn a_of(i: u32) -> vec4<f32> {
    return inp[3u * i];
}
fn b_of(i: u32) -> vec4<f32> {
    return inp[3u * i + 1u];
}
fn c_of(i: u32) -> vec4<f32> {
    return inp[3u * i + 2u];
}

@compute @workgroup_size(1)
fn probe_kernel(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    out[w.x] = vec4<f32>(kernel_w(a.x), kernel_grad_factor(a.x), 0.0, 0.0);
}

@compute @workgroup_size(1)
fn probe_eos(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    out[w.x] = vec4<f32>(eos_pressure(a.x), eos_drho(a.y), 0.0, 0.0);
}

@compute @workgroup_size(1)
fn probe_continuity_pressure(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    let b = b_of(w.x);
    let c = c_of(w.x);
    out[w.x] = vec4<f32>(continuity_rate(a.x, a.y, a.z),
        momentum_pressure_split(a.w, b.x, b.y, b.z, b.w, a.z),
        momentum_pressure_difference(a.x, c.x, c.y, c.z, a.z), 0.0);
}

@compute @workgroup_size(1)
fn probe_laminar(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    let b = b_of(w.x);
    let c = c_of(w.x);
    out[w.x] = vec4<f32>(viscosity_laminar(a.x, a.y, a.z, a.w),
        viscosity_laplacian_norm(b.x, b.y, b.z, b.w), viscosity_renormalisation(c.x, u32(c.y)),
        0.0);
}

@compute @workgroup_size(1)
fn probe_artificial(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    let b = b_of(w.x);
    let c = c_of(w.x);
    out[w.x] = vec4<f32>(viscosity_artificial(a.x, a.y, a.z, a.w, b.x, b.y, b.z, b.w, c.x),
        0.0, 0.0, 0.0);
}

@compute @workgroup_size(1)
fn probe_psi(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    out[w.x] = vec4<f32>(diffusion_psi(a.x, b_of(w.x).xyz, c_of(w.x).xyz, a.yzw), 0.0, 0.0, 0.0);
}

@compute @workgroup_size(1)
fn probe_diffusion_rate(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    out[w.x] = vec4<f32>(diffusion_rate(a.x, a.y, a.z, a.w, b_of(w.x).x), 0.0, 0.0, 0.0);
}

@compute @workgroup_size(1)
fn probe_shifting(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    let b = b_of(w.x);
    out[w.x] = vec4<f32>(shifting_pair(a.x, a.y, a.z), shifting_acceleration(a.w, b.x, c_of(w.x).xyz));
}

@compute @workgroup_size(1)
fn probe_relax_slabs(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    let b = b_of(w.x);
    out[w.x] = vec4<f32>(shifting_relax(a.x, a.y, a.z, a.w, b.x), slabs_at(b.y, u32(b.z)), 0.0);
}

@compute @workgroup_size(1)
fn probe_time_step(@builtin(workgroup_id) w: vec3<u32>) {
    let a = a_of(w.x);
    let b = b_of(w.x);
    out[w.x] = vec4<f32>(timestep_dt(a.x, a.y, a.z, a.w, b.x, b.y), 0.0, 0.0, 0.0);
}

// inp[0] = (count, dim, 0, 0), inp[1] = the offset; per neighbour two rows.
@compute @workgroup_size(1)
fn probe_mirror_fit() {
    var fit: MirrorFit;
    let n = u32(inp[0].x);
    for (var k = 0u; k < n; k++) {
        let r = inp[2u + 2u * k];
        let s = inp[3u + 2u * k];
        mirror_fit_add(&fit, r.x, r.yzw, s.x, s.yzw);
    }
    out[0] = mirror_fit_finish(fit, u32(inp[0].y), inp[1].xyz);
    out[1] = vec4<f32>(mirror_fit_mean_velocity(fit), 0.0);
}

// inp[0] = (count, dim, 0, 0); per neighbour three rows: (ln, d), (r2, k), vij.
@compute @workgroup_size(1)
fn probe_laplacian_moments() {
    var m: LaplacianMoments;
    let n = u32(inp[0].x);
    let dim = u32(inp[0].y);
    for (var k = 0u; k < n; k++) {
        let r = inp[1u + 3u * k];
        let s = inp[2u + 3u * k];
        let v = inp[3u + 3u * k];
        laplacian_moments_add(&m, r.x, r.yzw, s.x, s.y, v.xyz, dim);
    }
    out[0] = laplacian_moments_finish(m, dim);
}

// inp[0] = (count, dim, 0, 0); per neighbour two rows: (vol, d), (f, s).
@compute @workgroup_size(1)
fn probe_gradient_moments() {
    var m = mat3x3<f32>();
    var a = vec3<f32>(0.0);
    let n = u32(inp[0].x);
    for (var k = 0u; k < n; k++) {
        let r = inp[1u + 2u * k];
        let s = inp[2u + 2u * k];
        m += gradient_moments_add(r.x, s.x, r.yzw);
        a += s.y * r.yzw;
    }
    out[0] = vec4<f32>(gradient_moments_correct(m, a, u32(inp[0].y)), 0.0);
}

// inp[0] = (count, dim, 0, 0); per neighbour two rows: (vol, d), (f, vij).
@compute @workgroup_size(1)
fn probe_velocity_moments() {
    var m = mat3x3<f32>();
    var t = mat3x3<f32>();
    let n = u32(inp[0].x);
    for (var k = 0u; k < n; k++) {
        let r = inp[1u + 2u * k];
        let s = inp[2u + 2u * k];
        m += gradient_moments_add(r.x, s.x, r.yzw);
        t += velocity_moments_add(r.x, s.x, s.yzw, r.yzw);
    }
    out[0] = vec4<f32>(velocity_moments_rate(t, m, u32(inp[0].y)), 0.0, 0.0);
}

@compute @workgroup_size(1)
fn probe_gradient_sum() {
    var sum: GradientSum;
    let n = u32(inp[0].x);
    for (var k = 0u; k < n; k++) {
        let r = inp[2u + 2u * k];
        let s = inp[3u + 2u * k];
        gradient_sum_add(&sum, r.xyz, s.xyz, r.w, s.w);
    }
    out[0] = vec4<f32>(gradient_sum_finish(sum, u32(inp[0].y)), 0.0);
}
"#;

/// f32's unit roundoff: +, −, × and a constant's rounding to f32 are within
/// U relative (IEEE, and Vulkan requires it of these).
const U: f64 = f32::EPSILON as f64 / 2.0;
/// Vulkan's bound for a division: 2.5 ULP, an ULP being at most 2U relative.
const DIV: f64 = 5.0 * U;
/// Vulkan's sqrt: 1/inversesqrt, 2 + 2.5 ULP.
const SQRT: f64 = 9.0 * U;

/// The shader's physics functions on the GPU, with a real case's uniform
/// block (2D plates, 20 particles across, as tests/gpu_engine.rs runs).
struct Terms {
    gpu: &'static Gpu,
    source: String,
    uniforms: Uniforms,
    params: Params,
}

impl Terms {
    fn new() -> Option<Terms> {
        let gpu = gpu()?;
        let gap = 0.985e-3;
        let dp = gap / 20.0;
        let checked = chan::lang::check::check_source(&format!(
            "case plates\ndimensions 2\nfluid {{ density 1000 kg/m3 viscosity 1e-6 m2/s }}\n\
             channel {{ segment {{ length {} m gap {gap} m }} walls 4 layers }}\nperiodic\n\
             force 1e-3 m/s2\nparticles {{ spacing {dp} m }}\ntime {{ integrator symplectic cfl 0.2 end 1 s }}\n",
            10.0 * dp
        ));
        assert!(!checked.has_errors(), "{:#?}", checked.diagnostics);
        let case = checked.case.unwrap();
        let set = chan::geometry::build(&case).expect("builds");
        let params = Params::new(&case, &set.domain);
        let grid = Grid::for_run(&params, &set.domain);
        let counts = Counts {
            particles: 1,
            capacity: 1,
            regions: 1,
            next_id: 1,
        };
        let uniforms = Uniforms::new(&params, &grid, counts);
        let source = format!("{}{}{}", Uniforms::wgsl(), shaders::PHYSICS, TERMS);
        Some(Terms {
            gpu,
            source,
            uniforms,
            params,
        })
    }

    /// One item per row of (a, b, c).
    fn call(&self, entry: &str, rows: &[[[f32; 4]; 3]]) -> Vec<[f64; 4]> {
        let inp: Vec<[f32; 4]> = rows.iter().flatten().copied().collect();
        self.run(entry, &inp, rows.len() as u32, 1)
    }

    fn run(&self, entry: &str, inp: &[[f32; 4]], items: u32, outputs: usize) -> Vec<[f64; 4]> {
        let out = self.gpu.run_items(
            &self.source,
            entry,
            self.uniforms.bytes(),
            inp,
            items,
            outputs,
        );
        out.expect("the probe ran")
            .iter()
            .map(|o| o.map(|x| x as f64))
            .collect()
    }
}

/// Deterministic numbers in [lo, hi), already rounded to f32 (what the
/// GPU is given), as f64.
struct Numbers(u64);

impl Numbers {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        let u = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
        (lo + (hi - lo) * u) as f32 as f64
    }
}

/// |gpu − cpu| ≤ tol, with the term's name and the numbers when it is not.
fn close(what: &str, gpu: f64, cpu: f64, tol: f64) {
    assert!(
        (gpu - cpu).abs() <= tol,
        "{what}: GPU {gpu:e}, CPU {cpu:e}, |Δ| {:e} > {tol:e}",
        (gpu - cpu).abs()
    );
}

fn v4(a: f64, b: f64, c: f64, d: f64) -> [f32; 4] {
    [a as f32, b as f32, c as f32, d as f32]
}

/// W and F over the support, against `Kernel::w` and `Kernel::grad_factor`.
/// q = r/h carries 2U (1/h rounded, the product); t = 1 − q/2 then has
/// U(q/t + 1) relative (the cancellation as q → 2); W = α t²t²(2q + 1)
/// adds α's rounding, four products, 2·t² and (2q + 1)'s 3U; F = c t·t·t
/// adds c's rounding and three products.
#[test]
fn kernel_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let k = t.params.kernel;
    let qs = [0.0, 0.05, 0.3, 0.7, 1.0, 1.3, 1.6, 1.9, 1.99, 2.0, 2.3];
    let rows: Vec<_> = qs
        .iter()
        .map(|q| [v4(q * k.h, 0.0, 0.0, 0.0), [0.0; 4], [0.0; 4]])
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_kernel", &rows)) {
        let r = row[0][0] as f64;
        let q = r / k.h;
        let rel_t = U * (q / (1.0 - 0.5 * q).max(1e-300) + 1.0);
        let w_tol = (9.0 * U + 4.0 * rel_t) * k.w(r).abs();
        let f_tol = (4.0 * U + 3.0 * rel_t) * k.grad_factor(r).abs();
        close(&format!("W(q = {q})"), g[0], k.w(r), w_tol);
        close(&format!("F(q = {q})"), g[1], k.grad_factor(r), f_tol);
    }
}

/// Relative error of ln(1 + x) on the GPU given x's own relative error
/// `rel_x`: the Taylor branch's Horner sum is within 2U/(1 − |x|) (each
/// step's rounding damped by |x| < 0.1 further in; its truncation < 1e-9 of
/// x⁹/9 is below 1e-16 here), the log branch within Vulkan's 2^-21 absolute
/// for 1 + x in [0.5, 2] plus the rounding of 1 + x.
fn ln_1p_error(x: f64, rel_x: f64) -> f64 {
    let l = x.ln_1p();
    let cond = if l != 0.0 { x / ((1.0 + x) * l) } else { 1.0 };
    let own = if x.abs() < 0.1 {
        2.0 * U / (1.0 - x.abs())
    } else {
        (U + 2f64.powi(-21)) / l.abs()
    };
    cond.abs() * rel_x + own
}

/// The same for e^y − 1: Horner below 0.1, else Vulkan's exp (3 + 2|y|
/// ULP) and the subtraction of 1.
fn exp_m1_error(y: f64, rel_y: f64) -> f64 {
    let e = y.exp_m1();
    let cond = if e != 0.0 { y * y.exp() / e } else { 1.0 };
    let own = if y.abs() < 0.1 {
        2.0 * U / (1.0 - y.abs())
    } else {
        2.0 * (3.0 + 2.0 * y.abs()) * U * y.exp() / e.abs() + U
    };
    cond.abs() * rel_y + own
}

/// The Tait pressure and its inverse over ±3% of ρ0 (the 5% limit's
/// range), against `Eos`: x = δρ/ρ0 (ρ0's rounding, a division), ln_1p,
/// ×7, exp_m1, ×B (B's rounding, the product); the inverse likewise.
#[test]
fn eos_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let eos = t.params.eos;
    let drho = [
        -30.0, -5.0, -1.0, -1e-3, -1e-7, 0.0, 1e-6, 0.02, 0.2, 3.0, 14.0, 30.0,
    ];
    let rows: Vec<_> = drho
        .iter()
        .map(|&d| [v4(d, eos.pressure(d), 0.0, 0.0), [0.0; 4], [0.0; 4]])
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_eos", &rows)) {
        let (d, p) = (row[0][0] as f64, row[0][1] as f64);
        let x = d / eos.rho0;
        let y = 7.0 * x.ln_1p();
        let rel = exp_m1_error(y, ln_1p_error(x, U + DIV) + U) + 2.0 * U;
        close(
            &format!("p(δρ = {d})"),
            g[0],
            eos.pressure(d),
            rel * eos.pressure(d).abs(),
        );
        let x = p / eos.b;
        let y = x.ln_1p() / 7.0;
        let rel = exp_m1_error(y, ln_1p_error(x, U + DIV) + DIV) + 2.0 * U;
        close(
            &format!("δρ(p = {p})"),
            g[1],
            eos.drho(p),
            rel * eos.drho(p).abs(),
        );
    }
}

/// Pairs as the interaction sees them: j within the support of i in any
/// direction, velocities ~1e-4 m/s, densities ρ0 ± 0.2, the case's masses.
struct Pair {
    d: [f64; 3],
    r2: f64,
    f: f64,
    vol_j: f64,
    m_j: f64,
    vij_d: f64,
    rho: [f64; 2],
    p: [f64; 2],
}

fn pairs(t: &Terms, n: usize) -> Vec<Pair> {
    let k = t.params.kernel;
    let m = t.params.rho0() * t.params.dp * t.params.dp;
    let mut x = Numbers(7);
    (0..n)
        .map(|_| {
            let r = x.next(0.05, 1.98) * k.h;
            let a = x.next(0.0, std::f64::consts::TAU);
            let d = [r * a.cos(), r * a.sin(), 0.0].map(|c| c as f32 as f64);
            let r2 = d[0] * d[0] + d[1] * d[1];
            let rho = [1000.0 + x.next(-0.2, 0.2), 1000.0 + x.next(-0.2, 0.2)];
            let vij = [x.next(-1e-4, 1e-4), x.next(-1e-4, 1e-4)];
            Pair {
                d,
                r2: r2 as f32 as f64,
                f: k.grad_factor(r2.sqrt()) as f32 as f64,
                vol_j: (m / rho[1]) as f32 as f64,
                m_j: m as f32 as f64,
                vij_d: (vij[0] * d[0] + vij[1] * d[1]) as f32 as f64,
                rho,
                p: [x.next(-0.5, 0.5), x.next(-0.5, 0.5)],
            }
        })
        .collect()
}

/// The rows as the CPU sees them: exactly the f32 numbers the GPU got.
fn as_f64(row: &[[f32; 4]; 3]) -> [[f64; 4]; 3] {
    row.map(|v| v.map(|x| x as f64))
}

/// Continuity and the pressure terms over pairs, against
/// `continuity::rate`, `momentum::pressure_split` and (the corrected term's)
/// `momentum::pressure_difference`: products, U each, except the split
/// term's sum Pᵢ/ρᵢ/ρⱼ + Pⱼ/ρⱼ/ρᵢ and the difference Pⱼ − Pᵢ, which may
/// cancel: their error is within 2U of the sum of their parts' sizes.
#[test]
fn continuity_and_pressure_match_physics() {
    let Some(t) = Terms::new() else { return };
    let rows: Vec<_> = pairs(&t, 64)
        .iter()
        .map(|p| {
            let (ri, rj) = (1.0 / p.rho[0], 1.0 / p.rho[1]);
            [
                v4(p.vol_j, p.vij_d, p.f, p.m_j),
                v4(p.p[0] * ri, p.p[1] * rj, ri, rj),
                v4(p.p[0], p.p[1], ri, 0.0),
            ]
        })
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_continuity_pressure", &rows)) {
        let [a, b, c] = as_f64(row);
        let cont = continuity::rate(a[0], a[1] * a[2]);
        close("continuity_rate", g[0], cont, 2.0 * U * cont.abs());
        let pres = momentum::pressure_split(a[3], b[0], b[1], b[2], b[3], a[2]);
        let parts = (a[3] * a[2]).abs() * ((b[0] * b[3]).abs() + (b[1] * b[2]).abs());
        close(
            "pressure_split",
            g[1],
            pres,
            2.0 * U * pres.abs() + 2.0 * U * parts,
        );
        let diff = momentum::pressure_difference(a[0], c[0], c[1], c[2], a[2]);
        let parts = (a[0] * c[2] * a[2]).abs() * (c[0].abs() + c[1].abs());
        close(
            "pressure_difference",
            g[2],
            diff,
            3.0 * U * diff.abs() + 2.0 * U * parts,
        );
    }
}

/// The laminar viscosity, its normalisation's pair share (products, U
/// each) and the renormalisation (two divisions; exactly 1 at or below
/// half the dimension), against `viscosity::laminar`,
/// `viscosity::laplacian_norm` and `viscosity::renormalisation`.
#[test]
fn laminar_viscosity_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let nu = t.params.nu;
    let eta2 = t.params.eta2;
    let mut x = Numbers(11);
    let rows: Vec<_> = pairs(&t, 48)
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let r2e = p.r2 + eta2;
            let norm = [0.3, 0.5, 0.9, 1.7, 2.0, 2.6][k % 6] * x.next(0.9, 1.1);
            [
                v4(p.m_j, nu, p.f * p.r2, 1.0 / ((p.rho[0] + p.rho[1]) * r2e)),
                v4(p.vol_j, p.f, p.r2, 1.0 / r2e),
                v4(norm * [2.0, 3.0][k % 2], [2.0, 3.0][k % 2], 0.0, 0.0),
            ]
        })
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_laminar", &rows)) {
        let [a, b, c] = as_f64(row);
        let lam = viscosity::laminar(a[0], a[1], a[2], a[3]);
        close("laminar", g[0], lam, 4.0 * U * lam.abs());
        let norm = viscosity::laplacian_norm(b[0], b[1], b[2], b[3]);
        close("laplacian_norm", g[1], norm, 4.0 * U * norm.abs());
        let r = viscosity::renormalisation(c[0], c[1] as usize);
        close("renormalisation", g[2], r, 2.0 * DIV * r.abs());
    }
}

/// Monaghan's term over approaching and receding pairs, against
/// `viscosity::artificial`: μ a product and a division; Π two products,
/// the density sum and a division; s two products.
#[test]
fn artificial_viscosity_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let h = t.params.h();
    let c0 = t.params.eos.c0;
    let eta2 = t.params.eta2;
    let rows: Vec<_> = pairs(&t, 48)
        .iter()
        .map(|p| {
            [
                v4(p.m_j, 1.0, c0, h),
                v4(p.vij_d, p.r2 + eta2, p.rho[0], p.rho[1]),
                v4(p.f, 0.0, 0.0, 0.0),
            ]
        })
        .collect();
    let mut approaching = 0;
    for (row, g) in rows.iter().zip(t.call("probe_artificial", &rows)) {
        let [a, b, c] = as_f64(row);
        let s = viscosity::artificial(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], c[0]);
        close("artificial", g[0], s, (6.0 * U + 2.0 * DIV) * s.abs());
        approaching += (s != 0.0) as usize;
    }
    assert!(
        approaching > 10 && approaching < 38,
        "{approaching} of 48 approach"
    );
}

/// ψ and the diffusion rate, against `diffusion::psi` and
/// `diffusion::rate`. ψ rounds the gradients' sums, the products and the
/// dot product's two additions (4U of Σ|(∇ρᵢ + ∇ρⱼ)ₖ rₖ|, halved), then the
/// difference (U of |ψ|, and the density difference's own); the rate is
/// three products and a division.
#[test]
fn diffusion_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let h = t.params.h();
    let eta2 = t.params.eta2;
    let dhc = 0.1 * h * t.params.eos.c0;
    let mut x = Numbers(13);
    let ps = pairs(&t, 64);
    // Gradients of a density field varying by ~0.1 over dp.
    let g = 0.1 / t.params.dp;
    let psi_rows: Vec<_> = ps
        .iter()
        .map(|p| {
            [
                v4(p.rho[0] - p.rho[1], p.d[0], p.d[1], p.d[2]),
                v4(x.next(-g, g), x.next(-g, g), 0.0, 0.0),
                v4(x.next(-g, g), x.next(-g, g), 0.0, 0.0),
            ]
        })
        .collect();
    for (row, out) in psi_rows.iter().zip(t.call("probe_psi", &psi_rows)) {
        let [a, b, c] = as_f64(row);
        let d = [a[1], a[2], a[3]];
        let (gi, gj) = ([b[0], b[1], b[2]], [c[0], c[1], c[2]]);
        let psi = diffusion::psi(a[0], gi, gj, d);
        let parts: f64 = (0..3)
            .map(|k| (gi[k].abs() + gj[k].abs()) * d[k].abs())
            .sum();
        close(
            "psi",
            out[0],
            psi,
            U * (psi.abs() + a[0].abs()) + 2.0 * U * parts,
        );
    }
    let rate_rows: Vec<_> = ps
        .iter()
        .map(|p| {
            [
                v4(dhc, x.next(-0.2, 0.2), p.f * p.r2, p.r2 + eta2),
                v4(p.vol_j, 0.0, 0.0, 0.0),
                [0.0; 4],
            ]
        })
        .collect();
    for (row, out) in rate_rows
        .iter()
        .zip(t.call("probe_diffusion_rate", &rate_rows))
    {
        let [a, b, _] = as_f64(row);
        let rate = diffusion::rate(a[0], a[1], a[2], a[3], b[0]);
        close("diffusion_rate", out[0], rate, (3.0 * U + DIV) * rate.abs());
    }
}

/// The shifting's pair share (three products, a sum of two positives) and
/// its acceleration (a division, a product), against `shifting::pair` and
/// `shifting::acceleration`.
#[test]
fn shifting_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let pb = t.params.rho0() * t.params.eos.c0 * t.params.eos.c0;
    let mut x = Numbers(17);
    let s = 1e-14;
    let rows: Vec<_> = pairs(&t, 32)
        .iter()
        .map(|p| {
            [
                v4(p.vol_j * x.next(0.9, 1.1), p.vol_j, p.f, pb),
                v4(p.m_j, 0.0, 0.0, 0.0),
                v4(x.next(-s, s), x.next(-s, s), x.next(-s, s), 0.0),
            ]
        })
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_shifting", &rows)) {
        let [a, b, c] = as_f64(row);
        let pair = shifting::pair(a[0], a[1], a[2]);
        close("shifting pair", g[0], pair, 4.0 * U * pair.abs());
        let acc = shifting::acceleration(a[3], b[0], [c[0], c[1], c[2]]);
        for k in 0..3 {
            close(
                "shifting acceleration",
                g[1 + k],
                acc[k],
                (DIV + U) * acc[k].abs(),
            );
        }
    }
}

/// The summation relaxation and the slabs' hat weights, against
/// `shifting::relax` and `Slabs::at`. relax: q = Σ/lattice (a division),
/// X = ρ0(q − 1) − δρ, a·X, δρ + a·X, each rounding counted at the size of
/// what it rounds. Slabs::at: s − ½ and the weight's difference, U of |s|
/// each; the slab itself exact (no point lies near a slab's edge).
#[test]
fn relaxation_and_slabs_match_physics() {
    let Some(t) = Terms::new() else { return };
    let p = &t.params;
    let lattice = t.uniforms.lattice_sum as f64;
    let a = shifting::rate(2e-5, p.eos.c0, p.h());
    let mut x = Numbers(19);
    let rows: Vec<_> = (0..40)
        .map(|k| {
            let slab = (k / 4) as f64 + [0.1, 0.45, 0.55, 0.9][k % 4];
            [
                v4(
                    x.next(-1.0, 1.0),
                    lattice * x.next(0.95, 1.05),
                    lattice,
                    p.rho0(),
                ),
                v4(a, slab, 12.0, 0.0),
                [0.0; 4],
            ]
        })
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_relax_slabs", &rows)) {
        let [a, b, _] = as_f64(row);
        let res = shifting::relax(a[0], a[1], a[2], a[3], b[0]);
        let q = a[1] / a[2];
        let big_x = a[3] * (q - 1.0) - a[0];
        let tol = U * res.abs()
            + b[0].abs() * (a[3] * (DIV * q + 2.0 * U * (q - 1.0).abs()) + 2.0 * U * big_x.abs());
        close("relax", g[0], res, tol);
        let slabs = shifting::Slabs {
            origin: 0.0,
            width: 1.0,
            per_cell: 1,
            n: b[2] as usize,
        };
        let (lower, w) = slabs.at(b[1]);
        assert_eq!(g[1], lower as f64, "slab of {}", b[1]);
        close("slab weight", g[2], w, U * (b[1].abs() + 1.0));
    }
}

/// The time step against `timestep::dt`: √(h/|f|) (a division, halved by
/// the root, and the root), h/(c0 + μ) (a sum, a division), ×CFL; without
/// a force the acoustic or the viscous limit binds.
#[test]
fn time_step_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let p = &t.params;
    let limit = t.uniforms.viscous_dt_limit as f64;
    let rows: Vec<_> = (0..16)
        .map(|k| {
            let force = [0.0, 1e-3, 0.3, 30.0][k % 4];
            let mu = [0.0, 1e-4][(k / 4) % 2];
            let lim = limit * [1.0, 1e-3][k / 8];
            [
                v4(p.cfl, p.h(), p.eos.c0, lim),
                v4(force, mu, 0.0, 0.0),
                [0.0; 4],
            ]
        })
        .collect();
    for (row, g) in rows.iter().zip(t.call("probe_time_step", &rows)) {
        let [a, b, _] = as_f64(row);
        let dt = timestep::dt(a[0], a[1], a[2], a[3], b[0], b[1]);
        close("dt", g[0], dt, (DIV / 2.0 + SQRT + U) * dt);
    }
}

/// One neighbourhood's rows for the fits: (count, dim), the offset, then
/// two rows per neighbour.
fn fit_inputs(dim: usize, offset: [f64; 3], rows: &[([f64; 4], [f64; 4])]) -> Vec<[f32; 4]> {
    let mut inp = vec![v4(rows.len() as f64, dim as f64, 0.0, 0.0)];
    inp.push(v4(offset[0], offset[1], offset[2], 0.0));
    for (r, s) in rows {
        inp.push(r.map(|x| x as f32));
        inp.push(s.map(|x| x as f32));
    }
    inp
}

/// An error relative to a size (0 for nothing: a zero field is summed
/// exactly).
fn relative(error: f64, size: f64) -> f64 {
    if size > 0.0 {
        error / size
    } else {
        0.0
    }
}

/// The separations from a particle to the nodes of a lattice around it
/// (±3 spacings per axis, z only in 3D), each coordinate jittered by up to
/// 0.15 dp and rounded to f32 (what the GPU is given), in the order of the
/// draws; the caller keeps those inside its support.
fn jittered_lattice(x: &mut Numbers, dim: usize, dp: f64) -> Vec<[f64; 3]> {
    let zs: Vec<i32> = if dim == 3 {
        (-3..=3).collect()
    } else {
        vec![0]
    };
    let mut out = Vec::new();
    for i in -3..=3 {
        for j in -3..=3 {
            for &l in &zs {
                let mut jit = || x.next(-0.15, 0.15) * dp;
                let d = [
                    i as f64 * dp + jit(),
                    j as f64 * dp + jit(),
                    if dim == 3 { l as f64 * dp + jit() } else { 0.0 },
                ];
                out.push(d.map(|c| c as f32 as f64));
            }
        }
    }
    out
}

/// 2-norm condition numbers of the fits' matrices.
fn condition(m: nalgebra::DMatrix<f64>) -> f64 {
    let s = m.singular_values();
    s.max() / s.min()
}

/// The mirror fit of p and v around a point (no-slip walls, buffers),
/// against `MirrorFit`. The GPU sums N neighbours' weighted products in
/// f32 (each entry within (N + 2)U of the sum of its terms' sizes), then
/// eliminates with partial pivoting (γ₁₂, and four 2.5-ULP divisions), so
/// each solution column is within κ(A)·(A's and its right-hand side's
/// relative errors + those) of the exact one, κ from the f64 matrix.
/// Fluid on a jittered lattice on one side of the point, linear fields.
#[test]
fn mirror_fit_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let mut x = Numbers(23);
    for dim in [2usize, 3] {
        let mut fit = MirrorFit::default();
        let mut rows = Vec::new();
        let zs: Vec<i32> = if dim == 3 { vec![-1, 0, 1] } else { vec![0] };
        for i in -2..=2 {
            for j in 0..3 {
                for &l in &zs {
                    let d = [
                        i as f64 * 0.7 + x.next(-0.1, 0.1),
                        j as f64 * 0.7 + 0.3 + x.next(-0.1, 0.1),
                        if dim == 3 {
                            l as f64 * 0.7 + x.next(-0.1, 0.1)
                        } else {
                            0.0
                        },
                    ];
                    let w = x.next(0.1, 1.0);
                    let p = 0.02 - 0.003 * d[1] + x.next(-1e-4, 1e-4);
                    let r = [w, d[0], d[1], d[2]].map(|x| x as f32 as f64);
                    let s = [p, 1e-4 * d[1], 2e-6 * d[0], 0.0].map(|x| x as f32 as f64);
                    fit.add(r[0], [r[1], r[2], r[3]], s[0], [s[1], s[2], s[3]]);
                    rows.push((r, s));
                }
            }
        }
        let offset = [0.0, -1.2, 0.0];
        let (p, v) = fit.finish(dim, offset);
        let g = t.run("probe_mirror_fit", &fit_inputs(dim, offset, &rows), 1, 2);
        // The normal matrix as the fit solves it (2D: z padded), its
        // entries' sizes, and per field the right-hand side and its sizes.
        let mut a = nalgebra::Matrix4::<f64>::zeros();
        let mut a_abs = nalgebra::Matrix4::<f64>::zeros();
        let mut rhs = [nalgebra::Vector4::<f64>::zeros(); 4];
        let mut rhs_abs = [nalgebra::Vector4::<f64>::zeros(); 4];
        for (r, s) in &rows {
            let phi = [1.0, r[1], r[2], r[3]];
            for i in 0..4 {
                for j in 0..4 {
                    a[(i, j)] += r[0] * phi[i] * phi[j];
                    a_abs[(i, j)] += (r[0] * phi[i] * phi[j]).abs();
                }
                for k in 0..4 {
                    rhs[k][i] += r[0] * phi[i] * s[k];
                    rhs_abs[k][i] += (r[0] * phi[i] * s[k]).abs();
                }
            }
        }
        if dim == 2 {
            for k in 0..4 {
                a[(3, k)] = 0.0;
                a[(k, 3)] = 0.0;
                rhs[k][3] = 0.0;
            }
            a[(3, 3)] = 1.0;
        }
        let n = rows.len() as f64;
        let kappa = condition(nalgebra::DMatrix::from_column_slice(4, 4, a.as_slice()));
        let sums = (n + 2.0) * U;
        for k in 0..4 {
            let sol = a.lu().solve(&rhs[k]).unwrap();
            let rel = kappa
                * (sums * a_abs.norm() / a.norm()
                    + relative(sums * rhs_abs[k].norm(), rhs[k].norm())
                    + 12.0 * U
                    + 4.0 * DIV);
            let err = rel * sol.norm();
            if k == 0 {
                // Extrapolated over the offset: its sum's roundings too.
                let o = [1.0, offset[0], offset[1], offset[2]];
                let size: f64 = (0..4).map(|i| (sol[i] * o[i]).abs()).sum();
                let tol =
                    err * (1.0 + offset.iter().map(|c| c.abs()).sum::<f64>()) + 4.0 * U * size;
                close(&format!("{dim}D fit pressure"), g[0][0], p, tol);
            } else {
                close(
                    &format!("{dim}D ghost velocity {k}"),
                    g[0][k],
                    v[k - 1],
                    err,
                );
            }
        }
        // The mean velocity: two sums and a division.
        let mean = fit.mean_velocity();
        for k in 0..3 {
            let tol = sums * (rhs_abs[k + 1][0] / a[(0, 0)] + mean[k].abs()) + DIV * mean[k].abs();
            close(&format!("{dim}D mean velocity {k}"), g[1][k], mean[k], tol);
        }
    }
}

/// The renormalised density gradient against `GradientSum`: sums of N
/// neighbours' products in f32 (each entry within (N + 2)U of the sum of
/// its terms' sizes), then Cramer's rule (the determinant within 6U of the
/// sum of its products' sizes, a division), so within κ(M)·(those) of the
/// exact gradient, κ from the f64 matrix. A linear field over a jittered
/// neighbourhood, 2D and 3D.
#[test]
fn density_gradient_matches_physics() {
    let Some(t) = Terms::new() else { return };
    let k = t.params.kernel;
    let h = k.h;
    let mut x = Numbers(29);
    for dim in [2usize, 3] {
        let mut sum = GradientSum::default();
        let mut rows = Vec::new();
        let mut m = nalgebra::Matrix3::<f64>::zeros();
        let mut m_abs = nalgebra::Matrix3::<f64>::zeros();
        let mut g_abs = nalgebra::Vector3::<f64>::zeros();
        let mut g_sum = nalgebra::Vector3::<f64>::zeros();
        let zs: Vec<i32> = if dim == 3 { vec![-1, 0, 1] } else { vec![0] };
        let slope = [2.0 / h, -1.0 / h, 0.5 / h];
        for i in -1..=1 {
            for j in -1..=1 {
                for &l in &zs {
                    if i == 0 && j == 0 && l == 0 {
                        continue;
                    }
                    let c = [i as f64, j as f64, l as f64];
                    let rij: [f64; 3] = std::array::from_fn(|a| {
                        if a < dim {
                            (-(c[a] * 0.7 + x.next(-0.1, 0.1)) * h) as f32 as f64
                        } else {
                            0.0
                        }
                    });
                    let r = (rij[0] * rij[0] + rij[1] * rij[1] + rij[2] * rij[2]).sqrt();
                    let f = k.grad_factor(r);
                    let grad = rij.map(|c| (f * c) as f32 as f64);
                    let drho = (-(slope[0] * rij[0] + slope[1] * rij[1] + slope[2] * rij[2])) as f32
                        as f64;
                    let vol = (x.next(0.9, 1.1) * t.params.dp * t.params.dp) as f32 as f64;
                    if dim == 2 {
                        sum.add::<2>(grad, rij, drho, vol);
                    } else {
                        sum.add::<3>(grad, rij, drho, vol);
                    }
                    for a in 0..3 {
                        g_sum[a] += grad[a] * vol * drho;
                        g_abs[a] += (grad[a] * vol * drho).abs();
                        for b in 0..3 {
                            m[(a, b)] -= grad[a] * vol * rij[b];
                            m_abs[(a, b)] += (grad[a] * vol * rij[b]).abs();
                        }
                    }
                    rows.push((
                        [grad[0], grad[1], grad[2], drho],
                        [rij[0], rij[1], rij[2], vol],
                    ));
                }
            }
        }
        let expect = sum.finish(dim);
        let g = t.run(
            "probe_gradient_sum",
            &fit_inputs(dim, [0.0; 3], &rows),
            1,
            1,
        );
        let n = rows.len() as f64;
        let (kappa, det_parts, det) = if dim == 2 {
            let b = m.fixed_view::<2, 2>(0, 0).into_owned();
            let parts = (m[(0, 0)] * m[(1, 1)]).abs() + (m[(0, 1)] * m[(1, 0)]).abs();
            (
                condition(nalgebra::DMatrix::from_column_slice(2, 2, b.as_slice())),
                parts,
                b.determinant(),
            )
        } else {
            let c = |a: usize, b: usize, e: usize| (m[(0, a)] * m[(1, b)] * m[(2, e)]).abs();
            let parts = c(0, 1, 2) + c(1, 2, 0) + c(2, 0, 1) + c(0, 2, 1) + c(1, 0, 2) + c(2, 1, 0);
            (
                condition(nalgebra::DMatrix::from_column_slice(3, 3, m.as_slice())),
                parts,
                m.determinant(),
            )
        };
        let sums = (n + 2.0) * U;
        let rel = kappa
            * (sums * m_abs.norm() / m.norm()
                + relative(sums * g_abs.norm(), g_sum.norm())
                + 6.0 * U * det_parts / det.abs())
            + DIV;
        let norm = (expect[0].powi(2) + expect[1].powi(2) + expect[2].powi(2)).sqrt();
        for a in 0..3 {
            close(
                &format!("{dim}D gradient {a}"),
                g[0][a],
                expect[a],
                rel * norm,
            );
        }
    }
}

/// The tensor-renormalised laminar operator (`viscosity laminar tensor`)
/// against `LaplacianMoments`, on a jittered lattice with a quadratic
/// velocity field. The GPU sums N neighbours' products in f32 (each sum
/// within (N + 2)U of its terms' sizes, ŝ within 2U + DIV), then solves
/// G x = b by Cholesky: x within κ(G)·(G's relative error + the
/// factorisation's and substitutions' roundings) of the exact one, and the
/// acceleration Σ x_q S_q adds S's errors weighed by |x| and the dot
/// product's rounding.
#[test]
fn laplacian_moments_match_physics() {
    let Some(t) = Terms::new() else { return };
    let mut x = Numbers(31);
    for dim in [2usize, 3] {
        let dp = 2e-5;
        let h = (dim as f64).sqrt() * dp;
        let kern = Kernel::new(h, dim);
        let eta2 = 0.01 * h * h;
        let vol = dp.powi(dim as i32);
        let mut m = LaplacianMoments::default();
        let mut inp = vec![v4(0.0, dim as f64, 0.0, 0.0)];
        let mut terms: Vec<(f64, [f64; 6], [f64; 3])> = Vec::new();
        for d in jittered_lattice(&mut x, dim, dp) {
            let r2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f32 as f64;
            if r2 >= 4.0 * h * h || r2 < 1e-3 * dp * dp {
                continue;
            }
            let f = kern.grad_factor(r2.sqrt());
            let inv_r2e = 1.0 / (r2 + eta2);
            let ln = viscosity::laplacian_norm(vol, f, r2, inv_r2e) as f32 as f64;
            let k = viscosity::laminar(1e3 * vol, 1e-6, f * r2, inv_r2e / 2e3) as f32 as f64;
            let vij = [
                -0.5e6 * d[1] * d[1] * 1e-4,
                2e2 * d[0] * d[1],
                1e2 * d[2] * d[0],
            ]
            .map(|c| c as f32 as f64);
            if dim == 2 {
                m.add::<2>(ln, d, 1.0 / r2, k, vij);
            } else {
                m.add::<3>(ln, d, 1.0 / r2, k, vij);
            }
            inp.push(v4(ln, d[0], d[1], d[2]));
            inp.push(v4(r2, k, 0.0, 0.0));
            inp.push(v4(vij[0], vij[1], vij[2], 0.0));
            let mut sh = [0.0f64; 6];
            let pairs: &[(usize, usize)] = if dim == 2 {
                &[(0, 0), (1, 1), (0, 1)]
            } else {
                &[(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
            };
            for (q, &(a, b)) in pairs.iter().enumerate() {
                sh[q] = d[a] * d[b] / r2;
            }
            terms.push((ln, sh, [k * vij[0], k * vij[1], k * vij[2]]));
        }
        let count = terms.len();
        inp[0] = v4(count as f64, dim as f64, 0.0, 0.0);
        let cpu = m
            .finish(dim)
            .expect("a jittered lattice is well conditioned");
        let g = t.run("probe_laplacian_moments", &inp, 1, 1);
        assert_eq!(
            g[0][3], 1.0,
            "{dim}D: the GPU found the moments ill-conditioned"
        );
        // G, |G|'s sizes, S and its sizes, in f64.
        let n = if dim == 2 { 3 } else { 6 };
        let mut gm = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut g_abs = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut s_abs = [[0.0f64; 6]; 3];
        for (ln, sh, kv) in &terms {
            for p in 0..n {
                for q in 0..n {
                    gm[(p, q)] += ln * sh[p] * sh[q];
                    g_abs[(p, q)] += (ln * sh[p] * sh[q]).abs();
                }
                for c in 0..dim {
                    s_abs[c][p] += (kv[c] * sh[p]).abs();
                }
            }
        }
        let mut b = nalgebra::DVector::<f64>::zeros(n);
        for v in b.iter_mut().take(dim) {
            *v = 1.0;
        }
        let xs = gm.clone().lu().solve(&b).unwrap();
        let kappa = condition(gm.clone());
        let sums = (count as f64 + 2.0) * U + 2.0 * U + DIV;
        let rel_x = kappa
            * (sums * g_abs.norm() / gm.norm() + 2.0 * n as f64 * U + (2 * n) as f64 * DIV + SQRT);
        for c in 0..dim {
            let mut size = 0.0;
            let mut s_err = 0.0;
            for q in 0..n {
                size += (xs[q] * s_abs[c][q]).abs();
                s_err += xs[q].abs() * sums * s_abs[c][q];
            }
            let tol = s_err + rel_x * size + n as f64 * U * size;
            close(
                &format!("{dim}D tensor viscous acceleration {c}"),
                g[0][c],
                cpu[c],
                tol,
            );
        }
    }
}

/// Continuity's correction (`continuity corrected`), against
/// `VelocityMoments`: a jittered lattice around the particle, a linear
/// velocity with a uniform part. The GPU sums M and T in f32 (each entry
/// within (N + 2)U of the sum of its terms' sizes) and takes tr(T adj M)/det,
/// so the result is within ‖M⁻¹‖(‖δT‖ + κ(M)‖T‖·(M's relative error + the
/// adjugate's roundings)) times √dim (a trace of dim terms) of the exact one.
#[test]
fn velocity_moments_match_physics() {
    let Some(t) = Terms::new() else { return };
    let mut x = Numbers(53);
    for dim in [2usize, 3] {
        let dp = 2e-5;
        let h = (dim as f64).sqrt() * dp;
        let kern = Kernel::new(h, dim);
        // Volumes 5% above the lattice's (a compressed neighbourhood), so
        // that M is 1.05 times the lattice's (≈ I in 3D) and the plain sum
        // clearly off; the corrected one sees no scale of M.
        let vol = (1.05 * dp.powi(dim as i32)) as f32 as f64;
        let a = [[0.3, 0.1, -0.2], [0.05, -0.7, 0.4], [0.2, 0.3, 0.9]];
        let mut cpu_m = GradientMoments::default();
        let mut cpu_t = continuity::VelocityMoments::default();
        let mut inp = vec![v4(0.0, dim as f64, 0.0, 0.0)];
        let mut m64 = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut m_abs = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut t_abs = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut t64 = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let (mut plain, mut count) = (0.0f64, 0usize);
        for d in jittered_lattice(&mut x, dim, dp) {
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if r2 >= 4.0 * h * h || r2 < 1e-3 * dp * dp {
                continue;
            }
            let f = kern.grad_factor(r2.sqrt()) as f32 as f64;
            // vᵢⱼ = A (xᵢ − xⱼ) = A d (the uniform part cancels), in f32.
            let mut vij = [0.0f64; 3];
            for r in 0..dim {
                vij[r] = ((0..dim).map(|c| a[r][c] * d[c] * 1e4).sum::<f64>()) as f32 as f64;
            }
            if dim == 2 {
                cpu_m.add::<2>(vol, f, d);
                cpu_t.add::<2>(vol, f, vij, d);
            } else {
                cpu_m.add::<3>(vol, f, d);
                cpu_t.add::<3>(vol, f, vij, d);
            }
            plain += continuity::rate(vol, (0..dim).map(|c| vij[c] * d[c]).sum::<f64>() * f);
            for r in 0..dim {
                for c in 0..dim {
                    let e = -vol * f * d[r] * d[c];
                    m64[(r, c)] += e;
                    m_abs[(r, c)] += e.abs();
                    let e = vol * f * vij[r] * d[c];
                    t64[(r, c)] += e;
                    t_abs[(r, c)] += e.abs();
                }
            }
            inp.push(v4(vol, d[0], d[1], d[2]));
            inp.push(v4(f, vij[0], vij[1], vij[2]));
            count += 1;
        }
        inp[0] = v4(count as f64, dim as f64, 0.0, 0.0);
        let cpu = cpu_t
            .rate(&cpu_m, dim)
            .expect("a jittered lattice is well conditioned");
        let g = t.run("probe_velocity_moments", &inp, 1, 1);
        assert_eq!(g[0][1], 1.0, "{dim}D: the GPU found M ill-conditioned");
        let kappa = condition(m64.clone());
        let sums = (count as f64 + 2.0) * U;
        // The adjugate's products (a 2 × 2 minor, then a dot with a column
        // for the determinant), T adj's dots and the division.
        let solve = 12.0 * U + DIV;
        let rel_m = sums * m_abs.norm() / m64.norm();
        let inv_norm = 1.0 / m64.singular_values().min();
        let root = (dim as f64).sqrt();
        let tol = root * inv_norm * (sums * t_abs.norm() + kappa * (rel_m + solve) * t64.norm());
        close(&format!("{dim}D corrected continuity"), g[0][0], cpu, tol);
        // The correction matters here: the plain sum is off by more than
        // the tolerance, and by more than 1e-3 of the result.
        assert!(
            (plain - cpu).abs() > (1e-3 * cpu.abs()).max(10.0 * tol),
            "{dim}D: plain {plain:e}, corrected {cpu:e}, tolerance {tol:e}"
        );
    }
}

/// The pressure term's second-moment correction (`pressure corrected`),
/// against `GradientMoments`: a jittered lattice around the particle, a
/// linear pressure's pair terms s = −mⱼ(Pᵢ + Pⱼ)/(ρᵢρⱼ)F. The GPU sums M
/// and the term in f32 (each entry within (N + 2)U of the sum of its
/// terms' sizes) and inverts M by its adjugate (a cofactor and the
/// determinant within a few U each, one division), so the result is within
/// κ(M)·(M's relative error + those roundings) of the exact one, plus the
/// sum's own error.
#[test]
fn gradient_moments_match_physics() {
    let Some(t) = Terms::new() else { return };
    let mut x = Numbers(47);
    for dim in [2usize, 3] {
        let dp = 2e-5;
        let h = (dim as f64).sqrt() * dp;
        let kern = Kernel::new(h, dim);
        let vol = dp.powi(dim as i32);
        let rho = 1000.0;
        let mut cpu_m = GradientMoments::default();
        let mut sum = [0.0f64; 3];
        let mut inp = vec![v4(0.0, dim as f64, 0.0, 0.0)];
        let mut m_abs = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut m64 = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        let mut sum_abs = [0.0f64; 3];
        let mut count = 0usize;
        for d in jittered_lattice(&mut x, dim, dp) {
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if r2 >= 4.0 * h * h || r2 < 1e-3 * dp * dp {
                continue;
            }
            let f = kern.grad_factor(r2.sqrt()) as f32 as f64;
            // p = 10 + G·(x_j − x_i) with x_j − x_i = −d.
            let pj = 10.0 - (3e3 * d[0] - 1.5e3 * d[1] + 0.7e3 * d[2]);
            let s = momentum::pressure(rho * vol, 10.0, pj, rho, rho, f) as f32 as f64;
            if dim == 2 {
                cpu_m.add::<2>(vol, f, d);
            } else {
                cpu_m.add::<3>(vol, f, d);
            }
            for c in 0..3 {
                sum[c] += s * d[c];
                sum_abs[c] += (s * d[c]).abs();
            }
            for a in 0..dim {
                for b in 0..dim {
                    let e = -vol * f * d[a] * d[b];
                    m64[(a, b)] += e;
                    m_abs[(a, b)] += e.abs();
                }
            }
            inp.push(v4(vol, d[0], d[1], d[2]));
            inp.push(v4(f, s, 0.0, 0.0));
            count += 1;
        }
        inp[0] = v4(count as f64, dim as f64, 0.0, 0.0);
        let cpu = cpu_m
            .correct(sum, dim)
            .expect("a jittered lattice is well conditioned");
        let g = t.run("probe_gradient_moments", &inp, 1, 1);
        let kappa = condition(m64.clone());
        let sums = (count as f64 + 2.0) * U;
        // The adjugate's products (a 2 × 2 minor, then a dot with a column
        // for the determinant) and the division.
        let solve = 8.0 * U + DIV;
        let rel_m = sums * m_abs.norm() / m64.norm();
        let size = (0..dim).map(|c| cpu[c] * cpu[c]).sum::<f64>().sqrt();
        let inv_norm = 1.0 / m64.singular_values().min();
        for c in 0..dim {
            let tol = kappa * (rel_m + solve) * size + inv_norm * sums * sum_abs[c];
            close(
                &format!("{dim}D corrected pressure acceleration {c}"),
                g[0][c],
                cpu[c],
                tol,
            );
        }
        // The correction matters here: the plain sum is off by more than
        // the tolerance.
        assert!(
            (sum[0] - cpu[0]).abs() > 1e-3 * cpu[0].abs(),
            "{dim}D: M ≈ I"
        );
    }
}
