//! The tools, one module each: its flags (clap derive) and its `main`, a function from its
//! command line to its exit code ([`crate::run`]).

pub mod augment;
pub mod eval;
pub mod inspect;
pub mod manifest;
pub mod occgen;
pub mod shards;
pub mod synth;
pub mod validate;
