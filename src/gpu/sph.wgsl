// The SPH step on the GPU: one entry point per stage of `engine/cpu.rs`,
// the same formulas in f32. Positions are fixed-point offsets from the lower
// corner of the particle's cell (cells of 2h + skin, 2^30 quanta per cell
// side), plus the fraction of a quantum each coordinate's sum has carried:
// a separation is a small integer number of cells plus an exact integer
// difference of offsets, and a 1e-9 m step in a 1e-3 m channel is added
// exactly (absolute f32 coordinates would move it by whole ulps of 4.7e-10
// m; f32 offsets rounded the same step the same way each time, 7e-4 too
// fast at 1e-5 m/s). Densities are deviations ρ − ρ0. Every entry point shares
// one bind-group layout; threads are laid out in rows of P.misc.x
// workgroups of 256.

struct Params {
    // Cell size xyz; w = h.
    size: vec4<f32>,
    // Grid origin xyz (for the wall check); w = the period along x (0: none).
    origin: vec4<f32>,
    // Cells nx, ny, nz; w = particle count.
    n: vec4<u32>,
    // dim, periodic x (1/0), no-slip walls (1/0), artificial viscosity (1/0).
    flags: vec4<u32>,
    // Kernel: α, −5α/h², 1/h, (2h)².
    kern: vec4<f32>,
    // ρ0, B of the EOS, ν, η².
    phys: vec4<f32>,
    // Body force xyz; w = c0.
    force: vec4<f32>,
    // CFL, viscous dt limit, artificial α, (2h + skin)².
    stepc: vec4<f32>,
    // Dispatch row, region count, Verlet full step (1/0), neighbour lists
    // built (1; 0: every sum walks the 27 cells around it instead, for
    // cases whose lists exceed the device's buffers).
    misc: vec4<u32>,
    // Wall-check margin (dp/2), density limit (0.05), δ·h·c0 of the density
    // diffusion (0: off), the shifting's background pressure (0: off).
    check: vec4<f32>,
    // Inlet/outlet: the x cell of the inlet plane, the outlet plane and the
    // outlet buffer's end; w = the capacity of the particle arrays.
    pcell: vec4<u32>,
    // The planes' offsets in those cells (quanta); w = the inlet buffer's
    // depth (quanta).
    poff: vec4<i32>,
    // Inlet velocity, outlet pressure, a new particle's mass, Σ m₀W over a
    // perfect lattice (the summation density's reference).
    inflow: vec4<f32>,
    // The id of the next particle created; the slabs' count and number per
    // cell column (0: shifting off); unused.
    ids: vec4<u32>,
    // The quantum of the offsets per axis (cell size / 2^30), m; w = the
    // fraction of the density relaxed toward summation per second.
    quantum: vec4<f32>,
}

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
    return (wid.x + wid.y * P.misc.x) * 256u + lid.x;
}

fn coords(c: u32) -> vec3<i32> {
    let ny = P.n.y;
    let nz = P.n.z;
    return vec3<i32>(i32(c / (ny * nz)), i32((c / nz) % ny), i32(c % nz));
}

fn cell_index(c: vec3<i32>) -> u32 {
    return (u32(c.x) * P.n.y + u32(c.y)) * P.n.z + u32(c.z);
}

fn mass(j: u32) -> f32 {
    return bitcast<f32>(pos[j].w);
}

// ri − rj for particles at (cell ci, offset oi) and (cj, oj) in adjacent
// cells, across the periodic seam if there is one (≥ 3 cells along x).
fn separation(ci: vec3<i32>, oi: vec3<i32>, cj: vec3<i32>, oj: vec3<i32>) -> vec3<f32> {
    var d = ci - cj;
    if (P.flags.y == 1u) {
        let nx = i32(P.n.x);
        if (d.x > 1) {
            d.x -= nx;
        } else if (d.x < -1) {
            d.x += nx;
        }
    }
    return vec3<f32>(d) * P.size.xyz + vec3<f32>(oi - oj) * P.quantum.xyz;
}

