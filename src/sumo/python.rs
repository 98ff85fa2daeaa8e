//! Starting the embedded Python interpreter from the project's venv, independently of `$PATH`.
//!
//! pyo3's `auto-initialize` is off: with it, which standard library loads depends on the
//! `python3` first on `$PATH` (with `PATH=/usr/bin:/bin` the venv's libsumo failed to import).
//! We initialise explicitly with a `PyConfig` whose `program_name` is the venv's interpreter,
//! so `sys.prefix` is the venv whatever the environment.

use super::{CosimError, FailureKind};
use pyo3::ffi;
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::sync::OnceLock;

/// Environment variable that overrides the venv interpreter compiled into the binary.
pub const PYTHON_ENV: &str = "LCSIM_PYTHON";

/// The interpreter the worker starts: `$LCSIM_PYTHON`, else the venv's python lcsim was
/// built against (`.venv/bin/python`, recorded by build.rs).
pub fn python_executable() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(PYTHON_ENV).filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(p));
    }
    option_env!("LCSIM_BUILD_PYTHON").map(PathBuf::from)
}

static INIT: OnceLock<Result<(), String>> = OnceLock::new();

/// Initialise the interpreter once per process (later calls return the first outcome).
pub fn ensure_initialized() -> Result<(), CosimError> {
    INIT.get_or_init(initialize)
        .clone()
        .map_err(|m| CosimError::run(FailureKind::Python, m))
}

fn initialize() -> Result<(), String> {
    let exe = python_executable().ok_or_else(|| {
        format!("no Python interpreter known: set {PYTHON_ENV} or rebuild after `make setup`")
    })?;
    if !exe.exists() {
        return Err(format!(
            "the venv's interpreter {} does not exist: run `make setup` (or set {PYTHON_ENV})",
            exe.display()
        ));
    }
    let name = CString::new(exe.as_os_str().as_bytes())
        .map_err(|_| format!("interpreter path {} contains a NUL byte", exe.display()))?;
    // SAFETY: the standard embedding sequence of the CPython C API, run once per process
    // (guarded by INIT) before any other Python call. The config is initialised by
    // PyConfig_InitPythonConfig before use and cleared after Py_InitializeFromConfig.
    unsafe {
        if ffi::Py_IsInitialized() != 0 {
            return Ok(());
        }
        let mut config = std::mem::MaybeUninit::<ffi::PyConfig>::zeroed();
        ffi::PyConfig_InitPythonConfig(config.as_mut_ptr());
        let mut config = config.assume_init();
        // Leave SIGINT etc. to the Rust process.
        config.install_signal_handlers = 0;
        let status =
            ffi::PyConfig_SetBytesString(&mut config, &mut config.program_name, name.as_ptr());
        if ffi::PyStatus_Exception(status) != 0 {
            ffi::PyConfig_Clear(&mut config);
            return Err(status_message("setting program_name", &status));
        }
        let status = ffi::Py_InitializeFromConfig(&config);
        ffi::PyConfig_Clear(&mut config);
        if ffi::PyStatus_Exception(status) != 0 {
            return Err(status_message("Py_InitializeFromConfig", &status));
        }
        // Detach this thread so that pyo3's `Python::attach` works from any thread.
        ffi::PyEval_SaveThread();
    }
    Ok(())
}

/// # Safety
/// `status` must come from a CPython API call (its `err_msg` is NULL or a C string).
unsafe fn status_message(what: &str, status: &ffi::PyStatus) -> String {
    let msg = if status.err_msg.is_null() {
        "unknown error".to_string()
    } else {
        std::ffi::CStr::from_ptr(status.err_msg)
            .to_string_lossy()
            .into_owned()
    };
    format!("Python initialisation failed in {what}: {msg}")
}
