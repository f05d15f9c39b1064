//! Steady Stokes flow on a 2D mesh by Taylor–Hood elements: velocity
//! quadratic (P2), pressure linear (P1), an inf-sup stable pair, so the
//! saddle-point system is solved as it is, directly (faer's sparse LU).
//!
//! ν∫∇u:∇v − ∫p̃ ∇·v = ∫g·v and ∫q ∇·u = 0 for every test pair (v, q),
//! p̃ = p/ρ0; no-slip at the walls, the inlet's uniform velocity where there
//! is one, the outlet traction-free (its pressure the outlet's). Every
//! integrand is at most quadratic on a triangle (P2 gradients are linear),
//! so the three-point edge-midpoint rule integrates all of them exactly.

use super::mesh::{Mesh, Side};
use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};

/// The flow to solve for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Problem {
    /// Kinematic viscosity ν, m²/s.
    pub nu: f64,
    /// Body acceleration along x, m/s².
    pub g: f64,
    /// The inlet's uniform velocity along x, m/s (None: no inlet).
    pub inflow: Option<f64>,
}

/// The solution: velocity at every node, p/ρ0 at every vertex.
#[derive(Debug, Clone)]
pub struct Solution {
    pub mesh: Mesh,
    pub u: Vec<[f64; 2]>,
    pub p: Vec<f64>,
    /// Unknowns of the linear system.
    pub unknowns: usize,
}

/// The edge midpoints in barycentric coordinates: the quadrature points.
const POINTS: [[f64; 3]; 3] = [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]];

/// The six P2 basis functions at barycentric l (vertices, then edges 0–1,
/// 1–2, 2–0).
fn basis(l: [f64; 3]) -> [f64; 6] {
    [
        l[0] * (2.0 * l[0] - 1.0),
        l[1] * (2.0 * l[1] - 1.0),
        l[2] * (2.0 * l[2] - 1.0),
        4.0 * l[0] * l[1],
        4.0 * l[1] * l[2],
        4.0 * l[2] * l[0],
    ]
}

/// Their gradients at l, from the barycentric gradients gl.
fn basis_grad(l: [f64; 3], gl: [[f64; 2]; 3]) -> [[f64; 2]; 6] {
    let v = |i: usize| [(4.0 * l[i] - 1.0) * gl[i][0], (4.0 * l[i] - 1.0) * gl[i][1]];
    let e = |i: usize, j: usize| {
        [
            4.0 * (l[i] * gl[j][0] + l[j] * gl[i][0]),
            4.0 * (l[i] * gl[j][1] + l[j] * gl[i][1]),
        ]
    };
    [v(0), v(1), v(2), e(0, 1), e(1, 2), e(2, 0)]
}

/// Area and barycentric gradients of a triangle.
fn geometry(c: [[f64; 2]; 3]) -> (f64, [[f64; 2]; 3]) {
    let [a, b, d] = c;
    let det = (b[0] - a[0]) * (d[1] - a[1]) - (d[0] - a[0]) * (b[1] - a[1]);
    let gl = [
        [(b[1] - d[1]) / det, (d[0] - b[0]) / det],
        [(d[1] - a[1]) / det, (a[0] - d[0]) / det],
        [(a[1] - b[1]) / det, (b[0] - a[0]) / det],
    ];
    (0.5 * det.abs(), gl)
}

