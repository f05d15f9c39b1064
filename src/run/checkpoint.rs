//! Checkpoints: the complete state of a run — the backend's
//! ([`EngineCheckpoint`]: particles, integrator memory, the neighbour lists'
//! reference positions, the buffers' counters) and the loop's (step and
//! time are the state's; the last dt, the probes' sums and series, the
//! steady monitor, the output schedule, the frames written) — in
//! `checkpoint.bin` of the run's directory, so that a killed or interrupted
//! run continues bit for bit as if it had not stopped.
//!
//! Format: the 8 bytes `CHANCKPT`, a little-endian u32 version, then the
//! [`Checkpoint`] in bincode 1 (little-endian, fixed-width integers, f64 as
//! their bits). The checkpoint holds hashes of the case and of its initial
//! particles, so that one of another case is refused, and what `chan run
//! --resume` needs to rebuild the case (the input's path, bytes and `--set`
//! overrides). Written atomically (`io::atomic`), so a kill mid-write
//! leaves the previous checkpoint.

use super::sampling::SamplerState;
use super::setup::Schedule;
use crate::case::Case;
use crate::engine::EngineCheckpoint;
use crate::geometry::ParticleSet;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The checkpoint's name in a run's directory.
pub const FILE: &str = crate::io::outdir::CHECKPOINT;
const MAGIC: &[u8; 8] = b"CHANCKPT";
/// Changed with every change of what is stored.
const VERSION: u32 = 2;

/// Where a run's case came from: what `chan run --resume` rebuilds it from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Origin {
    /// The `.chan` file as given on the command line; None for a case
    /// derived in code (`chan validate`'s runs, which it resumes itself).
    pub input: Option<String>,
    /// Its bytes when the run started (the file may have changed since).
    pub source: Option<Vec<u8>>,
    /// The `--set` overrides, as `key=value`.
    pub overrides: Vec<String>,
    /// The start the run was built from: `chan run --from` (or a chained
    /// sweep point) sets one the file and overrides do not say.
    pub start: crate::case::Initial,
}

/// A checkpoint: which run it is of, and its state.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    pub origin: Origin,
    pub case_name: String,
    /// Of the case's JSON and of the initial particle set: a checkpoint of
    /// another case (or of another geometry) is refused by these.
    pub case_hash: u64,
    pub particles_hash: u64,
    /// chan's version and git description when written.
    pub chan_version: String,
    pub written_utc: String,
    pub engine: EngineCheckpoint,
    pub(super) run: LoopState,
}

/// The time loop's part of a checkpoint.
#[derive(Serialize, Deserialize)]
pub(super) struct LoopState {
    pub schedule: Schedule,
    pub sampler: SamplerState,
    pub frames: Vec<(f64, String)>,
    pub last_frame_step: Option<u64>,
    /// The packing series so far (version 2).
    pub packing: Vec<super::Packing>,
    pub last_dt: f64,
    pub started_utc: String,
    /// Wall time the run took before this checkpoint, s.
    pub wall_seconds: f64,
}

/// How a run writes checkpoints, and the one it continues from.
pub struct Checkpointing {
    /// Wall time between checkpoints; None: only when a stop signal ends
    /// the run.
    pub every: Option<Duration>,
    pub origin: Origin,
    pub resume: Option<Checkpoint>,
    /// Stop as if interrupted (the checkpoint written) once this many steps
    /// are taken: how the tests stop a run half-way.
    pub stop_at_step: Option<u64>,
}

impl Checkpointing {
    /// Checkpoints every `every` (and on a stop signal) of a run from
    /// `origin`, continuing `resume`.
    pub fn new(every: Option<Duration>, origin: Origin, resume: Option<Checkpoint>) -> Self {
        Checkpointing {
            every,
            origin,
            resume,
            stop_at_step: None,
        }
    }
}

