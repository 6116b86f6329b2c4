//! Message time stamps: seconds and nanoseconds as ROS sends them (ROS 1 `time`:
//! `secs: u32, nsecs: u32`; ROS 2 `builtin_interfaces/Time`: `sec: i32, nanosec: u32`).
//!
//! Kept as integers: the order test and the interval of the difference quotient (3.46) are
//! exact in nanoseconds, whereas an epoch time in `f64` seconds (about 1.7e9 s) resolves only
//! about 0.24 µs and would round every interval.

use core::fmt;

const NANOS_PER_SEC: i64 = 1_000_000_000;

/// A time stamp `sec + nsec * 1e-9` with `0 <= nsec < 1e9` (checked by [`Stamp::new`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Stamp {
    sec: i64,
    nsec: u32,
}

/// A stamp whose nanoseconds are not below one second.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidStamp {
    /// Seconds as sent.
    pub sec: i64,
    /// Nanoseconds as sent (`>= 1e9`).
    pub nsec: u32,
}

impl fmt::Display for InvalidStamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "stamp {}.{} has nanoseconds >= 1e9", self.sec, self.nsec)
    }
}

impl std::error::Error for InvalidStamp {}

impl Stamp {
    /// The stamp `sec + nsec * 1e-9`; refused if `nsec >= 1e9` (a malformed message: ROS
    /// normalises stamps) or if `sec` is beyond +-9.2e9 s (not representable in nanoseconds).
    pub fn new(sec: i64, nsec: u32) -> Result<Self, InvalidStamp> {
        if i64::from(nsec) >= NANOS_PER_SEC || sec.checked_mul(NANOS_PER_SEC).is_none() {
            return Err(InvalidStamp { sec, nsec });
        }
        Ok(Self { sec, nsec })
    }

    /// The stamp of `nanos` nanoseconds since the epoch.
    pub fn from_nanos(nanos: i64) -> Self {
        Self {
            sec: nanos.div_euclid(NANOS_PER_SEC),
            // In [0, 1e9) by div_euclid.
            nsec: nanos.rem_euclid(NANOS_PER_SEC) as u32,
        }
    }

    /// The current wall-clock time (what `ros::Time::now()` gives without simulated time).
    pub fn now() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self {
            sec: i64::try_from(d.as_secs()).unwrap_or(i64::MAX / NANOS_PER_SEC),
            nsec: d.subsec_nanos(),
        }
    }

    /// Whole seconds.
    pub fn sec(self) -> i64 {
        self.sec
    }

    /// Nanoseconds within the second, `< 1e9`.
    pub fn nsec(self) -> u32 {
        self.nsec
    }

    /// Nanoseconds since the epoch (exact: `sec` is bounded by [`Stamp::new`]).
    pub fn as_nanos(self) -> i64 {
        self.sec * NANOS_PER_SEC + i64::from(self.nsec)
    }

    /// `self - earlier` in seconds, from the exact nanosecond difference.
    pub fn seconds_since(self, earlier: Stamp) -> f64 {
        (self.as_nanos() - earlier.as_nanos()) as f64 * 1e-9
    }

    /// The zero stamp, which publishers send when they set none (`rostopic pub` without
    /// `-s ... stamp: now`).
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nsec == 0
    }
}

impl fmt::Display for Stamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:09}", self.sec, self.nsec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_by_seconds_then_nanoseconds() {
        let a = Stamp::new(10, 999_999_999).unwrap();
        let b = Stamp::new(11, 0).unwrap();
        assert!(a < b);
        assert_eq!(b.seconds_since(a), 1e-9);
        assert_eq!(
            Stamp::new(11, 5).unwrap().cmp(&b),
            core::cmp::Ordering::Greater
        );
    }

    #[test]
    fn nanoseconds_of_a_second_or_more_are_refused() {
        assert!(Stamp::new(1, 1_000_000_000).is_err());
        assert!(Stamp::new(i64::MAX, 0).is_err());
        assert!(Stamp::new(1, 999_999_999).is_ok());
    }

    #[test]
    fn intervals_are_exact_at_epoch_times() {
        // 1.7e9 s: in f64 seconds the 4.166667 ms of a 240 Hz sample would be rounded.
        let a = Stamp::new(1_700_000_000, 995_833_333).unwrap();
        let b = Stamp::new(1_700_000_001, 0).unwrap();
        assert_eq!(b.as_nanos() - a.as_nanos(), 4_166_667);
        assert!((b.seconds_since(a) - 4.166_667e-3).abs() < 1e-15);
    }

    #[test]
    fn from_nanos_round_trips_and_normalises_negative_times() {
        let s = Stamp::from_nanos(-1_700_000_000);
        assert_eq!((s.sec(), s.nsec()), (-2, 300_000_000));
        assert_eq!(s.as_nanos(), -1_700_000_000);
        assert_eq!(Stamp::from_nanos(5_000_000_007).to_string(), "5.000000007");
    }
}
