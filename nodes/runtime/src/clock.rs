//! The host clock every process stamps messages with.

/// Host `CLOCK_MONOTONIC` in nanoseconds: one clock for every process on the machine, so a
/// latency is a difference of two stamps taken in different processes.
pub fn now_host_ns() -> u64 {
    let ts = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Microseconds from `earlier_ns` to now (0 when `earlier_ns` lies in the future, as a foreign
/// or corrupt stamp may).
pub fn micros_since(earlier_ns: u64) -> f64 {
    now_host_ns().saturating_sub(earlier_ns) as f64 / 1_000.0
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_clock_moves_forward() {
        let a = super::now_host_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = super::now_host_ns();
        assert!(b > a + 1_000_000, "{a} -> {b}");
        assert_eq!(super::micros_since(u64::MAX), 0.0);
    }
}
