//! Neighbour lists on the CPU (the GPU's `lists` stage): the cell sort of
//! every per-particle array, each particle's neighbours within 2h + skin,
//! the walls that see fluid, and the fluid around each mirror point.

use super::buffers::plane_mirror;
use super::CpuBackend;
use crate::case::WallModel;
use crate::geometry::Kind;
use rayon::prelude::*;

impl CpuBackend {
    /// Re-sort every per-particle array by cell.
    pub(super) fn sort(&mut self) {
        if let Some((x0, x1)) = self.domain.periodic_x {
            let l = x1 - x0;
            for p in &mut self.state.pos {
                if p[0] < x0 || p[0] >= x1 {
                    p[0] = x0 + (p[0] - x0).rem_euclid(l);
                }
            }
        }
        let order = self.grid.sort(&self.state.pos);
        let identity = order.iter().enumerate().all(|(k, &i)| k == i as usize);
        self.moved = 0.0;
        if !identity {
            self.permute(&order);
        }
        self.list_pos.clone_from(&self.state.pos);
        self.lists();
    }

    /// The lists of the last sort again, from its positions `at` (in the
    /// current order, which that sort left): for a restored checkpoint.
    /// Refused when `at` is not in cell order.
    pub(super) fn relist(&mut self, at: Vec<[f64; 3]>) -> Result<(), String> {
        let order = self.grid.sort(&at);
        if !order.iter().enumerate().all(|(k, &i)| k == i as usize) {
            return Err(
                "the checkpoint's particles are not in the order its lists were built in".into(),
            );
        }
        let now = std::mem::replace(&mut self.state.pos, at);
        self.lists();
        self.list_pos = std::mem::replace(&mut self.state.pos, now);
        Ok(())
    }

    /// Neighbour lists from the (freshly sorted) cell grid.
    fn lists(&mut self) {
        let r = 2.0 * self.params.h() + self.skin;
        let r2 = r * r;
        let grid = &self.grid;
        let pos = &self.state.pos;
        let kind = &self.state.kind;
        let near = |p: [f64; 3], skip: usize, fluid_only: bool| -> Vec<u32> {
            let mut v = Vec::new();
            grid.for_each_range(p, |range| {
                for j in range {
                    if j == skip || (fluid_only && kind[j] == Kind::Wall) {
                        continue;
                    }
                    let d = grid.separation(p, pos[j]);
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2 {
                        v.push(j as u32);
                    }
                }
            });
            v
        };
        let (start, list) = self.pool.install(|| {
            csr((0..pos.len())
                .into_par_iter()
                .map(|i| near(pos[i], i, false))
                .collect())
        });
        self.active_wall = (0..pos.len())
            .map(|w| {
                kind[w] == Kind::Wall
                    && list[start[w] as usize..start[w + 1] as usize]
                        .iter()
                        .any(|&j| kind[j as usize] != Kind::Wall)
            })
            .collect();
        self.clusters = super::clusters::Clusters::build(
            pos,
            kind,
            &start,
            &list,
            self.domain.periodic_x.map(|(x0, x1)| x1 - x0),
            self.grid.origin(),
            self.domain.dp,
        );
        self.nbr_start = start;
        self.nbr = list;
        let noslip = self.params.wall == WallModel::NoSlip;
        let planes = self.buffers.as_ref().map(|b| (b.inlet_x, b.outlet_x));
        if noslip || planes.is_some() {
            let mirror = &self.mirror;
            let active = &self.active_wall;
            let (start, list) = self.pool.install(|| {
                csr((0..pos.len())
                    .into_par_iter()
                    .map(|w| match (kind[w], planes) {
                        (Kind::Wall, _) if noslip && active[w] => near(mirror[w], usize::MAX, true),
                        (Kind::InletBuffer, Some((xi, _))) => {
                            near(plane_mirror(pos[w], xi), usize::MAX, true)
                        }
                        (Kind::OutletBuffer, Some((_, xo))) => {
                            near(plane_mirror(pos[w], xo), usize::MAX, true)
                        }
                        _ => Vec::new(),
                    })
                    .collect())
            });
            self.mirror_start = start;
            self.mirror_nbr = list;
        }
    }

    /// Reorder every per-particle array.
    pub(super) fn permute(&mut self, order: &[u32]) {
        fn gather<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
            let sorted: Vec<T> = order.par_iter().map(|&i| v[i as usize]).collect();
            *v = sorted;
        }
        let s = &mut self.state;
        gather(&mut s.pos, order);
        gather(&mut s.vel, order);
        gather(&mut s.drho, order);
        gather(&mut s.mass, order);
        gather(&mut s.kind, order);
        gather(&mut s.id, order);
        gather(&mut s.pressure, order);
        gather(&mut self.vel_prev, order);
        gather(&mut self.drho_prev, order);
        gather(&mut self.wall_v, order);
        gather(&mut self.mirror, order);
    }
}

/// Compressed rows from per-particle lists.
fn csr(lists: Vec<Vec<u32>>) -> (Vec<u32>, Vec<u32>) {
    let mut start = Vec::with_capacity(lists.len() + 1);
    let mut total = 0u32;
    start.push(0);
    for l in &lists {
        total += l.len() as u32;
        start.push(total);
    }
    let mut flat = Vec::with_capacity(total as usize);
    for l in lists {
        flat.extend_from_slice(&l);
    }
    (start, flat)
}
