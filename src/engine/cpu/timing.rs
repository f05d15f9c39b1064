//! Wall time by stage, for the benchmark's breakdown of a step: which
//! stage to make faster, and which one does not scale with the threads.

use std::time::{Duration, Instant};

/// Wall time spent in each stage of the CPU backend's steps.
#[derive(Debug, Clone, Default)]
pub struct StageTimes {
    pub steps: u64,
    /// Re-sorts (with their neighbour lists) and the time they took.
    pub sorts: u64,
    pub sort: Duration,
    pub eos: Duration,
    pub buffer_fits: Duration,
    pub wall_fits: Duration,
    pub gradients: Duration,
    pub interaction: Duration,
    pub slab_remove: Duration,
    /// Predictor, corrector, density relaxation and the blow-up check.
    pub integrate: Duration,
    /// The role changes at the inlet and outlet planes.
    pub cross_planes: Duration,
}

impl StageTimes {
    /// The rate evaluations' stages summed.
    pub fn rates(&self) -> Duration {
        self.eos
            + self.buffer_fits
            + self.wall_fits
            + self.gradients
            + self.interaction
            + self.slab_remove
    }

    /// Every stage, named, in the order a step runs them.
    pub fn stages(&self) -> [(&'static str, Duration); 9] {
        [
            ("sort", self.sort),
            ("eos", self.eos),
            ("buffer_fits", self.buffer_fits),
            ("wall_fits", self.wall_fits),
            ("gradients", self.gradients),
            ("interaction", self.interaction),
            ("slab_remove", self.slab_remove),
            ("integrate", self.integrate),
            ("cross_planes", self.cross_planes),
        ]
    }

    /// Each stage's share of the time so far, as "name p%" (stages under
    /// 0.5% left out), and the sorts per step.
    pub fn breakdown(&self) -> String {
        let total: Duration = self.stages().iter().map(|(_, d)| *d).sum();
        let total = total.as_secs_f64().max(f64::MIN_POSITIVE);
        let mut parts: Vec<String> = self
            .stages()
            .iter()
            .map(|(name, d)| (name, 100.0 * d.as_secs_f64() / total))
            .filter(|(_, p)| *p >= 0.5)
            .map(|(name, p)| format!("{name} {p:.1}%"))
            .collect();
        parts.push(format!(
            "{:.3} sorts per step",
            self.sorts as f64 / self.steps.max(1) as f64
        ));
        parts.join(", ")
    }
}

/// A stopwatch whose laps are the times between successive calls.
pub(super) struct Stopwatch(Instant);

impl Stopwatch {
    pub(super) fn start() -> Self {
        Stopwatch(Instant::now())
    }

    /// The time since the last lap (or the start), and a new lap begun.
    pub(super) fn lap(&mut self) -> Duration {
        let now = Instant::now();
        now - std::mem::replace(&mut self.0, now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_breakdown_gives_each_stage_its_share_and_drops_the_small_ones() {
        let ms = Duration::from_millis;
        let t = StageTimes {
            steps: 8,
            sorts: 2,
            sort: ms(10),
            interaction: ms(750),
            wall_fits: ms(238),
            eos: ms(2),
            ..StageTimes::default()
        };
        assert_eq!(t.rates(), ms(990));
        assert_eq!(
            t.breakdown(),
            "sort 1.0%, wall_fits 23.8%, interaction 75.0%, 0.250 sorts per step"
        );
    }
}
