//! What a report records about how it was made: chan's version (and
//! `git describe` of the build, where it was built from a git checkout), the
//! command line, backend and threads, the wall-clock start and end (UTC,
//! RFC 3339), and the input case, which is copied into the output directory.

use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

/// The name of the input's copy in a run's output directory.
pub const INPUT_COPY: &str = "input.chan";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub chan_version: String,
    /// `git describe --always --dirty --tags` at build time, when known.
    pub git_describe: Option<String>,
    /// The command line, program name first.
    pub command_line: Vec<String>,
    pub backend: String,
    /// CPU threads asked for (`--threads`; 0: every core).
    pub threads_requested: usize,
    pub started_utc: String,
    pub finished_utc: String,
    /// When the run last resumed from a checkpoint: its wall time ran from
    /// the start until it stopped, then from here to the finish.
    #[serde(default)]
    pub resumed_utc: Option<String>,
    /// The input case as given on the command line, when the run read one.
    pub input: Option<String>,
    /// Its copy, relative to the output directory.
    pub input_copy: Option<String>,
    /// The `--set KEY=VALUE` overrides the run applied on top of the input
    /// (the copy is the file as given, without them).
    #[serde(default)]
    pub overrides: Vec<String>,
}

/// chan's version, with `git describe` where the build knew it.
pub fn version() -> (String, Option<String>) {
    (
        env!("CARGO_PKG_VERSION").to_string(),
        option_env!("CHAN_GIT_DESCRIBE").map(str::to_string),
    )
}

/// The time now, UTC, RFC 3339 to the second.
pub fn now_utc() -> String {
    rfc3339(SystemTime::now())
}

/// A time as RFC 3339, UTC, to the second: `2026-12-18T09:10:11Z`.
pub fn rfc3339(t: SystemTime) -> String {
    let secs = t
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Seconds since 1970-01-01T00:00:00Z of a time [`rfc3339`] wrote
/// (`YYYY-MM-DDTHH:MM:SSZ`); None for anything else.
pub fn parse_rfc3339(s: &str) -> Option<i64> {
    let b = s.as_bytes();
    if b.len() != 20 || [b[4], b[7], b[10], b[13], b[16], b[19]] != *b"--T::Z" {
        return None;
    }
    let field = |r: std::ops::Range<usize>| -> Option<i64> {
        let t = s.get(r)?;
        if !t.bytes().all(|c| c.is_ascii_digit()) {
            return None;
        }
        t.parse().ok()
    };
    let (year, month, day) = (field(0..4)?, field(5..7)?, field(8..10)?);
    let (hour, min, sec) = (field(11..13)?, field(14..16)?, field(17..19)?);
    if !(1..=12).contains(&month) || !(1..=31).contains(&day) || hour > 23 || min > 59 || sec > 60 {
        return None;
    }
    // Days from the civil date (H. Hinnant's algorithm, the inverse of the
    // one above).
    let y = year - i64::from(month <= 2);
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some(days * 86_400 + hour * 3600 + min * 60 + sec)
}

/// Copy the input case into `out` as [`INPUT_COPY`] (atomically: the input
/// may be that very file).
pub fn copy_input(input: &Path, out: &Path) -> std::io::Result<()> {
    let bytes = std::fs::read(input)?;
    crate::io::atomic::write_atomic(&out.join(INPUT_COPY), &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn rfc3339_dates() {
        assert_eq!(rfc3339(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let at = |s: u64| rfc3339(UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(at(1_798_025_411), "2026-12-23T11:30:11Z");
        assert_eq!(at(4_107_542_399), "2100-02-28T23:59:59Z");
    }

    #[test]
    fn rfc3339_read_back() {
        for s in [0, 951_782_400, 1_798_025_411, 4_107_542_399, 1_709_164_799] {
            let text = rfc3339(UNIX_EPOCH + Duration::from_secs(s));
            assert_eq!(parse_rfc3339(&text), Some(s as i64), "{text}");
        }
        for bad in [
            "",
            "2026-12-23 11:30:11Z",
            "2026-13-01T00:00:00Z",
            "2026-12-23T11:30:11",
        ] {
            assert_eq!(parse_rfc3339(bad), None, "{bad}");
        }
    }
}
