//! The allowlist for users' SUMO additional files (`.add.xml`).

use super::check::InputRejected;
use std::ops::Range;

/// An attribute of an additional file that names a file SUMO writes (a detector's or an
/// edge data's `file`).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputAttr {
    /// The element (`inductionLoop`, `edgeData`, ...).
    pub element: String,
    /// Its `id`, if it has one.
    pub id: Option<String>,
    /// The value as written.
    pub value: String,
    /// Byte range of the value (inside the quotes) in the checked text.
    pub range: Range<usize>,
}

/// Checks a user's additional file against the allowlist; returns its output attributes.
pub fn check_additional(_xml: &str) -> Result<Vec<OutputAttr>, InputRejected> {
    unimplemented!("filled in by the confine work")
}

/// `xml` with each output attribute's value replaced by `rename(attr)`.
pub fn redirect_outputs(
    _xml: &str,
    _outputs: &[OutputAttr],
    _rename: &mut dyn FnMut(&OutputAttr) -> String,
) -> String {
    unimplemented!("filled in by the confine work")
}
