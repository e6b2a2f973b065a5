//! Why writing or reading a log failed.

/// Logging failed.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The MCAP writer failed.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// I/O.
    #[error("log file: {0}")]
    Io(#[from] std::io::Error),
    /// A value to be logged is NaN or infinite.
    #[error("non-finite value in topic {topic}, field {field} at t = {t:.3} s")]
    NonFinite {
        /// Topic.
        topic: String,
        /// JSON path of the field.
        field: String,
        /// Time.
        t: f64,
    },
}
