//! Inlet/outlet buffers on the CPU: where the planes are, and the role
//! changes of the particles that cross them after a step.

use super::CpuBackend;
use crate::engine::{Exchange, Params, State};
use crate::geometry::{Domain, Kind};

/// Inlet/outlet buffer zones: where the planes are and what crossed them.
#[derive(Debug, Clone)]
pub(super) struct Buffers {
    pub(super) inlet_x: f64,
    /// Depth of the inlet buffer (its layers × dp): a particle entering the
    /// fluid is replaced this far upstream, one lattice spacing behind the
    /// rearmost buffer particle.
    pub(super) inlet_depth: f64,
    pub(super) velocity: f64,
    pub(super) outlet_x: f64,
    pub(super) outlet_end: f64,
    pub(super) pressure: f64,
    pub(super) next_id: u32,
    pub(super) counts: Exchange,
}

impl Buffers {
    /// The buffers of a domain with an inlet and an outlet, else None.
    pub(super) fn new(domain: &Domain, params: &Params, state: &State) -> Option<Self> {
        let (Some(inlet_x), Some(outlet_x), Some(ib), Some(ob)) = (
            domain.inlet_x,
            domain.outlet_x,
            domain.inlet_buffer.as_ref(),
            domain.outlet_buffer.as_ref(),
        ) else {
            return None;
        };
        Some(Buffers {
            inlet_x,
            inlet_depth: inlet_x - ib.x.0,
            velocity: params.inflow.unwrap_or(0.0),
            outlet_x,
            outlet_end: ob.x.1,
            pressure: params.outlet_pressure,
            next_id: state.id.iter().max().map_or(0, |m| m + 1),
            counts: Exchange::default(),
        })
    }
}

/// The mirror image of a buffer particle across its plane.
#[inline]
pub(super) fn plane_mirror(p: [f64; 3], plane: f64) -> [f64; 3] {
    [2.0 * plane - p[0], p[1], p[2]]
}

/// An inlet or outlet buffer particle.
pub(super) fn is_buffer(k: Kind) -> bool {
    matches!(k, Kind::InletBuffer | Kind::OutletBuffer)
}

impl CpuBackend {
    /// Role changes at the planes, after a step: inlet buffer → fluid (and a
    /// new buffer particle upstream), fluid → outlet buffer, outlet buffer
    /// past its end → removed.
    pub(super) fn cross_planes(&mut self) {
        let Some(buf) = self.buffers.as_mut() else {
            return;
        };
        let s = &mut self.state;
        let mut remove = Vec::new();
        let mut created: Vec<[f64; 3]> = Vec::new();
        for i in 0..s.len() {
            let x = s.pos[i][0];
            match s.kind[i] {
                Kind::InletBuffer if x >= buf.inlet_x => {
                    s.kind[i] = Kind::Fluid;
                    buf.counts.entered += 1;
                    let mut p = s.pos[i];
                    p[0] -= buf.inlet_depth;
                    created.push(p);
                }
                Kind::Fluid if x >= buf.outlet_x => {
                    s.kind[i] = Kind::OutletBuffer;
                    buf.counts.left += 1;
                    self.dirty = true;
                }
                Kind::OutletBuffer if x >= buf.outlet_end => remove.push(i),
                _ => {}
            }
        }
        if !created.is_empty() {
            self.dirty = true;
        }
        if !remove.is_empty() {
            buf.counts.removed += remove.len() as u64;
            let mut keep = Vec::with_capacity(s.len() - remove.len());
            let mut r = remove.iter().peekable();
            for i in 0..s.len() {
                if r.peek() == Some(&&i) {
                    r.next();
                } else {
                    keep.push(i as u32);
                }
            }
            self.permute(&keep);
            self.dirty = true;
        }
        let buf = self.buffers.as_mut().unwrap();
        let m0 = self.params.particle_mass;
        let s = &mut self.state;
        for p in created {
            s.pos.push(p);
            s.vel.push([buf.velocity, 0.0, 0.0]);
            s.drho.push(0.0);
            s.mass.push(m0);
            s.kind.push(Kind::InletBuffer);
            s.id.push(buf.next_id);
            s.pressure.push(0.0);
            self.vel_prev.push([buf.velocity, 0.0, 0.0]);
            self.drho_prev.push(0.0);
            self.wall_v.push([0.0; 3]);
            self.mirror.push(p);
            buf.next_id += 1;
            buf.counts.created += 1;
        }
        let n = s.len();
        self.acc.resize(n, [0.0; 3]);
        self.shift.resize(n, [0.0; 3]);
        self.wsum.resize(n, 0.0);
        self.ddrho.resize(n, 0.0);
    }
}
