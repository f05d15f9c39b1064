//! The GPU backend: the CPU backend's step (`engine/cpu.rs`) as WGSL compute
//! shaders (`sph.wgsl`), in f32 with positions relative to cells and
//! densities as deviations. The particle data stays on the GPU; a step reads
//! back 20 bytes (dt, the largest speed, the failure flag), and the state is
//! downloaded only when the time loop asks for it (probes, frames).
//!
//! Like the CPU backend it sorts particles by cell and builds neighbour
//! lists (within 2h + skin) only once they may have moved skin/2; the sort
//! is the GPU counting sort, the lists are built in two passes (count, the
//! GPU prefix sum, fill). Not on the GPU yet: inlet/outlet buffers and
//! density diffusion (`new` refuses those cases with a message).

use super::{grid as workgroups, scan::Scan, sort::CountingSort, Gpu, GpuError};
use crate::case::{Integrator, ViscosityModel, WallModel};
use crate::engine::grid::Grid;
use crate::engine::{
    first_failure, nearest_surface, Backend, Failure, Params, Rates, State, StepInfo,
};
use crate::geometry::{Domain, Kind};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    size: [f32; 4],
    origin: [f32; 4],
    n: [u32; 4],
    flags: [u32; 4],
    kern: [f32; 4],
    phys: [f32; 4],
    force: [f32; 4],
    stepc: [f32; 4],
    misc: [u32; 4],
    check: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GatherParams {
    n: u32,
    row: u32,
    pad: [u32; 2],
}

/// Storage buffers of the shared layout (binding 0 is the uniform block).
const STORAGE: u32 = 15;
/// Bytes of the per-step read-back: info[0..5].
const INFO: u64 = 20;

struct Pipes {
    rebin: wgpu::ComputePipeline,
    count_lists: wgpu::ComputePipeline,
    fill_lists: wgpu::ComputePipeline,
    eos: wgpu::ComputePipeline,
    walls: wgpu::ComputePipeline,
    interact: wgpu::ComputePipeline,
    timestep: wgpu::ComputePipeline,
    predict: wgpu::ComputePipeline,
    correct: wgpu::ComputePipeline,
    verlet: wgpu::ComputePipeline,
    check: wgpu::ComputePipeline,
    gather4: wgpu::ComputePipeline,
    gather1: wgpu::ComputePipeline,
}

/// The per-particle buffers, in the sorted order.
struct Buffers {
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
    /// Copies for undoing a failed step: positions; velocities (Verlet: and
    /// the previous step's).
    save_pos: wgpu::Buffer,
    save_vel: wgpu::Buffer,
    save_prev: wgpu::Buffer,
    /// Scratch for the gathers of a sort.
    tmp: wgpu::Buffer,
    staging: wgpu::Buffer,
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
    time: f64,
    step: u64,
    skin: f64,
    moved: f64,
    verlet_count: usize,
    /// Mass of each particle by id (the GPU holds it in f32).
    mass: Vec<f64>,
    /// The last downloaded state, until the next step.
    cache: Option<State>,
}

