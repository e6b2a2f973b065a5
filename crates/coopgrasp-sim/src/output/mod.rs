//! Writers and readers over recorded samples: the MCAP log for Foxglove ([`mcap`]), the
//! summary and CSV series of the seed's figures ([`csv`], its numbers formatted by `decimal`), the thread that writes both during
//! a run ([`writer`]), and reading a log back ([`read`]).
pub mod csv;
mod decimal;
pub mod error;
pub mod mcap;
pub mod read;
pub mod writer;

pub use self::csv::write_outputs;
pub use self::error::LogError;
pub use self::mcap::McapLog;
pub use self::read::{read_log, read_log_bytes, LogContents, LoggedMessage};
