// Stage `lists`: re-binning after a sort, the neighbour lists (within
// 2h + skin) and the mirror points' lists, and the iterators the sums walk.

// Particles within 2h + skin of the point (cell c, offset o), skipping
// `skip` and (fluid_only) walls: counted, and written from `base` into the
// particle lists (dest 1) or the mirror lists (dest 2). Returns (count,
// 1 if a non-wall particle was among them). Cells are visited in the CPU's
// order, so the lists are the CPU's lists.
fn visit(c: vec3<i32>, o: vec3<i32>, skip: u32, fluid_only: bool, base: u32, dest: u32) -> vec2<u32> {
    var count = 0u;
    var nonwall = 0u;
    let r2max = P.list_radius_squared;
    let nx = i32(P.cells.x);
    let ny = i32(P.cells.y);
    let nz = i32(P.cells.z);
    let y0 = max(c.y - 1, 0);
    let y1 = min(c.y + 1, ny - 1);
    let z0 = max(c.z - 1, 0);
    let z1 = min(c.z + 1, nz - 1);
    for (var dx = -1; dx <= 1; dx++) {
        var x = c.x + dx;
        if (P.periodic_x == 1u) {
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
    if (P.neighbour_lists == 1u) {
        return Iter(vec3<i32>(0), 0, 0, nstart[i], nstart[i + 1u], 1u, NONE);
    }
    return Iter(coords(cell[i]), -1, -2, 0u, 0u, 0u, i);
}

// Around particle i's mirror point, which lies in cell c.
fn iter_mirror(i: u32, c: vec3<i32>) -> Iter {
    if (P.neighbour_lists == 1u) {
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
    let nx = i32(P.cells.x);
    let y0 = max(c.y - 1, 0);
    let y1 = min(c.y + 1, i32(P.cells.y) - 1);
    let z0 = max(c.z - 1, 0);
    let z1 = min(c.z + 1, i32(P.cells.z) - 1);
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
        if (P.periodic_x == 1u) {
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
    if (i >= P.particle_count) {
        return;
    }
    if (kind[i] == DEAD) {
        cell[i] = P.cells.x * P.cells.y * P.cells.z;
        return;
    }
    var c = coords(cell[i]);
    var o = pos[i];
    let n = vec3<i32>(P.cells);
    for (var a = 0; a < 3; a++) {
        // floor(o / 2^30) (an arithmetic shift).
        let shift = o[a] >> 30u;
        if (shift == 0) {
            continue;
        }
        if (a == 0 && P.periodic_x == 1u) {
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
    let n = P.particle_count;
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
    if (k == (WALL | ACTIVE) && P.no_slip == 1u) {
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
    if (i >= P.particle_count) {
        return;
    }
    visit(coords(cell[i]), pos[i].xyz, i, false, nstart[i], 1u);
    let k = kind[i];
    if (k == (WALL | ACTIVE) && P.no_slip == 1u) {
        let m = mirror[i];
        visit(coords(u32(m.w)), m.xyz, NONE, true, mstart[i], 2u);
    } else if (k == INLET || k == OUTLET) {
        let m = plane_mirror(i);
        visit(m.c, m.o, NONE, true, mstart[i], 2u);
    }
}
