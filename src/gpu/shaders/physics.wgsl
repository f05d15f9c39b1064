// The formulas of src/physics, one function each, named after the Rust
// twin: `<module or type>_<function>` (`continuity::rate` →
// `continuity_rate`, `MirrorFit::add` → `mirror_fit_add`). They read no
// buffer, only their arguments and the kernel's and the EOS's constants in
// `P`, so tests/gpu.rs runs each one alone against the Rust. Where the
// arguments differ from the twin's, it is to keep the operation order the
// GPU step has always had (the results are bit-identical run to run and
// release to release on one device).

// Wendland C2 (physics/kernel.rs, Kernel::w): W(r) = α (1 − q/2)⁴ (2q + 1).
fn kernel_w(r: f32) -> f32 {
    let q = r * P.inverse_h;
    if (q >= 2.0) {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    return P.kernel_alpha * t2 * t2 * (2.0 * q + 1.0);
}

// F with ∇ᵢWᵢⱼ = F rᵢⱼ: −5α (1 − q/2)³ / h² (Kernel::grad_factor).
fn kernel_grad_factor(r: f32) -> f32 {
    let q = r * P.inverse_h;
    if (q >= 2.0) {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    return P.kernel_gradient_coefficient * t * t * t;
}

// ln(1 + x) and e^y − 1 that keep the digits of small arguments (f64's
// ln_1p and exp_m1, which physics/eos.rs calls; WGSL has neither): Taylor
// series below 0.1, where their truncation is < 1e-9.
fn ln_1p(x: f32) -> f32 {
    if (abs(x) < 0.1) {
        return x * (1.0 + x * (-0.5 + x * (1.0 / 3.0 + x * (-0.25 + x * (0.2
            + x * (-1.0 / 6.0 + x * (1.0 / 7.0 + x * (-0.125))))))));
    }
    return log(1.0 + x);
}

fn exp_m1(y: f32) -> f32 {
    if (abs(y) < 0.1) {
        return y * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (1.0 / 120.0
            + y * (1.0 / 720.0 + y * (1.0 / 5040.0)))))));
    }
    return exp(y) - 1.0;
}

// Tait on the density deviation (physics/eos.rs, Eos::pressure).
fn eos_pressure(drho: f32) -> f32 {
    return P.tait_b * exp_m1(7.0 * ln_1p(drho / P.rest_density));
}

// Its inverse (Eos::drho), clamped above −B where f32 still resolves it.
fn eos_drho(p: f32) -> f32 {
    let x = max(p / P.tait_b, -1.0 + 1e-6);
    return P.rest_density * exp_m1(ln_1p(x) / 7.0);
}

// One neighbour's share of dρᵢ/dt / ρᵢ: Vⱼ (vᵢⱼ·rᵢⱼ) F, i.e.
// continuity::rate(Vⱼ, vᵢⱼ·∇ᵢWᵢⱼ) with ∇ᵢWᵢⱼ = F rᵢⱼ.
fn continuity_rate(volume_j: f32, vij_dot_rij: f32, grad_f: f32) -> f32 {
    return volume_j * vij_dot_rij * grad_f;
}

// s of −mⱼ (Pᵢ/ρᵢ/ρⱼ + Pⱼ/ρⱼ/ρᵢ) ∇ᵢWᵢⱼ = s rᵢⱼ (momentum::pressure_split).
fn momentum_pressure_split(m_j: f32, p_over_rho_i: f32, p_over_rho_j: f32, inv_rho_i: f32,
    inv_rho_j: f32, grad_f: f32) -> f32 {
    return -m_j * (p_over_rho_i * inv_rho_j + p_over_rho_j * inv_rho_i) * grad_f;
}

// s of −Vⱼ (Pⱼ − Pᵢ)/ρᵢ ∇ᵢWᵢⱼ = s rᵢⱼ: pressure differences only, for
// `pressure corrected` (momentum::pressure_difference).
fn momentum_pressure_difference(volume_j: f32, p_i: f32, p_j: f32, inv_rho_i: f32,
    grad_f: f32) -> f32 {
    return -volume_j * (p_j - p_i) * inv_rho_i * grad_f;
}

// k of mⱼ 4ν (rᵢⱼ·∇ᵢWᵢⱼ)/((ρᵢ+ρⱼ)(rᵢⱼ²+η²)) vᵢⱼ = k vᵢⱼ (viscosity::laminar),
// `inv_den` = 1/((ρᵢ+ρⱼ)(rᵢⱼ²+η²)).
fn viscosity_laminar(m_j: f32, nu0: f32, rij_dot_grad: f32, inv_den: f32) -> f32 {
    return m_j * 4.0 * nu0 * rij_dot_grad * inv_den;
}