fn storage(gpu: &Gpu, label: &str, bytes: u64) -> Result<wgpu::Buffer, GpuError> {
    gpu.check_size(label, bytes)?;
    Ok(gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16),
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
        if domain.inlet_x.is_some() || domain.outlet_x.is_some() {
            return Err(GpuError::Unsupported("inlet/outlet buffers are".into()));
        }
        if params.delta > 0.0 {
            return Err(GpuError::Unsupported("density diffusion is".into()));
        }
        if gpu.limits.max_storage_buffers_per_shader_stage < STORAGE {
            return Err(GpuError::Unsupported(format!(
                "this GPU binds {} storage buffers per shader stage (the SPH step needs {STORAGE}), so the SPH step is",
                gpu.limits.max_storage_buffers_per_shader_stage
            )));
        }
        let n = state.len();
        let h = params.h();
        let skin = 0.1 * h;
        let (lo, hi) = domain.bounds;
        let grid = Grid::new(params.dim, lo, hi, 2.0 * h + skin, domain.periodic_x);
        let origin = grid.origin();
        let size = grid.size();
        // Cell and offset of a point, x wrapped into a periodic domain.
        let place = |p: [f64; 3]| -> (u32, [f32; 3]) {
            let p = [domain.wrap_x(p[0]), p[1], p[2]];
            let c = grid.coords(p);
            let mut off = [0.0f32; 3];
            for a in 0..3 {
                off[a] = (p[a] - (origin[a] + c[a] as f64 * size[a])) as f32;
            }
            (grid.index(c) as u32, off)
        };
        let noslip = params.wall == WallModel::NoSlip;
        let mut pos = Vec::with_capacity(n);
        let mut cell = Vec::with_capacity(n);
        let mut mirror = Vec::with_capacity(n);
        for i in 0..n {
            let (c, o) = place(state.pos[i]);
            pos.push([o[0], o[1], o[2], state.mass[i] as f32]);
            cell.push(c);
            let m = if state.kind[i] == Kind::Wall && noslip {
                let s = nearest_surface(&domain, state.pos[i]);
                let p = state.pos[i];
                let (mc, mo) = place([2.0 * s[0] - p[0], 2.0 * s[1] - p[1], 2.0 * s[2] - p[2]]);
                [mo[0], mo[1], mo[2], f32::from_bits(mc)]
            } else {
                [0.0; 4]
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
        let mut mass = vec![0.0; max_id + 1];
        for (&i, &m) in state.id.iter().zip(&state.mass) {
            mass[i as usize] = m;
        }
        let v4 = (n * 16) as u64;
        let u1 = (n * 4) as u64;
        let b = Buffers {
            pos: storage(&gpu, "positions", v4)?,
            vel: storage(&gpu, "velocities", v4)?,
            pv: storage(&gpu, "pressures", v4)?,
            rate: storage(&gpu, "rates", v4)?,
            cell: storage(&gpu, "cells", u1)?,
            kind: storage(&gpu, "kinds", u1)?,
            id: storage(&gpu, "ids", u1)?,
            nstart: storage(&gpu, "list starts", u1 + 4)?,
            nbr: storage(&gpu, "neighbour lists", 4)?,
            mstart: storage(&gpu, "mirror list starts", u1 + 4)?,
            mnbr: storage(&gpu, "mirror lists", 4)?,
            mirror: storage(&gpu, "mirror points", v4)?,
            info: storage(&gpu, "step info", 64)?,
            vel0: storage(&gpu, "start velocities", v4)?,
            regions: storage(&gpu, "fluid boxes", (regions.len() * 16) as u64)?,
            cell_end: storage(&gpu, "cell ends", grid.ncells() as u64 * 4)?,
            save_pos: storage(&gpu, "saved positions", v4)?,
            save_vel: storage(&gpu, "saved velocities", v4)?,
            save_prev: storage(&gpu, "saved previous velocities", v4)?,
            tmp: storage(&gpu, "sort scratch", v4)?,
            staging: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("step info read-back"),
                size: INFO,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        let q = &gpu.queue;
        q.write_buffer(&b.pos, 0, bytemuck::cast_slice(&pos));
        q.write_buffer(&b.vel, 0, bytemuck::cast_slice(&vel));
        q.write_buffer(&b.vel0, 0, bytemuck::cast_slice(&vel));
        q.write_buffer(&b.cell, 0, bytemuck::cast_slice(&cell));
        q.write_buffer(&b.kind, 0, bytemuck::cast_slice(&kind));
        q.write_buffer(&b.id, 0, bytemuck::cast_slice(&state.id));
        q.write_buffer(&b.mirror, 0, bytemuck::cast_slice(&mirror));
        q.write_buffer(&b.regions, 0, bytemuck::cast_slice(&regions));
        let k = params.kernel;
        let verlet_every = match params.integrator {
            Integrator::Verlet { full_step_every } => Some(full_step_every),
            Integrator::Symplectic => None,
        };
        let (row, _) = workgroups(n as u32 + 1);
        let uniforms = Uniforms {
            size: [size[0] as f32, size[1] as f32, size[2] as f32, h as f32],
            origin: [
                origin[0] as f32,
                origin[1] as f32,
                origin[2] as f32,
                grid.period.unwrap_or(0.0) as f32,
            ],
            n: [
                grid.n[0] as u32,
                grid.n[1] as u32,
                grid.n[2] as u32,
                n as u32,
            ],
            flags: [
                params.dim as u32,
                grid.period.is_some() as u32,
                noslip as u32,
                matches!(params.viscosity, ViscosityModel::Artificial { .. }) as u32,
            ],
            kern: [
                k.alpha as f32,
                (-5.0 * k.alpha / (h * h)) as f32,
                (1.0 / h) as f32,
                (k.support() * k.support()) as f32,
            ],
            phys: [
                params.eos.rho0 as f32,
                params.eos.b as f32,
                params.nu as f32,
                params.eta2 as f32,
            ],
            force: [
                params.g[0] as f32,
                params.g[1] as f32,
                params.g[2] as f32,
                params.eos.c0 as f32,
            ],
            stepc: [
                params.cfl as f32,
                crate::physics::timestep::viscous_limit(h, params.nu, verlet_every) as f32,
                match params.viscosity {
                    ViscosityModel::Artificial { alpha } => alpha as f32,
                    ViscosityModel::Laminar => 0.0,
                },
                ((2.0 * h + skin) * (2.0 * h + skin)) as f32,
            ],
            misc: [row, (regions.len() / 2) as u32, 0, 0],
            check: [(0.5 * params.dp) as f32, 0.05, 0.0, 0.0],
        };
        let ubuf = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        q.write_buffer(&ubuf, 0, bytemuck::bytes_of(&uniforms));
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
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipe);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    fn copy(&self, enc: &mut wgpu::CommandEncoder, from: &wgpu::Buffer, to: &wgpu::Buffer) {
        enc.copy_buffer_to_buffer(from, 0, to, 0, self.n as u64 * 16);
    }

    /// Re-bin by offset, sort every per-particle array by cell, and rebuild
    /// the neighbour and mirror lists.
    fn sort(&mut self) -> Result<(), GpuError> {
        let n = self.n;
        let ncells = self.grid.ncells() as u32;
        let gpu = &self.gpu;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.dispatch(&mut enc, &self.pipes.rebin);
        let (order, ends) = self.sorter.record(gpu, &mut enc, &self.b.cell, n, ncells)?;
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
        enc.copy_buffer_to_buffer(&ends, 0, &b.cell_end, 0, ncells as u64 * 4);
        self.dispatch(&mut enc, &self.pipes.count_lists);
        self.scan.record(gpu, &mut enc, &b.nstart, n + 1);
        self.scan.record(gpu, &mut enc, &b.mstart, n + 1);
        gpu.queue.submit([enc.finish()]);
        let total = gpu.download_range::<u32>(&b.nstart, n as usize, 1)[0] as u64;
        let mtotal = gpu.download_range::<u32>(&b.mstart, n as usize, 1)[0] as u64;
        self.b.nbr = storage(gpu, "neighbour lists", total * 4)?;
        self.b.mnbr = storage(gpu, "mirror lists", mtotal * 4)?;
        self.bind = bind(gpu, &self.layout, &self.ubuf, &self.b);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.dispatch(&mut enc, &self.pipes.fill_lists);
        gpu.queue.submit([enc.finish()]);
        self.moved = 0.0;
        Ok(())
    }

    /// Pressures, wall extrapolation, then continuity and momentum.
    fn record_rates(&self, enc: &mut wgpu::CommandEncoder) {
        self.dispatch(enc, &self.pipes.eos);
        if self.params.wall == WallModel::NoSlip {
            self.dispatch(enc, &self.pipes.walls);
        }
        self.dispatch(enc, &self.pipes.interact);
    }

    /// Submit, then read info[0..5]: (max |a|, max μ, max speed, flag, dt).
    fn finish(&self, mut enc: wgpu::CommandEncoder) -> [u32; 5] {
        enc.copy_buffer_to_buffer(&self.b.info, 0, &self.b.staging, 0, INFO);
        self.gpu.queue.submit([enc.finish()]);
        let slice = self.b.staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, |r| r.expect("map the step info"));
        self.gpu
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .expect("GPU poll");
        let out: [u32; 5] = {
            let view = slice.get_mapped_range().expect("read the step info");
            let w: &[u32] = bytemuck::cast_slice(&view);
            [w[0], w[1], w[2], w[3], w[4]]
        };
        self.b.staging.unmap();
        out
    }

    /// The rates at the current state (for comparing backends), by particle.
    pub fn evaluate_rates(&mut self) -> Rates {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.b.info, 0, None);
        self.record_rates(&mut enc);
        self.gpu.queue.submit([enc.finish()]);
        let n = self.n as usize;
        let rate: Vec<[f32; 4]> = self.gpu.download(&self.b.rate, n);
        let id: Vec<u32> = self.gpu.download(&self.b.id, n);
        Rates {
            id,
            acc: rate
                .iter()
                .map(|r| [r[0] as f64, r[1] as f64, r[2] as f64])
                .collect(),
            ddrho: rate.iter().map(|r| r[3] as f64).collect(),
        }
    }

    fn download_state(&self, time: f64, step: u64) -> State {
        let n = self.n as usize;
        let g = &self.gpu;
        let pos: Vec<[f32; 4]> = g.download(&self.b.pos, n);
        let vel: Vec<[f32; 4]> = g.download(&self.b.vel, n);
        let pv: Vec<[f32; 4]> = g.download(&self.b.pv, n);
        let cell: Vec<u32> = g.download(&self.b.cell, n);
        let kind: Vec<u32> = g.download(&self.b.kind, n);
        let id: Vec<u32> = g.download(&self.b.id, n);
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
            id: id.clone(),
            pressure: Vec::with_capacity(n),
            time,
            step,
        };
        for i in 0..n {
            let c = cell[i] as usize;
            let cc = [c / (ny * nz), (c / nz) % ny, c % nz];
            let mut p = [0.0; 3];
            for a in 0..3 {
                p[a] = origin[a] + cc[a] as f64 * size[a] + pos[i][a] as f64;
            }
            if self.params.dim == 2 {
                p[2] = pos[i][2] as f64;
            }
            let k = Kind::from_u8((kind[i] & 0xff) as u8).unwrap_or(Kind::Fluid);
            let drho = vel[i][3] as f64;
            s.pos.push(p);
            s.vel
                .push([vel[i][0] as f64, vel[i][1] as f64, vel[i][2] as f64]);
            s.drho.push(drho);
            s.mass.push(self.mass[id[i] as usize]);
            s.kind.push(k);
            s.pressure
                .push(if k == Kind::Fluid || (k == Kind::Wall && !noslip) {
                    eos.pressure(drho)
                } else {
                    pv[i][3] as f64
                });
        }
        s
    }

    fn symplectic(&self) -> (wgpu::CommandEncoder, bool) {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.copy(&mut enc, &self.b.pos, &self.b.save_pos);
        self.copy(&mut enc, &self.b.vel, &self.b.vel0);
        self.copy(&mut enc, &self.b.vel, &self.b.save_vel);
        enc.clear_buffer(&self.b.info, 0, None);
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
        self.uniforms.misc[2] = full as u32;
        self.gpu
            .queue
            .write_buffer(&self.ubuf, 0, bytemuck::bytes_of(&self.uniforms));
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.copy(&mut enc, &self.b.pos, &self.b.save_pos);
        self.copy(&mut enc, &self.b.vel, &self.b.save_vel);
        self.copy(&mut enc, &self.b.vel0, &self.b.save_prev);
        enc.clear_buffer(&self.b.info, 0, None);
        self.record_rates(&mut enc);
        self.dispatch_one(&mut enc, &self.pipes.timestep);
        self.dispatch(&mut enc, &self.pipes.verlet);
        self.dispatch(&mut enc, &self.pipes.check);
        (enc, true)
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        format!("GPU, {}", self.gpu.describe())
    }

    fn step(&mut self) -> Result<StepInfo, Failure> {
        self.cache = None;
        if self.moved > 0.5 * self.skin {
            // A sort fails only for sizes the device cannot hold; the lists
            // grow little between sorts, so this is a case the device
            // outgrew mid-run: report it as a failure of the run.
            if let Err(e) = self.sort() {
                panic!("re-sorting the particles on the GPU: {e}");
            }
        }
        let (enc, verlet) = match self.params.integrator {
            Integrator::Symplectic => self.symplectic(),
            Integrator::Verlet { full_step_every } => self.verlet(full_step_every),
        };
        let info = self.finish(enc);
        let dt = f32::from_bits(info[4]) as f64;
        let vmax = f32::from_bits(info[2]) as f64;
        if info[3] != 0 {
            let trial = self.download_state(self.time + dt, self.step + 1);
            if let Some(f) = first_failure(&trial, &self.params, &self.domain) {
                let mut enc = self.gpu.device.create_command_encoder(&Default::default());
                self.copy(&mut enc, &self.b.save_pos, &self.b.pos);
                self.copy(&mut enc, &self.b.save_vel, &self.b.vel);
                if verlet {
                    self.copy(&mut enc, &self.b.save_prev, &self.b.vel0);
                }
                self.gpu.queue.submit([enc.finish()]);
                return Err(f);
            }
        }
        self.time += dt;
        self.step += 1;
        self.moved += vmax * dt;
        Ok(StepInfo { dt })
    }

    fn state(&mut self) -> &State {
        if self.cache.is_none() {
            self.cache = Some(self.download_state(self.time, self.step));
        }
        self.cache.as_ref().unwrap()
    }

    fn time(&self) -> f64 {
        self.time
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
    ];
    let entries: Vec<wgpu::BindGroupEntry> = bufs
        .iter()
        .enumerate()
        .map(|(i, buf)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: buf.as_entire_binding(),
        })
        .collect();
    gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("sph"),
        layout,
        entries: &entries,
    })
}

fn pipes(gpu: &Gpu, layout: &wgpu::BindGroupLayout) -> Pipes {
    let m = gpu.module("sph", include_str!("sph.wgsl"));
    let pl = gpu
        .device
        .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sph"),
            bind_group_layouts: &[Some(layout)],
            immediate_size: 0,
        });
    let p = |entry: &str| {
        gpu.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pl),
                module: &m,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
    };
    let g4 = gpu.module("gather", include_str!("gather.wgsl"));
    let g1 = gpu.module(
        "gather u32",
        &include_str!("gather.wgsl").replace("vec4<f32>", "u32"),
    );
    Pipes {
        rebin: p("rebin"),
        count_lists: p("count_lists"),
        fill_lists: p("fill_lists"),
        eos: p("eos"),
        walls: p("walls"),
        interact: p("interact"),
        timestep: p("timestep"),
        predict: p("predict"),
        correct: p("correct"),
        verlet: p("verlet"),
        check: p("check"),
        gather4: gpu.pipeline(&g4, "gather"),
        gather1: gpu.pipeline(&g1, "gather"),
    }
}
