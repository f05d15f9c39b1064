//! Counting sort of particle indices by cell (`sort.wgsl`): atomic counts,
//! the GPU prefix sum, an atomic scatter, and a per-cell sort by index that
//! makes the order deterministic: exactly the CPU's stable sort by cell.

use super::{grid, scan::Scan, Gpu, GpuError};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    cells: u32,
    row: u32,
    pad: u32,
}

pub struct CountingSort {
    scan: Scan,
    count: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    sort_cells: wgpu::ComputePipeline,
}

/// The sorted order and where each cell's run ends.
pub struct Sorted {
    /// Particle indices, by cell, ascending within a cell.
    pub order: Vec<u32>,
    /// `ends[c]`: one past cell c's last slot (its start is `ends[c − 1]`).
    pub ends: Vec<u32>,
}

impl CountingSort {
    pub fn new(gpu: &Gpu) -> CountingSort {
        let m = gpu.module("sort", include_str!("sort.wgsl"));
        CountingSort {
            scan: Scan::new(gpu),
            count: gpu.pipeline(&m, "count"),
            scatter: gpu.pipeline(&m, "scatter"),
            sort_cells: gpu.pipeline(&m, "sort_cells"),
        }
    }

    /// Sort indices 0..keys.len() by `keys` (each < `cells`).
    pub fn sort(&self, gpu: &Gpu, keys: &[u32], cells: u32) -> Result<Sorted, GpuError> {
        gpu.check_size("the particle keys", keys.len() as u64 * 4)?;
        let keys_buf = gpu.upload("keys", keys);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let (order, ends) = self.record(gpu, &mut enc, &keys_buf, keys.len() as u32, cells)?;
        gpu.queue.submit([enc.finish()]);
        Ok(Sorted {
            order: gpu.download(&order, keys.len())?,
            ends: gpu.download(&ends, cells as usize)?,
        })
    }

    /// Record, into `enc`, the sort of the first `n` keys of a GPU buffer:
    /// returns (order, ends) buffers, filled once `enc` is submitted.
    pub fn record(
        &self,
        gpu: &Gpu,
        enc: &mut wgpu::CommandEncoder,
        keys: &wgpu::Buffer,
        n: u32,
        cells: u32,
    ) -> Result<(wgpu::Buffer, wgpu::Buffer), GpuError> {
        gpu.check_size("the cell counts", cells as u64 * 4)?;
        gpu.check_size("the sorted order", n as u64 * 4)?;
        let counter = gpu.zeroed_u32("cell counter", cells as usize);
        let order = gpu.zeroed_u32("order", n as usize);
        let (x, y) = grid(n);
        let (cx, cy) = grid(cells);
        let p = gpu.uniform(
            "sort params",
            &Params {
                n,
                cells,
                row: x,
                pad: 0,
            },
        );
        let pc = gpu.uniform(
            "sort params (cells)",
            &Params {
                n,
                cells,
                row: cx,
                pad: 0,
            },
        );
        let dispatch = |enc: &mut wgpu::CommandEncoder,
                        pipe: &wgpu::ComputePipeline,
                        params: &wgpu::Buffer,
                        (gx, gy): (u32, u32)| {
            let bg = gpu.bind(pipe, &[params, keys, &counter, &order]);
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipe);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        };
        dispatch(enc, &self.count, &p, (x, y));
        self.scan.record(gpu, enc, &counter, cells);
        dispatch(enc, &self.scatter, &p, (x, y));
        dispatch(enc, &self.sort_cells, &pc, (cx, cy));
        Ok((order, counter))
    }
}
