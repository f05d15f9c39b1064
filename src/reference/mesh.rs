//! A triangle mesh of a 2D channel as built: the union of its segments'
//! fluid boxes, on a tensor grid whose lines pass through every segment end
//! and every wall, graded toward the steps' re-entrant corners, each kept
//! cell cut into two triangles along its diagonal. Nodes are numbered for
//! quadratic (P2) elements: the grid vertices first (they carry the linear
//! pressure), then the edges' midpoints. A periodic channel's last grid
//! line is its first: the nodes there are the same nodes.

use std::collections::HashMap;

/// One fluid box, in metres: [x0, x1] × [y0, y1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Box2 {
    pub x: (f64, f64),
    pub y: (f64, f64),
}

/// Where a boundary node sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Wall,
    Inlet,
    Outlet,
}

#[derive(Debug, Clone)]
pub struct Mesh {
    pub nodes: Vec<[f64; 2]>,
    /// The first `vertices` nodes are grid vertices.
    pub vertices: usize,
    /// Per triangle: its three vertices (counter-clockwise), then the
    /// midpoints of edges 0–1, 1–2, 2–0.
    pub tris: Vec<[usize; 6]>,
    /// Per node, the boundary it lies on (a wall wins at a corner).
    pub side: Vec<Option<Side>>,
    pub periodic: bool,
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Per grid cell (i + j·(nx − 1)), its first triangle, if kept.
    cell_tri: Vec<Option<usize>>,
}

/// Points from a to b, spacing `h` far from the ends flagged `fine` and
/// growing from h/`grade` at them by 25% a cell.
pub fn graded(a: f64, b: f64, h: f64, fine: (bool, bool), grade: f64) -> Vec<f64> {
    let h_min = h / grade;
    let dist = |x: f64| {
        let da = if fine.0 { x - a } else { f64::INFINITY };
        let db = if fine.1 { b - x } else { f64::INFINITY };
        da.min(db)
    };
    let spacing = |x: f64| (h_min + 0.25 * dist(x)).clamp(h_min, h);
    let mut pts = vec![a];
    let mut x = a;
    while x < b {
        // The spacing at the cell's middle, one fixed-point step.
        let s = spacing(x + 0.5 * spacing(x));
        x += s;
        pts.push(x);
    }
    // Stretch the points onto [a, b]; the last cell is dropped if thin.
    if pts.len() > 2 && (pts[pts.len() - 1] - b) > 0.5 * (pts[pts.len() - 1] - pts[pts.len() - 2]) {
        pts.pop();
    }
    let last = *pts.last().unwrap();
    let scale = (b - a) / (last - a);
    for p in &mut pts {
        *p = a + (*p - a) * scale;
    }
    *pts.last_mut().unwrap() = b;
    pts
}

/// Merge sorted point lists of consecutive intervals (shared ends once).
fn join(parts: Vec<Vec<f64>>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for p in parts {
        let skip = usize::from(!out.is_empty());
        out.extend(p.into_iter().skip(skip));
    }
    out
}

impl Mesh {
    /// The mesh of `boxes` (in x order, each box's x-range following the
    /// last's), `n` cells across the narrowest box, `grade` times finer at
    /// the corners.
    pub fn channel(boxes: &[Box2], n: usize, grade: f64, periodic: bool) -> Result<Mesh, String> {
        if boxes.is_empty() {
            return Err("no fluid boxes".into());
        }
        let narrowest = boxes
            .iter()
            .map(|b| b.y.1 - b.y.0)
            .fold(f64::INFINITY, f64::min);
        let h = narrowest / n as f64;
        let eps = 1e-9 * narrowest;
        let differs =
            |a: &Box2, b: &Box2| (a.y.0 - b.y.0).abs() > eps || (a.y.1 - b.y.1).abs() > eps;
        // A step at the junction between two boxes whose sections differ
        // (and, periodic, between the last and the first).
        let step_at = |k: usize| -> bool {
            let next = if k + 1 < boxes.len() {
                Some(&boxes[k + 1])
            } else if periodic {
                Some(&boxes[0])
            } else {
                None
            };
            next.is_some_and(|nb| differs(&boxes[k], nb))
        };
        let mut parts = Vec::new();
        for k in 0..boxes.len() {
            let before = if k > 0 {
                step_at(k - 1)
            } else {
                periodic && step_at(boxes.len() - 1)
            };
            parts.push(graded(
                boxes[k].x.0,
                boxes[k].x.1,
                h,
                (before, step_at(k)),
                grade,
            ));
        }
        let xs = join(parts);
        // Across: every wall is a grid line, refined where a corner is.
        let mut walls: Vec<f64> = boxes.iter().flat_map(|b| [b.y.0, b.y.1]).collect();
        walls.sort_by(f64::total_cmp);
        walls.dedup_by(|a, b| (*a - *b).abs() <= eps);
        let corner = |y: f64| {
            boxes.iter().enumerate().any(|(k, b)| {
                ((b.y.0 - y).abs() <= eps || (b.y.1 - y).abs() <= eps)
                    && (step_at(k)
                        || (k > 0 && step_at(k - 1))
                        || (k == 0 && periodic && step_at(boxes.len() - 1)))
            })
        };
        let ys = join(
            walls
                .windows(2)
                .map(|w| graded(w[0], w[1], h, (corner(w[0]), corner(w[1])), grade))
                .collect(),
        );
        Self::from_grid(boxes, xs, ys, periodic)
    }

