//! The cdylib links the libpython PyO3 found at build time (`PYO3_PYTHON`, else `python3` on
//! `PATH`); an rpath to its directory lets the host `dlopen` the plugin without
//! `LD_LIBRARY_PATH` (pyenv and other non-system interpreters keep libpython outside the
//! loader's default directories).
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
