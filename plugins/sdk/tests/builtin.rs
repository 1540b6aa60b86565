//! Built-in learners ([`engram_plugin::register_builtin`]): a learner linked into the host is
//! found by name through the same checks as a file, and a plugin file that claims a built-in's
//! name follows the documented rule — the built-in wins by name, the file is reported as
//! shadowed, and its path still opens it. (Its own test binary: the registry is per process.)

mod common;

use common::{fixture, scratch};
use engram_plugin::{
    discover, register_builtin, resolve, Learner, LearnerError, LearnerSpec, Observation,
    PluginError, Transition,
};

/// A learner whose values are all 42, under the fixture plugin's name.
struct FortyTwo(usize);

impl Learner for FortyTwo {
    fn new(spec: &LearnerSpec, _config: &str) -> Result<Self, LearnerError> {
        Ok(FortyTwo(spec.n_actions))
    }
    fn begin_episode(&mut self) {}
    fn action_values(
        &mut self,
        _: &Observation<'_>,
        _: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        values[..self.0].fill(42.0);
        Ok(())
    }
    fn learn(&mut self, _: &Transition<'_>, values: &mut [f32]) -> Result<f32, LearnerError> {
        values[..self.0].fill(42.0);
        Ok(0.0)
    }
    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        Ok(Vec::new())
    }
    fn load(&mut self, _: &[u8]) -> Result<(), LearnerError> {
        Ok(())
    }
}

mod linked {
    engram_plugin::learner_vtable!(
        super::FortyTwo,
        name = "test-constant",
        version = "9.9.9",
        description = "a built-in with the fixture's name",
        max_actions = 4,
    );
}

#[test]
fn a_built_in_wins_by_name_and_a_file_of_its_name_is_reported_and_still_opens_by_path() {
    let file = fixture("constant");
    let dir = scratch("builtin-shadow");
    std::fs::copy(&file, dir.join(file.file_name().unwrap())).unwrap();

    let builtin = register_builtin(linked::engram_learner_vtable()).unwrap();
    assert!(builtin.info().is_builtin());
    assert_eq!(builtin.info().path.display().to_string(), "built-in");
    // Registered twice: refused, the first stays.
    assert!(matches!(
        register_builtin(linked::engram_learner_vtable()),
        Err(PluginError::Shadowed { .. })
    ));
    assert_eq!(engram_plugin::builtins().len(), 1);

    // By name: the built-in, not the file on the search path.
    let found = resolve("test-constant", std::slice::from_ref(&dir)).unwrap();
    assert!(found.info().is_builtin());
    assert_eq!(found.info().version, "9.9.9");
    let spec = LearnerSpec {
        n_actions: 2,
        n_categories: 1,
        vector_len: 0,
        seed: 1,
    };
    let mut l = found.create(&spec, "").unwrap();
    let mut values = [0.0f32; 2];
    let o = Observation {
        category: 0,
        vector: &[],
    };
    l.action_values(&o, 0b11, &mut values).unwrap();
    assert_eq!(
        values,
        [42.0, 42.0],
        "the linked learner runs through the ABI"
    );

    // Listed: the built-in first, the file as shadowed by it — nothing silently replaced.
    let d = discover(std::slice::from_ref(&dir));
    assert_eq!(d.plugins.len(), 1);
    assert!(d.plugins[0].info().is_builtin());
    assert_eq!(d.rejected.len(), 1, "{:?}", d.rejected);
    let message = d.rejected[0].error.to_string();
    assert!(
        message.contains("shadowed") && message.contains("built-in"),
        "{message}"
    );

    // By path: always the file.
    let by_path = resolve(dir.join(file.file_name().unwrap()).to_str().unwrap(), &[]).unwrap();
    assert!(!by_path.info().is_builtin());
    assert_eq!(by_path.info().version, "1.2.3");
}
