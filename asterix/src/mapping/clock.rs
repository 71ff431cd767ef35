//! UTC nanoseconds → ASTERIX time of day.

use crate::time::NS_PER_DAY;
use crate::{TimeOfDay, TOD_LSB_NS};

/// The time of day (1/128 s since midnight UTC) nearest to `utc_ns`. A time within half an
/// LSB of the next midnight becomes 00:00:00 (of the next day, which the receiver's
/// [`TimeOfDayResolver`](crate::TimeOfDayResolver) places correctly). Monotonic within a
/// day, so the order of times survives the rounding.
pub fn time_of_day_from_utc_ns(utc_ns: i64) -> TimeOfDay {
    let lsb = TOD_LSB_NS as i64;
    let of_day = utc_ns.rem_euclid(NS_PER_DAY);
    // lsb is even: half of it is exact; ties round up.
    let raw = (of_day + lsb / 2) / lsb;
    let raw = if raw >= NS_PER_DAY / lsb { 0 } else { raw };
    TimeOfDay(raw as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::utc_midnight_ns;

    #[test]
    fn rounds_to_the_nearest_lsb_and_wraps_at_midnight() {
        let d = utc_midnight_ns(2026, 6, 1).unwrap_or(0);
        assert_eq!(time_of_day_from_utc_ns(d), TimeOfDay(0));
        assert_eq!(time_of_day_from_utc_ns(d + 3_906_249), TimeOfDay(0));
        assert_eq!(time_of_day_from_utc_ns(d + 3_906_250), TimeOfDay(1));
        assert_eq!(time_of_day_from_utc_ns(d + 1_000_000_000), TimeOfDay(128));
        assert_eq!(time_of_day_from_utc_ns(d - 1), TimeOfDay(0));
        assert_eq!(
            time_of_day_from_utc_ns(d - 4_000_000),
            TimeOfDay(TimeOfDay::MAX_VALID_RAW)
        );
        // Before 1970 too (rem_euclid).
        assert_eq!(
            time_of_day_from_utc_ns(-NS_PER_DAY + 128 * 7_812_500),
            TimeOfDay(128)
        );
    }
}
