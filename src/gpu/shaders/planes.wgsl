// Stage `planes`: role changes at the inlet and outlet planes after a good
// step, and the new inlet particles.

// 8. Role changes at the planes after a good step (a failed one is undone):
// inlet → fluid (marked in `spawn` for a new inlet particle), fluid →
// outlet, outlet past its end → DEAD. Run over n + 1 threads.
@compute @workgroup_size(256)
fn cross_planes(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    let n = P.particle_count;
    if (i > n) {
        return;
    }
    var entered = 0u;
    if (i < n && atomicLoad(&info[3]) == 0u) {
        let k = kind[i] & KIND;
        if (k == INLET && beyond(i, P.inlet_cell, P.inlet_offset) >= 0.0) {
            kind[i] = FLUID;
            entered = 1u;
            atomicAdd(&info[8], 1u);
        } else if (k == FLUID && beyond(i, P.outlet_cell, P.outlet_offset) >= 0.0) {
            kind[i] = OUTLET;
            atomicAdd(&info[6], 1u);
        } else if (k == OUTLET && beyond(i, P.outlet_end_cell, P.outlet_end_offset) >= 0.0) {
            kind[i] = DEAD;
            atomicAdd(&info[7], 1u);
        }
    }
    spawn[i] = entered;
}

// After the exclusive scan of `spawn`: each particle that entered the fluid
// puts a new inlet particle one buffer depth upstream, at slot n + its rank
// (so ids and slots do not depend on the order of atomics).
@compute @workgroup_size(256)
fn create(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    let n = P.particle_count;
    if (i >= n) {
        if (i == n) {
            atomicStore(&info[5], spawn[n]);
        }
        return;
    }
    let rank = spawn[i];
    if (spawn[i + 1u] == rank || kind[i] != FLUID) {
        return;
    }
    let slot = n + rank;
    if (slot >= P.capacity) {
        return;
    }
    let o = pos[i];
    pos[slot] = vec4<i32>(o.x - P.inlet_depth, o.y, o.z, bitcast<i32>(P.new_particle_mass));
    poslo[slot] = poslo[i];
    cell[slot] = cell[i];
    let v = vec4<f32>(P.inflow_velocity, 0.0, 0.0, 0.0);
    vel[slot] = v;
    vel0[slot] = v;
    pv[slot] = v;
    rate[slot] = vec4<f32>(0.0);
    kind[slot] = INLET;
    id[slot] = P.next_id + rank;
}
