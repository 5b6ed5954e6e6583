//! How simulated time relates to wall-clock time in the `neuronav-sim` shell.
//!
//! The simulation itself only knows its own time (a step counter times `dt`). This module
//! decides how many steps the runner should take given how much wall time has passed:
//! real time (the default, what external MAVLink clients expect), accelerated by a constant
//! factor, or as fast as the CPU allows. [`Pacer`] is pure: wall time is an argument, so it
//! is tested without sleeping. It is not a timer and does no I/O.

use std::fmt;
use std::str::FromStr;

/// How the runner paces simulated time against the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ClockMode {
    /// One simulated second per wall-clock second.
    #[default]
    RealTime,
    /// `factor` simulated seconds per wall-clock second (`factor > 0`, finite).
    Accelerated(f64),
    /// Step as fast as possible; input and streams are still served between step batches.
    AsFastAsPossible,
}

/// Error for an unparsable or out-of-range clock mode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid clock mode {input:?}: expected \"realtime\", \"accelerated:N\" (N > 0) or \"afap\"")]
pub struct ClockModeError {
    pub input: String,
}

impl ClockMode {
    /// Simulated seconds per wall second; `None` for as-fast-as-possible.
    pub fn factor(self) -> Option<f64> {
        match self {
            ClockMode::RealTime => Some(1.0),
            ClockMode::Accelerated(f) => Some(f),
            ClockMode::AsFastAsPossible => None,
        }
    }

    /// Checks the acceleration factor.
    pub fn validate(self) -> Result<(), ClockModeError> {
        match self {
            ClockMode::Accelerated(f) if !(f.is_finite() && f > 0.0) => {
                Err(ClockModeError { input: self.to_string() })
            }
            _ => Ok(()),
        }
    }
}

impl fmt::Display for ClockMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClockMode::RealTime => f.write_str("realtime"),
            ClockMode::Accelerated(x) => write!(f, "accelerated:{x}"),
            ClockMode::AsFastAsPossible => f.write_str("afap"),
        }
    }
}

impl FromStr for ClockMode {
    type Err = ClockModeError;

    /// Parses `realtime`, `accelerated:N` (also `xN`) or `afap`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || ClockModeError { input: s.to_owned() };
        let t = s.trim().to_ascii_lowercase();
        let mode = match t.as_str() {
            "realtime" | "real-time" | "real_time" => ClockMode::RealTime,
            "afap" | "as-fast-as-possible" | "as_fast_as_possible" => ClockMode::AsFastAsPossible,
            _ => {
                let n = t.strip_prefix("accelerated:").or_else(|| t.strip_prefix('x')).ok_or_else(err)?;
                ClockMode::Accelerated(n.trim().parse::<f64>().map_err(|_| err())?)
            }
        };
        mode.validate().map_err(|_| err())?;
        Ok(mode)
    }
}

impl serde::Serialize for ClockMode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for ClockMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// Decides how many fixed steps are due, given elapsed wall time.
///
/// In paced modes the target simulated time is `sim_start + factor × wall_elapsed`; when the
/// simulation falls behind by more than `max_lag_s` (a slow machine, a debugger pause) the
/// pacer gives up on catching up and re-anchors, counting the slip, instead of spinning.
#[derive(Debug, Clone)]
pub struct Pacer {
    mode: ClockMode,
    max_lag_s: f64,
    batch_steps: u64,
    anchor_wall_s: f64,
    anchor_sim_s: f64,
    slips: u64,
}

impl Pacer {
    /// `batch_steps` is how many steps as-fast-as-possible mode takes between I/O turns.
    pub fn new(mode: ClockMode, sim_time_s: f64, max_lag_s: f64, batch_steps: u64) -> Self {
        Self {
            mode,
            max_lag_s,
            batch_steps: batch_steps.max(1),
            anchor_wall_s: 0.0,
            anchor_sim_s: sim_time_s,
            slips: 0,
        }
    }

    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// Number of times the pacer had to give up catching up.
    pub fn slips(&self) -> u64 {
        self.slips
    }

