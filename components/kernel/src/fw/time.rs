//! Time: the time tag carried by every event, telemetry value and packet, and the clocks
//! that produce it (a simulated clock stepped by the sim, a wall clock for real time).

use serde::{Deserialize, Serialize};

/// Which clock a [`Time`] was read from; times of different bases are not comparable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[repr(u8)]
pub enum TimeBase {
    /// No time yet (before the clock started).
    #[default]
    None = 0,
    /// Simulated time, stepped by the simulator: deterministic.
    Sim = 1,
    /// Wall-clock time (a monotonic clock since process start).
    Wall = 2,
}

/// A time tag: whole seconds plus microseconds, and the base it is counted in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct Time {
    /// The clock this time was read from.
    pub base: TimeBase,
    /// Whole seconds.
    pub seconds: u32,
    /// Microseconds within the second, `0..1_000_000`.
    pub micros: u32,
}

impl Time {
    /// The zero time of a base.
    pub const fn zero(base: TimeBase) -> Self {
        Self {
            base,
            seconds: 0,
            micros: 0,
        }
    }

    /// A time from a count of microseconds since the base's epoch.
    pub const fn from_micros(base: TimeBase, us: u64) -> Self {
        let s = us / 1_000_000;
        // Saturates past 2^32 s (136 years); the remainder is below 10^6.
        #[allow(clippy::cast_possible_truncation)]
        Self {
            base,
            seconds: if s > u32::MAX as u64 {
                u32::MAX
            } else {
                s as u32
            },
            micros: (us % 1_000_000) as u32,
        }
    }

    /// This time as microseconds since the base's epoch.
    pub const fn as_micros(&self) -> u64 {
        self.seconds as u64 * 1_000_000 + self.micros as u64
    }

    /// This time as seconds (floating point, for telemetry and plots).
    pub fn as_secs_f64(&self) -> f64 {
        self.seconds as f64 + self.micros as f64 * 1e-6
    }

    /// This time advanced by `us` microseconds (saturating at the end of the range).
    pub const fn add_micros(&self, us: u64) -> Self {
        Self::from_micros(self.base, self.as_micros().saturating_add(us))
    }
}

/// A source of time tags.
pub trait Clock {
    /// The current time.
    fn now(&self) -> Time;
}

/// A clock stepped explicitly (by the simulator or a test): every run is reproducible.
#[derive(Clone, Debug, Default)]
pub struct SimClock {
    us: u64,
}

impl SimClock {
    /// A simulated clock at zero.
    pub const fn new() -> Self {
        Self { us: 0 }
    }

    /// Advances the clock by `us` microseconds.
    pub fn step(&mut self, us: u64) {
        self.us = self.us.saturating_add(us);
    }

    /// Sets the clock to an absolute time in microseconds.
    pub fn set_micros(&mut self, us: u64) {
        self.us = us;
    }
}

impl Clock for SimClock {
    fn now(&self) -> Time {
        Time::from_micros(TimeBase::Sim, self.us)
    }
}

/// A monotonic wall clock, counted from its creation.
#[cfg(feature = "std")]
#[derive(Clone, Debug)]
pub struct WallClock {
    start: std::time::Instant,
}

#[cfg(feature = "std")]
impl WallClock {
    /// A wall clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            start: std::time::Instant::now(),
        }
    }

    /// The instant of this clock's epoch.
    pub fn epoch(&self) -> std::time::Instant {
        self.start
    }
}

#[cfg(feature = "std")]
impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(feature = "std")]
impl Clock for WallClock {
    fn now(&self) -> Time {
        let us = self.start.elapsed().as_micros();
        Time::from_micros(TimeBase::Wall, u64::try_from(us).unwrap_or(u64::MAX))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn micros_round_trip_and_carry() {
        let t = Time::from_micros(TimeBase::Sim, 3_999_999);
        assert_eq!((t.seconds, t.micros), (3, 999_999));
        let u = t.add_micros(1);
        assert_eq!((u.seconds, u.micros), (4, 0));
        assert_eq!(u.as_micros(), 4_000_000);
    }

    #[test]
    fn sim_clock_steps_deterministically() {
        let mut c = SimClock::new();
        c.step(1000);
        c.step(500);
        assert_eq!(
            c.now(),
            Time {
                base: TimeBase::Sim,
                seconds: 0,
                micros: 1500
            }
        );
    }
}
