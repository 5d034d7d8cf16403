//! Runs built on the engine: greedy and fixed-policy evaluation ([`eval`]), training
//! ([`train`]) and the thesis's real-robot trials ([`trials`]).

pub mod eval;
pub mod train;
pub mod trials;
