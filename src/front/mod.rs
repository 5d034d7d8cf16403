//! The front-ends a user or another program talks to: the batch API ([`batch`]), the
//! policy server ([`serve`]), state probes ([`probe`]), drawn scenes ([`scene`]) and
//! replays ([`replay`]).

pub mod batch;
pub mod probe;
pub mod replay;
pub mod scene;
pub mod serve;