    /// Steps to take now. `wall_s` is wall time since the pacer started; `sim_time_s` the
    /// simulation's current time; `dt_s` its fixed step.
    pub fn steps_due(&mut self, wall_s: f64, sim_time_s: f64, dt_s: f64) -> u64 {
        let Some(factor) = self.mode.factor() else {
            return self.batch_steps;
        };
        let target = self.anchor_sim_s + factor * (wall_s - self.anchor_wall_s);
        let behind = target - sim_time_s;
        if behind > self.max_lag_s * factor {
            self.slips += 1;
            self.anchor_wall_s = wall_s;
            self.anchor_sim_s = sim_time_s;
            return 0;
        }
        if behind <= 0.0 {
            return 0;
        }
        // Half-step tolerance so floating error never leaves a due step waiting a whole tick.
        ((behind / dt_s) + 0.5).floor() as u64
    }

    /// Wall time at which simulated time `sim_time_s` is due; `None` when not paced.
    pub fn wall_time_for(&self, sim_time_s: f64) -> Option<f64> {
        let factor = self.mode.factor()?;
        Some(self.anchor_wall_s + (sim_time_s - self.anchor_sim_s) / factor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_mode_and_rejects_nonsense() {
        assert_eq!("realtime".parse::<ClockMode>().unwrap(), ClockMode::RealTime);
        assert_eq!("afap".parse::<ClockMode>().unwrap(), ClockMode::AsFastAsPossible);
        assert_eq!("accelerated:4".parse::<ClockMode>().unwrap(), ClockMode::Accelerated(4.0));
        assert_eq!("x2.5".parse::<ClockMode>().unwrap(), ClockMode::Accelerated(2.5));
        for bad in ["", "fast", "accelerated:", "accelerated:0", "accelerated:-1", "accelerated:nan", "xinf"]
        {
            assert!(bad.parse::<ClockMode>().is_err(), "{bad:?} accepted");
        }
        for m in [ClockMode::RealTime, ClockMode::Accelerated(3.0), ClockMode::AsFastAsPossible] {
            assert_eq!(m.to_string().parse::<ClockMode>().unwrap(), m);
        }
    }

    #[test]
    fn real_time_pacing_keeps_sim_time_on_wall_time() {
        let dt = 0.001;
        let mut p = Pacer::new(ClockMode::RealTime, 0.0, 0.25, 100);
        let mut sim = 0.0;
        let mut steps = 0;
        for tick in 1..=1000 {
            let wall = tick as f64 * 0.004;
            let n = p.steps_due(wall, sim, dt);
            steps += n;
            sim = steps as f64 * dt;
            assert!((sim - wall).abs() <= dt, "sim {sim} wall {wall}");
        }
        assert_eq!(steps, 4000);
        assert_eq!(p.slips(), 0);
    }

    #[test]
    fn accelerated_pacing_scales_and_slips_are_counted() {
        let dt = 0.001;
        let mut p = Pacer::new(ClockMode::Accelerated(10.0), 0.0, 0.25, 100);
        assert_eq!(p.steps_due(0.01, 0.0, dt), 100);
        // A long stall: the pacer re-anchors instead of demanding 20 s worth of steps.
        assert_eq!(p.steps_due(2.0, 0.1, dt), 0);
        assert_eq!(p.slips(), 1);
        // From the new anchor on it paces normally again.
        assert_eq!(p.steps_due(2.001, 0.1, dt), 10);
    }

    #[test]
    fn as_fast_as_possible_returns_batches() {
        let mut p = Pacer::new(ClockMode::AsFastAsPossible, 0.0, 0.25, 500);
        assert_eq!(p.steps_due(0.0, 0.0, 0.001), 500);
        assert_eq!(p.wall_time_for(1.0), None);
    }
}
