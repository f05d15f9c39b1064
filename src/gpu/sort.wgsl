// Counting sort of particle indices by cell key: count, (exclusive scan of
// the counts, see scan.wgsl), scatter, then each cell's slots sorted by
// particle index so the order is the CPU's stable one whatever the atomics
// did. Threads are laid out in rows of `p.row` workgroups of 256.

struct Params { n: u32, cells: u32, row: u32, pad: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> keys: array<u32>;
@group(0) @binding(2) var<storage, read_write> counter: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> order: array<u32>;

fn index(lid: vec3<u32>, wid: vec3<u32>) -> u32 {
    return (wid.x + wid.y * p.row) * 256u + lid.x;
}

@compute @workgroup_size(256)
fn count(@builtin(local_invocation_id) lid: vec3<u32>,
         @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i < p.n) {
        atomicAdd(&counter[keys[i]], 1u);
        // Keep `order` in this entry point's layout: the same bind group serves all three.
        if (p.n == 0xffffffffu) {
            order[0] = 0u;
        }
    }
}

@compute @workgroup_size(256)
fn scatter(@builtin(local_invocation_id) lid: vec3<u32>,
           @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i < p.n) {
        let slot = atomicAdd(&counter[keys[i]], 1u);
        order[slot] = i;
    }
}

// After `scatter`, counter[c] is the end of cell c's slots and the start is
// the end of cell c − 1 (0 for the first): insertion sort of each cell.
@compute @workgroup_size(256)
fn sort_cells(@builtin(local_invocation_id) lid: vec3<u32>,
              @builtin(workgroup_id) wid: vec3<u32>) {
    let c = index(lid, wid);
    if (c >= p.cells) {
        return;
    }
    let end = atomicLoad(&counter[c]);
    var start = 0u;
    if (c > 0u) {
        start = atomicLoad(&counter[c - 1u]);
    }
    // Touch `keys` so the layout matches the other entry points.
    if (p.n == 0xffffffffu) {
        start = keys[0];
    }
    for (var a = start + 1u; a < end; a = a + 1u) {
        let v = order[a];
        var b = a;
        while (b > start && order[b - 1u] > v) {
            order[b] = order[b - 1u];
            b = b - 1u;
        }
        order[b] = v;
    }
}