// Wendland C2: W(r) and F with ∇W = F r.
fn kernel_w(r: f32) -> f32 {
    let q = r * P.kern.z;
    if (q >= 2.0) {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    return P.kern.x * t2 * t2 * (2.0 * q + 1.0);
}

fn grad_factor(r: f32) -> f32 {
    let q = r * P.kern.z;
    if (q >= 2.0) {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    return P.kern.y * t * t * t;
}

// ln(1 + x) and e^y − 1 that keep the digits of small arguments (WGSL has
// neither): Taylor series below 0.1, where their truncation is < 1e-9.
fn ln1p(x: f32) -> f32 {
    if (abs(x) < 0.1) {
        return x * (1.0 + x * (-0.5 + x * (1.0 / 3.0 + x * (-0.25 + x * (0.2
            + x * (-1.0 / 6.0 + x * (1.0 / 7.0 + x * (-0.125))))))));
    }
    return log(1.0 + x);
}

fn expm1(y: f32) -> f32 {
    if (abs(y) < 0.1) {
        return y * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (1.0 / 120.0
            + y * (1.0 / 720.0 + y * (1.0 / 5040.0)))))));
    }
    return exp(y) - 1.0;
}

// Tait on the density deviation, and its inverse (physics/eos.rs).
fn eos_pressure(drho: f32) -> f32 {
    return P.phys.y * expm1(7.0 * ln1p(drho / P.phys.x));
}

fn eos_drho(p: f32) -> f32 {
    let x = max(p / P.phys.y, -1.0 + 1e-6);
    return P.phys.x * expm1(ln1p(x) / 7.0);
}

fn is_bad(x: f32) -> bool {
    // Infinity or NaN, by the exponent bits (compilers may assume x == x).
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}

// Particles within 2h + skin of the point (cell c, offset o), skipping
// `skip` and (fluid_only) walls: counted, and written from `base` into the
// particle lists (dest 1) or the mirror lists (dest 2). Returns (count,
// 1 if a non-wall particle was among them). Cells are visited in the CPU's
// order, so the lists are the CPU's lists.
fn visit(c: vec3<i32>, o: vec3<i32>, skip: u32, fluid_only: bool, base: u32, dest: u32) -> vec2<u32> {
    var count = 0u;
    var nonwall = 0u;
    let r2max = P.stepc.w;
    let nx = i32(P.n.x);
    let ny = i32(P.n.y);
    let nz = i32(P.n.z);
    let y0 = max(c.y - 1, 0);
    let y1 = min(c.y + 1, ny - 1);
    let z0 = max(c.z - 1, 0);
    let z1 = min(c.z + 1, nz - 1);
    for (var dx = -1; dx <= 1; dx++) {
        var x = c.x + dx;
        if (P.flags.y == 1u) {
            x = (x + nx) % nx;
        } else if (x < 0 || x >= nx) {
            continue;
        }
        for (var y = y0; y <= y1; y++) {
            // Cells (x, y, z0..z1) are one run of the sorted particles.
            let first = cell_index(vec3<i32>(x, y, z0));
            var a = 0u;
            if (first > 0u) {
                a = cell_end[first - 1u];
            }
            let b = cell_end[cell_index(vec3<i32>(x, y, z1))];
            for (var j = a; j < b; j++) {
                if (j == skip) {
                    continue;
                }
                let kj = kind[j] & KIND;
                if (fluid_only && kj == WALL) {
                    continue;
                }
                let d = separation(c, o, coords(cell[j]), pos[j].xyz);
                if (dot(d, d) < r2max) {
                    if (dest == 1u) {
                        nbr[base + count] = j;
                    } else if (dest == 2u) {
                        mnbr[base + count] = j;
                    }
                    count++;
                    if (kj != WALL) {
                        nonwall = 1u;
                    }
                }
            }
        }
    }
    return vec2<u32>(count, nonwall);
}

