//! The GPU backend: the CPU backend's step (`engine/cpu`) as WGSL compute
//! shaders (`shaders/`, one file per stage), in f32 with positions relative
//! to cells and densities as deviations. The particle data stays on the GPU; a step reads
//! back 20 bytes (dt, the largest speed, the failure flag), and the state is
//! downloaded only when the time loop asks for it (probes, frames).
//!
//! Like the CPU backend it sorts particles by cell and builds neighbour
//! lists (within 2h + skin) only once they may have moved skin/2; the sort
//! is the GPU counting sort, the lists are built in two passes (count, the
//! GPU prefix sum, fill). Inlet/outlet role changes run on the GPU too: the
//! arrays have spare capacity; a new inlet particle goes to slot n + its
//! rank among this step's entries (a prefix sum, so slots and ids do not
//! depend on the order of atomics); removed particles are marked and
//! dropped by the next sort.

use super::uniforms::{Counts, Uniforms};
use super::{grid as workgroups, scan::Scan, sort::CountingSort, Gpu, GpuError};
use crate::case::{Integrator, WallModel};
use crate::engine::grid::Grid;
use crate::engine::{
    first_failure, nearest_surface, Backend, Exchange, Params, Rates, State, StepError, StepInfo,
};
use crate::geometry::{Domain, Kind};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GatherParams {
    n: u32,
    row: u32,
    pad: [u32; 2],
}

/// Quanta per cell side of the fixed-point offsets: 2^30 leaves room in an
/// i32 for the skin on either side of the cell.
pub(crate) const QUANTA: f64 = (1u64 << 30) as f64;

/// Storage buffers of the shared layout (binding 0 is the uniform block).
const STORAGE: u32 = 21;
/// Words of the per-step read-back: info[0..9].
const INFO: usize = 9;

struct Pipes {
    rebin: wgpu::ComputePipeline,
    count_lists: wgpu::ComputePipeline,
    fill_lists: wgpu::ComputePipeline,
    eos: wgpu::ComputePipeline,
    wall_fits: wgpu::ComputePipeline,
    interaction: wgpu::ComputePipeline,
    slab_sum: wgpu::ComputePipeline,
    slab_remove: wgpu::ComputePipeline,
    timestep: wgpu::ComputePipeline,
    predict: wgpu::ComputePipeline,
    correct: wgpu::ComputePipeline,
    verlet: wgpu::ComputePipeline,
    check: wgpu::ComputePipeline,
    gradients: wgpu::ComputePipeline,
    buffer_fits: wgpu::ComputePipeline,
    cross: wgpu::ComputePipeline,
    create: wgpu::ComputePipeline,
    gather4: wgpu::ComputePipeline,
    gather1: wgpu::ComputePipeline,
}

/// The per-particle buffers, in the sorted order, with room for `cap`.
struct Buffers {
    cap: usize,
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    pv: wgpu::Buffer,
    rate: wgpu::Buffer,
    cell: wgpu::Buffer,
    kind: wgpu::Buffer,
    id: wgpu::Buffer,
    nstart: wgpu::Buffer,
    nbr: wgpu::Buffer,
    mstart: wgpu::Buffer,
    mnbr: wgpu::Buffer,
    mirror: wgpu::Buffer,
    info: wgpu::Buffer,
    vel0: wgpu::Buffer,
    regions: wgpu::Buffer,
    cell_end: wgpu::Buffer,
    /// Copies for undoing a failed step: positions; Verlet's velocities and
    /// the previous step's (symplectic undoes from vel0).
    save_pos: wgpu::Buffer,
    save_vel: wgpu::Buffer,
    save_prev: wgpu::Buffer,
    /// Scratch for the gathers of a sort.
    tmp: wgpu::Buffer,
    spawn: wgpu::Buffer,
    grad: wgpu::Buffer,
    poslo: wgpu::Buffer,
    save_lo: wgpu::Buffer,
    /// Shifting acceleration xyz; w = Σⱼ mⱼWᵢⱼ (physics/shifting.rs).
    shift: wgpu::Buffer,
    /// Per slab across the channel: Σ m·w·shiftₓ, Σ m·w (physics/shifting.rs, Slabs).
    slab: wgpu::Buffer,
    staging: wgpu::Buffer,
}

