//! Time of day (1/128 s since midnight UTC, as CAT048 I140, CAT034 I030 and CAT062 I070
//! carry it) to full UTC timestamps in nanoseconds since the Unix epoch.
//!
//! A time of day says nothing about the date, so it is resolved against a reference:
//! a packet's capture time ([`resolve_near`]), or a running resolver that starts from a
//! reference date/time and follows the data across midnight ([`TimeOfDayResolver`]).
//! Leap seconds are ignored, as in Unix time.

use crate::common::TimeOfDay;

/// Nanoseconds in a day.
pub const NS_PER_DAY: i64 = 86_400 * 1_000_000_000;

/// Why a time of day could not be resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TimeError {
    /// The raw value is 24 h or more.
    #[error("time of day {raw}/128 s is not below 24 h")]
    InvalidTimeOfDay { raw: u32 },
    /// The result does not fit an i64 of nanoseconds since 1970.
    #[error("resolved time is outside the representable range")]
    OutOfRange,
}

fn check(tod: TimeOfDay) -> Result<i64, TimeError> {
    if !tod.is_valid() {
        return Err(TimeError::InvalidTimeOfDay { raw: tod.0 });
    }
    Ok(tod.nanos() as i64)
}

/// The UTC time with time of day `tod` that is nearest to `around_utc_ns` (within ±12 h):
/// the right choice when each record comes with a capture timestamp.
pub fn resolve_near(tod: TimeOfDay, around_utc_ns: i64) -> Result<i64, TimeError> {
    let t = check(tod)?;
    let day = around_utc_ns.div_euclid(NS_PER_DAY);
    let mut best: Option<i64> = None;
    for d in [day - 1, day, day + 1] {
        let Some(c) = d.checked_mul(NS_PER_DAY).and_then(|x| x.checked_add(t)) else {
            continue;
        };
        let better = match best {
            None => true,
            Some(b) => c.abs_diff(around_utc_ns) < b.abs_diff(around_utc_ns),
        };
        if better {
            best = Some(c);
        }
    }
    best.ok_or(TimeError::OutOfRange)
}

/// Midnight UTC of a calendar date (proleptic Gregorian), in ns since the Unix epoch;
/// `None` for an invalid date.
pub fn utc_midnight_ns(year: i32, month: u32, day: u32) -> Option<i64> {
    if !(1..=12).contains(&month) || day == 0 {
        return None;
    }
    let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    let dim = [
        31,
        if leap { 29 } else { 28 },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    if day > dim[month as usize - 1] {
        return None;
    }
    // Days from civil (H. Hinnant's algorithm).
    let y = i64::from(year) - i64::from(month <= 2);
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    days.checked_mul(NS_PER_DAY)
}

/// Resolves a stream of times of day (one radar's records, in order) to UTC, following
/// the day across midnight: each time of day is placed on the day that puts it nearest
/// to the latest time resolved so far, so 23:59:59 followed by 00:00:01 moves to the next
/// day, and a late 23:59:58 after that stays on the day before (without moving the
/// resolver back). A gap of more than 12 h in the data cannot be told from a step back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimeOfDayResolver {
    /// Latest resolved time, or the reference before the first record.
    latest_ns: i64,
    /// Before the first record: place it on the day starting at `latest_ns` (a date given)
    /// rather than nearest to it (a time given).
    on_day: bool,
    started: bool,
}

impl TimeOfDayResolver {
    /// Starts from a reference time near the first record (e.g. the first packet's
    /// capture time): the first record is placed within ±12 h of it.
    pub fn near(reference_utc_ns: i64) -> Self {
        TimeOfDayResolver {
            latest_ns: reference_utc_ns,
            on_day: false,
            started: false,
        }
    }

    /// Starts from a date: the first record is placed on the day that begins at
    /// `midnight_utc_ns` (see [`utc_midnight_ns`]).
    pub fn on_day(midnight_utc_ns: i64) -> Self {
        TimeOfDayResolver {
            latest_ns: midnight_utc_ns,
            on_day: true,
            started: false,
        }
    }

