//! The command line's names of the library's enums (clap's `ValueEnum`, derived in the
//! library behind the `clap` feature) are the names the library prints (`Display`), so
//! `default_value_t` round-trips and records, logs and flags agree.

use clap::ValueEnum;
use pbrcl::bench::frame::IndexOrder;
use pbrcl::compute::DeviceChoice;
use pbrcl::interop::InteropChoice;
use pbrcl::platform::GlBackend;

/// Each offered value with its command-line name.
fn names<T: ValueEnum>() -> Vec<(T, String)> {
    T::value_variants()
        .iter()
        .filter_map(|v| Some((v.clone(), v.to_possible_value()?.get_name().to_string())))
        .collect()
}

#[test]
fn cli_names_are_the_display_names() {
    for (v, name) in names::<GlBackend>() {
        assert_eq!(v.to_string(), name);
    }
    for (v, name) in names::<InteropChoice>() {
        assert_eq!(v.to_string(), name);
    }
    for (v, name) in names::<IndexOrder>() {
        assert_eq!(v.to_string(), name);
    }
    for (v, name) in names::<DeviceChoice>() {
        assert_eq!(v.to_string(), name);
    }
    let offered = names::<GlBackend>();
    assert_eq!(offered.len(), 3, "{offered:?}");
    assert!(
        offered.iter().all(|(b, _)| *b != GlBackend::Glx),
        "GLX is not a headless choice"
    );
}
