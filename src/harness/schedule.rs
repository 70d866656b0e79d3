//! When things happen in a training loop, in frames (frames = action_repeat ×
//! agent steps, the course's unit).

/// The run's budget: train until `total_steps` agent steps.
#[derive(Debug, Clone, Copy)]
pub struct Until {
    pub repeat: u64,
    pub total_steps: u64,
}

impl Until {
    /// `num_train_frames` frames at `action_repeat` frames per agent step.
    pub fn frames(num_train_frames: u64, action_repeat: usize) -> Self {
        let repeat = action_repeat.max(1) as u64;
        Until { repeat, total_steps: num_train_frames / repeat }
    }

    /// The frame count at agent step `step`.
    pub fn frame(&self, step: u64) -> u64 {
        step * self.repeat
    }
}

/// An event every `period` frames.
#[derive(Debug, Clone, Copy)]
pub struct Every(u64);

impl Every {
    /// A period of 0 is read as 1.
    pub fn new(period: u64) -> Self {
        Every(period.max(1))
    }

    /// `frame` is a multiple of the period.
    pub fn at(self, frame: u64) -> bool {
        frame.is_multiple_of(self.0)
    }

    /// A multiple of the period lies in `(before, after]`: the event falls
    /// within a step that advanced the count from `before` to `after`.
    pub fn crossed(self, before: u64, after: u64) -> bool {
        after / self.0 > before / self.0
    }

    /// The first frame due a period after an event at `frame`.
    pub fn after(self, frame: u64) -> u64 {
        frame + self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_is_the_modulo_rule() {
        // The off-policy learner row: `next % p < repeat` for next = frame + repeat.
        for p in 1..12u64 {
            for repeat in 1..5u64 {
                for next in repeat..80 {
                    assert_eq!(
                        Every::new(p).crossed(next - repeat, next),
                        next % p < repeat,
                        "p {p} r {repeat} n {next}"
                    );
                }
            }
        }
        assert!(Every::new(0).at(7));
        assert_eq!(Until::frames(1001, 2).total_steps, 500);
    }
}
