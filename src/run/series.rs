//! The run's CSV series: `flowrate.csv`, `shear.csv`, `packing.csv` and one CSV per profile probe,
//! rewritten whole at every output so that an interrupted run leaves
//! complete files.

use super::result::{FlowRates, ProfileSeries};
use super::sampling::ShearSeries;
use super::{io, RunError};
use crate::io::atomic::write_atomic;
use crate::io::format::num;
use std::fmt::Write as _;
use std::path::Path;

/// The shear probes' series, beside `flowrate.csv`.
pub const SHEAR_CSV: &str = "shear.csv";

/// The file name of profile probe k (0-based) of case `name`.
pub fn profile_csv_name(name: &str, k: usize, x: f64) -> String {
    format!("{name}_profile{}_x={}m.csv", k + 1, num(x))
}

/// The CSV text of a profile series: the coordinate of each fixed row, then
/// u at each output time (a cell is empty only where no fluid particle
/// crossed that bin's slab over the interval).
fn profile_csv(ser: &ProfileSeries) -> String {
    let mut s = format!("{}_m", ser.along);
    for t in &ser.times {
        let _ = write!(s, ",u_at_t={}s", num(*t));
    }
    s.push('\n');
    for &(bin, c) in &ser.rows {
        let _ = write!(s, "{c:e}");
        for p in &ser.profiles {
            match p.bins.iter().position(|&b| b == bin) {
                Some(j) => {
                    let _ = write!(s, ",{:e}", p.u[j]);
                }
                None => s.push(','),
            }
        }
        s.push('\n');
    }
    s
}

/// The CSV text of the flow rates: time, then one column per station.
fn flow_csv(flow: &FlowRates) -> String {
    let mut s = String::from("t_s");
    for x in &flow.stations {
        let _ = write!(s, ",Q_at_x={}m", num(*x));
    }
    s.push('\n');
    for (t, row) in flow.times.iter().zip(&flow.values) {
        let _ = write!(s, "{t:e}");
        for v in row {
            let _ = write!(s, ",{v:e}");
        }
        s.push('\n');
    }
    s
}

/// The CSV text of the shear probes' series: time, then |du/dn| (mean of
/// both walls) at each station; an empty cell where the fit had too few bins.
fn shear_csv(shear: &ShearSeries) -> String {
    let mut s = String::from("t_s");
    for x in &shear.stations {
        let _ = write!(s, ",shear_at_x={}m", num(*x));
    }
    s.push('\n');
    for (t, row) in shear.times.iter().zip(&shear.rows) {
        let _ = write!(s, "{t:e}");
        for v in row {
            match v {
                Some(v) => {
                    let _ = write!(s, ",{v:e}");
                }
                None => s.push(','),
            }
        }
        s.push('\n');
    }
    s
}

/// flowrate.csv (when there are stations), shear.csv (when there are shear
/// probes) and one profile CSV per profile probe, in the probes' order,
/// into `out`.
pub(super) fn write_series<'s>(
    out: &Path,
    name: &str,
    flow: &FlowRates,
    shear: &ShearSeries,
    profiles: impl Iterator<Item = &'s ProfileSeries>,
    packing: &[super::Packing],
) -> Result<(), RunError> {
    if !packing.is_empty() {
        let path = out.join(super::packing::CSV);
        write_atomic(&path, super::packing::csv(packing).as_bytes()).map_err(io(&path))?;
    }
    if !flow.stations.is_empty() {
        let path = out.join("flowrate.csv");
        write_atomic(&path, flow_csv(flow).as_bytes()).map_err(io(&path))?;
    }
    if !shear.stations.is_empty() {
        let path = out.join(SHEAR_CSV);
        write_atomic(&path, shear_csv(shear).as_bytes()).map_err(io(&path))?;
    }
    for (k, ser) in profiles.enumerate() {
        let path = out.join(profile_csv_name(name, k, ser.x));
        write_atomic(&path, profile_csv(ser).as_bytes()).map_err(io(&path))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::SeriesProfile;

    #[test]
    fn profile_rows_are_matched_by_bin_not_by_coordinate() {
        // The same bins, their mean coordinates drifting by 1e-10 m.
        let ser = ProfileSeries {
            x: 0.0,
            along: "y".into(),
            through: None,
            walls: None,
            rows: vec![(1, 1.5e-5), (2, 2.5e-5)],
            times: vec![0.1, 0.2],
            profiles: vec![
                SeriesProfile {
                    bins: vec![1, 2],
                    coord: vec![1.5e-5, 2.5e-5],
                    u: vec![1.0, 2.0],
                },
                SeriesProfile {
                    bins: vec![1, 2],
                    coord: vec![1.5e-5 + 1e-10, 2.5e-5 - 1e-10],
                    u: vec![3.0, 4.0],
                },
            ],
        };
        let csv = profile_csv(&ser);
        assert_eq!(
            csv,
            "y_m,u_at_t=0.1s,u_at_t=0.2s\n1.5e-5,1e0,3e0\n2.5e-5,2e0,4e0\n"
        );
    }
}
