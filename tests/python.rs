//! engram for Python (`python/`): its pytest suite (`python/tests`), run in the venv
//! `.ci/python-venv` makes (which builds and installs the package), against the `engram` binary
//! this test was built with. Without that venv (ENGRAM_PYTHON unset, or engram not installed in
//! it) the check is skipped (`tests/common/skip.rs`), which CI counts as a failure.

mod common;

use std::process::Command;

#[test]
fn the_python_package_passes_its_pytest_suite() {
    let how = "eval \"$(bash .ci/python-venv)\" (builds and installs python/ into .venv)";
    let Some(python) = std::env::var_os("ENGRAM_PYTHON") else {
        common::skip(
            "the Python package's tests",
            "ENGRAM_PYTHON is not set",
            how,
        );
        return;
    };
    let probe = Command::new(&python)
        .args(["-c", "import engram, gymnasium, pytest, numpy"])
        .output()
        .expect("ENGRAM_PYTHON runs");
    if !probe.status.success() {
        common::skip(
            "the Python package's tests",
            &format!(
                "ENGRAM_PYTHON lacks engram, gymnasium, pytest or numpy: {}",
                String::from_utf8_lossy(&probe.stderr).trim()
            ),
            how,
        );
        return;
    }
    let root = env!("CARGO_MANIFEST_DIR");
    let scratch = common::scratch("python");
    let out = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "--basetemp"])
        .arg(scratch.join("pytest"))
        .arg(format!("{root}/python/tests"))
        .env("ENGRAM_BIN", env!("CARGO_BIN_EXE_engram"))
        .current_dir(root)
        .output()
        .expect("pytest runs");
    let text = common::stdout_and_stderr(&out);
    // pytest's exit 5 is "no tests ran": a suite that found nothing has not passed.
    assert!(
        out.status.success(),
        "pytest failed ({}):\n{text}",
        out.status
    );
    assert!(text.contains(" passed"), "pytest ran no test:\n{text}");
    assert!(!text.contains(" skipped"), "pytest skipped checks:\n{text}");
}
