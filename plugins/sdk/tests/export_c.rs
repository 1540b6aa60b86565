//! The optional `export_c` entry (SDK 0.3): a learner that has one gives its C through the
//! host; one without, or a vtable built before the entry existed, answers "none", not an error.

use std::path::Path;

use engram_plugin::abi::{EngramPluginVTable, VTABLE_EXPORT_C_SIZE, VTABLE_V1_SIZE};
use engram_plugin::{
    CExport, Learner, LearnerError, LearnerPlugin, LearnerSpec, Observation, Transition,
};

/// A constant learner; `EXPORTS` says whether it has a C exporter.
struct Constant<const EXPORTS: bool>;

impl<const EXPORTS: bool> Learner for Constant<EXPORTS> {
    fn new(_: &LearnerSpec, _: &str) -> Result<Self, LearnerError> {
        Ok(Self)
    }
    fn begin_episode(&mut self) {}
    fn action_values(
        &mut self,
        _: &Observation<'_>,
        _: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        values.fill(0.5);
        Ok(())
    }
    fn learn(&mut self, _: &Transition<'_>, values: &mut [f32]) -> Result<f32, LearnerError> {
        values.fill(0.5);
        Ok(0.0)
    }
    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        Ok(Vec::new())
    }
    fn load(&mut self, _: &[u8]) -> Result<(), LearnerError> {
        Ok(())
    }
    fn export_c(&self) -> Option<Result<CExport, LearnerError>> {
        EXPORTS.then(|| {
            Ok(CExport {
                header: "#define ENGRAM_LEARNER_HALF 0.5f\n".into(),
                source: "static void engram_learner_reset(void) {}\n".into(),
                libm: vec![],
                notes: vec!["none".into(), "at all".into()],
            })
        })
    }
}

static WITH: EngramPluginVTable =
    engram_plugin::export::vtable::<Constant<true>, 4>(c"with", c"0.1.0", c"has a C exporter");
static WITHOUT: EngramPluginVTable =
    engram_plugin::export::vtable::<Constant<false>, 4>(c"without", c"0.1.0", c"has none");

fn spec() -> LearnerSpec {
    LearnerSpec {
        n_actions: 2,
        n_categories: 1,
        vector_len: 0,
        seed: 0,
    }
}

fn plugin(vtable: &'static EngramPluginVTable) -> LearnerPlugin {
    // SAFETY: a static vtable of this process.
    unsafe { LearnerPlugin::from_vtable(vtable, Path::new("(test)")) }.unwrap()
}

#[test]
fn a_learner_with_an_exporter_gives_its_c_through_the_abi() {
    let mut l = plugin(&WITH).create(&spec(), "").unwrap();
    let c = l.export_c().unwrap().expect("an export");
    assert_eq!(c.header, "#define ENGRAM_LEARNER_HALF 0.5f\n");
    assert!(c.source.contains("engram_learner_reset"));
    assert!(c.libm.is_empty());
    assert_eq!(c.notes, ["none", "at all"]);
}

#[test]
fn a_learner_without_one_answers_none() {
    let mut l = plugin(&WITHOUT).create(&spec(), "").unwrap();
    assert_eq!(l.export_c().unwrap(), None);
    // And keeps working: "unsupported" does not poison it.
    l.begin_episode().unwrap();
}

#[test]
fn a_vtable_of_the_first_layout_is_never_asked_for_the_entry_it_does_not_have() {
    assert_eq!(
        VTABLE_V1_SIZE + std::mem::size_of::<usize>(),
        VTABLE_EXPORT_C_SIZE
    );
    // As a plugin built before SDK 0.3 reports itself: `struct_size` ends before `export_c`
    // (whatever bytes lie there are not read).
    static OLD: EngramPluginVTable = {
        let mut v = engram_plugin::export::vtable::<Constant<true>, 4>(c"old", c"0.1.0", c"old");
        v.struct_size = VTABLE_V1_SIZE;
        v
    };
    let mut l = plugin(&OLD).create(&spec(), "").unwrap();
    assert_eq!(l.export_c().unwrap(), None);
}
