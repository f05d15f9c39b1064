// The SPH step on the GPU: one entry point per stage of the CPU backend
// (src/engine/cpu), the same formulas in f32. The shader is these files
// concatenated (src/gpu/shaders/mod.rs): common (this: bindings, kinds,
// cells), physics (one function per formula of src/physics, named after
// it), lists, fits (eos, buffer fits, wall fits, gradients), interaction,
// integrate, planes. `struct Params` is generated from src/gpu/uniforms.rs.
//
// Positions are fixed-point offsets from the lower corner of the
// particle's cell (cells of 2h + skin, 2^30 quanta per cell side), plus the
// fraction of a quantum each coordinate's sum has carried: a separation is
// a small integer number of cells plus an exact integer difference of
// offsets, and a 1e-9 m step in a 1e-3 m channel is added exactly (absolute
// f32 coordinates would move it by whole ulps of 4.7e-10 m; f32 offsets
// rounded the same step the same way each time, 7e-4 too fast at 1e-5
// m/s). Densities are deviations ρ − ρ0. Every entry point shares one
// bind-group layout; threads are laid out in rows of P.dispatch_row
// workgroups of 256.

@group(0) @binding(0) var<uniform> P: Params;
// Offset in the cell xyz, in quanta; w = mass (f32 bits).
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<i32>>;
// Velocity xyz; w = ρ − ρ0.
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<f32>>;
// What a neighbour shows: the velocity the viscous term sees (a no-slip
// wall's ghost velocity) xyz; w = pressure.
@group(0) @binding(3) var<storage, read_write> pv: array<vec4<f32>>;
// Acceleration xyz; w = dρ/dt.
@group(0) @binding(4) var<storage, read_write> rate: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> cell: array<u32>;
// Kind (0 fluid, 1 wall, 2 inlet, 3 outlet) | ACTIVE for walls with fluid near.
@group(0) @binding(6) var<storage, read_write> kind: array<u32>;
// Neighbour lists (CSR) within 2h + skin, self excluded, in cell order.
@group(0) @binding(7) var<storage, read_write> nstart: array<u32>;
@group(0) @binding(8) var<storage, read_write> nbr: array<u32>;
// No-slip walls: the non-wall particles around each wall's mirror point.
@group(0) @binding(9) var<storage, read_write> mstart: array<u32>;
@group(0) @binding(10) var<storage, read_write> mnbr: array<u32>;
// A wall particle's mirror point: offset xyz in its cell (quanta); w = the cell.
@group(0) @binding(11) var<storage, read_write> mirror: array<vec4<i32>>;
// [0] max |a|, [1] max μ, [2] max |v|·√3 (f32 bits, ≥ 0, so the u32 order
// is the f32 order), [3] failure flag, [4] dt; this step's [5] created,
// [6] fluid → outlet, [7] removed, [8] inlet → fluid.
@group(0) @binding(12) var<storage, read_write> info: array<atomic<u32>>;
// Symplectic: velocity and density at the start of the step; Verlet: of
// the previous step.
@group(0) @binding(13) var<storage, read_write> vel0: array<vec4<f32>>;
// Fluid boxes (lo, hi) pairs, for the wall check.
@group(0) @binding(14) var<storage, read_write> regions: array<vec4<f32>>;
// One past each cell's last particle in the sorted order.
@group(0) @binding(15) var<storage, read_write> cell_end: array<u32>;
@group(0) @binding(16) var<storage, read_write> id: array<u32>;
// Inlet particles entering the fluid this step (1/0), then their rank.
@group(0) @binding(17) var<storage, read_write> spawn: array<u32>;
// Renormalised density gradient (fluid, with density diffusion on).
@group(0) @binding(18) var<storage, read_write> grad: array<vec4<f32>>;
// The fraction of a quantum each coordinate's sum carries, in [−½, ½].
@group(0) @binding(19) var<storage, read_write> poslo: array<vec4<f32>>;
// Shifting acceleration xyz; w = Σⱼ mⱼWᵢⱼ (physics/shifting.rs).
@group(0) @binding(20) var<storage, read_write> shift: array<vec4<f32>>;
// Per slab across the channel: Σ m·w·shiftₓ, Σ m·w (physics/shifting.rs, Slabs).
@group(0) @binding(21) var<storage, read_write> slab: array<vec2<f32>>;

