// Exclusive prefix sum of u32, one 256-element block per workgroup
// (Hillis–Steele in workgroup memory); the block totals go to `sums`, are
// scanned the same way, and added back by `add_offsets`. Workgroups are laid
// out in rows of `p.y` (at most 65535), so any length fits one dispatch.

struct Params { n: u32, row: u32, blocks: u32, pad: u32 }

@group(0) @binding(0) var<storage, read_write> data: array<u32>;
@group(0) @binding(1) var<storage, read_write> sums: array<u32>;
@group(0) @binding(2) var<uniform> p: Params;

const WG: u32 = 256u;
var<workgroup> tmp: array<u32, 256>;

@compute @workgroup_size(256)
fn scan_blocks(@builtin(local_invocation_id) lid: vec3<u32>,
               @builtin(workgroup_id) wid: vec3<u32>) {
    let block = wid.x + wid.y * p.row;
    let i = block * WG + lid.x;
    var v = 0u;
    if (i < p.n) {
        v = data[i];
    }
    tmp[lid.x] = v;
    workgroupBarrier();
    for (var off = 1u; off < WG; off = off * 2u) {
        var t = 0u;
        if (lid.x >= off) {
            t = tmp[lid.x - off];
        }
        workgroupBarrier();
        tmp[lid.x] = tmp[lid.x] + t;
        workgroupBarrier();
    }
    if (i < p.n) {
        data[i] = tmp[lid.x] - v;
    }
    if (lid.x == WG - 1u && block < p.blocks) {
        sums[block] = tmp[WG - 1u];
    }
}

@compute @workgroup_size(256)
fn add_offsets(@builtin(local_invocation_id) lid: vec3<u32>,
               @builtin(workgroup_id) wid: vec3<u32>) {
    let block = wid.x + wid.y * p.row;
    let i = block * WG + lid.x;
    if (i < p.n && block < p.blocks) {
        data[i] = data[i] + sums[block];
    }
}
