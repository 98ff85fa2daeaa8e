//! A parameter's allowed values, declared with the parameter itself (`range = ...` in
//! [`crate::param_section!`]) and used twice: [`crate::params::Params::validate`] checks
//! every value against it, and the server's OpenAPI document states it (minimum, maximum,
//! type), so a client or a fuzzer knows what the server takes.

/// Numbers from `min` to `max`, each end open or closed; finite numbers only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamRange {
    /// Smallest value (or the bound just below the values, if `min_open`).
    pub min: f64,
    /// `min` itself is excluded.
    pub min_open: bool,
    /// Largest value (or the bound just above the values, if `max_open`).
    pub max: f64,
    /// `max` itself is excluded.
    pub max_open: bool,
}

impl ParamRange {
    /// [min, max].
    pub const fn closed(min: f64, max: f64) -> Self {
        ParamRange {
            min,
            min_open: false,
            max,
            max_open: false,
        }
    }

    /// (min, max]: e.g. a positive quantity with a cap.
    pub const fn above(min: f64, max: f64) -> Self {
        ParamRange {
            min,
            min_open: true,
            max,
            max_open: false,
        }
    }

    /// [min, max): e.g. a negative quantity with a floor.
    pub const fn below(min: f64, max: f64) -> Self {
        ParamRange {
            min,
            min_open: false,
            max,
            max_open: true,
        }
    }

    /// (min, max).
    pub const fn open(min: f64, max: f64) -> Self {
        ParamRange {
            min,
            min_open: true,
            max,
            max_open: true,
        }
    }

    /// A flag (`true` or `false`): no numeric range to check.
    pub const FLAG: ParamRange = ParamRange::closed(0.0, 1.0);

    /// Whether `v` is finite and inside.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && if self.min_open {
                v > self.min
            } else {
                v >= self.min
            }
            && if self.max_open {
                v < self.max
            } else {
                v <= self.max
            }
    }
}

impl std::fmt::Display for ParamRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.min_open { '(' } else { '[' },
            self.min,
            self.max,
            if self.max_open { ')' } else { ']' }
        )
    }
}

/// The JSON type of a parameter's value, for the OpenAPI document.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// A number (f64).
    Number,
    /// A non-negative integer (usize).
    Integer,
    /// `true` or `false`.
    Boolean,
    /// Exactly this many numbers, each in the range.
    Numbers(usize),
}

/// A parameter's value type: its kind and the check against its range.
pub trait RangedValue {
    /// The kind of value it is.
    fn kind() -> ParamKind;
    /// Whether the value lies in `range` (every element, for an array; always for a flag).
    fn in_range(&self, range: &ParamRange) -> bool;
}

impl RangedValue for f64 {
    fn kind() -> ParamKind {
        ParamKind::Number
    }
    fn in_range(&self, range: &ParamRange) -> bool {
        range.contains(*self)
    }
}

impl RangedValue for usize {
    fn kind() -> ParamKind {
        ParamKind::Integer
    }
    fn in_range(&self, range: &ParamRange) -> bool {
        range.contains(*self as f64)
    }
}

impl RangedValue for bool {
    fn kind() -> ParamKind {
        ParamKind::Boolean
    }
    fn in_range(&self, _: &ParamRange) -> bool {
        true
    }
}

impl<const N: usize> RangedValue for [f64; N] {
    fn kind() -> ParamKind {
        ParamKind::Numbers(N)
    }
    fn in_range(&self, range: &ParamRange) -> bool {
        self.iter().all(|v| range.contains(*v))
    }
}

/// The kind of a field's value, from a reference to it (the macro's way to name its type).
pub fn kind_of<T: RangedValue>(_: &T) -> ParamKind {
    T::kind()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_open_and_closed() {
        let r = ParamRange::above(0.0, 1.0);
        assert!(!r.contains(0.0) && r.contains(1e-9) && r.contains(1.0) && !r.contains(1.0001));
        assert!(
            !r.contains(f64::NAN) && !ParamRange::closed(0.0, f64::MAX).contains(f64::INFINITY)
        );
        assert_eq!(ParamRange::open(0.0, 90.0).to_string(), "(0, 90)");
        assert_eq!(ParamRange::closed(0.001, 1.0).to_string(), "[0.001, 1]");
        assert!([1.0, 2.0].in_range(&ParamRange::closed(0.0, 2.0)));
        assert!(![1.0, 3.0].in_range(&ParamRange::closed(0.0, 2.0)));
    }
}
