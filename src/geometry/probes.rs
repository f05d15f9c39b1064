//! The probes' refusals: a probe must measure inside the built fluid.

use super::error::{At, GeometryError};
use super::model::{Domain, Region};
use crate::case::{Axis, Case, Probe, Span};
use crate::io::format::mm;

/// The flow-rate filter's Gaussian, its standard deviation in spacings: a
/// station's flow rate weighs the particles within [`FLUX_REACH`] spacings
/// of it by a tapered Gaussian averaged over one spacing (`run::probes` says
/// why).
pub const FLUX_SIGMA: f64 = 1.7;
/// The taper's power: the Gaussian times (1 − s²/r²)^FLUX_TAPER ends at r
/// with its first four derivatives zero.
pub const FLUX_TAPER: i32 = 5;
/// The flow-rate filter's half-width, in spacings: the taper's r plus the
/// half spacing of the average.
pub const FLUX_REACH: f64 = 6.0;

/// Probes must measure inside the built fluid: stations within the channel,
/// profile lines strictly inside the section.
pub(super) fn check_probes(case: &Case, domain: &Domain) -> Result<(), GeometryError> {
    let (x0, x1b) = domain.channel_x();
    let x1 = x1b.max(case.x_end());
    let station = |x: f64, span: Span, what: &str| -> Result<&Region, GeometryError> {
        if !(x >= x0 && x <= x1) {
            return Err(GeometryError::new(
                format!(
                    "{what} station x = {} is outside the channel, which runs from x = {} to {}",
                    mm(x),
                    mm(x0),
                    mm(x1)
                ),
                Some(span),
                format!("choose a station between {} and {}", mm(x0), mm(x1)),
            ));
        }
        Ok(domain
            .segments
            .iter()
            .find(|r| x <= r.x.1)
            .unwrap_or(&domain.segments[domain.segments.len() - 1]))
    };
    for (i, p) in case.output.probes.iter().enumerate() {
        let at = |e: GeometryError| e.at(At::Probe(i));
        match p {
            Probe::Profile {
                x, through, span, ..
            } => {
                let r = station(*x, *span, "profile").map_err(at)?;
                if domain.dim == 3 {
                    if let Some((axis, pos)) = through {
                        let (name, (lo, hi)) = match axis {
                            Axis::Y => ("y", r.y),
                            Axis::Z => ("z", r.z),
                        };
                        if !(*pos > lo && *pos < hi) {
                            return Err(GeometryError::new(
                                format!(
                                    "the profile line at {name} = {} is not inside the fluid of segment `{}` at x = {}: \
                                     the fluid spans {name} = {} … {}, so the line runs through the wall",
                                    mm(*pos),
                                    r.name,
                                    mm(*x),
                                    mm(lo),
                                    mm(hi)
                                ),
                                Some(*span),
                                format!(
                                    "choose {name} strictly between {} and {} (the centre is {name} = {})",
                                    mm(lo),
                                    mm(hi),
                                    mm((lo + hi) / 2.0)
                                ),
                            )
                            .at(At::Probe(i)));
                        }
                    }
                }
            }
            Probe::FlowRate { stations, span } => {
                for &x in stations {
                    station(x, *span, "flow-rate").map_err(at)?;
                    // The filter must see fluid on both sides: an open end
                    // (a buffer, or no fluid) inside it would read low.
                    let reach = FLUX_REACH * domain.dp;
                    let (a, b) = domain.channel_x();
                    if domain.periodic_x.is_none() && (x - a < reach || b - x < reach) {
                        return Err(GeometryError::new(
                            format!(
                                "flow-rate station x = {} is within {} of the channel's end: a station's \
                                 flow rate averages the fluid {} ({} spacings) either side of it",
                                mm(x),
                                mm(reach),
                                mm(reach),
                                FLUX_REACH
                            ),
                            Some(*span),
                            format!(
                                "choose a station between {} and {}",
                                mm(a + reach),
                                mm(b - reach)
                            ),
                        )
                        .at(At::Probe(i)));
                    }
                }
            }
            Probe::WallShear { x, span } => {
                station(*x, *span, "wall-shear").map_err(at)?;
            }
        }
    }
    Ok(())
}