impl Buffers {
    fn new(
        gpu: &Gpu,
        cap: usize,
        ncells: usize,
        regions: usize,
        slabs: usize,
    ) -> Result<Buffers, GpuError> {
        let v4 = (cap * 16) as u64;
        let u1 = (cap * 4) as u64;
        Ok(Buffers {
            cap,
            pos: storage(gpu, "positions", v4)?,
            vel: storage(gpu, "velocities", v4)?,
            pv: storage(gpu, "pressures", v4)?,
            rate: storage(gpu, "rates", v4)?,
            cell: storage(gpu, "cells", u1)?,
            kind: storage(gpu, "kinds", u1)?,
            id: storage(gpu, "ids", u1)?,
            nstart: storage(gpu, "list starts", u1 + 4)?,
            nbr: storage(gpu, "neighbour lists", 4)?,
            mstart: storage(gpu, "mirror list starts", u1 + 4)?,
            mnbr: storage(gpu, "mirror lists", 4)?,
            mirror: storage(gpu, "mirror points", v4)?,
            info: storage(gpu, "step info", 64)?,
            vel0: storage(gpu, "start velocities", v4)?,
            regions: storage(gpu, "fluid boxes", (regions * 16) as u64)?,
            cell_end: storage(gpu, "cell ends", ncells as u64 * 4 + 4)?,
            save_pos: storage(gpu, "saved positions", v4)?,
            save_vel: storage(gpu, "saved velocities", v4)?,
            save_prev: storage(gpu, "saved previous velocities", v4)?,
            tmp: storage(gpu, "sort scratch", v4)?,
            spawn: storage(gpu, "new inlet particles", u1 + 4)?,
            grad: storage(gpu, "density gradients", v4)?,
            poslo: storage(gpu, "position remainders", v4)?,
            save_lo: storage(gpu, "saved position remainders", v4)?,
            shift: storage(gpu, "shifting", v4)?,
            slab: storage(gpu, "slab sums", slabs as u64 * 8)?,
            staging: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("step info read-back"),
                size: (INFO * 4) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        })
    }
}

/// Inlet/outlet bookkeeping on the CPU side.
struct Exchanges {
    counts: Exchange,
    /// The most particles one step can create: the inlet buffer's count.
    per_step: usize,
}

pub struct GpuBackend {
    gpu: Gpu,
    params: Params,
    domain: Domain,
    grid: Grid,
    n: u32,
    uniforms: Uniforms,
    ubuf: wgpu::Buffer,
    layout: wgpu::BindGroupLayout,
    bind: wgpu::BindGroup,
    b: Buffers,
    pipes: Pipes,
    sorter: CountingSort,
    scan: Scan,
    /// Slots in use: n plus this step's new inlet particles (the arrays
    /// hold n_alloc until the next sort, which also drops the removed).
    n_alloc: u32,
    removed: u32,
    /// A role change happened: sort before the next step.
    dirty: bool,
    /// Build neighbour lists when they fit (tests turn them off).
    allow_lists: bool,
    exchange: Option<Exchanges>,
    time: f64,
    step: u64,
    skin: f64,
    moved: f64,
    verlet_count: usize,
    /// Mass of each particle by id (the GPU holds it in f32); new inlet
    /// particles all have `m0`.
    mass: Vec<f64>,
    m0: f64,
    /// The last downloaded state, until the next step.
    cache: Option<State>,
    /// Rate evaluations recorded so far (benchmarks: evaluations per step).
    evaluations: std::cell::Cell<u64>,
}

fn storage(gpu: &Gpu, label: &str, bytes: u64) -> Result<wgpu::Buffer, GpuError> {
    gpu.check_size(label, bytes)?;
    Ok(gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    }))
}

fn kind_code(k: Kind) -> u32 {
    k as u32
}

