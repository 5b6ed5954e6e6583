//! Which telemetry messages are due on a link, in simulated time.
//!
//! Each link has its own [`StreamSchedule`]: a fixed table of the messages PX4 streams
//! unprompted, each with a default interval from the run config and an override set by
//! `MAV_CMD_SET_MESSAGE_INTERVAL`. Times are simulated microseconds, so streams keep their
//! rates relative to the vehicle whatever the clock mode. No I/O, no allocation per step.

use serde::{Deserialize, Serialize};

/// The streamed messages, in the order they are emitted when due together.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    Heartbeat,
    SysStatus,
    ExtendedSysState,
    LocalPositionNed,
    GlobalPositionInt,
    Attitude,
    AttitudeQuaternion,
    GpsRawInt,
    HomePosition,
    BatteryStatus,
}

impl Stream {
    pub const ALL: [Stream; 10] = [
        Stream::Heartbeat,
        Stream::SysStatus,
        Stream::ExtendedSysState,
        Stream::LocalPositionNed,
        Stream::GlobalPositionInt,
        Stream::Attitude,
        Stream::AttitudeQuaternion,
        Stream::GpsRawInt,
        Stream::HomePosition,
        Stream::BatteryStatus,
    ];

    /// MAVLink message id.
    pub const fn message_id(self) -> u32 {
        match self {
            Stream::Heartbeat => 0,
            Stream::SysStatus => 1,
            Stream::GpsRawInt => 24,
            Stream::Attitude => 30,
            Stream::AttitudeQuaternion => 31,
            Stream::LocalPositionNed => 32,
            Stream::GlobalPositionInt => 33,
            Stream::BatteryStatus => 147,
            Stream::HomePosition => 242,
            Stream::ExtendedSysState => 245,
        }
    }

    pub fn from_message_id(id: u32) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.message_id() == id)
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Default stream rates in Hz (0 disables a stream). Defaults follow PX4's onboard/normal
/// link profiles closely enough for MAVSDK, pymavlink and MAVProxy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StreamRates {
    pub heartbeat_hz: f64,
    pub sys_status_hz: f64,
    pub extended_sys_state_hz: f64,
    pub local_position_ned_hz: f64,
    pub global_position_int_hz: f64,
    pub attitude_hz: f64,
    pub attitude_quaternion_hz: f64,
    pub gps_raw_int_hz: f64,
    pub home_position_hz: f64,
    pub battery_status_hz: f64,
}

impl Default for StreamRates {
    fn default() -> Self {
        Self {
            heartbeat_hz: 1.0,
            sys_status_hz: 1.0,
            extended_sys_state_hz: 2.0,
            local_position_ned_hz: 30.0,
            global_position_int_hz: 30.0,
            attitude_hz: 50.0,
            attitude_quaternion_hz: 50.0,
            gps_raw_int_hz: 5.0,
            home_position_hz: 0.5,
            battery_status_hz: 1.0,
        }
    }
}

/// Highest stream rate accepted, Hz (one message per physics step at 1 kHz).
pub const MAX_RATE_HZ: f64 = 1000.0;

/// Why a SET_MESSAGE_INTERVAL was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntervalError {
    /// The message is not one this autopilot streams (PX4 answers FAILED).
    NotStreamed,
    /// The HEARTBEAT may be made faster, not slower than its configured rate nor disabled:
    /// without it every client drops the vehicle. (PX4 refuses any change with FAILED; a
    /// faster HEARTBEAT is this simulator's extension, for tests that watch mode changes.)
    Heartbeat,
    /// The interval is not a number (NaN).
    BadInterval,
}

/// Longest stream interval, µs (one day): longer requests are held to it, so that the
/// schedule's µs arithmetic cannot overflow.
pub const MAX_INTERVAL_US: u64 = 86_400_000_000;

impl StreamRates {
    pub fn rate_hz(&self, s: Stream) -> f64 {
        match s {
            Stream::Heartbeat => self.heartbeat_hz,
            Stream::SysStatus => self.sys_status_hz,
            Stream::ExtendedSysState => self.extended_sys_state_hz,
            Stream::LocalPositionNed => self.local_position_ned_hz,
            Stream::GlobalPositionInt => self.global_position_int_hz,
            Stream::Attitude => self.attitude_hz,
            Stream::AttitudeQuaternion => self.attitude_quaternion_hz,
            Stream::GpsRawInt => self.gps_raw_int_hz,
            Stream::HomePosition => self.home_position_hz,
            Stream::BatteryStatus => self.battery_status_hz,
        }
    }

