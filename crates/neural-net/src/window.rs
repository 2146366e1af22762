//! The force estimator's input: the last [`HISTORY`] states at 50 Hz.

use std::collections::VecDeque;

use crate::cnn::HISTORY;
use crate::observation::STATE_LEN;

/// The last `HISTORY` states, oldest first.
#[derive(Debug, Clone, Default)]
pub struct StateWindow {
    states: VecDeque<[f32; STATE_LEN]>,
}

impl StateWindow {
    pub fn push(&mut self, s: [f32; STATE_LEN]) {
        if self.states.len() == HISTORY {
            self.states.pop_front();
        }
        self.states.push_back(s);
    }

    pub fn is_full(&self) -> bool {
        self.states.len() == HISTORY
    }

    pub fn clear(&mut self) {
        self.states.clear();
    }

    /// The window, oldest first, once full.
    pub fn window(&self) -> Option<[[f32; STATE_LEN]; HISTORY]> {
        self.is_full()
            .then(|| core::array::from_fn(|i| self.states[i]))
    }
}