const FLUID: u32 = 0u;
const WALL: u32 = 1u;
const INLET: u32 = 2u;
const OUTLET: u32 = 3u;
// Removed past the outlet buffer's end; dropped by the next sort.
const DEAD: u32 = 4u;
const ACTIVE: u32 = 256u;
const KIND: u32 = 255u;
const NONE: u32 = 0xffffffffu;

var<workgroup> red: array<vec2<f32>, 256>;

fn index(lid: vec3<u32>, wid: vec3<u32>) -> u32 {
    return (wid.x + wid.y * P.dispatch_row) * 256u + lid.x;
}

fn coords(c: u32) -> vec3<i32> {
    let ny = P.cells.y;
    let nz = P.cells.z;
    return vec3<i32>(i32(c / (ny * nz)), i32((c / nz) % ny), i32(c % nz));
}

fn cell_index(c: vec3<i32>) -> u32 {
    return (u32(c.x) * P.cells.y + u32(c.y)) * P.cells.z + u32(c.z);
}

fn mass(j: u32) -> f32 {
    return bitcast<f32>(pos[j].w);
}

// ri − rj for particles at (cell ci, offset oi) and (cj, oj) in adjacent
// cells, across the periodic seam if there is one (≥ 3 cells along x).
fn separation(ci: vec3<i32>, oi: vec3<i32>, cj: vec3<i32>, oj: vec3<i32>) -> vec3<f32> {
    var d = ci - cj;
    if (P.periodic_x == 1u) {
        let nx = i32(P.cells.x);
        if (d.x > 1) {
            d.x -= nx;
        } else if (d.x < -1) {
            d.x += nx;
        }
    }
    return vec3<f32>(d) * P.cell_size + vec3<f32>(oi - oj) * P.quantum;
}

fn is_bad(x: f32) -> bool {
    // Infinity or NaN, by the exponent bits (compilers may assume x == x).
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}

// The maximum over the workgroup of `v`, added to info[slot..slot + 2]
// (call from uniform control flow).
fn reduce_max(lid: u32, v: vec2<f32>, slot: u32) {
    red[lid] = v;
    workgroupBarrier();
    for (var s = 128u; s > 0u; s >>= 1u) {
        if (lid < s) {
            red[lid] = max(red[lid], red[lid + s]);
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        atomicMax(&info[slot], bitcast<u32>(red[0].x));
        atomicMax(&info[slot + 1u], bitcast<u32>(red[0].y));
    }
}

// x of particle i past a plane at x cell `pc`, offset `po` in it.
fn beyond(i: u32, pc: u32, po: i32) -> f32 {
    return f32(coords(cell[i]).x - i32(pc)) * P.cell_size.x + f32(pos[i].x - po) * P.quantum.x;
}

struct Point {
    c: vec3<i32>,
    o: vec3<i32>,
}

// A buffer particle's mirror image across its plane (inlet or outlet).
fn plane_mirror(i: u32) -> Point {
    var pc = P.inlet_cell;
    var po = P.inlet_offset;
    if ((kind[i] & KIND) == OUTLET) {
        pc = P.outlet_cell;
        po = P.outlet_offset;
    }
    var c = coords(cell[i]);
    var o = pos[i].xyz;
    // Metres past the lower corner of the plane's cell.
    let x = f32(po) * P.quantum.x - beyond(i, pc, po);
    let shift = i32(floor(x / P.cell_size.x));
    c.x = clamp(i32(pc) + shift, 0, i32(P.cells.x) - 1);
    o.x = i32(round((x - f32(c.x - i32(pc)) * P.cell_size.x) / P.quantum.x));
    return Point(c, o);
}
