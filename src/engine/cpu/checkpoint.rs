//! The CPU backend's checkpoint: what its next step depends on besides the
//! particles (the Verlet memory, the lists' reference positions, the
//! buffers' counters), out and back in.

use super::CpuBackend;
use crate::engine::EngineCheckpoint;

impl CpuBackend {
    /// Everything the next step depends on.
    pub(super) fn checkpoint(&mut self) -> EngineCheckpoint {
        // The pressures the outputs show; the next step recomputes them.
        let state = crate::engine::Backend::state(self).clone();
        EngineCheckpoint {
            state,
            vel_prev: self.vel_prev.clone(),
            drho_prev: self.drho_prev.clone(),
            verlet_count: self.verlet_count as u64,
            list_pos: (!self.dirty).then(|| self.list_pos.clone()),
            moved: self.moved,
            wall_v: self.wall_v.clone(),
            mirror: self.mirror.clone(),
            next_id: self.buffers.as_ref().map(|b| b.next_id),
            exchange: self.buffers.as_ref().map(|b| b.counts),
        }
    }

    /// Continue from `c`, a checkpoint of a backend of the same case.
    pub(super) fn restore(&mut self, c: EngineCheckpoint) -> Result<(), String> {
        let n = c.state.len();
        let lens = [
            c.vel_prev.len(),
            c.drho_prev.len(),
            c.wall_v.len(),
            c.mirror.len(),
            c.list_pos.as_ref().map_or(n, Vec::len),
        ];
        if lens.iter().any(|&l| l != n) || c.state.is_empty() {
            return Err(format!(
                "the checkpoint's arrays disagree in length ({n} particles, {lens:?})"
            ));
        }
        if c.next_id.is_some() != self.buffers.is_some() {
            return Err("the checkpoint's inlet/outlet buffers are not this case's".into());
        }
        self.state = c.state;
        self.vel_prev = c.vel_prev;
        self.drho_prev = c.drho_prev;
        self.verlet_count = c.verlet_count as usize;
        self.wall_v = c.wall_v;
        self.mirror = c.mirror;
        // Rates are overwritten by the next evaluation; only their length counts.
        self.acc = vec![[0.0; 3]; n];
        self.ddrho = vec![0.0; n];
        self.shift = vec![[0.0; 3]; n];
        self.wsum = vec![0.0; n];
        match c.list_pos {
            Some(at) => {
                self.relist(at)?;
                self.dirty = false;
            }
            None => self.dirty = true,
        }
        self.moved = c.moved;
        if let (Some(b), Some(id), Some(e)) = (self.buffers.as_mut(), c.next_id, c.exchange) {
            b.next_id = id;
            b.counts = e;
        }
        self.pressure_stale = true;
        Ok(())
    }
}
