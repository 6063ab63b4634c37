//! The machinery behind [`param_group!`]: one declaration per tunable
//! (name, default, unit, valid range, scaling, group, help) feeds the
//! parameter struct, its `Default`, the clap arguments, validation and the
//! documentation table. Nothing here knows any single parameter.

use clap::builder::ValueParser;
use clap::{Arg, ArgAction, ArgMatches};
use std::fmt::Write as _;

/// The range a value must lie in; checked by `validate` and printed in the
/// parameter table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Check {
    /// Greater than zero and finite.
    Positive,
    /// Zero or more and finite.
    NonNegative,
    /// Strictly between the bounds.
    Open(f64, f64),
    /// Within the bounds, both included.
    Closed(f64, f64),
    /// A whole number of at least this.
    AtLeast(f64),
    /// 0 (native resolution) or at least this many rows.
    ZeroOrAtLeast(f64),
    /// On or off: nothing to check.
    Flag,
}

impl Check {
    /// `None` when `value` is valid, else why not, naming `flag`.
    pub fn fails(self, flag: &str, value: f64) -> Option<String> {
        let ok = match self {
            Check::Positive => value > 0.0 && value.is_finite(),
            Check::NonNegative => value >= 0.0 && value.is_finite(),
            Check::Open(a, b) => value > a && value < b,
            Check::Closed(a, b) => (a..=b).contains(&value),
            Check::AtLeast(a) => value >= a,
            Check::ZeroOrAtLeast(a) => value == 0.0 || value >= a,
            Check::Flag => true,
        };
        (!ok).then(|| format!("{flag} must be {}, got {value}", self.describe()))
    }

    /// The range in words, as the error messages and the table give it.
    pub fn describe(self) -> String {
        match self {
            Check::Positive => "positive".into(),
            Check::NonNegative => "zero or more".into(),
            Check::Open(a, b) => format!("in ({a}, {b})"),
            Check::Closed(a, b) => format!("in [{a}, {b}]"),
            Check::AtLeast(a) => format!("at least {a}"),
            Check::ZeroOrAtLeast(a) => format!("0 (native) or at least {a}"),
            Check::Flag => "on or off".into(),
        }
    }
}

/// How a pixel size follows the frame: sizes are stated for a frame of
/// [`super::REFERENCE_HEIGHT`] rows and multiplied by `height / 720`
/// (lengths) or its square (areas), unless `--no-scale` is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scaling {
    /// Used as given at every frame size.
    Fixed,
    /// A length: scales with the frame height.
    Length,
    /// A length made odd after scaling (a kernel with a centre pixel).
    OddLength,
    /// An area: scales with the square of the frame height.
    Area,
}

impl Scaling {
    pub fn describe(self) -> &'static str {
        match self {
            Scaling::Fixed => "-",
            Scaling::Length => "with height",
            Scaling::OddLength => "with height, odd",
            Scaling::Area => "with height squared",
        }
    }
}

/// One tunable, as declared.
#[derive(Clone, Debug)]
pub struct ParamSpec {
    /// The field name, also the argument id.
    pub name: &'static str,
    /// The option, `--` and the name with dashes.
    pub flag: String,
    pub help: String,
    /// The default as the option would take it; `None` for optional values.
    pub default: Option<String>,
    pub unit: &'static str,
    pub check: Check,
    pub scaling: Scaling,
    /// The `--help` heading and the table's group.
    pub group: &'static str,
}

/// The option for a field name: `blur_px` -> `--blur-px`.
pub fn flag_of(name: &str) -> String {
    format!("--{}", name.replace('_', "-"))
}

