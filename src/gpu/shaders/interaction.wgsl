// Stage `interaction`: continuity and momentum over each particle's
// neighbours (the CPU backend's pair loop), then the shift's slab means.

// 3. Continuity and momentum; returns (|a|, max μ) for the time step.
// Each term is its physics function; this only sums them.
fn interact_one(i: u32) -> vec2<f32> {
    let ki = kind[i];
    let k = ki & KIND;
    let noslip = P.no_slip == 1u;
    if (P.background_pressure > 0.0) {
        shift[i] = vec4<f32>(0.0);
    }
    if (k > WALL || (k == WALL && (noslip || ki != (WALL | ACTIVE)))) {
        rate[i] = vec4<f32>(0.0);
        return vec2<f32>(0.0);
    }
    let fluid_i = k == FLUID;
    let ci = coords(cell[i]);
    let oi = pos[i].xyz;
    let vi = vel[i];
    let rho_i = P.rest_density + vi.w;
    let inv_rho_i = 1.0 / rho_i;
    let p_i = pv[i].w;
    let p_over_i = p_i * inv_rho_i;
    let h = P.smoothing_length;
    let r2max = P.support_squared;
    let eta2 = P.eta_squared;
    let nu = P.kinematic_viscosity;
    let artificial = P.artificial_viscosity == 1u;
    var acc = vec3<f32>(0.0);
    var visc = vec3<f32>(0.0);
    var lap_norm = 0.0;
    let tensor = (P.corrections & CORRECT_LAPLACIAN) != 0u;
    var moments: LaplacianMoments;
    // `pressure corrected`: the pressure term summed apart with its second
    // moment (momentum::GradientMoments).
    let corrected = (P.corrections & CORRECT_PRESSURE) != 0u;
    // `continuity corrected`: the velocity moment, with the same second
    // moment (continuity::VelocityMoments).
    let continuity_corrected = (P.corrections & CORRECT_CONTINUITY) != 0u;
    let second = corrected || continuity_corrected;
    var ap = vec3<f32>(0.0);
    var gm = mat3x3<f32>();
    var tv = mat3x3<f32>();
    var dr = 0.0;
    var diff = 0.0;
    var mu_max = 0.0;
    let pb = P.background_pressure;
    let vol_i = mass(i) * inv_rho_i;
    var sh = vec3<f32>(0.0);
    var mw = 0.0;
    let dhc = P.diffusion_coefficient;
    var gi = vec3<f32>(0.0);
    if (dhc > 0.0 && fluid_i) {
        gi = grad[i].xyz;
    }
    var it = iter_particle(i);
    loop {
        let j = next(&it);
        if (j == NONE) {
            break;
        }
        let d = separation(ci, oi, coords(cell[j]), pos[j].xyz);
        let r2 = dot(d, d);
        if (r2 >= r2max) {
            continue;
        }
        let kj = kind[j] & KIND;
        // Wall–wall pairs do nothing (walls are at rest).
        if (!fluid_i && kj == WALL) {
            continue;
        }
        let vj = vel[j];
        let m_j = mass(j);
        let rho_j = P.rest_density + vj.w;
        let inv_rho_j = 1.0 / rho_j;
        let vol_j = m_j * inv_rho_j;
        let f = kernel_grad_factor(sqrt(r2));
        let vij = vi.xyz - vj.xyz;
        dr += continuity_rate(vol_j, dot(vij, d), f);
        if (!fluid_i) {
            continue;
        }
        if (second) {
            gm += gradient_moments_add(vol_j, f, d);
        }
        if (continuity_corrected) {
            tv += velocity_moments_add(vol_j, f, vij, d);
        }
        if (pb > 0.0) {
            sh += shifting_pair(vol_i, vol_j, f) * d;
            mw += m_j * kernel_w(sqrt(r2));
        }
        let r2e = r2 + eta2;
        let rho_sum = rho_i + rho_j;
        let inv_den = 1.0 / (rho_sum * r2e);
        let inv_r2e = inv_den * rho_sum;
        // Fluid–fluid pairs only: walls and buffers hold extrapolated
        // densities that the fluid's term must not leak into.
        if (dhc > 0.0 && kj == FLUID) {
            let psi = diffusion_psi(vi.w - vj.w, gi, grad[j].xyz, d);
            diff += diffusion_rate(dhc, psi, f * r2, r2e, vol_j);
        }
        let pvj = pv[j];
        // The symmetric pressure term, or none where the corrected one is
        // summed apart.
        var sp = 0.0;
        if (corrected) {
            ap += momentum_pressure_difference(vol_j, p_i, pvj.w, inv_rho_i, f) * d;
        } else {
            sp = momentum_pressure_split(m_j, p_over_i, pvj.w * inv_rho_j, inv_rho_i, inv_rho_j, f);
        }
        let vv = vi.xyz - pvj.xyz;
        let vv_d = dot(vv, d);
        if (artificial) {
            let sv = viscosity_artificial(m_j, P.artificial_alpha, P.sound_speed, h, vv_d, r2e,
                rho_i, rho_j, f);
            acc += (sp + sv) * d;
        } else {
            let kv = viscosity_laminar(m_j, nu, f * r2, inv_den);
            let ln = viscosity_laplacian_norm(vol_j, f, r2, inv_r2e);
            lap_norm += ln;
            if (tensor) {
                laplacian_moments_add(&moments, ln, d, r2, kv, vv, P.dimension);
            }
            acc += sp * d;
            visc += kv * vv;
        }
        mu_max = max(mu_max, abs(h * vv_d * inv_r2e));
    }
    if (!fluid_i) {
        rate[i] = vec4<f32>(0.0, 0.0, 0.0, rho_i * dr + diff);
        return vec2<f32>(0.0, mu_max);
    }
    // The plain sum where the moment is ill-conditioned.
    if (continuity_corrected) {
        let fixed_dr = velocity_moments_rate(tv, gm, P.dimension);
        if (fixed_dr.y == 1.0) {
            dr = fixed_dr.x;
        }
    }
    let ddrho = rho_i * dr + diff;
    // The tensor form where its moments are well conditioned, else the trace's.
    var fixed = vec4<f32>(0.0);
    if (tensor) {
        fixed = laplacian_moments_finish(moments, P.dimension);
    }
    if (corrected) {
        acc += gradient_moments_correct(gm, ap, P.dimension);
    }
    if (fixed.w == 1.0) {
        acc += P.body_force + fixed.xyz;
    } else {
        acc += P.body_force + visc * viscosity_renormalisation(lap_norm, P.dimension);
    }
    rate[i] = vec4<f32>(acc, ddrho);
    if (pb > 0.0) {
        shift[i] = vec4<f32>(shifting_acceleration(pb, mass(i), sh), mw);
    }
    return vec2<f32>(length(acc), mu_max);
}

