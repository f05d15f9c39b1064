//! Exclusive prefix sum of u32 on the GPU (`scan.wgsl`): block scans in
//! workgroup memory, the block totals scanned recursively, then added back.
//! Every level is one parallel dispatch; nothing is scanned serially.

use super::{grid, Gpu, GpuError};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    row: u32,
    blocks: u32,
    pad: u32,
}

pub struct Scan {
    blocks: wgpu::ComputePipeline,
    offsets: wgpu::ComputePipeline,
}

impl Scan {
    pub fn new(gpu: &Gpu) -> Scan {
        let m = gpu.module("scan", include_str!("scan.wgsl"));
        Scan {
            blocks: gpu.pipeline(&m, "scan_blocks"),
            offsets: gpu.pipeline(&m, "add_offsets"),
        }
    }

    /// Record, into `enc`, the exclusive scan of the first `n` u32 of `data`
    /// in place.
    pub fn record(&self, gpu: &Gpu, enc: &mut wgpu::CommandEncoder, data: &wgpu::Buffer, n: u32) {
        if n == 0 {
            return;
        }
        let blocks = n.div_ceil(256);
        let (x, y) = grid(n);
        let sums = gpu.zeroed_u32("scan sums", blocks as usize);
        let p = gpu.uniform(
            "scan params",
            &Params {
                n,
                row: x,
                blocks,
                pad: 0,
            },
        );
        {
            let bg = gpu.bind(&self.blocks, &[data, &sums, &p]);
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.blocks);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        if blocks > 1 {
            self.record(gpu, enc, &sums, blocks);
            let bg = gpu.bind(&self.offsets, &[data, &sums, &p]);
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.offsets);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
    }

    /// Scan `values` (upload, scan, download): for tests and one-off use.
    pub fn exclusive(&self, gpu: &Gpu, values: &[u32]) -> Result<Vec<u32>, GpuError> {
        let buf = gpu.upload("scan data", values);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.record(gpu, &mut enc, &buf, values.len() as u32);
        gpu.queue.submit([enc.finish()]);
        gpu.download(&buf, values.len())
    }
}