// The candidates of one sum: its particle's (or point's) list, or, without
// lists, every particle in the cells around it (in the same order; the
// consumers drop those beyond 2h). Walls are never among a mirror's.
struct Iter {
    c: vec3<i32>,
    dx: i32,
    y: i32,
    j: u32,
    end: u32,
    // 1: the particle lists, 2: the mirror lists, 0: cells.
    list: u32,
    skip: u32,
}

fn iter_particle(i: u32) -> Iter {
    if (P.misc.w == 1u) {
        return Iter(vec3<i32>(0), 0, 0, nstart[i], nstart[i + 1u], 1u, NONE);
    }
    return Iter(coords(cell[i]), -1, -2, 0u, 0u, 0u, i);
}

// Around particle i's mirror point, which lies in cell c.
fn iter_mirror(i: u32, c: vec3<i32>) -> Iter {
    if (P.misc.w == 1u) {
        return Iter(vec3<i32>(0), 0, 0, mstart[i], mstart[i + 1u], 2u, NONE);
    }
    return Iter(c, -1, -2, 0u, 0u, 0u, NONE);
}

fn next(it: ptr<function, Iter>) -> u32 {
    if ((*it).list != 0u) {
        if ((*it).j >= (*it).end) {
            return NONE;
        }
        let q = (*it).j;
        (*it).j = q + 1u;
        if ((*it).list == 1u) {
            return nbr[q];
        }
        return mnbr[q];
    }
    let c = (*it).c;
    let nx = i32(P.n.x);
    let y0 = max(c.y - 1, 0);
    let y1 = min(c.y + 1, i32(P.n.y) - 1);
    let z0 = max(c.z - 1, 0);
    let z1 = min(c.z + 1, i32(P.n.z) - 1);
    loop {
        if ((*it).j < (*it).end) {
            let j = (*it).j;
            (*it).j = j + 1u;
            if (j == (*it).skip) {
                continue;
            }
            return j;
        }
        // The next run of cells (x, y, z0..z1); y = −2: not started.
        if ((*it).y == -2) {
            (*it).y = y0;
        } else if ((*it).y >= y1) {
            (*it).dx += 1;
            (*it).y = y0;
            if ((*it).dx > 1) {
                return NONE;
            }
        } else {
            (*it).y += 1;
        }
        var x = c.x + (*it).dx;
        if (P.flags.y == 1u) {
            x = (x + nx) % nx;
        } else if (x < 0 || x >= nx) {
            (*it).y = y1;
            continue;
        }
        let first = cell_index(vec3<i32>(x, (*it).y, z0));
        var a = 0u;
        if (first > 0u) {
            a = cell_end[first - 1u];
        }
        (*it).j = a;
        (*it).end = cell_end[cell_index(vec3<i32>(x, (*it).y, z1))];
    }
    return NONE;
}

// After a sort: move each particle to the cell its offset now lies in.
@compute @workgroup_size(256)
fn rebin(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.n.w) {
        return;
    }
    if (kind[i] == DEAD) {
        cell[i] = P.n.x * P.n.y * P.n.z;
        return;
    }
    var c = coords(cell[i]);
    var o = pos[i];
    let n = vec3<i32>(P.n.xyz);
    for (var a = 0; a < 3; a++) {
        // floor(o / 2^30) (an arithmetic shift).
        let shift = o[a] >> 30u;
        if (shift == 0) {
            continue;
        }
        if (a == 0 && P.flags.y == 1u) {
            c[a] = ((c[a] + shift) % n[a] + n[a]) % n[a];
            o[a] -= shift << 30u;
        } else {
            let to = clamp(c[a] + shift, 0, n[a] - 1);
            o[a] -= (to - c[a]) << 30u;
            c[a] = to;
        }
    }
    pos[i] = o;
    cell[i] = cell_index(c);
}

