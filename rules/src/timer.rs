//! Timers counted in steps (one step is 0.05 s of simulated time).

/// One timer's dynamic state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct TimerState {
    /// The step at which it expires, while it runs.
    pub expires_at: Option<u32>,
    /// Whether it ran out (and was not started again since).
    pub expired: bool,
}

impl TimerState {
    /// Starts (or restarts) the timer at step `now` for `steps` steps: it expires at step `now + steps`.
    /// A duration of 0 expires at the next step, since a step's events are already being applied.
    pub fn start(&mut self, now: u32, steps: u32) {
        self.expires_at = Some(now.saturating_add(steps.max(1)));
        self.expired = false;
    }

    /// Stops the timer without it expiring.
    pub fn stop(&mut self) {
        self.expires_at = None;
    }

    /// Whether it runs.
    pub fn running(&self) -> bool {
        self.expires_at.is_some()
    }

    /// Steps left at step `now` (0 when it does not run).
    pub fn remaining(&self, now: u32) -> u32 {
        self.expires_at.map_or(0, |t| t.saturating_sub(now))
    }

    /// If the timer is due at step `now`, marks it expired and returns true.
    pub fn take_expiry(&mut self, now: u32) -> bool {
        match self.expires_at {
            Some(t) if t <= now => {
                self.expires_at = None;
                self.expired = true;
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expires_after_its_duration() {
        let mut t = TimerState::default();
        t.start(0, 600);
        assert!(!t.take_expiry(599));
        assert_eq!(t.remaining(599), 1);
        assert!(t.take_expiry(600));
        assert!(t.expired && !t.running());
        assert!(!t.take_expiry(601));
    }

    #[test]
    fn zero_duration_expires_next_step() {
        let mut t = TimerState::default();
        t.start(7, 0);
        assert!(!t.take_expiry(7));
        assert!(t.take_expiry(8));
    }
}
