//! One module per command.

pub mod closure;
pub mod plot;
pub mod table;
