//! The vehicle's recent states, so that ground truth can be given at an event batch's end.
//!
//! A batch is released by the first DVS render sample at or after its end, which can be
//! several physics steps later (samples are up to `1 / min_rate_hz` apart). The truth of a
//! batch is the state at the batch's end, interpolated between the two physics steps around
//! it; this keeps the steps since the oldest batch end that may still be asked for.

use std::collections::VecDeque;

use crate::camera::suite::interpolate;
use crate::vehicle::VehicleState;

/// States at increasing step times, µs.
#[derive(Debug, Default)]
pub struct VehicleHistory {
    steps: VecDeque<(u64, VehicleState)>,
}

impl VehicleHistory {
    /// Records the state at step time `t_us`; a time not after the last one replaces it.
    pub fn push(&mut self, t_us: u64, state: &VehicleState) {
        while self.steps.back().is_some_and(|&(t, _)| t >= t_us) {
            self.steps.pop_back();
        }
        self.steps.push_back((t_us, *state));
    }

    /// The state at `t_us`: interpolated between the steps around it, the first or last
    /// recorded one outside their span; `None` before anything was recorded.
    pub fn at(&self, t_us: u64) -> Option<VehicleState> {
        // First step after `t_us`.
        let i = self.steps.partition_point(|&(t, _)| t <= t_us);
        match (i.checked_sub(1).map(|j| &self.steps[j]), self.steps.get(i)) {
            (Some(&(t0, ref s0)), Some(&(t1, ref s1))) => {
                Some(interpolate(s0, s1, (t_us - t0) as f64 / (t1 - t0) as f64))
            }
            (Some((_, s)), None) | (None, Some((_, s))) => Some(*s),
            (None, None) => None,
        }
    }

    /// Forgets the steps no longer needed for times at or after `t_us` (keeps the last one
    /// at or before it).
    pub fn forget_before(&mut self, t_us: u64) {
        while self.steps.get(1).is_some_and(|&(t, _)| t <= t_us) {
            self.steps.pop_front();
        }
    }

    /// Steps held.
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.steps.len()
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;

    fn at_east(y_m: f64) -> VehicleState {
        VehicleState::at_rest(Vector3::new(0.0, y_m, -1.5))
    }

    #[test]
    fn states_are_interpolated_between_the_steps_around_the_time() {
        let mut h = VehicleHistory::default();
        assert!(h.at(5).is_none());
        for k in 0..=5u64 {
            h.push(k * 1000, &at_east(k as f64));
        }
        assert_eq!(h.at(2500).unwrap().pos_ned.y, 2.5);
        assert_eq!(h.at(3000).unwrap().pos_ned.y, 3.0);
        assert_eq!(h.at(0).unwrap().pos_ned.y, 0.0);
        assert_eq!(h.at(9000).unwrap().pos_ned.y, 5.0, "after the last step: the last state");
        h.forget_before(2500);
        assert_eq!(h.len(), 4, "2000 (the last at or before 2500), 3000, 4000, 5000");
        assert_eq!(h.at(2500).unwrap().pos_ned.y, 2.5, "still answered exactly");
        assert_eq!(h.at(100).unwrap().pos_ned.y, 2.0, "before the first kept step: the first");
        h.forget_before(u64::MAX);
        assert_eq!(h.len(), 1, "the newest step is always kept");
    }

    #[test]
    fn a_repeated_or_earlier_time_replaces_the_later_steps() {
        let mut h = VehicleHistory::default();
        h.push(1000, &at_east(1.0));
        h.push(2000, &at_east(2.0));
        h.push(2000, &at_east(7.0));
        assert_eq!(h.len(), 2);
        assert_eq!(h.at(2000).unwrap().pos_ned.y, 7.0);
        h.push(1500, &at_east(3.0));
        assert_eq!(h.len(), 2);
        assert_eq!(h.at(1250).unwrap().pos_ned.y, 2.0);
    }
}
