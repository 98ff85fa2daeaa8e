//! A run refused before it starts: [`InvalidRun`] names the request's field at fault;
//! [`check_id`] is the one rule for the ids a request names.

/// Longest id (the ego's id in a user's route file).
pub const MAX_ID_LEN: usize = 128;

/// A run that cannot be run, naming the request field at fault (`duration_s`,
/// `params.mpc.ts`, `ego`, ...). The CLI prints it and exits 2; the server answers 422.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct InvalidRun {
    /// The field at fault, as the request names it.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl InvalidRun {
    /// An error naming `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        InvalidRun {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// An id SUMO and lcsim can both carry without quoting: `[A-Za-z0-9_.-]+`.
pub fn check_id(field: &str, value: &str) -> Result<(), InvalidRun> {
    let ok = !value.is_empty()
        && value.len() <= MAX_ID_LEN
        && value
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-'));
    if ok {
        Ok(())
    } else {
        Err(InvalidRun::new(
            field,
            format!("`{field}` must match [A-Za-z0-9_.-]+ (at most {MAX_ID_LEN} characters)"),
        ))
    }
}
