//! Comparing times built on a fixed clock (`k dt`, or repeated `t += dt`) with event times
//! (`210.0 + 40.0`): they differ by round-off only, and one tolerance absorbs it everywhere
//! (the supervisor, the channel, the decision rules, the run's metrics).

/// Tolerance used when comparing two times near `t` \[s\]: `1e-9 max(1, |t|)`, far below any
/// sensible step (`dt >= 1e-6 s`).
pub fn time_eps(t: f64) -> f64 {
    1e-9 * t.abs().max(1.0)
}

/// `t >= event` up to [`time_eps`]: the event has happened by `t`.
pub fn time_reached(t: f64, event: f64) -> bool {
    t >= event - time_eps(event)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_off_counts_as_reached_and_a_step_early_does_not() {
        let dt = 0.1;
        let t: f64 = (0..2500).map(|_| dt).sum(); // 250 up to accumulated round-off
        assert!((t - 250.0).abs() > 0.0 && (t - 250.0).abs() < 1e-9);
        assert!(time_reached(t, 250.0));
        assert!(!time_reached(250.0 - 1e-6, 250.0));
        assert!(time_reached(0.0, 0.0));
    }
}