// Lengths of the lists (run over n + 1 threads: the last zeroes the
// sentinel, so the exclusive scan of n + 1 entries ends with the total).
// Marks walls with fluid near as ACTIVE.
@compute @workgroup_size(256)
fn count_lists(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    let n = P.n.w;
    if (i > n) {
        return;
    }
    if (i == n) {
        nstart[n] = 0u;
        mstart[n] = 0u;
        return;
    }
    let r = visit(coords(cell[i]), pos[i].xyz, i, false, 0u, 0u);
    nstart[i] = r.x;
    var k = kind[i] & KIND;
    if (k == WALL && r.y == 1u) {
        k = k | ACTIVE;
    }
    kind[i] = k;
    var mc = 0u;
    if (k == (WALL | ACTIVE) && P.flags.z == 1u) {
        let m = mirror[i];
        mc = visit(coords(u32(m.w)), m.xyz, NONE, true, 0u, 0u).x;
    } else if (k == INLET || k == OUTLET) {
        let m = plane_mirror(i);
        mc = visit(m.c, m.o, NONE, true, 0u, 0u).x;
    }
    mstart[i] = mc;
}

@compute @workgroup_size(256)
fn fill_lists(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.n.w) {
        return;
    }
    visit(coords(cell[i]), pos[i].xyz, i, false, nstart[i], 1u);
    let k = kind[i];
    if (k == (WALL | ACTIVE) && P.flags.z == 1u) {
        let m = mirror[i];
        visit(coords(u32(m.w)), m.xyz, NONE, true, mstart[i], 2u);
    } else if (k == INLET || k == OUTLET) {
        let m = plane_mirror(i);
        visit(m.c, m.o, NONE, true, mstart[i], 2u);
    }
}

// 1. Pressure from the EOS (fluid; DBC walls too); what neighbours see.
@compute @workgroup_size(256)
fn eos(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.n.w) {
        return;
    }
    let k = kind[i] & KIND;
    if (k == FLUID || (k == WALL && P.flags.z == 0u)) {
        let v = vel[i];
        pv[i] = vec4<f32>(v.xyz, eos_pressure(v.w));
    }
}

// x of particle i past a plane at x cell `pc`, offset `po` in it.
fn beyond(i: u32, pc: u32, po: i32) -> f32 {
    return f32(coords(cell[i]).x - i32(pc)) * P.size.x + f32(pos[i].x - po) * P.quantum.x;
}

struct Point {
    c: vec3<i32>,
    o: vec3<i32>,
}

// A buffer particle's mirror image across its plane (inlet or outlet).
fn plane_mirror(i: u32) -> Point {
    var pc = P.pcell.x;
    var po = P.poff.x;
    if ((kind[i] & KIND) == OUTLET) {
        pc = P.pcell.y;
        po = P.poff.y;
    }
    var c = coords(cell[i]);
    var o = pos[i].xyz;
    // Metres past the lower corner of the plane's cell.
    let x = f32(po) * P.quantum.x - beyond(i, pc, po);
    let shift = i32(floor(x / P.size.x));
    c.x = clamp(i32(pc) + shift, 0, i32(P.n.x) - 1);
    o.x = i32(round((x - f32(c.x - i32(pc)) * P.size.x) / P.quantum.x));
    return Point(c, o);
}

// Weighted least-squares sums of a linear fit of p and v around a point
// (physics/boundary.rs, MirrorFit), offsets in units of h so the normal
// matrix stays far from f32's underflow.
struct Fit {
    a: array<vec4<f32>, 4>,
    b: array<vec4<f32>, 4>,
}

fn accumulate(i: u32, cm: vec3<i32>, om: vec3<i32>, fluid_only: bool) -> Fit {
    var fit: Fit;
    let inv_h = P.kern.z;
    let r2max = P.kern.w;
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
        let wt = kernel_w(sqrt(r2)) * mass(f) / (P.phys.x + vel[f].w);
        let phi = vec4<f32>(1.0, d * inv_h);
        let val = vec4<f32>(pv[f].w, vel[f].xyz);
        for (var r = 0; r < 4; r++) {
            fit.a[r] += wt * phi[r] * phi;
            fit.b[r] += wt * phi[r] * val;
        }
    }
    return fit;
}

