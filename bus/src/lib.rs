//! placeholder (the lead is writing the bus API here)
pub mod messages;
pub mod schema;
pub use messages::*;