/// Solve `problem` on `mesh`.
pub fn solve(mesh: Mesh, problem: &Problem) -> Result<Solution, String> {
    let nn = mesh.nodes.len();
    let inlet = inlet_value(&mesh, problem.inflow.unwrap_or(0.0));
    // A node's prescribed velocity, or its unknowns' index (u at 2k, v at
    // 2k + 1).
    let fixed = |n: usize| -> Option<[f64; 2]> {
        match mesh.side[n] {
            Some(Side::Wall) => Some([0.0, 0.0]),
            Some(Side::Inlet) => Some([inlet, 0.0]),
            _ => None,
        }
    };
    let mut vel_dof = vec![usize::MAX; nn];
    let mut nv = 0;
    for (n, d) in vel_dof.iter_mut().enumerate() {
        if fixed(n).is_none() {
            *d = nv;
            nv += 2;
        }
    }
    // Pressure: one unknown per vertex; without an outlet the level is
    // free, so the first vertex's is held at 0 (then the mean is removed).
    let outlet = mesh.side.contains(&Some(Side::Outlet));
    let held = if outlet { usize::MAX } else { 0 };
    let mut p_dof = vec![usize::MAX; mesh.vertices];
    let mut np = 0;
    for (k, d) in p_dof.iter_mut().enumerate() {
        if k != held {
            *d = nv + np;
            np += 1;
        }
    }
    let n = nv + np;
    let mut trip: Vec<Triplet<usize, usize, f64>> = Vec::new();
    let mut rhs = vec![0.0f64; n];
    for t in 0..mesh.tris.len() {
        let tri = mesh.tris[t];
        let (area, gl) = geometry(mesh.corners(t));
        let w = area / 3.0;
        let mut a = [[0.0f64; 6]; 6];
        let mut b = [[[0.0f64; 6]; 3]; 2];
        let mut f = [0.0f64; 6];
        for l in POINTS {
            let nb = basis(l);
            let gb = basis_grad(l, gl);
            for i in 0..6 {
                for j in 0..6 {
                    a[i][j] += w * problem.nu * (gb[i][0] * gb[j][0] + gb[i][1] * gb[j][1]);
                }
                for k in 0..3 {
                    for c in 0..2 {
                        b[c][k][i] -= w * l[k] * gb[i][c];
                    }
                }
                f[i] += w * problem.g * nb[i];
            }
        }
        for i in 0..6 {
            let ni = tri[i];
            let free_i = fixed(ni).is_none();
            if free_i {
                rhs[vel_dof[ni]] += f[i];
            }
            for j in 0..6 {
                let nj = tri[j];
                match (free_i, fixed(nj)) {
                    (true, None) => {
                        for c in 0..2 {
                            trip.push(Triplet::new(vel_dof[ni] + c, vel_dof[nj] + c, a[i][j]));
                        }
                    }
                    (true, Some(val)) => {
                        for c in 0..2 {
                            rhs[vel_dof[ni] + c] -= a[i][j] * val[c];
                        }
                    }
                    _ => {}
                }
            }
            for k in 0..3 {
                let pk = p_dof[tri[k]];
                if pk == usize::MAX {
                    continue;
                }
                for c in 0..2 {
                    let v = b[c][k][i];
                    match fixed(ni) {
                        None => {
                            trip.push(Triplet::new(vel_dof[ni] + c, pk, v));
                            trip.push(Triplet::new(pk, vel_dof[ni] + c, v));
                        }
                        Some(val) => rhs[pk] -= v * val[c],
                    }
                }
            }
        }
    }
    let m = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip)
        .map_err(|e| format!("the Stokes matrix: {e:?}"))?;
    let lu = m
        .sp_lu()
        .map_err(|e| format!("the Stokes system's LU: {e:?}"))?;
    let mut x = Mat::<f64>::zeros(n, 1);
    for (k, r) in rhs.iter().enumerate() {
        x[(k, 0)] = *r;
    }
    let x = lu.solve(&x);
    let u = (0..nn)
        .map(|k| fixed(k).unwrap_or_else(|| [x[(vel_dof[k], 0)], x[(vel_dof[k] + 1, 0)]]))
        .collect();
    let mut p: Vec<f64> = p_dof
        .iter()
        .map(|&d| if d == usize::MAX { 0.0 } else { x[(d, 0)] })
        .collect();
    if x.col(0).iter().any(|v| !v.is_finite()) {
        return Err("the Stokes system is singular".into());
    }
    let mut sol = Solution {
        mesh,
        u,
        p: Vec::new(),
        unknowns: n,
    };
    if !outlet {
        // Zero mean pressure over the module, as the developed start has.
        let (mut s, mut area) = (0.0, 0.0);
        for t in 0..sol.mesh.tris.len() {
            let (a, _) = geometry(sol.mesh.corners(t));
            let tri = sol.mesh.tris[t];
            s += a * (p[tri[0]] + p[tri[1]] + p[tri[2]]) / 3.0;
            area += a;
        }
        let mean = s / area;
        for v in &mut p {
            *v -= mean;
        }
    }
    sol.p = p;
    Ok(sol)
}