/// FNV-1a, 64 bit: a hash that stays the same across builds and platforms
/// (std's `DefaultHasher` promises neither).
fn fnv(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The hash of a case: of its JSON (every setting, in SI).
pub fn case_hash(case: &Case) -> u64 {
    fnv(serde_json::to_vec(case).unwrap_or_default())
}

/// The hash of a particle set: positions, velocities, densities, masses,
/// kinds and ids, bit for bit.
pub fn particles_hash(set: &ParticleSet) -> u64 {
    let mut bytes = Vec::with_capacity(set.len() * 72);
    for i in 0..set.len() {
        for c in set.pos[i].iter().chain(&set.vel[i]) {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&set.density[i].to_le_bytes());
        bytes.extend_from_slice(&set.mass[i].to_le_bytes());
        bytes.push(set.kind[i] as u8);
        bytes.extend_from_slice(&set.id[i].to_le_bytes());
    }
    fnv(bytes)
}

/// The checkpoint's path in a run's directory.
pub fn path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

impl Checkpoint {
    /// Write atomically to `dir`/checkpoint.bin.
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        let p = path(dir);
        crate::io::atomic::write_atomic_with(
            &p,
            |w| {
                w.write_all(MAGIC).map_err(|e| e.to_string())?;
                w.write_all(&VERSION.to_le_bytes())
                    .map_err(|e| e.to_string())?;
                bincode::serialize_into(w, self).map_err(|e| e.to_string())
            },
            |p, e| format!("{}: {e}", p.display()),
        )
        .map_err(|e| format!("cannot write the checkpoint {e}"))
    }

    /// Read `dir`/checkpoint.bin; None when there is none.
    pub fn read(dir: &Path) -> Result<Option<Self>, String> {
        let p = path(dir);
        let file = match std::fs::File::open(&p) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("cannot read {}: {e}", p.display())),
        };
        let mut r = std::io::BufReader::with_capacity(1 << 20, file);
        let mut head = [0u8; 12];
        let bad = |what: &str| format!("{} is not a chan checkpoint ({what})", p.display());
        r.read_exact(&mut head).map_err(|_| bad("too short"))?;
        if &head[..8] != MAGIC {
            return Err(bad("no CHANCKPT header"));
        }
        let version = u32::from_le_bytes(head[8..12].try_into().unwrap());
        if version != VERSION {
            return Err(format!(
                "{} is a checkpoint of format {version}; this chan reads format {VERSION} (run the case again from the start)",
                p.display()
            ));
        }
        bincode::deserialize_from(r)
            .map(Some)
            .map_err(|e| format!("{} is damaged: {e}", p.display()))
    }

    /// Whether this is a checkpoint of `case` built as `set`; why not, else.
    pub fn check(&self, case: &Case, set: &ParticleSet) -> Result<(), String> {
        if self.case_hash != case_hash(case) {
            return Err(format!(
                "the checkpoint is of another case (`{}`, written {}); `{}` differs in its settings: run it from the start, or resume the checkpoint's own case",
                self.case_name, self.written_utc, case.name
            ));
        }
        if self.particles_hash != particles_hash(set) {
            return Err(format!(
                "the checkpoint of `{}` was written from other initial particles (another chan build, {}); run the case from the start",
                self.case_name, self.chan_version
            ));
        }
        Ok(())
    }
}

/// Remove a finished run's checkpoint (nothing is left to resume).
pub fn remove(dir: &Path) -> Result<(), String> {
    match std::fs::remove_file(path(dir)) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("cannot remove {}: {e}", path(dir).display())),
    }
}

/// A `--checkpoint-every` value: `30s`, `10min`, `2h`, `500ms`, a bare
/// number of seconds; `0` or `off` for no periodic checkpoints (None).
pub fn parse_every(text: &str) -> Result<Option<Duration>, String> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("off") {
        return Ok(None);
    }
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let factor = match unit.trim() {
        "" | "s" => 1.0,
        "ms" => 1e-3,
        "min" => 60.0,
        "h" => 3600.0,
        u => {
            return Err(format!(
                "--checkpoint-every {text}: unknown unit `{u}`; write e.g. 30s, 10min, 1h, or off"
            ))
        }
    };
    let v: f64 = num.parse().map_err(|_| {
        format!("--checkpoint-every {text}: not a duration; write e.g. 30s, 10min, 1h, or off")
    })?;
    Ok((v > 0.0).then(|| Duration::from_secs_f64(v * factor)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_parse_with_their_units() {
        assert_eq!(parse_every("30s").unwrap(), Some(Duration::from_secs(30)));
        assert_eq!(
            parse_every("10min").unwrap(),
            Some(Duration::from_secs(600))
        );
        assert_eq!(parse_every("2h").unwrap(), Some(Duration::from_secs(7200)));
        assert_eq!(
            parse_every("250ms").unwrap(),
            Some(Duration::from_millis(250))
        );
        assert_eq!(parse_every("5").unwrap(), Some(Duration::from_secs(5)));
        assert_eq!(parse_every("0").unwrap(), None);
        assert_eq!(parse_every("off").unwrap(), None);
        assert!(parse_every("10 parsecs")
            .unwrap_err()
            .contains("unknown unit"));
        assert!(parse_every("soon").is_err());
    }

    #[test]
    fn the_hash_is_fnv1a() {
        // The published FNV-1a 64 test vectors.
        assert_eq!(fnv(*b""), 0xcbf29ce484222325);
        assert_eq!(fnv(*b"a"), 0xaf63dc4c8601ec8c);
    }
}
