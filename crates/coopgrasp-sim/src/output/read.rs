//! Reading an MCAP log back: every message with its topic and log time, and the coopgrasp
//! metadata records (scenario, summary); a truncated file yields what came before the cut.
use std::path::Path;

use super::error::LogError;

/// One logged message.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedMessage {
    /// Topic.
    pub topic: String,
    /// Log time (ns; simulated time).
    pub log_time: u64,
    /// The JSON message.
    pub data: String,
}

/// What [`read_log`] found in an MCAP file.
#[derive(Debug, Clone, Default)]
pub struct LogContents {
    /// Every message, in file order.
    pub messages: Vec<LoggedMessage>,
    /// The run's summary (metadata record `coopgrasp.summary`), absent when the run did not
    /// finish.
    pub summary: Option<String>,
    /// The scenario (metadata record `coopgrasp.scenario`, JSON).
    pub scenario: Option<String>,
    /// Whether the file ended properly (a killed run leaves a readable prefix).
    pub complete: bool,
}

/// Reads the messages and coopgrasp metadata of an MCAP file; a truncated file yields the
/// messages before the cut and `complete = false`.
pub fn read_log(path: &Path) -> Result<LogContents, LogError> {
    let bytes = std::fs::read(path)?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not an MCAP file (bad magic)",
        )));
    }
    let mut out = LogContents {
        complete: true,
        ..Default::default()
    };
    let stream = mcap::MessageStream::new(&bytes)?;
    for message in stream {
        match message {
            Ok(m) => out.messages.push(LoggedMessage {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                data: String::from_utf8_lossy(&m.data).into_owned(),
            }),
            Err(_) => {
                out.complete = false;
                break;
            }
        }
    }
    if let Ok(reader) = mcap::read::LinearReader::new(&bytes) {
        for record in reader {
            match record {
                Ok(mcap::records::Record::Metadata(m)) => {
                    let value = m.metadata.get("json").cloned();
                    match m.name.as_str() {
                        "coopgrasp.summary" => out.summary = value,
                        "coopgrasp.scenario" => out.scenario = value,
                        _ => {}
                    }
                }
                Ok(_) => {}
                Err(_) => {
                    out.complete = false;
                    break;
                }
            }
        }
    }
    Ok(out)
}