// (p at `off` (in h) from the point, v at the point) of the fit, as
// (p, vx, vy, vz); the Shepard mean where the fit has no slope; 0 without
// neighbours.
fn solve(fit_in: Fit, off: vec3<f32>) -> vec4<f32> {
    var a = fit_in.a;
    var b = fit_in.b;
    let w0 = a[0][0];
    if (w0 <= 0.0) {
        return vec4<f32>(0.0);
    }
    let shepard = b[0] / w0;
    if (P.flags.x == 2u) {
        // No z: an identity row and column.
        for (var r = 0; r < 3; r++) {
            a[r][3] = 0.0;
            a[3][r] = 0.0;
        }
        a[3] = vec4<f32>(0.0, 0.0, 0.0, 1.0);
        b[3] = vec4<f32>(0.0);
    }
    let diag = a[0][0] * a[1][1] * a[2][2] * a[3][3];
    // Gaussian elimination with partial pivoting, four right-hand sides.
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
    let p = x[0].x + x[1].x * off.x + x[2].x * off.y + x[3].x * off.z;
    return vec4<f32>(p, x[0].yzw);
}

// 2a. Buffers: the inlet imposes its velocity and continues the fluid's
// pressure linearly (the fit at the mirror point across the plane,
// evaluated at the buffer particle); the outlet imposes its pressure and
// takes the kernel-weighted mean velocity there.
@compute @workgroup_size(256)
fn buffers(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let b = index(lid, wid);
    if (b >= P.n.w) {
        return;
    }
    let k = kind[b] & KIND;
    if (k != INLET && k != OUTLET) {
        return;
    }
    let m = plane_mirror(b);
    let fit = accumulate(b, m.c, m.o, true);
    var p = P.inflow.y;
    var v = vec3<f32>(P.inflow.x, 0.0, 0.0);
    if (k == INLET) {
        let off = separation(coords(cell[b]), pos[b].xyz, m.c, m.o) * P.kern.z;
        p = solve(fit, off).x;
    } else {
        let w0 = fit.a[0][0];
        v = vec3<f32>(0.0);
        if (w0 > 0.0) {
            v = fit.b[0].yzw / w0;
        }
    }
    pv[b] = vec4<f32>(v, p);
    vel[b] = vec4<f32>(v, eos_drho(p));
}

// 2b. No-slip walls: the fit at the mirror point across the wall; the
// pressure extrapolated to the wall particle, the ghost velocity −v(mirror).
@compute @workgroup_size(256)
fn walls(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let w = index(lid, wid);
    if (w >= P.n.w || kind[w] != (WALL | ACTIVE)) {
        return;
    }
    let m = mirror[w];
    let cm = coords(u32(m.w));
    let fit = accumulate(w, cm, m.xyz, false);
    let off = separation(coords(cell[w]), pos[w].xyz, cm, m.xyz) * P.kern.z;
    let r = solve(fit, off);
    pv[w] = vec4<f32>(-r.yzw, r.x);
    vel[w].w = eos_drho(r.x);
}