impl GpuBackend {
    /// Upload a state; fails with a message for what the GPU path does not
    /// do yet, or when the case does not fit the device.
    pub fn new(gpu: Gpu, params: Params, domain: Domain, state: State) -> Result<Self, GpuError> {
        if gpu.limits.max_storage_buffers_per_shader_stage < STORAGE {
            return Err(GpuError::Unsupported(format!(
                "this GPU binds {} storage buffers per shader stage (the SPH step needs {STORAGE}), so the SPH step is",
                gpu.limits.max_storage_buffers_per_shader_stage
            )));
        }
        let n = state.len();
        let skin = params.skin();
        let grid = Grid::for_run(&params, &domain);
        let origin = grid.origin();
        let size = grid.size();
        let quantum: [f64; 3] = std::array::from_fn(|a| size[a] / QUANTA);
        // Cell, offset (quanta) and the fraction of a quantum of a point, x
        // wrapped into a periodic domain.
        let place = |p: [f64; 3]| -> (u32, [i32; 3], [f32; 3]) {
            let p = [domain.wrap_x(p[0]), p[1], p[2]];
            let c = grid.coords(p);
            let mut off = [0i32; 3];
            let mut frac = [0.0f32; 3];
            for a in 0..3 {
                let q = (p[a] - (origin[a] + c[a] as f64 * size[a])) / quantum[a];
                off[a] = q.round() as i32;
                frac[a] = (q - q.round()) as f32;
            }
            (grid.index(c) as u32, off, frac)
        };
        let noslip = params.wall == WallModel::NoSlip;
        let mut pos = Vec::with_capacity(n);
        let mut poslo = Vec::with_capacity(n);
        let mut cell = Vec::with_capacity(n);
        let mut mirror = Vec::with_capacity(n);
        for i in 0..n {
            let (c, o, f) = place(state.pos[i]);
            pos.push([o[0], o[1], o[2], (state.mass[i] as f32).to_bits() as i32]);
            poslo.push([f[0], f[1], f[2], 0.0]);
            cell.push(c);
            let m = if state.kind[i] == Kind::Wall && noslip {
                let s = nearest_surface(&domain, state.pos[i]);
                let p = state.pos[i];
                let (mc, mo, _) = place([2.0 * s[0] - p[0], 2.0 * s[1] - p[1], 2.0 * s[2] - p[2]]);
                [mo[0], mo[1], mo[2], mc as i32]
            } else {
                [0; 4]
            };
            mirror.push(m);
        }
        let vel: Vec<[f32; 4]> = (0..n)
            .map(|i| {
                let v = state.vel[i];
                [v[0] as f32, v[1] as f32, v[2] as f32, state.drho[i] as f32]
            })
            .collect();
        let kind: Vec<u32> = state.kind.iter().map(|&k| kind_code(k)).collect();
        let mut regions = Vec::new();
        for r in domain.regions() {
            regions.push([r.x.0 as f32, r.y.0 as f32, r.z.0 as f32, 0.0]);
            regions.push([r.x.1 as f32, r.y.1 as f32, r.z.1 as f32, 0.0]);
        }
        let max_id = state.id.iter().copied().max().unwrap_or(0) as usize;
        let m0 = params.particle_mass;
        let mut mass = vec![0.0; max_id + 1];
        for (&i, &m) in state.id.iter().zip(&state.mass) {
            mass[i as usize] = m;
        }
        let inlet_count = state
            .kind
            .iter()
            .filter(|&&k| k == Kind::InletBuffer)
            .count();
        // Room for a step's new inlet particles and for the fluid count to
        // drift; `sort` grows the arrays if a case needs more.
        let cap = n + 2 * inlet_count + n / 20 + 256;
        let slabs = params.slabs(&grid);
        let b = Buffers::new(
            &gpu,
            cap,
            grid.ncells(),
            regions.len(),
            slabs.map_or(0, |s| s.n),
        )?;
        let q = &gpu.queue;
        q.write_buffer(&b.pos, 0, bytemuck::cast_slice(&pos));
        q.write_buffer(&b.poslo, 0, bytemuck::cast_slice(&poslo));
        q.write_buffer(&b.vel, 0, bytemuck::cast_slice(&vel));
        q.write_buffer(&b.vel0, 0, bytemuck::cast_slice(&vel));
        q.write_buffer(&b.cell, 0, bytemuck::cast_slice(&cell));
        q.write_buffer(&b.kind, 0, bytemuck::cast_slice(&kind));
        q.write_buffer(&b.id, 0, bytemuck::cast_slice(&state.id));
        q.write_buffer(&b.mirror, 0, bytemuck::cast_slice(&mirror));
        q.write_buffer(&b.regions, 0, bytemuck::cast_slice(&regions));
        let mut uniforms = Uniforms::new(
            &params,
            &grid,
            Counts {
                particles: n as u32,
                capacity: cap as u32,
                regions: (regions.len() / 2) as u32,
                next_id: max_id as u32 + 1,
            },
        );
        let mut exchange = None;
        if let (Some(xi), Some(xo), Some(ib), Some(ob)) = (
            domain.inlet_x,
            domain.outlet_x,
            domain.inlet_buffer.as_ref(),
            domain.outlet_buffer.as_ref(),
        ) {
            // A plane as (x cell, offset in it in quanta).
            let plane = |x: f64| {
                let c = grid.coords([x, origin[1], origin[2]])[0];
                let q = (x - (origin[0] + c as f64 * size[0])) / quantum[0];
                (c as u32, q.round() as i32)
            };
            let (ci, oi) = plane(xi);
            let (co, oo) = plane(xo);
            let (ce, oe) = plane(ob.x.1);
            let depth = ((xi - ib.x.0) / quantum[0]).round() as i32;
            uniforms.set_planes((ci, oi), (co, oo), (ce, oe), depth);
            exchange = Some(Exchanges {
                counts: Exchange::default(),
                per_step: inlet_count,
            });
        }
        let ubuf = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        q.write_buffer(&ubuf, 0, uniforms.bytes());
        let layout = layout(&gpu);
        let pipes = pipes(&gpu, &layout);
        let bind = bind(&gpu, &layout, &ubuf, &b);
        let mut me = GpuBackend {
            sorter: CountingSort::new(&gpu),
            scan: Scan::new(&gpu),
            gpu,
            params,
            domain,
            grid,
            n: n as u32,
            n_alloc: n as u32,
            removed: 0,
            dirty: false,
            allow_lists: true,
            exchange,
            m0,
            uniforms,
            ubuf,
            layout,
            bind,
            b,
            pipes,
            time: state.time,
            step: state.step,
            skin,
            moved: 0.0,
            verlet_count: 0,
            evaluations: std::cell::Cell::new(0),
            mass,
            cache: None,
        };
        me.sort()?;
        Ok(me)
    }

