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
    /// A record of the file cannot be what it claims (a corrupt byte), found before anything
    /// is decoded or allocated for it.
    #[error("corrupt MCAP record at byte {offset}: {reason}")]
    Corrupt {
        /// Where the record starts in the file.
        offset: usize,
        /// What is implausible.
        reason: String,
    },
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
