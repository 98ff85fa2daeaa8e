//! What the subcommands share: the parameter-file option, the error type and its exit
//! codes, quantity checks, JSON output.

use std::path::PathBuf;
use std::process::ExitCode;

/// Options shared by the commands that take a parameter set.
#[derive(Debug, clap::Args)]
pub struct ParamsOpt {
    /// A (partial) TOML parameter file over the defaults; unknown keys are an error.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
}

impl ParamsOpt {
    pub fn load(&self) -> Result<lcsim::params::Params, CliError> {
        match &self.params {
            Some(path) => Ok(lcsim::params::Params::from_toml_file(path)?),
            None => Ok(lcsim::params::Params::default()),
        }
    }
}

/// The bytes of an input file, or of stdin for `-`; `what` names the input in the error
/// (the user's mistake: a missing or unreadable file).
#[cfg(feature = "sumo")]
pub fn read_input(path: &std::path::Path, what: &str) -> Result<Vec<u8>, CliError> {
    use std::io::Read;
    let mut text = Vec::new();
    let read = if path.as_os_str() == "-" {
        std::io::stdin().lock().read_to_end(&mut text).map(|_| ())
    } else {
        std::fs::read(path).map(|t| text = t)
    };
    read.map_err(|e| CliError::Usage(format!("cannot read {what}{}: {e}", path.display())))?;
    Ok(text)
}

/// Why a command failed, and so which exit code it returns.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The user's input is wrong (exit code 2).
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Params(#[from] lcsim::params::ParamsError),
    /// lcsim's own fault (exit code 1).
    #[error("internal error: {0}")]
    Internal(String),
    /// A run started and failed at a step; its record was kept (exit code 3).
    #[error("the run failed {0}")]
    RunFailed(String),
}

impl From<lcsim::engine::EngineError> for CliError {
    fn from(e: lcsim::engine::EngineError) -> Self {
        match e {
            lcsim::engine::EngineError::Usage(m) => CliError::Usage(m),
            lcsim::engine::EngineError::Internal(m) => CliError::Internal(m),
        }
    }
}

/// The exit code of a failed command.
pub fn exit_code(err: &CliError) -> ExitCode {
    match err {
        CliError::Usage(_) | CliError::Params(_) => ExitCode::from(2),
        CliError::Internal(_) => ExitCode::from(1),
        CliError::RunFailed(_) => ExitCode::from(3),
    }
}

/// Check that a command-line quantity is a finite number within its range.
pub fn check_quantity(
    name: &str,
    value: f64,
    min: f64,
    min_inclusive: bool,
) -> Result<f64, CliError> {
    let ok = value.is_finite()
        && if min_inclusive {
            value >= min
        } else {
            value > min
        };
    if ok {
        Ok(value)
    } else {
        let bound = if min_inclusive { ">=" } else { ">" };
        Err(CliError::Usage(format!(
            "--{name} must be a finite number {bound} {min}, got {value}"
        )))
    }
}

/// Write `bytes` to DIR/name (an unwritable output is the user's to fix).
#[cfg(feature = "sumo")]
pub fn write_file(dir: &std::path::Path, name: &str, bytes: &[u8]) -> Result<(), CliError> {
    let path = dir.join(name);
    std::fs::write(&path, bytes)
        .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))
}

/// Serialise `value` as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<(), CliError> {
    let text =
        serde_json::to_string_pretty(value).map_err(|e| CliError::Internal(e.to_string()))?;
    println!("{text}");
    Ok(())
}