    /// Every rate finite and within `0..=MAX_RATE_HZ`; the heartbeat must stream.
    pub fn validate(&self) -> Result<(), String> {
        for s in Stream::ALL {
            let r = self.rate_hz(s);
            if !(r.is_finite() && (0.0..=MAX_RATE_HZ).contains(&r)) {
                return Err(format!("stream rate for {s:?} must be in 0..={MAX_RATE_HZ} Hz, got {r}"));
            }
        }
        if self.heartbeat_hz <= 0.0 {
            return Err("heartbeat_hz must be > 0: clients drop a silent autopilot".into());
        }
        Ok(())
    }
}

/// Interval in µs for a rate in Hz, `None` when disabled.
fn interval_us(rate_hz: f64) -> Option<u64> {
    (rate_hz > 0.0).then(|| (1e6 / rate_hz).round().max(1.0) as u64)
}

/// Per-link schedule of the streamed messages.
#[derive(Debug, Clone)]
pub struct StreamSchedule {
    default_us: [Option<u64>; 10],
    interval_us: [Option<u64>; 10],
    next_due_us: [u64; 10],
}

impl StreamSchedule {
    /// All streams due at `start_us` (so a client hears everything at once on connect).
    pub fn new(rates: &StreamRates, start_us: u64) -> Self {
        let mut default_us = [None; 10];
        for s in Stream::ALL {
            default_us[s.index()] = interval_us(rates.rate_hz(s));
        }
        Self { default_us, interval_us: default_us, next_due_us: [start_us; 10] }
    }

    /// `MAV_CMD_SET_MESSAGE_INTERVAL` semantics, as PX4's: a negative interval disables, `0`
    /// restores the default, `> 0` sets the interval in µs (at most [`MAX_INTERVAL_US`]); the
    /// HEARTBEAT only speeds up ([`IntervalError::Heartbeat`]).
    pub fn set_interval(
        &mut self,
        message_id: u32,
        interval_us: f32,
        now_us: u64,
    ) -> Result<(), IntervalError> {
        let Some(s) = Stream::from_message_id(message_id) else {
            return Err(IntervalError::NotStreamed);
        };
        let i = s.index();
        let new = if interval_us.is_nan() {
            return Err(IntervalError::BadInterval);
        } else if interval_us < 0.0 {
            None
        } else if interval_us == 0.0 {
            self.default_us[i]
        } else {
            // (+∞ saturates to the longest interval.)
            Some(
                (interval_us.min(MAX_INTERVAL_US as f32) as u64)
                    .clamp((1e6 / MAX_RATE_HZ) as u64, MAX_INTERVAL_US),
            )
        };
        if s == Stream::Heartbeat && (new.is_none() || new > self.default_us[i]) {
            return Err(IntervalError::Heartbeat);
        }
        self.interval_us[i] = new;
        self.next_due_us[i] = now_us;
        Ok(())
    }

    /// Current interval of a stream, µs (`None`: disabled).
    pub fn interval_of(&self, s: Stream) -> Option<u64> {
        self.interval_us[s.index()]
    }

    /// Earliest time any enabled stream is due, µs.
    pub fn next_due_us(&self) -> Option<u64> {
        Stream::ALL
            .into_iter()
            .filter(|s| self.interval_us[s.index()].is_some())
            .map(|s| self.next_due_us[s.index()])
            .min()
    }

