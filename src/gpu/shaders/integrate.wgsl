// Stages of the time step after the rates: dt, the integrators (symplectic
// predictor and corrector, Verlet), and the check of the result.

// 4. dt = min(CFL·min(√(h/|a|max), h/(c0 + μmax)), viscous limit).
@compute @workgroup_size(1)
fn timestep() {
    let force = bitcast<f32>(atomicLoad(&info[0]));
    let mu = bitcast<f32>(atomicLoad(&info[1]));
    let dt = timestep_dt(P.cfl, P.smoothing_length, P.sound_speed, P.viscous_dt_limit, force, mu);
    atomicStore(&info[4], bitcast<u32>(dt));
}

// Move particle i by `inc` metres: whole quanta into the offset, the rest
// carried (x − round(x) is exact in f32 and no compiler can fold it away,
// where a compensated f32 sum was folded to nothing on lavapipe).
fn advance(i: u32, inc: vec3<f32>) {
    let x = inc / P.quantum + poslo[i].xyz;
    let r = round(x);
    poslo[i] = vec4<f32>(x - r, 0.0);
    let o = pos[i];
    pos[i] = vec4<i32>(o.xyz + vec3<i32>(r), o.w);
}

// A fluid density deviation a step's fraction toward the summation
// density of the last evaluation (physics/shifting.rs, relax).
fn relaxed(i: u32, d: f32, dt: f32) -> f32 {
    if (P.background_pressure == 0.0) {
        return d;
    }
    return shifting_relax(d, shift[i].w, P.lattice_sum, P.rest_density, P.relaxation_rate * dt);
}

fn step_dt() -> f32 {
    return bitcast<f32>(atomicLoad(&info[4]));
}

fn speed(v: vec3<f32>) -> f32 {
    return max(max(abs(v.x), abs(v.y)), abs(v.z));
}

// 5. Symplectic predictor: half a step with the rates at n.
@compute @workgroup_size(256)
fn predict(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.particle_count) {
        return;
    }
    let half = 0.5 * step_dt();
    let k = kind[i] & KIND;
    let r = rate[i];
    var v = vel[i];
    if (k == WALL) {
        if (P.no_slip == 0u) {
            vel[i].w = v.w + half * r.w;
        }
        return;
    }
    if (k != FLUID) {
        advance(i, half * v.xyz);
        return;
    }
    v.w += half * r.w;
    advance(i, half * v.xyz);
    v = vec4<f32>(v.xyz + half * r.xyz, v.w);
    vel[i] = v;
}

// 6. Symplectic corrector with the rates at n + ½; the density update
// ρ^{n+1} = ρ^n (2 − ε)/(2 + ε), ε = −(dρ/dt / ρ)^{n+½} dt, for the deviation.
fn correct_one(i: u32) -> f32 {
    let dt = step_dt();
    let half = 0.5 * dt;
    let k = kind[i] & KIND;
    let r = rate[i];
    let v = vel[i];
    if (k > WALL) {
        advance(i, half * v.xyz);
        return speed(v.xyz) * sqrt(3.0);
    }
    let v0 = vel0[i];
    var d = v.w;
    if (k == FLUID || P.no_slip == 0u) {
        let eps = -r.w / (P.rest_density + v.w) * dt;
        d = v0.w - (P.rest_density + v0.w) * 2.0 * eps / (2.0 + eps);
    }
    if (k == WALL) {
        vel[i].w = d;
        return 0.0;
    }
    let nv = v0.xyz + dt * r.xyz;
    let sh = half * dt * shift[i].xyz;
    advance(i, half * nv + sh);
    vel[i] = vec4<f32>(nv, relaxed(i, d, dt));
    return max(speed(abs(nv) + abs(sh / dt)), speed(v0.xyz)) * sqrt(3.0);
}

@compute @workgroup_size(256)
fn correct(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    var vm = 0.0;
    if (i < P.particle_count) {
        vm = correct_one(i);
    }
    reduce_max(lid.x, vec2<f32>(vm, 0.0), 2u);
}

// Verlet: v^{n+1} = v^{n−1} + 2dt·a (every step but the full one, which
// uses v^n + dt·a); vel0 holds the previous step.
fn verlet_one(i: u32) -> f32 {
    let dt = step_dt();
    let k = kind[i] & KIND;
    let v = vel[i];
    if (k > WALL) {
        advance(i, dt * v.xyz);
        vel0[i] = v;
        return speed(v.xyz) * sqrt(3.0);
    }
    let r = rate[i];
    var base = vel0[i];
    var kdt = 2.0 * dt;
    if (P.verlet_full_step == 1u) {
        base = v;
        kdt = dt;
    }
    var nd = v.w;
    if (k == FLUID || P.no_slip == 0u) {
        nd = base.w + kdt * r.w;
    }
    vel0[i] = v;
    if (k == WALL) {
        vel[i].w = nd;
        return 0.0;
    }
    let nv = base.xyz + kdt * r.xyz;
    let a = 0.5 * dt * (r.xyz + shift[i].xyz);
    advance(i, dt * (v.xyz + a));
    vel[i] = vec4<f32>(nv, relaxed(i, nd, dt));
    return max(speed(nv), speed(abs(v.xyz) + abs(a))) * sqrt(3.0);
}

@compute @workgroup_size(256)
fn verlet(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    var vm = 0.0;
    if (i < P.particle_count) {
        vm = verlet_one(i);
    }
    reduce_max(lid.x, vec2<f32>(vm, 0.0), 2u);
}

// 7. Raise the failure flag for a non-finite value, a fluid (or DBC wall)
// density off by more than the limit, or fluid outside every fluid box by
// more than the margin; the CPU then names the particle from a download.
@compute @workgroup_size(256)
fn check(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.particle_count) {
        return;
    }
    let k = kind[i] & KIND;
    let o = pos[i];
    let v = vel[i];
    let fr = poslo[i];
    var bad = is_bad(fr.x) || is_bad(fr.y) || is_bad(fr.z) || is_bad(v.x) || is_bad(v.y)
        || is_bad(v.z) || is_bad(v.w);
    let derived = k > WALL || (k == WALL && P.no_slip == 1u);
    if (!derived && abs(v.w / P.rest_density) > P.density_limit) {
        bad = true;
    }
    if (k == FLUID && !bad) {
        var x = P.grid_origin + vec3<f32>(coords(cell[i])) * P.cell_size
            + vec3<f32>(o.xyz) * P.quantum;
        if (P.period_x > 0.0) {
            let l = P.period_x;
            x.x = P.grid_origin.x + (x.x - P.grid_origin.x) - floor((x.x - P.grid_origin.x) / l) * l;
        }
        let mg = P.wall_margin;
        var inside = false;
        for (var r = 0u; r < P.region_count; r++) {
            let lo = regions[2u * r].xyz - mg;
            let hi = regions[2u * r + 1u].xyz + mg;
            var ok = x.x >= lo.x && x.x <= hi.x && x.y >= lo.y && x.y <= hi.y;
            if (P.dimension == 3u) {
                ok = ok && x.z >= lo.z && x.z <= hi.z;
            }
            inside = inside || ok;
        }
        bad = !inside;
    }
    if (bad) {
        atomicMax(&info[3], 1u);
    }
}