@compute @workgroup_size(256)
fn interaction(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    var lim = vec2<f32>(0.0);
    if (i < P.particle_count) {
        lim = interact_one(i);
    }
    reduce_max(lid.x, lim, 0u);
}

// 3b. The shift's mean streamwise part over each slab across the channel,
// removed (physics/shifting.rs, Slabs::remove_mean). A particle's lower
// slab and its weight on the upper one (Slabs::at), from its x in cells.
fn slab_of(i: u32) -> vec2<f32> {
    let k = f32(P.slabs_per_cell);
    let x = f32(coords(cell[i]).x) + f32(pos[i].x) * (P.quantum.x / P.cell_size.x);
    return slabs_at(x * k, P.slab_count);
}

// One workgroup per slab: its sums over the cell columns it can reach (one
// more each side for particles that moved since the last sort).
@compute @workgroup_size(256)
fn slab_sum(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let j = wid.x;
    let k = f32(P.slabs_per_cell);
    let nx = i32(P.cells.x);
    let per_col = P.cells.y * P.cells.z;
    let c0 = clamp(i32(floor((f32(j) - 0.5) / k)) - 1, 0, nx - 1);
    let c1 = clamp(i32(floor((f32(j) + 1.5) / k)) + 1, 0, nx - 1);
    var first = 0u;
    if (c0 > 0) {
        first = cell_end[u32(c0) * per_col - 1u];
    }
    let last = cell_end[u32(c1 + 1) * per_col - 1u];
    var s = vec2<f32>(0.0);
    for (var i = first + lid.x; i < last; i += 256u) {
        if ((kind[i] & KIND) == FLUID) {
            let bf = slab_of(i);
            let b = u32(bf.x);
            var w = 0.0;
            if (b == j) {
                w = 1.0 - bf.y;
            } else if (b + 1u == j) {
                w = bf.y;
            }
            let mw = w * mass(i);
            s += vec2<f32>(mw * shift[i].x, mw);
        }
    }
    red[lid.x] = s;
    workgroupBarrier();
    for (var o = 128u; o > 0u; o >>= 1u) {
        if (lid.x < o) {
            red[lid.x] += red[lid.x + o];
        }
        workgroupBarrier();
    }
    if (lid.x == 0u) {
        slab[j] = red[0];
    }
}

fn slab_mean(j: u32) -> f32 {
    let s = slab[j];
    if (s.y > 0.0) {
        return s.x / s.y;
    }
    return 0.0;
}

@compute @workgroup_size(256)
fn slab_remove(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.particle_count || (kind[i] & KIND) != FLUID) {
        return;
    }
    let bf = slab_of(i);
    let b = u32(bf.x);
    shift[i].x -= (1.0 - bf.y) * slab_mean(b) + bf.y * slab_mean(b + 1u);
}