/// Joins a doc comment's lines into one help paragraph.
pub fn help_of(lines: &[&str]) -> String {
    lines
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// A type a parameter can have: how clap parses it, how it is shown and
/// how it is checked.
pub trait ParamValue: Sized + Clone {
    fn value_parser() -> ValueParser;
    /// The default as text, `None` where the parameter is optional.
    fn default_text(&self) -> Option<String>;
    /// The value to check against its range, `None` when absent.
    fn checked(&self) -> Option<f64>;
    fn from_matches(m: &ArgMatches, id: &str) -> Self;
    /// A switch that takes no value.
    fn is_switch() -> bool {
        false
    }
}

macro_rules! plain_value {
    ($($t:ty),*) => {$(
        impl ParamValue for $t {
            fn value_parser() -> ValueParser {
                clap::value_parser!($t).into()
            }
            fn default_text(&self) -> Option<String> {
                Some(self.to_string())
            }
            fn checked(&self) -> Option<f64> {
                Some(*self as f64)
            }
            fn from_matches(m: &ArgMatches, id: &str) -> Self {
                *m.get_one::<$t>(id).expect("declared with a default")
            }
        }
        impl ParamValue for Option<$t> {
            fn value_parser() -> ValueParser {
                clap::value_parser!($t).into()
            }
            fn default_text(&self) -> Option<String> {
                self.map(|v| v.to_string())
            }
            fn checked(&self) -> Option<f64> {
                self.map(|v| v as f64)
            }
            fn from_matches(m: &ArgMatches, id: &str) -> Self {
                m.get_one::<$t>(id).copied()
            }
        }
    )*};
}
plain_value!(f64, u32, usize);

impl ParamValue for bool {
    fn value_parser() -> ValueParser {
        ValueParser::bool()
    }
    fn default_text(&self) -> Option<String> {
        Some(self.to_string())
    }
    fn checked(&self) -> Option<f64> {
        None
    }
    fn from_matches(m: &ArgMatches, id: &str) -> Self {
        m.get_flag(id)
    }
    fn is_switch() -> bool {
        true
    }
}

/// A declared group of parameters (see [`param_group!`]).
pub trait ParamGroup: Default + Clone {
    fn specs() -> Vec<ParamSpec>;
    fn from_matches(m: &ArgMatches) -> Self;
    /// Each value within its declared range; the message names the option.
    fn validate(&self) -> Result<(), String>;
}

/// The clap argument of one declared parameter.
pub fn arg_of<V: ParamValue>(spec: &ParamSpec) -> Arg {
    let help = match spec.scaling {
        Scaling::Fixed => spec.help.clone(),
        Scaling::Area => format!(
            "{} Stated at 720 rows; scales with the square of the frame height.",
            spec.help
        ),
        _ => format!(
            "{} Stated at 720 rows; scales with the frame height.",
            spec.help
        ),
    };
    let arg = Arg::new(spec.name)
        .long(spec.flag.trim_start_matches("--").to_string())
        .help(help)
        .help_heading(spec.group);
    if V::is_switch() {
        return arg.action(ArgAction::SetTrue);
    }
    let arg = arg
        .value_parser(V::value_parser())
        .allow_negative_numbers(true)
        .value_name(value_name(spec));
    match &spec.default {
        Some(d) => arg.default_value(d.clone()),
        None => arg,
    }
}

fn value_name(spec: &ParamSpec) -> String {
    match spec.unit {
        "" | "-" => "N".into(),
        u => u.to_uppercase(),
    }
}

/// The parameter table in Markdown, one row per parameter.
pub fn markdown_table(specs: &[ParamSpec]) -> String {
    let mut out = String::from(
        "| option | default | unit | valid | scales | group | meaning |\n|---|---|---|---|---|---|---|\n",
    );
    for s in specs {
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} | {} | {} | {} |",
            s.flag,
            s.default.as_deref().unwrap_or("none"),
            if s.unit.is_empty() { "-" } else { s.unit },
            s.check.describe(),
            s.scaling.describe(),
            s.group,
            s.help.replace('|', "\\|"),
        );
    }
    out
}

/// Declares one group of parameters: the struct with its doc comments, its
/// `Default`, and [`ParamGroup`] (clap arguments, validation, table rows).
///
/// ```text
/// param_group! {
///     /// The group's doc.
///     pub struct EdgeParams, heading "Edges" {
///         /// Help text (the option's --help).
///         blur_px: f64 = 15.0, Check::Positive, Scaling::OddLength, "px";
///     }
/// }
/// ```
#[macro_export]
macro_rules! param_group {
    (
        $(#[doc = $gdoc:literal])*
        pub struct $name:ident, heading $heading:literal {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr, $check:expr, $scaling:expr, $unit:literal;
            )*
        }
    ) => {
        $(#[doc = $gdoc])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $crate::params::declare::ParamGroup for $name {
            fn specs() -> Vec<$crate::params::declare::ParamSpec> {
                use $crate::params::declare::*;
                let defaults = $name::default();
                vec![$(
                    ParamSpec {
                        name: stringify!($field),
                        flag: flag_of(stringify!($field)),
                        help: help_of(&[$($doc),+]),
                        default: ParamValue::default_text(&defaults.$field),
                        unit: $unit,
                        check: $check,
                        scaling: $scaling,
                        group: $heading,
                    },
                )*]
            }

            fn from_matches(m: &clap::ArgMatches) -> Self {
                use $crate::params::declare::ParamValue;
                $name { $( $field: <$ty as ParamValue>::from_matches(m, stringify!($field)), )* }
            }

            fn validate(&self) -> Result<(), String> {
                use $crate::params::declare::*;
                $(
                    if let Some(v) = ParamValue::checked(&self.$field) {
                        if let Some(e) = Check::fails($check, &flag_of(stringify!($field)), v) {
                            return Err(e);
                        }
                    }
                )*
                Ok(())
            }
        }

        impl $name {
            /// The clap arguments of this group, in declaration order.
            pub fn args() -> Vec<clap::Arg> {
                use $crate::params::declare::*;
                let specs = <$name as ParamGroup>::specs();
                let mut it = specs.iter();
                vec![$( arg_of::<$ty>(it.next().expect(stringify!($field))), )*]
            }
        }
    };
}
