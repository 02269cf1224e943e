//! One module per subcommand; each turns its arguments into library calls and prints.

pub mod bench;
pub mod chart;
pub mod info;
pub mod interop_probe;
pub mod meshtool;
pub mod render;
pub mod smooth;
pub mod soak;
pub mod stability;
pub mod user_kernel;
pub mod view;