    /// Calls `emit` for every stream due at `now_us` and schedules its next emission.
    /// A stream that fell behind (time jumped) is rescheduled from now rather than bursting.
    pub fn poll(&mut self, now_us: u64, mut emit: impl FnMut(Stream)) {
        for s in Stream::ALL {
            let i = s.index();
            let Some(iv) = self.interval_us[i] else {
                continue;
            };
            if now_us >= self.next_due_us[i] {
                emit(s);
                let next = self.next_due_us[i].saturating_add(iv);
                self.next_due_us[i] = if next <= now_us { now_us.saturating_add(iv) } else { next };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_huge_interval_is_held_to_a_day_and_does_not_wrap() {
        let mut s = StreamSchedule::new(&StreamRates::default(), 0);
        assert!(s.set_interval(30, 3.0e19, 5_000_000).is_ok());
        assert_eq!(s.interval_of(Stream::from_message_id(30).unwrap()), Some(MAX_INTERVAL_US));
        let mut sent = 0;
        for k in 0..1000u64 {
            s.poll(5_000_000 + k * 1000, |st| sent += (st.message_id() == 30) as u32);
        }
        assert_eq!(sent, 1, "once now, then not for a day");
    }

    fn count_over(sched: &mut StreamSchedule, s: Stream, end_us: u64, step_us: u64) -> usize {
        let mut n = 0;
        let mut t = 0;
        while t < end_us {
            sched.poll(t, |x| n += usize::from(x == s));
            t += step_us;
        }
        n
    }

    #[test]
    fn default_rates_are_met_in_sim_time() {
        let rates = StreamRates::default();
        let mut sched = StreamSchedule::new(&rates, 0);
        assert_eq!(count_over(&mut sched, Stream::Heartbeat, 10_000_000, 1000), 10);
        let mut sched = StreamSchedule::new(&rates, 0);
        assert_eq!(count_over(&mut sched, Stream::Attitude, 1_000_000, 1000), 50);
        let mut sched = StreamSchedule::new(&rates, 0);
        assert_eq!(count_over(&mut sched, Stream::LocalPositionNed, 1_000_000, 1000), 30);
    }

    #[test]
    fn set_message_interval_changes_disables_and_restores() {
        let mut sched = StreamSchedule::new(&StreamRates::default(), 0);
        assert!(sched.set_interval(245, 100_000.0, 0).is_ok());
        assert_eq!(sched.interval_of(Stream::ExtendedSysState), Some(100_000));
        assert_eq!(count_over(&mut sched, Stream::ExtendedSysState, 1_000_000, 1000), 10);
        assert!(sched.set_interval(245, -1.0, 0).is_ok());
        assert_eq!(count_over(&mut sched, Stream::ExtendedSysState, 1_000_000, 1000), 0);
        assert!(sched.set_interval(245, 0.0, 0).is_ok());
        assert_eq!(sched.interval_of(Stream::ExtendedSysState), Some(500_000));
        assert_eq!(sched.set_interval(9999, 1000.0, 0), Err(IntervalError::NotStreamed));
        assert_eq!(sched.set_interval(245, f32::NAN, 0), Err(IntervalError::BadInterval));
        // Any negative interval disables, as in PX4.
        assert!(sched.set_interval(245, 100_000.0, 0).is_ok());
        assert!(sched.set_interval(245, -2.0, 0).is_ok());
        assert_eq!(sched.interval_of(Stream::ExtendedSysState), None);
    }

    #[test]
    fn the_heartbeat_can_be_made_faster_but_never_slower_or_silent() {
        let mut sched = StreamSchedule::new(&StreamRates::default(), 0);
        assert_eq!(sched.set_interval(0, -1.0, 0), Err(IntervalError::Heartbeat));
        assert_eq!(sched.set_interval(0, 86_400e6, 0), Err(IntervalError::Heartbeat));
        assert_eq!(sched.set_interval(0, 2e6, 0), Err(IntervalError::Heartbeat));
        assert_eq!(sched.interval_of(Stream::Heartbeat), Some(1_000_000), "unchanged");
        assert!(sched.set_interval(0, 20_000.0, 0).is_ok());
        assert_eq!(sched.interval_of(Stream::Heartbeat), Some(20_000));
        assert!(sched.set_interval(0, 0.0, 0).is_ok());
        assert_eq!(sched.interval_of(Stream::Heartbeat), Some(1_000_000));
    }

    #[test]
    fn rates_are_validated() {
        assert!(StreamRates::default().validate().is_ok());
        let bad = StreamRates { attitude_hz: -1.0, ..StreamRates::default() };
        assert!(bad.validate().is_err());
        let silent = StreamRates { heartbeat_hz: 0.0, ..StreamRates::default() };
        assert!(silent.validate().is_err());
    }
}
