//! A run's output directory: held by one run at a time, and cleared of a
//! previous run's outputs before a new run writes there.
//!
//! The lock is a file, `.chan.lock`, holding the owner's pid, command line
//! and start time. A second run into the same directory is refused while its
//! owner lives, naming it; a lock left by a process that died (SIGKILL, a
//! crash) is taken over with a note. Before the run, the outputs a run
//! writes there — frames and their `.pvd`, profile CSVs and plots, the
//! flow-rate CSV and plot, the report — are removed, so that a shorter rerun
//! leaves no stale frame beside a `.pvd` that does not list it, and
//! temporary files left by a killed writer are removed too. Subdirectories
//! (a sweep's points) and other files are left alone.

use std::io::Write as _;
use std::path::{Path, PathBuf};

const LOCK: &str = ".chan.lock";

/// The held lock of an output directory; dropping it releases it.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` is alive (on Unix: signal 0 reaches it or it
/// exists under another user).
pub fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: kill with signal 0 sends nothing; it only checks the pid.
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// The owner recorded in a lock file: (pid, the rest of its text).
fn owner(text: &str) -> Option<(u32, String)> {
    let mut pid = None;
    let mut rest = Vec::new();
    for line in text.lines() {
        match line.strip_prefix("pid ") {
            Some(p) => pid = p.trim().parse().ok(),
            None => rest.push(line.to_string()),
        }
    }
    Some((pid?, rest.join(", ")))
}

/// Take the lock of `dir` (created if missing). Err: another live run holds
/// it, or the lock cannot be written. Notes (a stale lock taken over) go
/// to stderr.
pub fn lock(dir: &Path) -> Result<Lock, String> {
    if dir.exists() && !dir.is_dir() {
        return Err(format!(
            "the output directory {} is a file, not a directory; give --out a directory",
            dir.display()
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let path = dir.join(LOCK);
    let text = format!(
        "pid {}\ncommand `{}`\nstarted {}\n",
        std::process::id(),
        std::env::args().collect::<Vec<_>>().join(" "),
        crate::io::provenance::now_utc()
    );
    for _ in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                f.write_all(text.as_bytes())
                    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
                return Ok(Lock { path });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let held = std::fs::read_to_string(&path).unwrap_or_default();
                match owner(&held) {
                    Some((pid, what)) if pid != std::process::id() && alive(pid) => {
                        return Err(format!(
                            "{} is in use by another run (pid {pid}, {what}); wait for it to \
                             end, or give this run another --out",
                            dir.display()
                        ))
                    }
                    Some((pid, what)) => eprintln!(
                        "note: {} was locked by a run that is gone (pid {pid}, {what}); taking it over",
                        dir.display()
                    ),
                    None => eprintln!(
                        "note: {} held an unreadable lock file; taking it over",
                        dir.display()
                    ),
                }
                std::fs::remove_file(&path)
                    .map_err(|e| format!("cannot remove the stale {}: {e}", path.display()))?;
            }
            Err(e) => return Err(format!("cannot create {}: {e}", path.display())),
        }
    }
    Err(format!(
        "{} is being locked by another run at the same moment; try again",
        dir.display()
    ))
}

/// A run's checkpoint (`run::checkpoint`): a fresh run removes a previous
/// run's, which it must not continue.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// Whether `name` is a file a run writes (besides the frames): the report,
/// the flow-rate CSV and plot, the packing CSV, profile plots and CSVs.
fn run_output(name: &str) -> bool {
    let profile_svg = name
        .strip_prefix("profile_")
        .and_then(|r| r.strip_suffix(".svg"))
        .is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()));
    matches!(
        name,
        "report.json" | "report.md" | "flowrate.csv" | "flowrate.svg" | "packing.csv" | CHECKPOINT
    ) || profile_svg
        || (name.contains("_profile") && name.contains("_x=") && name.ends_with("m.csv"))
}

/// Whether `name` is a frame `<stem>_<digits>.vtp` of a collection whose
/// stem is in `stems`.
fn frame_of(name: &str, stems: &[String]) -> bool {
    let Some(base) = name.strip_suffix(".vtp") else {
        return false;
    };
    let Some((stem, digits)) = base.rsplit_once('_') else {
        return false;
    };
    !digits.is_empty()
        && digits.bytes().all(|b| b.is_ascii_digit())
        && stems.iter().any(|s| s == stem)
}

/// A temporary file of an atomic write (`.<name>.<pid>.<n>.tmp`) whose
/// writer is gone.
fn stale_temp(name: &str) -> bool {
    let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
        return false;
    };
    let mut parts = inner.rsplitn(3, '.');
    let (_serial, pid) = (parts.next(), parts.next());
    pid.and_then(|p| p.parse::<u32>().ok())
        .is_some_and(|pid| pid != std::process::id() && !alive(pid))
}

/// Remove a previous run's outputs from `dir` (held by the caller's lock):
/// the frames of every `.pvd` there and of case `case`, the `.pvd`s, the
/// report, CSVs and plots, and stale temporary files. Returns what was
/// removed: (frames, other files).
pub fn clear(dir: &Path, case: &str) -> Result<(usize, usize), String> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((0, 0)),
        Err(e) => return Err(format!("cannot read {}: {e}", dir.display())),
    };
    let files: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    let mut stems: Vec<String> = files
        .iter()
        .filter_map(|f| f.strip_suffix(".pvd").map(str::to_string))
        .collect();
    stems.push(case.to_string());
    let (mut frames, mut others) = (0, 0);
    for f in &files {
        let frame = frame_of(f, &stems);
        if frame || f.ends_with(".pvd") || run_output(f) || stale_temp(f) {
            let p = dir.join(f);
            std::fs::remove_file(&p).map_err(|e| format!("cannot remove {}: {e}", p.display()))?;
            if frame {
                frames += 1;
            } else {
                others += 1;
            }
        }
    }
    Ok((frames, others))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_run_outputs() {
        let stems = vec!["plates".to_string()];
        assert!(frame_of("plates_00012.vtp", &stems));
        assert!(!frame_of("particles.vtp", &stems));
        assert!(!frame_of("other_00001.vtp", &stems));
        assert!(!frame_of("plates_.vtp", &stems));
        assert!(run_output("profile_2.svg"));
        assert!(run_output("plates_profile1_x=2e-3m.csv"));
        assert!(!run_output("profile_a.svg"));
        assert!(!run_output("notes.md"));
        assert!(!run_output("input.chan"));
        assert!(run_output("checkpoint.bin"));
        assert!(!stale_temp(&format!(".a.vtp.{}.0.tmp", std::process::id())));
        assert!(!stale_temp("a.tmp"));
    }
}