    fn dispatch(&self, enc: &mut wgpu::CommandEncoder, pipe: &wgpu::ComputePipeline) {
        let (x, y) = workgroups(self.n + 1);
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipe);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }

    fn dispatch_one(&self, enc: &mut wgpu::CommandEncoder, pipe: &wgpu::ComputePipeline) {
        self.dispatch_groups(enc, pipe, 1);
    }

    /// `groups` workgroups in a row (the entry point indexes by workgroup).
    fn dispatch_groups(
        &self,
        enc: &mut wgpu::CommandEncoder,
        pipe: &wgpu::ComputePipeline,
        groups: u32,
    ) {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipe);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.dispatch_workgroups(groups, 1, 1);
    }

    fn copy(&self, enc: &mut wgpu::CommandEncoder, from: &wgpu::Buffer, to: &wgpu::Buffer) {
        enc.copy_buffer_to_buffer(from, 0, to, 0, self.n as u64 * 16);
    }

    /// The particle count the kernels see.
    fn set_count(&mut self, n: u32) {
        self.uniforms.set_particle_count(n);
        self.gpu
            .queue
            .write_buffer(&self.ubuf, 0, self.uniforms.bytes());
    }

    /// Room for `need` particles: larger arrays, the live part copied over.
    fn reserve(&mut self, need: usize) -> Result<(), GpuError> {
        if need <= self.b.cap {
            return Ok(());
        }
        let cap = need + need / 4;
        let nb = Buffers::new(
            &self.gpu,
            cap,
            self.grid.ncells(),
            self.uniforms.region_count as usize * 2,
            self.uniforms.slab_count as usize,
        )?;
        let n = self.n_alloc as u64;
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        let old = &self.b;
        for (from, to, size) in [
            (&old.pos, &nb.pos, 16),
            (&old.poslo, &nb.poslo, 16),
            (&old.vel, &nb.vel, 16),
            (&old.pv, &nb.pv, 16),
            (&old.vel0, &nb.vel0, 16),
            (&old.mirror, &nb.mirror, 16),
            (&old.cell, &nb.cell, 4),
            (&old.kind, &nb.kind, 4),
            (&old.id, &nb.id, 4),
        ] {
            enc.copy_buffer_to_buffer(from, 0, to, 0, n * size);
        }
        enc.copy_buffer_to_buffer(&old.regions, 0, &nb.regions, 0, old.regions.size());
        self.gpu.queue.submit([enc.finish()]);
        self.b = nb;
        self.uniforms.capacity = cap as u32;
        self.bind = bind(&self.gpu, &self.layout, &self.ubuf, &self.b);
        Ok(())
    }

    /// Re-bin by offset, sort every per-particle array by cell (the removed
    /// last, then dropped), and rebuild the neighbour and mirror lists.
    fn sort(&mut self) -> Result<(), GpuError> {
        let live = self.n_alloc - self.removed;
        let per_step = self.exchange.as_ref().map_or(0, |e| e.per_step);
        self.reserve(live as usize + per_step)?;
        let n = self.n_alloc;
        self.set_count(n);
        // One key past the cells: the removed.
        let keys = self.grid.ncells() as u32 + 1;
        let gpu = &self.gpu;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.dispatch(&mut enc, &self.pipes.rebin);
        let (order, ends) = self.sorter.record(gpu, &mut enc, &self.b.cell, n, keys)?;
        let gp = gpu.uniform(
            "gather params",
            &GatherParams {
                n,
                row: workgroups(n).0,
                pad: [0; 2],
            },
        );
        let b = &self.b;
        for (buf, wide) in [
            (&b.pos, true),
            (&b.poslo, true),
            (&b.vel, true),
            (&b.pv, true),
            (&b.vel0, true),
            (&b.mirror, true),
            (&b.cell, false),
            (&b.kind, false),
            (&b.id, false),
        ] {
            let pipe = if wide {
                &self.pipes.gather4
            } else {
                &self.pipes.gather1
            };
            let bg = gpu.bind(pipe, &[&gp, &order, buf, &b.tmp]);
            {
                let (x, y) = workgroups(n);
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(pipe);
                pass.set_bind_group(0, &bg, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
            let bytes = n as u64 * if wide { 16 } else { 4 };
            enc.copy_buffer_to_buffer(&b.tmp, 0, buf, 0, bytes);
        }
        enc.copy_buffer_to_buffer(&ends, 0, &b.cell_end, 0, (keys as u64 - 1) * 4);
        gpu.queue.submit([enc.finish()]);
        self.n = live;
        self.n_alloc = live;
        self.removed = 0;
        self.set_count(live);
        let gpu = &self.gpu;
        let b = &self.b;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.dispatch(&mut enc, &self.pipes.count_lists);
        self.scan.record(gpu, &mut enc, &b.nstart, live + 1);
        self.scan.record(gpu, &mut enc, &b.mstart, live + 1);
        gpu.queue.submit([enc.finish()]);
        let total = gpu.download_range::<u32>(&b.nstart, live as usize, 1)?[0] as u64;
        let mtotal = gpu.download_range::<u32>(&b.mstart, live as usize, 1)?[0] as u64;
        // Lists keep their room between sorts (inlet cases sort every few
        // steps); they grow by a quarter when they must. Lists the device
        // cannot hold in one buffer are not built: the sums then walk the
        // cells (the same pairs in the same order, ~6× the candidates in 3D).
        let fits = |bytes: u64| gpu.check_size("", bytes + bytes / 4 + 16).is_ok();
        let lists = self.allow_lists && fits(total * 4) && fits(mtotal * 4);
        let mut rebind = false;
        if lists {
            for (buf, need, what) in [
                (&mut self.b.nbr, total * 4, "neighbour lists"),
                (&mut self.b.mnbr, mtotal * 4, "mirror lists"),
            ] {
                if need > buf.size() {
                    *buf = storage(gpu, what, need + need / 4)?;
                    rebind = true;
                }
            }
        }
        if rebind {
            self.bind = bind(gpu, &self.layout, &self.ubuf, &self.b);
        }
        if lists != (self.uniforms.neighbour_lists == 1) {
            self.uniforms.neighbour_lists = lists as u32;
            self.gpu
                .queue
                .write_buffer(&self.ubuf, 0, self.uniforms.bytes());
        }
        if lists {
            let mut enc = self.gpu.device.create_command_encoder(&Default::default());
            self.dispatch(&mut enc, &self.pipes.fill_lists);
            self.gpu.queue.submit([enc.finish()]);
        }
        self.moved = 0.0;
        self.dirty = false;
        Ok(())
    }

    /// Pressures, wall extrapolation, then continuity and momentum.
    fn record_rates(&self, enc: &mut wgpu::CommandEncoder) {
        self.evaluations.set(self.evaluations.get() + 1);
        self.dispatch(enc, &self.pipes.eos);
        if self.exchange.is_some() {
            self.dispatch(enc, &self.pipes.buffer_fits);
        }
        if self.params.wall == WallModel::NoSlip {
            self.dispatch(enc, &self.pipes.wall_fits);
        }
        if self.params.delta > 0.0 {
            self.dispatch(enc, &self.pipes.gradients);
        }
        self.dispatch(enc, &self.pipes.interaction);
        let slabs = self.uniforms.slab_count;
        if slabs > 0 {
            self.dispatch_groups(enc, &self.pipes.slab_sum, slabs);
            self.dispatch(enc, &self.pipes.slab_remove);
        }
    }

    /// Role changes (after the check; they do nothing after a failed step),
    /// submit, then read info[0..9]: (max |a|, max μ, max speed, flag, dt,
    /// created, left, removed, entered).
    fn finish(&self, mut enc: wgpu::CommandEncoder) -> Result<[u32; INFO], GpuError> {
        if self.exchange.is_some() {
            self.dispatch(&mut enc, &self.pipes.cross);
            self.scan
                .record(&self.gpu, &mut enc, &self.b.spawn, self.n + 1);
            self.dispatch(&mut enc, &self.pipes.create);
        }
        enc.copy_buffer_to_buffer(&self.b.info, 0, &self.b.staging, 0, (INFO * 4) as u64);
        self.gpu.queue.submit([enc.finish()]);
        let w: Vec<u32> = self
            .gpu
            .read_mapped(&self.b.staging, "reading back the step's dt and limits")?;
        Ok(std::array::from_fn(|k| w[k]))
    }

    /// Whether the sums walk neighbour lists (else the cells around them).
    pub fn uses_lists(&self) -> bool {
        self.uniforms.neighbour_lists == 1
    }

    /// Build no neighbour lists (as for a case too big for them), or allow
    /// them again; takes effect now.
    pub fn set_lists(&mut self, allow: bool) -> Result<(), GpuError> {
        self.allow_lists = allow;
        self.sort()
    }

    /// Rate evaluations recorded since the backend was made.
    pub fn evaluations(&self) -> u64 {
        self.evaluations.get()
    }

    /// The rates at the current state (for comparing backends), by particle.
    pub fn evaluate_rates(&mut self) -> Result<Rates, GpuError> {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.b.info, 0, None);
        self.record_rates(&mut enc);
        self.gpu.queue.submit([enc.finish()]);
        let n = self.n as usize;
        let rate: Vec<[f32; 4]> = self.gpu.download(&self.b.rate, n)?;
        let id: Vec<u32> = self.gpu.download(&self.b.id, n)?;
        let shift: Vec<[f32; 4]> = self.gpu.download(&self.b.shift, n)?;
        Ok(Rates {
            id,
            acc: rate
                .iter()
                .map(|r| [r[0] as f64, r[1] as f64, r[2] as f64])
                .collect(),
            ddrho: rate.iter().map(|r| r[3] as f64).collect(),
            shift: shift
                .iter()
                .map(|r| [r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64])
                .collect(),
        })
    }

    fn download_state(&self, time: f64, step: u64) -> Result<State, GpuError> {
        let n = self.n_alloc as usize;
        let g = &self.gpu;
        let pos: Vec<[i32; 4]> = g.download(&self.b.pos, n)?;
        let lo: Vec<[f32; 4]> = g.download(&self.b.poslo, n)?;
        let vel: Vec<[f32; 4]> = g.download(&self.b.vel, n)?;
        let pv: Vec<[f32; 4]> = g.download(&self.b.pv, n)?;
        let cell: Vec<u32> = g.download(&self.b.cell, n)?;
        let kind: Vec<u32> = g.download(&self.b.kind, n)?;
        let id: Vec<u32> = g.download(&self.b.id, n)?;
        let origin = self.grid.origin();
        let size = self.grid.size();
        let (ny, nz) = (self.grid.n[1], self.grid.n[2]);
        let noslip = self.params.wall == WallModel::NoSlip;
        let eos = self.params.eos;
        let mut s = State {
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            drho: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            kind: Vec::with_capacity(n),
            id: Vec::with_capacity(n),
            pressure: Vec::with_capacity(n),
            time,
            step,
        };
        for i in 0..n {
            // Removed past the outlet, not yet dropped by a sort.
            let Some(k) = Kind::from_u8((kind[i] & 0xff) as u8) else {
                continue;
            };
            let c = cell[i] as usize;
            let cc = [c / (ny * nz), (c / nz) % ny, c % nz];
            let mut p = [0.0; 3];
            for a in 0..3 {
                let q = size[a] / QUANTA;
                p[a] =
                    origin[a] + cc[a] as f64 * size[a] + (pos[i][a] as f64 + lo[i][a] as f64) * q;
            }
            let drho = vel[i][3] as f64;
            s.pos.push(p);
            s.vel
                .push([vel[i][0] as f64, vel[i][1] as f64, vel[i][2] as f64]);
            s.drho.push(drho);
            s.mass
                .push(self.mass.get(id[i] as usize).copied().unwrap_or(self.m0));
            s.id.push(id[i]);
            s.kind.push(k);
            s.pressure
                .push(if k == Kind::Fluid || (k == Kind::Wall && !noslip) {
                    eos.pressure(drho)
                } else {
                    pv[i][3] as f64
                });
        }
        Ok(s)
    }

    /// A step's encoder: positions saved for undoing a failed step, the
    /// step's maxima and counters cleared.
    fn begin_step(&self) -> wgpu::CommandEncoder {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.copy(&mut enc, &self.b.pos, &self.b.save_pos);
        self.copy(&mut enc, &self.b.poslo, &self.b.save_lo);
        enc.clear_buffer(&self.b.info, 0, None);
        enc
    }

    /// vel0 holds the step's start velocities, which also undo a failed one.
    fn symplectic(&self) -> (wgpu::CommandEncoder, bool) {
        let mut enc = self.begin_step();
        self.copy(&mut enc, &self.b.vel, &self.b.vel0);
        self.record_rates(&mut enc);
        self.dispatch_one(&mut enc, &self.pipes.timestep);
        self.dispatch(&mut enc, &self.pipes.predict);
        self.record_rates(&mut enc);
        self.dispatch(&mut enc, &self.pipes.correct);
        self.dispatch(&mut enc, &self.pipes.check);
        (enc, false)
    }

    fn verlet(&mut self, full_every: usize) -> (wgpu::CommandEncoder, bool) {
        self.verlet_count += 1;
        let full = self.verlet_count >= full_every;
        if full {
            self.verlet_count = 0;
        }
        self.uniforms.verlet_full_step = full as u32;
        self.gpu
            .queue
            .write_buffer(&self.ubuf, 0, self.uniforms.bytes());
        let mut enc = self.begin_step();
        self.copy(&mut enc, &self.b.vel, &self.b.save_vel);
        self.copy(&mut enc, &self.b.vel0, &self.b.save_prev);
        self.record_rates(&mut enc);
        self.dispatch_one(&mut enc, &self.pipes.timestep);
        self.dispatch(&mut enc, &self.pipes.verlet);
        self.dispatch(&mut enc, &self.pipes.check);
        (enc, true)
    }

    /// The step itself; `Backend::step` runs it inside error scopes.
    fn try_step(&mut self) -> Result<StepInfo, StepError> {
        self.cache = None;
        if self.dirty || self.moved > 0.5 * self.skin {
            // A sort fails only for arrays the device cannot hold (the lists
            // fall back to walking the cells): a case that outgrew the
            // device mid-run: a device error, not a physical failure.
            self.sort().map_err(|e| {
                StepError::Device(format!("re-sorting the particles on the GPU: {e}"))
            })?;
        }
        let (enc, verlet) = match self.params.integrator {
            Integrator::Symplectic => self.symplectic(),
            Integrator::Verlet { full_step_every } => self.verlet(full_step_every),
        };
        let info = self.finish(enc)?;
        let dt = f32::from_bits(info[4]) as f64;
        let vmax = f32::from_bits(info[2]) as f64;
        if info[3] != 0 {
            let trial = self.download_state(self.time + dt, self.step + 1)?;
            if let Some(f) = first_failure(&trial, &self.params, &self.domain) {
                let mut enc = self.gpu.device.create_command_encoder(&Default::default());
                self.copy(&mut enc, &self.b.save_pos, &self.b.pos);
                self.copy(&mut enc, &self.b.save_lo, &self.b.poslo);
                if verlet {
                    self.copy(&mut enc, &self.b.save_vel, &self.b.vel);
                    self.copy(&mut enc, &self.b.save_prev, &self.b.vel0);
                } else {
                    self.copy(&mut enc, &self.b.vel0, &self.b.vel);
                }
                self.gpu.queue.submit([enc.finish()]);
                return Err(f.into());
            }
        }
        self.time += dt;
        self.step += 1;
        self.moved += vmax * dt;
        if let Some(e) = self.exchange.as_mut() {
            let [created, left, removed, entered] = [info[5], info[6], info[7], info[8]];
            e.counts.created += created as u64;
            e.counts.left += left as u64;
            e.counts.removed += removed as u64;
            e.counts.entered += entered as u64;
            if created + left + removed > 0 {
                self.dirty = true;
            }
            self.n_alloc = self.n + created;
            self.removed = removed;
            self.uniforms.next_id += created;
            if created > 0 {
                self.gpu
                    .queue
                    .write_buffer(&self.ubuf, 0, self.uniforms.bytes());
            }
        }
        Ok(StepInfo { dt })
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        format!("GPU, {}", self.gpu.describe())
    }

    fn step(&mut self) -> Result<StepInfo, StepError> {
        let scopes = self.gpu.error_scopes();
        let result = self.try_step();
        // A device error inside the step outranks its result, which it may
        // have spoiled.
        scopes.pop("running a step")?;
        result
    }

    fn state(&mut self) -> &State {
        if self.cache.is_none() {
            // `Backend::state` has no way to report a device error.
            let s = self
                .download_state(self.time, self.step)
                .unwrap_or_else(|e| panic!("downloading the particles: {e}"));
            self.cache = Some(s);
        }
        self.cache.as_ref().unwrap()
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn exchange(&self) -> Option<Exchange> {
        self.exchange.as_ref().map(|e| e.counts)
    }

    fn neighbours(&self) -> Option<&'static str> {
        Some(if self.uses_lists() {
            "neighbour lists"
        } else {
            "cell walk"
        })
    }

    fn steps(&self) -> u64 {
        self.step
    }

    /// A download costs about as much as tens of steps at 1e5–1e6
    /// particles; probes of these slow flows change little in 25 steps.
    fn probe_stride(&self) -> u64 {
        25
    }
}

