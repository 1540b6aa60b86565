//! Loader test fixture: a plugin whose learner panics in the call named by its configuration.
//!
//! The configuration text is one of `create`, `begin_episode`, `action_values`, `learn`,
//! `save`, `load`, `destroy` (or empty: never panic).
#![deny(missing_docs)]

use engram_plugin::{Learner, LearnerError, LearnerSpec, Observation, Transition};

/// The fixture learner.
pub struct Panicky {
    panic_in: String,
}

impl Panicky {
    fn maybe_panic(&self, op: &str) {
        if self.panic_in == op {
            panic!("deliberate panic in {op}");
        }
    }
}

impl Learner for Panicky {
    fn new(_spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError> {
        let learner = Panicky {
            panic_in: config.trim().to_owned(),
        };
        learner.maybe_panic("create");
        Ok(learner)
    }

    fn begin_episode(&mut self) {
        self.maybe_panic("begin_episode");
    }

    fn action_values(
        &mut self,
        _observation: &Observation<'_>,
        _feasible: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        self.maybe_panic("action_values");
        values.fill(0.0);
        Ok(())
    }

    fn learn(
        &mut self,
        _transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, LearnerError> {
        self.maybe_panic("learn");
        values.fill(0.0);
        Ok(0.0)
    }

    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        self.maybe_panic("save");
        Ok(Vec::new())
    }

    fn load(&mut self, _checkpoint: &[u8]) -> Result<(), LearnerError> {
        self.maybe_panic("load");
        Ok(())
    }
}

impl Drop for Panicky {
    fn drop(&mut self) {
        self.maybe_panic("destroy");
    }
}

engram_plugin::export_learner!(
    Panicky,
    name = "test-panicky",
    version = "0.0.1",
    description = "loader test fixture: panics where its config says",
    max_actions = 4,
);