    /// Starts on a calendar date; `None` for an invalid date.
    pub fn on_date(year: i32, month: u32, day: u32) -> Option<Self> {
        utc_midnight_ns(year, month, day).map(Self::on_day)
    }

    /// The latest time resolved so far (the reference before the first record).
    pub fn latest_ns(&self) -> i64 {
        self.latest_ns
    }

    /// Resolves the next time of day and moves the resolver on.
    pub fn resolve(&mut self, tod: TimeOfDay) -> Result<i64, TimeError> {
        let t = if !self.started && self.on_day {
            self.latest_ns
                .checked_add(check(tod)?)
                .ok_or(TimeError::OutOfRange)?
        } else {
            resolve_near(tod, self.latest_ns)?
        };
        if !self.started || t > self.latest_ns {
            self.latest_ns = t;
        }
        self.started = true;
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn tod(s: f64) -> TimeOfDay {
        TimeOfDay::from_seconds(s).unwrap()
    }

    #[test]
    fn dates() {
        assert_eq!(utc_midnight_ns(1970, 1, 1), Some(0));
        assert_eq!(utc_midnight_ns(2013, 5, 30), Some(1_369_872_000 * S));
        assert_eq!(utc_midnight_ns(2024, 2, 29), Some(1_709_164_800 * S));
        assert_eq!(utc_midnight_ns(2023, 2, 29), None);
        assert_eq!(utc_midnight_ns(1969, 12, 31), Some(-NS_PER_DAY));
    }

    #[test]
    fn near_picks_the_closest_day() {
        let midnight = utc_midnight_ns(2024, 1, 2).unwrap();
        // Packet at 00:00:02, record stamped 23:59:59 the day before.
        let t = resolve_near(tod(86_399.0), midnight + 2 * S).unwrap();
        assert_eq!(t, midnight - S);
        let t = resolve_near(tod(1.5), midnight - S).unwrap();
        assert_eq!(t, midnight + 3 * S / 2);
        assert!(resolve_near(TimeOfDay(86_400 * 128), midnight).is_err());
    }

    #[test]
    fn resolver_crosses_midnight_and_keeps_late_records() {
        let mut r = TimeOfDayResolver::on_date(2024, 12, 31).unwrap();
        let d = utc_midnight_ns(2024, 12, 31).unwrap();
        assert_eq!(r.resolve(tod(86_398.0)).unwrap(), d + 86_398 * S);
        assert_eq!(r.resolve(tod(86_399.5)).unwrap(), d + 86_399 * S + S / 2);
        assert_eq!(r.resolve(tod(0.5)).unwrap(), d + NS_PER_DAY + S / 2);
        // A late record from before midnight stays on the old day.
        assert_eq!(r.resolve(tod(86_399.0)).unwrap(), d + 86_399 * S);
        assert_eq!(r.latest_ns(), d + NS_PER_DAY + S / 2);
        assert_eq!(r.resolve(tod(3600.0)).unwrap(), d + NS_PER_DAY + 3600 * S);
        // Next midnight too (steps under 12 h).
        assert_eq!(
            r.resolve(tod(40_000.0)).unwrap(),
            d + NS_PER_DAY + 40_000 * S
        );
        assert_eq!(
            r.resolve(tod(80_000.0)).unwrap(),
            d + NS_PER_DAY + 80_000 * S
        );
        assert_eq!(r.resolve(tod(10.0)).unwrap(), d + 2 * NS_PER_DAY + 10 * S);
    }

    #[test]
    fn on_day_places_the_first_record_on_that_date() {
        // A recording of date D starting just before midnight: with a date reference the
        // first record is on D, not on D - 1.
        let d = utc_midnight_ns(2024, 6, 1).unwrap();
        let mut r = TimeOfDayResolver::on_day(d);
        assert_eq!(r.resolve(tod(86_390.0)).unwrap(), d + 86_390 * S);
        let mut n = TimeOfDayResolver::near(d);
        assert_eq!(n.resolve(tod(86_390.0)).unwrap(), d - 10 * S);
    }
}