    fn from_grid(
        boxes: &[Box2],
        xs: Vec<f64>,
        ys: Vec<f64>,
        periodic: bool,
    ) -> Result<Mesh, String> {
        let (nx, ny) = (xs.len(), ys.len());
        let inside = |i: usize, j: usize| {
            let (xc, yc) = (0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1]));
            boxes
                .iter()
                .any(|b| xc > b.x.0 && xc < b.x.1 && yc > b.y.0 && yc < b.y.1)
        };
        let kept: Vec<bool> = (0..(nx - 1) * (ny - 1))
            .map(|c| inside(c % (nx - 1), c / (nx - 1)))
            .collect();
        let cell = |i: isize, j: isize| -> bool {
            let i = if periodic {
                i.rem_euclid(nx as isize - 1)
            } else {
                i
            };
            i >= 0
                && j >= 0
                && (i as usize) < nx - 1
                && (j as usize) < ny - 1
                && kept[i as usize + j as usize * (nx - 1)]
        };
        if periodic {
            for j in 0..ny - 1 {
                if cell(0, j as isize) != kept[nx - 2 + j * (nx - 1)] {
                    return Err(
                        "a periodic channel must end with the section it starts with".into(),
                    );
                }
            }
        }
        // Periodic: grid column nx − 1 is column 0.
        let wrap = |i: usize| if periodic && i == nx - 1 { 0 } else { i };
        let mut ids: HashMap<(u8, usize, usize), usize> = HashMap::new();
        let mut nodes: Vec<[f64; 2]> = Vec::new();
        // Vertices first.
        for j in 0..ny {
            for i in 0..nx {
                let used = (0..2).any(|di| (0..2).any(|dj| cell(i as isize - di, j as isize - dj)));
                if used && !ids.contains_key(&(0, wrap(i), j)) {
                    ids.insert((0, wrap(i), j), nodes.len());
                    nodes.push([xs[i], ys[j]]);
                }
            }
        }
        let vertices = nodes.len();
        fn node(
            ids: &mut HashMap<(u8, usize, usize), usize>,
            nodes: &mut Vec<[f64; 2]>,
            key: (u8, usize, usize),
            at: [f64; 2],
        ) -> usize {
            *ids.entry(key).or_insert_with(|| {
                nodes.push(at);
                nodes.len() - 1
            })
        }
        let mut tris = Vec::new();
        let mut cell_tri = vec![None; (nx - 1) * (ny - 1)];
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                if !kept[i + j * (nx - 1)] {
                    continue;
                }
                let v = |a: usize, b: usize| ids[&(0, wrap(a), b)];
                let (a, b, c, d) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
                let (x0, x1, y0, y1) = (xs[i], xs[i + 1], ys[j], ys[j + 1]);
                let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
                let bottom = node(&mut ids, &mut nodes, (1, i, j), [xm, y0]);
                let top = node(&mut ids, &mut nodes, (1, i, j + 1), [xm, y1]);
                let left = node(&mut ids, &mut nodes, (2, wrap(i), j), [x0, ym]);
                let right = node(&mut ids, &mut nodes, (2, wrap(i + 1), j), [x1, ym]);
                let diag = node(&mut ids, &mut nodes, (3, i, j), [xm, ym]);
                cell_tri[i + j * (nx - 1)] = Some(tris.len());
                tris.push([a, b, c, bottom, right, diag]);
                tris.push([a, c, d, diag, top, left]);
            }
        }
        // Boundary edges: a cell edge with a kept cell on one side only.
        let mut side = vec![None; nodes.len()];
        let mut mark = |ns: [usize; 3], s: Side| {
            for n in ns {
                if side[n] != Some(Side::Wall) {
                    side[n] = Some(s);
                }
            }
        };
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                if !kept[i + j * (nx - 1)] {
                    continue;
                }
                let (ii, jj) = (i as isize, j as isize);
                let v = |a: usize, b: usize| ids[&(0, wrap(a), b)];
                if !cell(ii, jj - 1) {
                    mark([v(i, j), v(i + 1, j), ids[&(1, i, j)]], Side::Wall);
                }
                if !cell(ii, jj + 1) {
                    mark(
                        [v(i, j + 1), v(i + 1, j + 1), ids[&(1, i, j + 1)]],
                        Side::Wall,
                    );
                }
                for (k, di, end) in [(i, -1isize, Side::Inlet), (i + 1, 1, Side::Outlet)] {
                    if cell(ii + di, jj) {
                        continue;
                    }
                    let at_end = !periodic && (k == 0 || k == nx - 1);
                    let s = if at_end { end } else { Side::Wall };
                    mark([v(k, j), v(k, j + 1), ids[&(2, wrap(k), j)]], s);
                }
            }
        }
        Ok(Mesh {
            nodes,
            vertices,
            tris,
            side,
            periodic,
            xs,
            ys,
            cell_tri,
        })
    }

    /// Grid cells along x and across.
    pub fn cells(&self) -> (usize, usize) {
        (self.xs.len() - 1, self.ys.len() - 1)
    }

    /// The triangle holding (x, y) and its barycentric coordinates; at a
    /// grid line the cell above or to the right (the last cell at the far
    /// end).
    pub fn locate(&self, x: f64, y: f64) -> Option<(usize, [f64; 3])> {
        let find = |g: &[f64], v: f64| -> Option<usize> {
            if v < g[0] || v > g[g.len() - 1] {
                return None;
            }
            Some(g.partition_point(|&p| p <= v).clamp(1, g.len() - 1) - 1)
        };
        let (i, j) = (find(&self.xs, x)?, find(&self.ys, y)?);
        let first = self.cell_tri[i + j * (self.xs.len() - 1)]?;
        for t in [first, first + 1] {
            let l = self.barycentric(t, [x, y]);
            if l.iter().all(|&c| c >= -1e-12) {
                return Some((t, l));
            }
        }
        None
    }

    /// Triangle t's vertex coordinates. A periodic triangle on the last
    /// column has vertices numbered at x0: put them back at x1.
    pub fn corners(&self, t: usize) -> [[f64; 2]; 3] {
        let tri = &self.tris[t];
        let mut c = [self.nodes[tri[0]], self.nodes[tri[1]], self.nodes[tri[2]]];
        if self.periodic {
            let (x0, x1) = (self.xs[0], self.xs[self.xs.len() - 1]);
            // Node 3 (a bottom or diagonal midpoint) is never on a
            // periodic line, so it says which end the triangle is at.
            let right = self.nodes[tri[3]][0];
            for p in &mut c {
                if p[0] == x0 && right > 0.5 * (x0 + x1) {
                    p[0] = x1;
                }
            }
        }
        c
    }

    /// Barycentric coordinates of p in triangle t.
    pub fn barycentric(&self, t: usize, p: [f64; 2]) -> [f64; 3] {
        let [a, b, c] = self.corners(t);
        let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        let l1 = ((b[0] - p[0]) * (c[1] - p[1]) - (c[0] - p[0]) * (b[1] - p[1])) / det;
        let l2 = ((c[0] - p[0]) * (a[1] - p[1]) - (a[0] - p[0]) * (c[1] - p[1])) / det;
        [l1, l2, 1.0 - l1 - l2]
    }

    /// The y-intervals of the cells the vertical line x crosses, split at
    /// each cell's diagonal (the pieces on which a P2 field is quadratic).
    pub fn column_pieces(&self, x: f64) -> Vec<(f64, f64)> {
        let g = &self.xs;
        if x < g[0] || x > g[g.len() - 1] {
            return Vec::new();
        }
        let i = g.partition_point(|&p| p <= x).clamp(1, g.len() - 1) - 1;
        let s = (x - g[i]) / (g[i + 1] - g[i]);
        let mut out = Vec::new();
        for j in 0..self.ys.len() - 1 {
            if self.cell_tri[i + j * (g.len() - 1)].is_none() {
                continue;
            }
            let (y0, y1) = (self.ys[j], self.ys[j + 1]);
            let yd = y0 + s * (y1 - y0);
            for piece in [(y0, yd), (yd, y1)] {
                if piece.1 > piece.0 {
                    out.push(piece);
                }
            }
        }
        out
    }
}
