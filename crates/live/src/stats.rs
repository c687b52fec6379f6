//! What a live session counts and measures: packets by fate, the sender's timing, the
//! latency from a packet's arrival to the physics step that applied it, and how late the
//! physics steps ran against their schedule.

use std::collections::BTreeMap;

use serde::Serialize;

/// Percentiles of a sample, in milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Percentiles {
    pub count: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl Percentiles {
    /// From a sample in seconds (nearest-rank percentiles, as [`cueing::metrics::Percentiles`]).
    pub fn of_seconds(sample: &[f64]) -> Self {
        let p = cueing::metrics::Percentiles::of(sample).scaled(1e3);
        Percentiles {
            count: sample.len(),
            p50_ms: p.median,
            p99_ms: p.p99,
            max_ms: p.max,
        }
    }
}

/// Packet statistics of a session.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PacketStats {
    /// The physics loop's scheduler: `normal` unless real-time priority was asked for.
    pub scheduling: String,
    /// Datagrams received, of every kind.
    pub received: usize,
    /// Valid commands whose sequence number was new.
    pub commands: usize,
    /// Commands the setpoint generator took (a real-time loop takes the newest at each step).
    pub applied: usize,
    /// Valid commands replaced by a newer one before a physics step took them.
    pub superseded: usize,
    /// Valid commands with a sequence number at or below the newest one seen: dropped.
    pub reordered_or_duplicate: usize,
    /// Sequence numbers skipped between consecutive new commands (lost on the way).
    pub missing: u64,
    /// Applied commands that arrived more than a tick later than the sender's own clock says
    /// they should (against the session's earliest arrival relative to that clock).
    pub late: usize,
    /// Datagrams from another address than the session's sender (the first one whose
    /// packet decoded): ignored.
    pub foreign: usize,
    /// Datagrams dropped unread because the loop was that far behind a flood.
    pub overflow: usize,
    /// Commands received after the watchdog stop: ignored (the stop latches).
    pub ignored_after_stop: usize,
    /// Datagrams dropped as malformed, by reason (see [`crate::packet::Malformed::category`]).
    pub malformed: BTreeMap<String, usize>,
    /// The first malformed datagram's reason, as a person reads it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_malformed: Option<String>,
    /// State replies sent, and replies the socket refused.
    pub replies: usize,
    pub reply_errors: usize,
    /// Arrival of a command to the start of the physics step that applied it.
    pub latency: Percentiles,
    /// Start of each physics step after its scheduled time (real-time sessions).
    pub lateness: Percentiles,
    /// Physics steps that started more than a step late.
    pub overruns: usize,
    /// Wall-clock time of each physics step's work (packets, servos, physics, monitor,
    /// reply): what the schedule has to fit in (real-time sessions).
    pub step_work: Percentiles,
    /// Vehicle mode in real time: from a tick's start to the physics step that applied the
    /// MCA's command for it (its solve, on a thread of its own).
    pub mca_delay: Percentiles,
    /// Largest distance between the position a command said the setpoint should be at and
    /// the setpoint generator's own, m or rad (over all DOFs).
    pub max_setpoint_drift: f64,
}

impl PacketStats {
    pub(crate) fn malformed(&mut self, reason: &crate::packet::Malformed) {
        *self
            .malformed
            .entry(reason.category().to_string())
            .or_insert(0) += 1;
        if self.first_malformed.is_none() {
            self.first_malformed = Some(reason.to_string());
        }
    }

    /// Datagrams dropped for any reason.
    pub fn dropped(&self) -> usize {
        self.malformed.values().sum::<usize>()
            + self.reordered_or_duplicate
            + self.ignored_after_stop
    }
}

/// How many of the commands were late: arrival − sender time more than `tick_s` beyond the
/// smallest such offset of the session (the clocks' offset plus the fastest delivery).
pub(crate) fn count_late(offsets_s: &[f64], tick_s: f64) -> usize {
    let Some(base) = offsets_s.iter().copied().reduce(f64::min) else {
        return 0;
    };
    offsets_s.iter().filter(|o| **o - base > tick_s).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank_in_milliseconds() {
        let sample: Vec<f64> = (1..=100).map(|i| i as f64 * 1e-3).collect();
        let p = Percentiles::of_seconds(&sample);
        assert_eq!(p.count, 100);
        assert!((p.p50_ms - 50.0).abs() < 1e-9);
        assert!((p.p99_ms - 99.0).abs() < 1e-9);
        assert!((p.max_ms - 100.0).abs() < 1e-9);
        assert_eq!(Percentiles::of_seconds(&[]), Percentiles::default());
    }

    #[test]
    fn late_counts_offsets_beyond_a_tick_over_the_earliest() {
        // clocks 5 s apart, one packet held up 15 ms, one 9 ms
        let offsets = [5.000, 5.001, 5.015, 5.009, 5.0005];
        assert_eq!(count_late(&offsets, 0.01), 1);
        assert_eq!(count_late(&[], 0.01), 0);
    }
}