fn layout(gpu: &Gpu) -> wgpu::BindGroupLayout {
    let mut entries = vec![wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }];
    for binding in 1..=STORAGE {
        entries.push(wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: false },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        });
    }
    gpu.device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("sph"),
            entries: &entries,
        })
}

fn bind(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    ubuf: &wgpu::Buffer,
    b: &Buffers,
) -> wgpu::BindGroup {
    let bufs = [
        ubuf,
        &b.pos,
        &b.vel,
        &b.pv,
        &b.rate,
        &b.cell,
        &b.kind,
        &b.nstart,
        &b.nbr,
        &b.mstart,
        &b.mnbr,
        &b.mirror,
        &b.info,
        &b.vel0,
        &b.regions,
        &b.cell_end,
        &b.id,
        &b.spawn,
        &b.grad,
        &b.poslo,
        &b.shift,
        &b.slab,
    ];
    gpu.bind_layout(layout, &bufs)
}

fn pipes(gpu: &Gpu, layout: &wgpu::BindGroupLayout) -> Pipes {
    let m = gpu.module("sph", &super::shaders::sph());
    let pl = gpu
        .device
        .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sph"),
            bind_group_layouts: &[Some(layout)],
            immediate_size: 0,
        });
    let p = |entry: &str| gpu.pipeline_with(Some(&pl), &m, entry);
    let g4 = gpu.module("gather", include_str!("gather.wgsl"));
    let g1 = gpu.module(
        "gather u32",
        &include_str!("gather.wgsl").replace("vec4<u32>", "u32"),
    );
    Pipes {
        rebin: p("rebin"),
        count_lists: p("count_lists"),
        fill_lists: p("fill_lists"),
        eos: p("eos"),
        wall_fits: p("wall_fits"),
        interaction: p("interaction"),
        slab_sum: p("slab_sum"),
        slab_remove: p("slab_remove"),
        timestep: p("timestep"),
        predict: p("predict"),
        correct: p("correct"),
        verlet: p("verlet"),
        check: p("check"),
        gradients: p("gradients"),
        buffer_fits: p("buffer_fits"),
        cross: p("cross_planes"),
        create: p("create"),
        gather4: gpu.pipeline(&g4, "gather"),
        gather1: gpu.pipeline(&g1, "gather"),
    }
}
