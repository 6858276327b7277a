//! One module per command.

pub mod closure;
pub mod plot;
pub mod probe;
pub mod run;
pub mod table;
