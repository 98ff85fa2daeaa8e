/// Declares one parameter section: a plain struct whose fields each carry a default, a
/// unit, a range and a source. The doc comment of a field becomes its "meaning" in the
/// docs. The range is the one declaration of the values a field takes: `check_ranges`
/// (called by `Params::validate`) refuses a value outside it, and `describe` hands it to
/// the docs and the OpenAPI document. Checks across fields stay in the section's `check`.
///
/// ```text
/// param_section! {
///     /// Section doc.
///     pub struct ExampleParams {
///         /// What it is.
///         width: f64 = 1.8, unit = "m", range = ParamRange::above(0.0, 5.0),
///             source = "why 1.8";
///     }
/// }
/// ```
#[macro_export]
macro_rules! param_section {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr, unit = $unit:literal, range = $range:expr, source = $source:literal;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $name {
            $(
                $(#[doc = $doc])+
                #[doc = concat!("\n\nUnit: `", $unit, "`. Range: `", stringify!($range), "`. Source: ", $source)]
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        impl $name {
            /// Metadata of every field, keys prefixed with `section`.
            pub fn describe(section: &str) -> Vec<$crate::params::ParamInfo> {
                let defaults = Self::default();
                vec![$(
                    $crate::params::ParamInfo {
                        key: format!("{}.{}", section, stringify!($field)),
                        default: $crate::params::macros::toml_value(&defaults.$field),
                        unit: $unit,
                        meaning: [$($doc),+]
                            .iter()
                            .map(|line| line.trim())
                            .collect::<Vec<_>>()
                            .join(" "),
                        source: $source,
                        range: $range,
                        kind: $crate::params::kind_of(&defaults.$field),
                    },
                )*]
            }

            /// Every field against its declared range; the first outside it is named.
            pub(crate) fn check_ranges(&self, section: &str) -> Result<(), $crate::params::ParamsError> {
                $(
                    let range: $crate::params::ParamRange = $range;
                    if !$crate::params::RangedValue::in_range(&self.$field, &range) {
                        return Err($crate::params::ParamsError::Invalid {
                            key: format!("{}.{}", section, stringify!($field)),
                            message: format!("must lie in {} {}", range, $unit),
                        });
                    }
                )*
                Ok(())
            }
        }
    };
}

/// Render one value as inline TOML (numbers keep a decimal point so they stay floats).
pub fn toml_value<T: serde::Serialize>(value: &T) -> String {
    let json = serde_json::to_value(value).expect("parameters serialise");
    render(&json)
}

fn render(value: &serde_json::Value) -> String {
    match value {
        serde_json::Value::Number(n) => {
            if let Some(f) = n.as_f64().filter(|_| n.is_f64()) {
                let s = format!("{f:?}");
                if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
                    s
                } else {
                    format!("{s}.0")
                }
            } else {
                n.to_string()
            }
        }
        serde_json::Value::Array(items) => {
            let inner: Vec<String> = items.iter().map(render).collect();
            format!("[{}]", inner.join(", "))
        }
        serde_json::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    }
}