// 2c. Density gradients for the diffusion term, over fluid neighbours:
// ∇ρᵢ = Mᵢ⁻¹ Σⱼ (ρⱼ − ρᵢ) ∇ᵢWᵢⱼ Vⱼ, Mᵢ = Σⱼ ∇ᵢWᵢⱼ ⊗ (rⱼ − rᵢ) Vⱼ
// (physics/diffusion.rs, GradientSum); zero where M is singular.
@compute @workgroup_size(256)
fn gradients(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    if (i >= P.n.w) {
        return;
    }
    if ((kind[i] & KIND) != FLUID) {
        grad[i] = vec4<f32>(0.0);
        return;
    }
    let ci = coords(cell[i]);
    let oi = pos[i].xyz;
    let di = vel[i].w;
    let r2max = P.kern.w;
    var m0 = vec3<f32>(0.0);
    var m1 = vec3<f32>(0.0);
    var m2 = vec3<f32>(0.0);
    var g = vec3<f32>(0.0);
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
        let ga = grad_factor(sqrt(r2)) * d * (mass(j) / (P.phys.x + vel[j].w));
        g += ga * (vel[j].w - di);
        m0 -= ga.x * d;
        m1 -= ga.y * d;
        m2 -= ga.z * d;
    }
    var x = vec3<f32>(0.0);
    if (P.flags.x == 2u) {
        let det = m0.x * m1.y - m0.y * m1.x;
        let norm2 = dot(m0.xy, m0.xy) + dot(m1.xy, m1.xy);
        if (abs(det) > 1e-12 * norm2) {
            x = vec3<f32>(m1.y * g.x - m0.y * g.y, -m1.x * g.x + m0.x * g.y, 0.0) / det;
        }
    } else {
        // Rows m0, m1, m2: the inverse's columns are the rows' cross products.
        let det = dot(m0, cross(m1, m2));
        let norm2 = dot(m0, m0) + dot(m1, m1) + dot(m2, m2);
        if (abs(det) > 1e-12 * norm2 * sqrt(norm2)) {
            x = (cross(m1, m2) * g.x + cross(m2, m0) * g.y + cross(m0, m1) * g.z) / det;
        }
    }
    grad[i] = vec4<f32>(x, 0.0);
}

