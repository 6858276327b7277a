//! Random streams: the shared splitmix64 generator of [`protocol::rng`] (one stream per
//! sediment or per trial, so results never depend on thread count or order).

pub use protocol::rng::Rng;