// −Vⱼ F rᵢⱼ² · rᵢⱼ²/(rᵢⱼ²+η²) (viscosity::laplacian_norm).
fn viscosity_laplacian_norm(volume_j: f32, grad_f: f32, r2: f32, inv_r2e: f32) -> f32 {
    return -volume_j * grad_f * r2 * r2 * inv_r2e;
}

// dim / Σ laplacian_norm where that sum is over half the dimension, else 1
// (viscosity::renormalisation).
fn viscosity_renormalisation(norm_sum: f32, dim: u32) -> f32 {
    let k = norm_sum / f32(dim);
    if (k > 0.5) {
        return 1.0 / k;
    }
    return 1.0;
}

// The tensor-renormalised laminar operator's sums (viscosity::LaplacianMoments):
// g[p][q] = Σ ln ŝ_p ŝ_q and s[c][q] = Σ k v_c ŝ_q, ŝ_q = ê_a ê_b over the
// index pairs q = (a, b): xx, yy, xy in 2D; xx, yy, zz, xy, xz, yz in 3D.
struct LaplacianMoments {
    g: array<array<f32, 6>, 6>,
    s: array<array<f32, 6>, 3>,
}

// ŝ of a separation (the pairs of `LaplacianMoments`).
fn laplacian_pairs(d: vec3<f32>, r2: f32, dim: u32) -> array<f32, 6> {
    let e = d / r2;
    if (dim == 2u) {
        return array<f32, 6>(d.x * e.x, d.y * e.y, d.x * e.y, 0.0, 0.0, 0.0);
    }
    return array<f32, 6>(d.x * e.x, d.y * e.y, d.z * e.z, d.x * e.y, d.x * e.z, d.y * e.z);
}

// One neighbour (LaplacianMoments::add).
fn laplacian_moments_add(m: ptr<function, LaplacianMoments>, ln: f32, d: vec3<f32>, r2: f32,
    k: f32, vij: vec3<f32>, dim: u32) {
    let sh = laplacian_pairs(d, r2, dim);
    let n = select(6u, 3u, dim == 2u);
    for (var p = 0u; p < n; p++) {
        let lp = ln * sh[p];
        for (var q = p; q < n; q++) {
            (*m).g[p][q] += lp * sh[q];
        }
    }
    for (var c = 0u; c < dim; c++) {
        let kv = k * vij[c];
        for (var q = 0u; q < n; q++) {
            (*m).s[c][q] += kv * sh[q];
        }
    }
}