// 3. Continuity and momentum (engine/cpu.rs, Interaction::particle);
// returns (|a|, max μ) for the time step.
fn interact_one(i: u32) -> vec2<f32> {
    let ki = kind[i];
    let k = ki & KIND;
    let noslip = P.flags.z == 1u;
    if (P.check.w > 0.0) {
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
    let rho_i = P.phys.x + vi.w;
    let inv_rho_i = 1.0 / rho_i;
    let p_over_i = pv[i].w * inv_rho_i;
    let h = P.size.w;
    let r2max = P.kern.w;
    let eta2 = P.phys.w;
    let nu = P.phys.z;
    let artificial = P.flags.w == 1u;
    var acc = vec3<f32>(0.0);
    var visc = vec3<f32>(0.0);
    var lap_norm = 0.0;
    var dr = 0.0;
    var diff = 0.0;
    var mu_max = 0.0;
    let pb = P.check.w;
    let vol_i = mass(i) * inv_rho_i;
    var sh = vec3<f32>(0.0);
    var mw = 0.0;
    let dhc = P.check.z;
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
        if (!fluid_i && kj == WALL) {
            continue;
        }
        let vj = vel[j];
        let m_j = mass(j);
        let rho_j = P.phys.x + vj.w;
        let inv_rho_j = 1.0 / rho_j;
        let vol_j = m_j * inv_rho_j;
        let f = grad_factor(sqrt(r2));
        dr += vol_j * dot(vi.xyz - vj.xyz, d) * f;
        if (!fluid_i) {
            continue;
        }
        if (pb > 0.0) {
            sh += (vol_i * vol_i + vol_j * vol_j) * f * d;
            mw += m_j * kernel_w(sqrt(r2));
        }
        let r2e = r2 + eta2;
        let rho_sum = rho_i + rho_j;
        let inv_den = 1.0 / (rho_sum * r2e);
        let inv_r2e = inv_den * rho_sum;
        // Fluid–fluid pairs only: walls and buffers hold extrapolated
        // densities that the fluid's term must not leak into.
        if (dhc > 0.0 && kj == FLUID) {
            let psi = (vi.w - vj.w) - 0.5 * dot(gi + grad[j].xyz, d);
            diff += dhc * 2.0 * psi * (f * r2) / r2e * vol_j;
        }
        let pvj = pv[j];
        let sp = -m_j * (p_over_i * inv_rho_j + pvj.w * inv_rho_j * inv_rho_i) * f;
        let vv = vi.xyz - pvj.xyz;
        let vv_d = dot(vv, d);
        if (artificial) {
            var sv = 0.0;
            if (vv_d < 0.0) {
                let mu = h * vv_d / r2e;
                let pi_ij = -P.stepc.z * P.force.w * mu / (0.5 * rho_sum);
                sv = -m_j * pi_ij * f;
            }
            acc += (sp + sv) * d;
        } else {
            let kv = m_j * 4.0 * nu * (f * r2) * inv_den;
            lap_norm += -vol_j * f * r2 * r2 * inv_r2e;
            acc += sp * d;
            visc += kv * vv;
        }
        mu_max = max(mu_max, abs(h * vv_d * inv_r2e));
    }
    let ddrho = rho_i * dr + diff;
    if (!fluid_i) {
        rate[i] = vec4<f32>(0.0, 0.0, 0.0, ddrho);
        return vec2<f32>(0.0, mu_max);
    }
    // The laminar operator's renormalisation (physics/viscosity.rs).
    let kn = lap_norm / f32(P.flags.x);
    var scale = 1.0;
    if (kn > 0.5) {
        scale = 1.0 / kn;
    }
    acc += P.force.xyz + visc * scale;
    rate[i] = vec4<f32>(acc, ddrho);
    if (pb > 0.0) {
        shift[i] = vec4<f32>(-pb / mass(i) * sh, mw);
    }
    return vec2<f32>(length(acc), mu_max);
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

@compute @workgroup_size(256)
fn interact(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    var lim = vec2<f32>(0.0);
    if (i < P.n.w) {
        lim = interact_one(i);
    }
    reduce_max(lid.x, lim, 0u);
}

// 3b. The shift's mean streamwise part over each slab across the channel,
// removed (physics/shifting.rs, Slabs::remove_mean). A particle's lower
// slab and its weight on the upper one, from its x in slab units.
fn slab_of(i: u32) -> vec2<f32> {
    let k = f32(P.ids.z);
    let x = f32(coords(cell[i]).x) + f32(pos[i].x) * (P.quantum.x / P.size.x);
    let u = x * k - 0.5;
    let b = clamp(floor(u), 0.0, f32(P.ids.y) - 2.0);
    return vec2<f32>(b, clamp(u - b, 0.0, 1.0));
}

// One workgroup per slab: its sums over the cell columns it can reach (one
// more each side for particles that moved since the last sort).
@compute @workgroup_size(256)
fn slab_sum(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let j = wid.x;
    let k = f32(P.ids.z);
    let nx = i32(P.n.x);
    let per_col = P.n.y * P.n.z;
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
    if (i >= P.n.w || (kind[i] & KIND) != FLUID) {
        return;
    }
    let bf = slab_of(i);
    let b = u32(bf.x);
    shift[i].x -= (1.0 - bf.y) * slab_mean(b) + bf.y * slab_mean(b + 1u);
}

// 4. dt = min(CFL·min(√(h/|a|max), h/(c0 + μmax)), viscous limit).
@compute @workgroup_size(1)
fn timestep() {
    let h = P.size.w;
    let force = bitcast<f32>(atomicLoad(&info[0]));
    let mu = bitcast<f32>(atomicLoad(&info[1]));
    var dt_f = 3.0e38;
    if (force > 0.0) {
        dt_f = sqrt(h / force);
    }
    let dt_cv = h / (P.force.w + mu);
    let dt = min(P.stepc.x * min(dt_f, dt_cv), P.stepc.y);
    atomicStore(&info[4], bitcast<u32>(dt));
}

// Move particle i by `inc` metres: whole quanta into the offset, the rest
// carried (x − round(x) is exact in f32 and no compiler can fold it away,
// where a compensated f32 sum was folded to nothing on lavapipe).
fn advance(i: u32, inc: vec3<f32>) {
    let x = inc / P.quantum.xyz + poslo[i].xyz;
    let r = round(x);
    poslo[i] = vec4<f32>(x - r, 0.0);
    let o = pos[i];
    pos[i] = vec4<i32>(o.xyz + vec3<i32>(r), o.w);
}

// A fluid density deviation a step's fraction toward the summation
// density of the last evaluation (physics/shifting.rs, relax).
fn relaxed(i: u32, d: f32, dt: f32) -> f32 {
    if (P.check.w == 0.0) {
        return d;
    }
    let a = P.quantum.w * dt;
    return d + a * (P.phys.x * (shift[i].w / P.inflow.w - 1.0) - d);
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
    if (i >= P.n.w) {
        return;
    }
    let half = 0.5 * step_dt();
    let k = kind[i] & KIND;
    let r = rate[i];
    var v = vel[i];
    if (k == WALL) {
        if (P.flags.z == 0u) {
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
    if (k == FLUID || P.flags.z == 0u) {
        let eps = -r.w / (P.phys.x + v.w) * dt;
        d = v0.w - (P.phys.x + v0.w) * 2.0 * eps / (2.0 + eps);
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
    if (i < P.n.w) {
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
    if (P.misc.z == 1u) {
        base = v;
        kdt = dt;
    }
    var nd = v.w;
    if (k == FLUID || P.flags.z == 0u) {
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
    if (i < P.n.w) {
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
    if (i >= P.n.w) {
        return;
    }
    let k = kind[i] & KIND;
    let o = pos[i];
    let v = vel[i];
    let fr = poslo[i];
    var bad = is_bad(fr.x) || is_bad(fr.y) || is_bad(fr.z) || is_bad(v.x) || is_bad(v.y)
        || is_bad(v.z) || is_bad(v.w);
    let derived = k > WALL || (k == WALL && P.flags.z == 1u);
    if (!derived && abs(v.w / P.phys.x) > P.check.y) {
        bad = true;
    }
    if (k == FLUID && !bad) {
        var x = P.origin.xyz + vec3<f32>(coords(cell[i])) * P.size.xyz
            + vec3<f32>(o.xyz) * P.quantum.xyz;
        if (P.origin.w > 0.0) {
            let l = P.origin.w;
            x.x = P.origin.x + (x.x - P.origin.x) - floor((x.x - P.origin.x) / l) * l;
        }
        let mg = P.check.x;
        var inside = false;
        for (var r = 0u; r < P.misc.y; r++) {
            let lo = regions[2u * r].xyz - mg;
            let hi = regions[2u * r + 1u].xyz + mg;
            var ok = x.x >= lo.x && x.x <= hi.x && x.y >= lo.y && x.y <= hi.y;
            if (P.flags.x == 3u) {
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

// 8. Role changes at the planes after a good step (a failed one is undone):
// inlet → fluid (marked in `spawn` for a new inlet particle), fluid →
// outlet, outlet past its end → DEAD. Run over n + 1 threads.
@compute @workgroup_size(256)
fn cross_planes(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = index(lid, wid);
    let n = P.n.w;
    if (i > n) {
        return;
    }
    var entered = 0u;
    if (i < n && atomicLoad(&info[3]) == 0u) {
        let k = kind[i] & KIND;
        if (k == INLET && beyond(i, P.pcell.x, P.poff.x) >= 0.0) {
            kind[i] = FLUID;
            entered = 1u;
            atomicAdd(&info[8], 1u);
        } else if (k == FLUID && beyond(i, P.pcell.y, P.poff.y) >= 0.0) {
            kind[i] = OUTLET;
            atomicAdd(&info[6], 1u);
        } else if (k == OUTLET && beyond(i, P.pcell.z, P.poff.z) >= 0.0) {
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
    let n = P.n.w;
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
    if (slot >= P.pcell.w) {
        return;
    }
    let o = pos[i];
    pos[slot] = vec4<i32>(o.x - P.poff.w, o.y, o.z, bitcast<i32>(P.inflow.z));
    poslo[slot] = poslo[i];
    cell[slot] = cell[i];
    let v = vec4<f32>(P.inflow.x, 0.0, 0.0, 0.0);
    vel[slot] = v;
    vel0[slot] = v;
    pv[slot] = v;
    rate[slot] = vec4<f32>(0.0);
    kind[slot] = INLET;
    id[slot] = P.ids.x + rank;
}
