//! A learner *name* is looked up on the plugin search path only: a file of that name in the
//! current directory is never loaded (its initialisers never run), and a *path* is opened as
//! that absolute file. Its own test binary: it changes the process's current directory.

mod common;

use common::{fixture, scratch};
use engram_plugin::{resolve, PluginError};

/// Whether the process has mapped `path` (a loaded library shows in /proc/self/maps).
fn mapped(path: &std::path::Path) -> bool {
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap_or_default();
    maps.lines().any(|l| l.ends_with(&*path.to_string_lossy()))
}

#[test]
fn a_file_in_the_current_directory_named_like_a_learner_is_never_loaded() {
    let cwd = scratch("decoy");
    let empty = cwd.join("empty-search-dir");
    std::fs::create_dir(&empty).unwrap();
    // Decoys: real plugin libraries under bare learner names, where a careless lookup finds them.
    for name in ["rl-lstm", "test-constant", "libengram_rl_lstm.so"] {
        std::fs::copy(fixture("constant"), cwd.join(name)).unwrap();
    }
    std::env::set_current_dir(&cwd).unwrap();

    for name in ["rl-lstm", "test-constant", "libengram_rl_lstm.so"] {
        match resolve(name, std::slice::from_ref(&empty)) {
            Err(PluginError::NotFound { name: n, .. }) => assert_eq!(n, name),
            Ok(p) => panic!("{name}: the decoy {} was loaded", p.info().path.display()),
            Err(e) => panic!("{name}: {e}"),
        }
        assert!(!mapped(&cwd.join(name)), "{name}: the decoy was dlopened");
    }

    // A path is explicit: it is opened, as an absolute path (never searched by the loader).
    let plugin = resolve("./rl-lstm", &[]).expect("an explicit path loads");
    assert_eq!(plugin.info().name, "test-constant");
    assert_eq!(plugin.info().path, cwd.join("rl-lstm"));
    assert!(plugin.info().path.is_absolute());
}
