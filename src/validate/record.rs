//! The runs' record: a compact copy of every validation run's results
//! (`report.json`, `flowrate.csv` and, where the document maps a
//! cross-section, `cross_section.json`), kept in git next to the figures.
//! The runs take hours on 2 cores and their VTK frames do not belong in
//! git, so without it `--reuse` and `--only` would need every other case's
//! run on the same disk; with it a fresh clone rebuilds the document, or
//! reruns one case, from what the last runs measured.

use super::measure::{self, Slab};
use super::{EntryRuns, Run};
use crate::io::atomic::write_atomic;
use std::path::{Path, PathBuf};

/// The record of the runs whose document goes to `docs`.
pub fn dir(docs: &Path) -> PathBuf {
    docs.join("validation").join("runs")
}

/// Where `run`'s record goes: its work directory's place under `record`.
pub fn place(run: &Run, work: &Path, record: &Path) -> Option<PathBuf> {
    run.job
        .out
        .strip_prefix(work)
        .ok()
        .map(|rel| record.join(rel))
}

// The report, the stations' series, the shear probes' and the packing's
// (which a record from before them lacks).
const FILES: [&str; 4] = [
    "report.json",
    "flowrate.csv",
    crate::run::SHEAR_CSV,
    crate::run::packing::CSV,
];
const SLAB: &str = "cross_section.json";

/// The cross-section at `x` of a run read back from its work directory
/// (from its last VTK frame) or from the record (what was saved there).
pub fn slab(run: &Run, x: f64) -> Result<Option<Slab>, String> {
    if run.source == run.job.out {
        return measure::slab(run, x);
    }
    let path = run.source.join(SLAB);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    Ok(slabs(&text)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .into_iter()
        .find(|s| s.x == x))
}

/// The record's cross-sections: a list of them (or one, as records written
/// before several were kept).
fn slabs(text: &str) -> Result<Vec<Slab>, serde_json::Error> {
    Ok(serde_json::from_str::<super::manifest::OneOrMany<Slab>>(text)?.into_vec())
}

/// Whether the run's directory still holds the report it was read back with.
fn still_there(run: &Run) -> bool {
    let now = std::fs::read_to_string(run.source.join("report.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<crate::report::Report>(&t).ok());
    match (now, &run.report) {
        // serde_json reads a float back to within an ulp, not always exactly.
        (Some(a), Some(b)) => {
            let same = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
            a.steps == b.steps
                && same(a.simulated_time, b.simulated_time)
                && same(a.wall_seconds, b.wall_seconds)
        }
        _ => false,
    }
}

/// A run's profile series in `dir`, by name (so by probe number).
pub fn profile_files(dir: &Path, case: &str) -> Vec<PathBuf> {
    let prefix = format!("{case}_profile");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&prefix) && n.ends_with(".csv"))
        })
        .collect();
    files.sort();
    files
}

/// Copy the results of every run read from the work directory into the
/// record, replacing what the record held for that run.
pub fn save(entries: &[EntryRuns], work: &Path, record: &Path) -> Result<(), String> {
    let io = |p: &Path, e: std::io::Error| format!("cannot write {}: {e}", p.display());
    for e in entries {
        for run in e.runs() {
            if run.report.is_none() || run.source != run.job.out {
                continue;
            }
            let Some(dest) = place(run, work, record) else {
                continue;
            };
            // The work directory may have been emptied and reused by another
            // run since it was read back (another `chan validate` at the same
            // time): copy only what is still the run that was read.
            if !still_there(run) {
                eprintln!(
                    "{}: its work directory {} no longer holds the run read back from it; its record is left as it was",
                    run.job.case.name,
                    run.source.display()
                );
                continue;
            }
            std::fs::create_dir_all(&dest).map_err(|err| io(&dest, err))?;
            for f in FILES {
                let (from, to) = (run.source.join(f), dest.join(f));
                match std::fs::read(&from) {
                    Ok(bytes) => write_atomic(&to, &bytes).map_err(|err| io(&to, err))?,
                    // A run without stations (or shear probes) writes no
                    // flowrate.csv (shear.csv): drop an older run's.
                    Err(_) if to.exists() => {
                        std::fs::remove_file(&to).map_err(|err| io(&to, err))?
                    }
                    Err(_) => {}
                }
            }
            // The profile series (`NAME_profileK_….csv`), which the report
            // keeps only the last of.
            for stale in profile_files(&dest, &run.job.case.name) {
                std::fs::remove_file(&stale).map_err(|err| io(&stale, err))?;
            }
            for from in profile_files(&run.source, &run.job.case.name) {
                let to = dest.join(from.file_name().unwrap_or_default());
                let bytes = std::fs::read(&from).map_err(|err| io(&from, err))?;
                write_atomic(&to, &bytes).map_err(|err| io(&to, err))?;
            }
            let to = dest.join(SLAB);
            let mut kept = Vec::new();
            if e.baseline().is_some_and(|b| std::ptr::eq(b, run)) {
                for &x in &e.entry.cross_section {
                    kept.extend(measure::slab(run, x)?);
                }
            }
            match (!kept.is_empty()).then_some(kept) {
                Some(s) => {
                    let text = serde_json::to_string(&s).map_err(|err| err.to_string())?;
                    write_atomic(&to, text.as_bytes()).map_err(|err| io(&to, err))?
                }
                None if to.exists() => std::fs::remove_file(&to).map_err(|err| io(&to, err))?,
                None => {}
            }
        }
    }
    Ok(())
}