/// The inlet nodes' velocity that carries u0 times the inlet's width: the
/// plug meets the no-slip corners, and the quadratic interpolant between a
/// corner (0) and its neighbours (u0) loses a sixth of an edge's flux at
/// each, while a particle inflow carries u0 over the whole width.
fn inlet_value(mesh: &Mesh, u0: f64) -> f64 {
    let x0 = mesh
        .nodes
        .iter()
        .map(|n| n[0])
        .fold(f64::INFINITY, f64::min);
    let unit = Solution {
        mesh: mesh.clone(),
        u: mesh
            .side
            .iter()
            .map(|s| {
                if *s == Some(Side::Inlet) {
                    [1.0, 0.0]
                } else {
                    [0.0; 2]
                }
            })
            .collect(),
        p: Vec::new(),
        unknowns: 0,
    };
    let carried = unit.flow_rate(x0);
    let width: f64 = mesh.column_pieces(x0).iter().map(|(a, b)| b - a).sum();
    if carried > 0.0 {
        u0 * width / carried
    } else {
        u0
    }
}

impl Solution {
    /// The velocity at (x, y); None outside the fluid.
    pub fn velocity(&self, x: f64, y: f64) -> Option<[f64; 2]> {
        let (t, l) = self.mesh.locate(x, y)?;
        let nb = basis(l);
        let tri = self.mesh.tris[t];
        let mut v = [0.0; 2];
        for k in 0..6 {
            for c in 0..2 {
                v[c] += nb[k] * self.u[tri[k]][c];
            }
        }
        Some(v)
    }

    /// p/ρ0 at (x, y) (linear on each triangle).
    pub fn pressure(&self, x: f64, y: f64) -> Option<f64> {
        let (t, l) = self.mesh.locate(x, y)?;
        let tri = self.mesh.tris[t];
        Some((0..3).map(|k| l[k] * self.p[tri[k]]).sum())
    }

    /// The flow rate through the section at x, ∫u dy (m²/s): three-point
    /// Gauss–Legendre on each piece where u is quadratic, so exact.
    pub fn flow_rate(&self, x: f64) -> f64 {
        const G: [(f64, f64); 3] = [
            (-0.774_596_669_241_483_4, 5.0 / 9.0),
            (0.0, 8.0 / 9.0),
            (0.774_596_669_241_483_4, 5.0 / 9.0),
        ];
        let mut q = 0.0;
        for (y0, y1) in self.mesh.column_pieces(x) {
            let (m, r) = (0.5 * (y0 + y1), 0.5 * (y1 - y0));
            for (s, w) in G {
                q += w * r * self.velocity(x, m + s * r).map_or(0.0, |v| v[0]);
            }
        }
        q
    }

    /// ∫u dA over the fluid (m³/s per metre of depth times m): over a
    /// periodic module's length, its mean flow rate.
    pub fn volume_flux(&self) -> f64 {
        let mut s = 0.0;
        for t in 0..self.mesh.tris.len() {
            let (area, _) = geometry(self.mesh.corners(t));
            let tri = self.mesh.tris[t];
            for l in POINTS {
                let nb = basis(l);
                s += area / 3.0 * (0..6).map(|k| nb[k] * self.u[tri[k]][0]).sum::<f64>();
            }
        }
        s
    }
}
