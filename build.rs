//! With the `sumo` feature: links the binary against the venv's libpython (RUNPATH, so no
//! LD_LIBRARY_PATH is needed) and records the venv's interpreter so the worker can start
//! Python from it regardless of `$PATH` (see `src/sumo/python.rs`). Without it: nothing.

fn main() {
    #[cfg(feature = "sumo")]
    {
        pyo3_build_config::add_libpython_rpath_link_args();
        let config = pyo3_build_config::get();
        if let Some(exe) = config.executable() {
            println!("cargo:rustc-env=LCSIM_BUILD_PYTHON={exe}");
        }
        println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
