//! One module per command.

pub mod closure;
pub mod figures;
pub mod plot;
pub mod probe;
pub mod run;
pub mod table;