// (the viscous acceleration, 1) where the moments are well conditioned,
// else 0 (LaplacianMoments::finish): g x = (1 on the diagonal pairs, 0 off
// them) by Cholesky, the acceleration Σ_q x_q s[c][q].
fn laplacian_moments_finish(m: LaplacianMoments, dim: u32) -> vec4<f32> {
    let n = select(6u, 3u, dim == 2u);
    var l: array<array<f32, 6>, 6>;
    var ratio = 1.0;
    for (var j = 0u; j < n; j++) {
        var d = m.g[j][j];
        for (var k = 0u; k < j; k++) {
            d -= l[j][k] * l[j][k];
        }
        if (!(d > 0.0 && m.g[j][j] > 0.0)) {
            return vec4<f32>(0.0);
        }
        ratio *= d / m.g[j][j];
        let ljj = sqrt(d);
        l[j][j] = ljj;
        for (var i = j + 1u; i < n; i++) {
            var s = m.g[j][i];
            for (var k = 0u; k < j; k++) {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    if (!(ratio > 1e-8)) {
        return vec4<f32>(0.0);
    }
    var y: array<f32, 6>;
    for (var i = 0u; i < n; i++) {
        var s = select(0.0, 1.0, i < dim);
        for (var k = 0u; k < i; k++) {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    var x: array<f32, 6>;
    for (var ii = 0u; ii < n; ii++) {
        let i = n - 1u - ii;
        var s = y[i];
        for (var k = i + 1u; k < n; k++) {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    var out = vec3<f32>(0.0);
    for (var c = 0u; c < dim; c++) {
        var a = 0.0;
        for (var q = 0u; q < n; q++) {
            a += x[q] * m.s[c][q];
        }
        out[c] = a;
    }
    return vec4<f32>(out, 1.0);
}

// One neighbour's share of M = −Σ Vⱼ F rᵢⱼ rᵢⱼᵀ (GradientMoments::add; a sum of these is M).
fn gradient_moments_add(vol_j: f32, f: f32, d: vec3<f32>) -> mat3x3<f32> {
    let w = -vol_j * f;
    return mat3x3<f32>(w * d.x * d, w * d.y * d, w * d.z * d);
}

// M's adjugate and determinant (2D: the xy block's, its z row and column
// 0), det = 0 where M is ill-conditioned: its determinant over the product
// of its diagonal at most 1e-8 (GradientMoments::correct's Cholesky test,
// the same ratio).
struct Adjugate {
    adj: mat3x3<f32>,
    det: f32,
}

fn gradient_moments_adjugate(m: mat3x3<f32>, dim: u32) -> Adjugate {
    if (dim == 2u) {
        let det = m[0].x * m[1].y - m[1].x * m[0].y;
        let diag = m[0].x * m[1].y;
        if (!(m[0].x > 0.0 && m[1].y > 0.0 && det > 1e-8 * diag)) {
            return Adjugate(mat3x3<f32>(), 0.0);
        }
        let adj = mat3x3<f32>(vec3<f32>(m[1].y, -m[0].y, 0.0), vec3<f32>(-m[1].x, m[0].x, 0.0),
            vec3<f32>(0.0));
        return Adjugate(adj, det);
    }
    let det = determinant(m);
    let diag = m[0].x * m[1].y * m[2].z;
    if (!(m[0].x > 0.0 && m[1].y > 0.0 && m[2].z > 0.0 && det > 1e-8 * diag)) {
        return Adjugate(mat3x3<f32>(), 0.0);
    }
    // The inverse's rows are the cross products of M's columns over det;
    // M is symmetric, so they are its columns too.
    return Adjugate(mat3x3<f32>(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1])), det);
}

// M⁻¹ a, or a where M is ill-conditioned. 2D solves the xy block.
fn gradient_moments_correct(m: mat3x3<f32>, a: vec3<f32>, dim: u32) -> vec3<f32> {
    let inv = gradient_moments_adjugate(m, dim);
    if (inv.det == 0.0) {
        return a;
    }
    return inv.adj * a / inv.det;
}

// One neighbour's share of T = Σ Vⱼ F vᵢⱼ rᵢⱼᵀ (VelocityMoments::add): row a,
// column b holds (vᵢⱼ)ₐ (rᵢⱼ)_b, so column b is (rᵢⱼ)_b vᵢⱼ.
fn velocity_moments_add(vol_j: f32, f: f32, vij: vec3<f32>, d: vec3<f32>) -> mat3x3<f32> {
    let w = vol_j * f;
    return mat3x3<f32>(w * d.x * vij, w * d.y * vij, w * d.z * vij);
}

// tr(T M⁻¹), continuity's corrected sum (VelocityMoments::rate), as (sum, 1),
// or (0, 0) where M is ill-conditioned. 2D takes the xy blocks.
fn velocity_moments_rate(t: mat3x3<f32>, m: mat3x3<f32>, dim: u32) -> vec2<f32> {
    let inv = gradient_moments_adjugate(m, dim);
    if (inv.det == 0.0) {
        return vec2<f32>(0.0);
    }
    let p = t * inv.adj;
    return vec2<f32>((p[0].x + p[1].y + p[2].z) / inv.det, 1.0);
}

// Monaghan's s of −mⱼ Πᵢⱼ ∇ᵢWᵢⱼ = s rᵢⱼ, Πᵢⱼ = −α c0 μᵢⱼ / ρ̄ᵢⱼ for approaching
// pairs, μᵢⱼ = h vᵢⱼ·rᵢⱼ/(rᵢⱼ² + η²) (viscosity::artificial).
fn viscosity_artificial(m_j: f32, alpha: f32, c0: f32, h: f32, vij_dot_rij: f32, r2_eta2: f32,
    rho_i: f32, rho_j: f32, grad_f: f32) -> f32 {
    if (vij_dot_rij < 0.0) {
        let mu = h * vij_dot_rij / r2_eta2;
        let pi = -alpha * c0 * mu / (0.5 * (rho_i + rho_j));
        return -m_j * pi * grad_f;
    }
    return 0.0;
}

// ψᵢⱼ = (ρᵢ − ρⱼ) − ½(∇ρᵢ + ∇ρⱼ)·rᵢⱼ (diffusion::psi).
fn diffusion_psi(drho_i_minus_j: f32, grad_i: vec3<f32>, grad_j: vec3<f32>, rij: vec3<f32>) -> f32 {
    return drho_i_minus_j - 0.5 * dot(grad_i + grad_j, rij);
}

// δhc0 · 2ψᵢⱼ (rᵢⱼ·∇ᵢWᵢⱼ)/(rᵢⱼ² + η²) · Vⱼ (diffusion::rate).
fn diffusion_rate(dhc: f32, psi: f32, rij_dot_grad: f32, r2_eta2: f32, volume_j: f32) -> f32 {
    return dhc * 2.0 * psi * rij_dot_grad / r2_eta2 * volume_j;
}

// s of (Vᵢ² + Vⱼ²)∇ᵢWᵢⱼ = s rᵢⱼ (shifting::pair).
fn shifting_pair(vol_i: f32, vol_j: f32, grad_f: f32) -> f32 {
    return (vol_i * vol_i + vol_j * vol_j) * grad_f;
}

// −(p_b/mᵢ) Σⱼ (Vᵢ² + Vⱼ²)∇ᵢWᵢⱼ from that sum (shifting::acceleration).
fn shifting_acceleration(pb: f32, m_i: f32, sum: vec3<f32>) -> vec3<f32> {
    let k = -pb / m_i;
    return k * sum;
}

// The density deviation a fraction `a` toward ρ0 Σ mⱼWᵢⱼ / (the lattice
// sum) (shifting::relax).
fn shifting_relax(drho: f32, mw_sum: f32, lattice: f32, rho0: f32, a: f32) -> f32 {
    return drho + a * (rho0 * (mw_sum / lattice - 1.0) - drho);
}

// The lower of the two slabs around a point `slabs` slab widths past the
// slabs' origin, and its weight on the upper (Slabs::at, whose
// (x − origin)/width the caller computes).
fn slabs_at(slabs: f32, n: u32) -> vec2<f32> {
    let u = slabs - 0.5;
    let b = clamp(floor(u), 0.0, f32(n) - 2.0);
    return vec2<f32>(b, clamp(u - b, 0.0, 1.0));
}

// dt = min(CFL·min(√(h/|f|max), h/(c0 + μmax)), viscous limit)
// (timestep::dt; f32's 3e38 for no force).
fn timestep_dt(cfl: f32, h: f32, c0: f32, visc_limit: f32, max_force: f32, max_mu: f32) -> f32 {
    var dt_f = 3.0e38;
    if (max_force > 0.0) {
        dt_f = sqrt(h / max_force);
    }
    let dt_cv = h / (c0 + max_mu);
    return min(cfl * min(dt_f, dt_cv), visc_limit);
}

// Weighted least-squares sums of a linear fit of p and v around a point
// (physics/boundary.rs, MirrorFit): m = Σ w φ φᵀ, rhs[a] = Σ w φₐ (p, v),
// φ = (1, d), d = r_m − r_f in units of h so the normal matrix stays far
// from f32's underflow (the slopes are along r_m − r, as in the Rust).
struct MirrorFit {
    m: array<vec4<f32>, 4>,
    rhs: array<vec4<f32>, 4>,
}

// A fluid particle at separation d = r_m − r_f (in h) with weight w = W·V
// (MirrorFit::add).
fn mirror_fit_add(fit: ptr<function, MirrorFit>, w: f32, d: vec3<f32>, p: f32, v: vec3<f32>) {
    let phi = vec4<f32>(1.0, d);
    let val = vec4<f32>(p, v);
    for (var r = 0; r < 4; r++) {
        (*fit).m[r] += w * phi[r] * phi;
        (*fit).rhs[r] += w * phi[r] * val;
    }
}

// The kernel-weighted mean velocity (MirrorFit::mean_velocity).
fn mirror_fit_mean_velocity(fit: MirrorFit) -> vec3<f32> {
    let w0 = fit.m[0][0];
    if (w0 > 0.0) {
        return fit.rhs[0].yzw / w0;
    }
    return vec3<f32>(0.0);
}

// (p at `offset` (in h) from the point, −v at the point): a wall
// particle's pressure and ghost velocity (MirrorFit::finish).
fn mirror_fit_finish(fit: MirrorFit, dim: u32, offset: vec3<f32>) -> vec4<f32> {
    let r = mirror_fit_solve(fit, dim, offset);
    return vec4<f32>(r.x, -r.yzw);
}

// (p at `offset`, v at the point) of the fit; the Shepard mean where the
// fit has no slope; 0 without neighbours. Gaussian elimination with
// partial pivoting (where the Rust takes a Cholesky factorisation of the
// symmetric sums; the same fit, to rounding).
fn mirror_fit_solve(fit: MirrorFit, dim: u32, offset: vec3<f32>) -> vec4<f32> {
    var a = fit.m;
    var b = fit.rhs;
    let w0 = a[0][0];
    if (w0 <= 0.0) {
        return vec4<f32>(0.0);
    }
    let shepard = b[0] / w0;
    if (dim == 2u) {
        // No z: an identity row and column.
        for (var r = 0; r < 3; r++) {
            a[r][3] = 0.0;
            a[3][r] = 0.0;
        }
        a[3] = vec4<f32>(0.0, 0.0, 0.0, 1.0);
        b[3] = vec4<f32>(0.0);
    }
    let diag = a[0][0] * a[1][1] * a[2][2] * a[3][3];
    // Four right-hand sides.
    var det = 1.0;
    for (var c = 0; c < 4; c++) {
        var piv = c;
        for (var r = c + 1; r < 4; r++) {
            if (abs(a[r][c]) > abs(a[piv][c])) {
                piv = r;
            }
        }
        if (a[piv][c] == 0.0) {
            det = 0.0;
            break;
        }
        if (piv != c) {
            let ta = a[c];
            a[c] = a[piv];
            a[piv] = ta;
            let tb = b[c];
            b[c] = b[piv];
            b[piv] = tb;
            det = -det;
        }
        det *= a[c][c];
        for (var r = c + 1; r < 4; r++) {
            let f = a[r][c] / a[c][c];
            a[r] -= f * a[c];
            b[r] -= f * b[c];
        }
    }
    // Hadamard ratio det/Π diag: → 0 when the neighbours carry no slope.
    if (!(diag > 0.0 && det / diag > 1e-6)) {
        return shepard;
    }
    var x: array<vec4<f32>, 4>;
    for (var r = 3; r >= 0; r--) {
        var s = b[r];
        for (var k = r + 1; k < 4; k++) {
            s -= a[r][k] * x[k];
        }
        x[r] = s / a[r][r];
    }
    // Along r_m − r = −offset.
    let p = x[0].x - x[1].x * offset.x - x[2].x * offset.y - x[3].x * offset.z;
    return vec4<f32>(p, x[0].yzw);
}

// The renormalised density gradient's sums (physics/diffusion.rs,
// GradientSum): ∇ρᵢ = M⁻¹ g, rows m0, m1, m2 of M = Σⱼ ∇ᵢWᵢⱼ ⊗ (rⱼ − rᵢ) Vⱼ,
// g = Σⱼ (ρⱼ − ρᵢ) ∇ᵢWᵢⱼ Vⱼ.
struct GradientSum {
    m0: vec3<f32>,
    m1: vec3<f32>,
    m2: vec3<f32>,
    g: vec3<f32>,
}

// A neighbour j: `grad` = ∇ᵢWᵢⱼ, `rij` = rᵢ − rⱼ (GradientSum::add).
fn gradient_sum_add(sum: ptr<function, GradientSum>, grad: vec3<f32>, rij: vec3<f32>,
    drho_j_minus_i: f32, volume_j: f32) {
    let ga = grad * volume_j;
    (*sum).g += ga * drho_j_minus_i;
    (*sum).m0 -= ga.x * rij;
    (*sum).m1 -= ga.y * rij;
    (*sum).m2 -= ga.z * rij;
}

// The gradient; zero where M is singular against its size
// (GradientSum::finish; Cramer's rule where the Rust takes nalgebra's
// inverse).
fn gradient_sum_finish(sum: GradientSum, dim: u32) -> vec3<f32> {
    let m0 = sum.m0;
    let m1 = sum.m1;
    let m2 = sum.m2;
    let g = sum.g;
    var x = vec3<f32>(0.0);
    if (dim == 2u) {
        let det = m0.x * m1.y - m0.y * m1.x;
        let norm2 = dot(m0.xy, m0.xy) + dot(m1.xy, m1.xy);
        if (abs(det) > 1e-12 * norm2) {
            x = vec3<f32>(m1.y * g.x - m0.y * g.y, -m1.x * g.x + m0.x * g.y, 0.0) / det;
        }
    } else {
        // The inverse's columns are the rows' cross products.
        let det = dot(m0, cross(m1, m2));
        let norm2 = dot(m0, m0) + dot(m1, m1) + dot(m2, m2);
        if (abs(det) > 1e-12 * norm2 * sqrt(norm2)) {
            x = (cross(m1, m2) * g.x + cross(m2, m0) * g.y + cross(m0, m1) * g.z) / det;
        }
    }
    return x;
}
