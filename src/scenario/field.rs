//! The one shape of "this field, and why": a refused scenario field, learner size,
//! command-line override or probe state names the field and the reason.

/// A value a field cannot take: the field (a dotted path such as `learner.tiles`, or a
/// request's `joints[2]`) and why. Displays as `field: reason`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct FieldError {
    /// The field, as the file, the command line or the request names it.
    pub field: String,
    /// Why it is refused.
    pub reason: String,
}

impl FieldError {
    /// A refusal of `field` for `reason`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> FieldError {
        FieldError {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
