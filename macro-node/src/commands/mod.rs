//! One module per command.

pub mod closure;
