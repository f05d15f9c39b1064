// Stages `eos`, `buffer_fits`, `wall_fits`, `gradients`: what each
// particle shows its neighbours before the interaction (pressures, the
// buffers' and no-slip walls' extrapolated values, density gradients).

// 1. Pressure from the EOS (fluid; DBC walls too); what neighbours see.
@compute @workgroup_size(256)
fn eos(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.particle_count) {
        return;
    }
    let k = kind[i] & KIND;
    if (k == FLUID || (k == WALL && P.no_slip == 0u)) {
        let v = vel[i];
        pv[i] = vec4<f32>(v.xyz, eos_pressure(v.w));
    }
}

// The mirror fit around point (cell cm, offset om) over the non-wall
// particles (fluid only: `fluid_only`) of particle i's mirror list.
fn accumulate(i: u32, cm: vec3<i32>, om: vec3<i32>, fluid_only: bool) -> MirrorFit {
    var fit: MirrorFit;
    let inv_h = P.inverse_h;
    let r2max = P.support_squared;
    var it = iter_mirror(i, cm);
    loop {
        let f = next(&it);
        if (f == NONE) {
            break;
        }
        let kf = kind[f] & KIND;
        if (kf == WALL || (fluid_only && kf != FLUID)) {
            continue;
        }
        let d = separation(coords(cell[f]), pos[f].xyz, cm, om);
        let r2 = dot(d, d);
        if (r2 >= r2max) {
            continue;
        }
        let w = kernel_w(sqrt(r2)) * mass(f) / (P.rest_density + vel[f].w);
        // r_m − r_f, the fit's separation.
        mirror_fit_add(&fit, w, -d * inv_h, pv[f].w, vel[f].xyz);
    }
    return fit;
}

// 2a. Buffers: the inlet imposes its velocity and continues the fluid's
// pressure linearly (the fit at the mirror point across the plane,
// evaluated at the buffer particle); the outlet imposes its pressure and
// takes the kernel-weighted mean velocity there.
@compute @workgroup_size(256)
fn buffer_fits(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let b = index(lid, wid);
    if (b >= P.particle_count) {
        return;
    }
    let k = kind[b] & KIND;
    if (k != INLET && k != OUTLET) {
        return;
    }
    let m = plane_mirror(b);
    let fit = accumulate(b, m.c, m.o, true);
    var p = P.outlet_pressure;
    var v = vec3<f32>(P.inflow_velocity, 0.0, 0.0);
    if (k == INLET) {
        let off = separation(coords(cell[b]), pos[b].xyz, m.c, m.o) * P.inverse_h;
        p = mirror_fit_finish(fit, P.dimension, off).x;
    } else {
        v = mirror_fit_mean_velocity(fit);
    }
    pv[b] = vec4<f32>(v, p);
    vel[b] = vec4<f32>(v, eos_drho(p));
}

// 2b. No-slip walls: the fit at the mirror point across the wall; the
// pressure extrapolated to the wall particle, the ghost velocity −v(mirror).
@compute @workgroup_size(256)
fn wall_fits(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let w = index(lid, wid);
    if (w >= P.particle_count || kind[w] != (WALL | ACTIVE)) {
        return;
    }
    let m = mirror[w];
    let cm = coords(u32(m.w));
    let fit = accumulate(w, cm, m.xyz, false);
    let off = separation(coords(cell[w]), pos[w].xyz, cm, m.xyz) * P.inverse_h;
    let r = mirror_fit_finish(fit, P.dimension, off);
    pv[w] = vec4<f32>(r.yzw, r.x);
    vel[w].w = eos_drho(r.x);
}

// 2c. Density gradients for the diffusion term, over fluid neighbours
// (physics/diffusion.rs, GradientSum); zero where M is singular.
@compute @workgroup_size(256)
fn gradients(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.particle_count) {
        return;
    }
    if ((kind[i] & KIND) != FLUID) {
        grad[i] = vec4<f32>(0.0);
        return;
    }
    let ci = coords(cell[i]);
    let oi = pos[i].xyz;
    let di = vel[i].w;
    let r2max = P.support_squared;
    var sum: GradientSum;
    var it = iter_particle(i);
    loop {
        let j = next(&it);
        if (j == NONE) {
            break;
        }
        if ((kind[j] & KIND) != FLUID) {
            continue;
        }
        let d = separation(ci, oi, coords(cell[j]), pos[j].xyz);
        let r2 = dot(d, d);
        if (r2 >= r2max) {
            continue;
        }
        let volume_j = mass(j) / (P.rest_density + vel[j].w);
        gradient_sum_add(&sum, kernel_grad_factor(sqrt(r2)) * d, d, vel[j].w - di, volume_j);
    }
    grad[i] = vec4<f32>(gradient_sum_finish(sum, P.dimension), 0.0);
}
