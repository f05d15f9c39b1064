// dst[k] = src[order[k]]: one per-particle array put into the sorted order,
// as bits (the Rust side makes a u32 copy of this shader by replacing the
// type).

struct Params { n: u32, row: u32, pad0: u32, pad1: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> order: array<u32>;
@group(0) @binding(2) var<storage, read> src: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec4<u32>>;

@compute @workgroup_size(256)
fn gather(@builtin(local_invocation_id) lid: vec3<u32>,
          @builtin(workgroup_id) wid: vec3<u32>) {
    let k = (wid.x + wid.y * p.row) * 256u + lid.x;
    if (k < p.n) {
        dst[k] = src[order[k]];
    }
}
