//! One module per subcommand; each turns its arguments into library calls and prints.

pub mod bench;
pub mod info;
pub mod meshtool;
pub mod render;
pub mod smooth;
