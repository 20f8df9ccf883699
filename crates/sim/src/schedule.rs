//! The true traffic mode over time, as the loop reads it: `alpha(t)` is the mode of the last
//! change at or before `t` (the initial mode before the first change). Built once from
//! `[schedule]`; the loop's times only increase, so a cursor makes each read O(1).

use crate::scenario::ScheduleSettings;

/// `alpha(t)` with a cursor over the sorted changes.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSchedule {
    initial: u32,
    changes: Vec<(f64, u32)>,
    next: usize,
    current: u32,
}

impl ModeSchedule {
    /// The schedule of validated settings (changes strictly increasing in time).
    pub fn new(s: &ScheduleSettings) -> Self {
        Self {
            initial: s.initial_mode,
            changes: s.changes.iter().map(|c| (c.t, c.mode)).collect(),
            next: 0,
            current: s.initial_mode,
        }
    }

    /// `alpha(t)` for `t` not below the previous call's (the cursor only moves forward).
    pub fn mode_at(&mut self, t: f64) -> u32 {
        while let Some(&(tc, m)) = self.changes.get(self.next)
            && tc <= t
        {
            self.current = m;
            self.next += 1;
        }
        self.current
    }

    /// `alpha(t)` for any `t` (no cursor).
    pub fn mode_at_any(&self, t: f64) -> u32 {
        self.changes
            .iter()
            .take_while(|c| c.0 <= t)
            .last()
            .map_or(self.initial, |c| c.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::ModeChange;

    #[test]
    fn cursor_agrees_with_the_definition() {
        let s = ScheduleSettings {
            initial_mode: 2,
            changes: vec![
                ModeChange { t: 10.0, mode: 1 },
                ModeChange { t: 20.0, mode: 3 },
            ],
        };
        let mut m = ModeSchedule::new(&s);
        for k in 0..300 {
            let t = k as f64 * 0.1;
            assert_eq!(m.mode_at(t), s.mode_at(t), "t = {t}");
            assert_eq!(m.mode_at_any(t), s.mode_at(t));
        }
    }
}
