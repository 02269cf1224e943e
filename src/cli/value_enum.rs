//! Command-line values for the library's enums, without clap in the library.
//!
//! The library's enums (`GlBackend`, `InteropChoice`, `DeviceChoice`, …) cannot derive
//! `clap::ValueEnum` any more, and this binary cannot implement clap's trait for them (both
//! are foreign here: the orphan rule). So [`cli_value_enum!`] implements this module's own
//! [`CliValueEnum`] for a library enum — its CLI names and per-value help — and
//! [`value_enum`] turns that into a clap value parser with the same behaviour and `--help`
//! as a derived `ValueEnum` (possible values listed, help per value, the same errors):
//!
//! ```ignore
//! cli_value_enum!(GlBackend {
//!     /// EGL device platform first, then OSMesa.
//!     Auto => "auto",
//!     Egl => "egl",
//! });
//! #[arg(long, value_parser = value_enum::<GlBackend>(), default_value_t = GlBackend::Auto)]
//! gl: GlBackend,
//! ```
//!
//! A variant left out of the list is not offered (what `#[value(skip)]` did). A doc comment
//! on a value is its help, one paragraph, shown as clap's derive shows it (lines joined, the
//! final full stop dropped). `default_value_t` needs the enum's `Display` to print the CLI
//! name; where it does not, write `default_value = "name"`.

use std::ffi::OsStr;
use std::marker::PhantomData;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};

/// A library enum as the command line offers it; implemented by [`cli_value_enum!`].
pub trait CliValueEnum: Sized + Clone + Send + Sync + 'static {
    /// Each offered value with its CLI name and help lines (empty: no help), in `--help` order.
    const VALUES: &'static [(Self, &'static str, &'static [&'static str])];
}

/// Implements [`CliValueEnum`] for a library enum: `cli_value_enum!(Type { Variant => "name", … })`,
/// each entry optionally preceded by a `///` help line or lines.
macro_rules! cli_value_enum {
    ($ty:ty { $( $(#[doc = $doc:literal])* $variant:ident => $name:literal ),+ $(,)? }) => {
        impl $crate::cli::value_enum::CliValueEnum for $ty {
            const VALUES: &'static [(Self, &'static str, &'static [&'static str])] =
                &[$( (<$ty>::$variant, $name, &[$($doc),*]) ),+];
        }
    };
}
pub(crate) use cli_value_enum;

/// The clap value parser of a [`CliValueEnum`]: `value_parser = value_enum::<T>()`.
pub fn value_enum<T: CliValueEnum>() -> EnumParser<T> {
    EnumParser(PhantomData)
}

/// See [`value_enum`]; behaves as clap's `EnumValueParser` (matching, `ignore_case`, errors).
pub struct EnumParser<T>(PhantomData<fn() -> T>);

impl<T> Clone for EnumParser<T> {
    fn clone(&self) -> Self {
        EnumParser(PhantomData)
    }
}

/// One value's `PossibleValue`, its help joined as clap's derive joins a doc comment.
fn possible_value(name: &'static str, doc: &[&str]) -> PossibleValue {
    let pv = PossibleValue::new(name);
    if doc.is_empty() {
        return pv;
    }
    let text = doc.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ");
    pv.help(text.strip_suffix('.').unwrap_or(&text).to_string())
}

impl<T: CliValueEnum> TypedValueParser for EnumParser<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        // clap's own parser gives the same errors as a derived `ValueEnum`.
        let names = T::VALUES
            .iter()
            .map(|(_, name, _)| PossibleValue::new(*name));
        let text = PossibleValuesParser::new(names).parse_ref(cmd, arg, value)?;
        let ignore_case = arg.is_some_and(|a| a.is_ignore_case_set());
        let found = T::VALUES
            .iter()
            .find(|(_, name, _)| PossibleValue::new(*name).matches(&text, ignore_case));
        // Unreachable: the parser above accepted one of these names with the same matching.
        found
            .map(|(v, _, _)| v.clone())
            .ok_or_else(|| clap::Error::new(clap::error::ErrorKind::InvalidValue).with_cmd(cmd))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            T::VALUES
                .iter()
                .map(|(_, name, doc)| possible_value(name, doc)),
        ))
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    enum Colour {
        Red,
        DarkBlue,
        Hidden,
    }

    impl std::fmt::Display for Colour {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(match self {
                Colour::Red => "red",
                Colour::DarkBlue => "dark-blue",
                Colour::Hidden => "hidden",
            })
        }
    }

    cli_value_enum!(Colour {
        /// The colour of
        /// a fire engine.
        Red => "red",
        DarkBlue => "dark-blue",
    });

    #[derive(Parser, Debug)]
    struct Args {
        #[arg(long, value_parser = value_enum::<Colour>(), default_value_t = Colour::Red)]
        colour: Colour,
    }

    #[test]
    fn parses_names_and_defaults() {
        let a = Args::try_parse_from(["x", "--colour", "dark-blue"]).unwrap();
        assert_eq!(a.colour, Colour::DarkBlue);
        assert_eq!(Args::try_parse_from(["x"]).unwrap().colour, Colour::Red);
        assert!(Colour::VALUES.iter().all(|(v, _, _)| *v != Colour::Hidden));
    }

    #[test]
    fn rejects_unlisted_values_naming_the_possible_ones() {
        let e = Args::try_parse_from(["x", "--colour", "hidden"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::InvalidValue);
        let text = e.to_string();
        assert!(text.contains("'hidden'"), "{text}");
        assert!(text.contains("[possible values: red, dark-blue]"), "{text}");
    }

    #[test]
    fn help_per_value_is_the_joined_doc_comment() {
        let help: Vec<(String, Option<String>)> = value_enum::<Colour>()
            .possible_values()
            .unwrap()
            .map(|p| {
                let help = p.get_help().map(|h| h.to_string());
                (p.get_name().to_string(), help)
            })
            .collect();
        assert_eq!(
            help,
            [
                (
                    "red".to_string(),
                    Some("The colour of a fire engine".to_string())
                ),
                ("dark-blue".to_string(), None),
            ]
        );
    }
}
