//! The subcommands that are flags around one crate call: each a clap `Args` struct with its own
//! `run`, returning the exit code. (`demo`, `train`, `eval` and `node` live in their own modules
//! beside this one.)

pub mod bench;
pub mod bus;
pub mod config;
pub mod echo;
pub mod events;
pub mod export;
pub mod plugins;
pub mod reward;
pub mod robot_emulator;
pub mod run;
pub mod session;
