//! Reading an MCAP log back: every message with its topic and log time, and the coopgrasp
//! metadata records (scenario, summary); a truncated file yields what came before the cut.
//!
//! Before the `mcap` crate decodes anything, the file's top-level records are walked here, each
//! chunk's declared uncompressed size is bounded and its CRC checked (zstd, lz4 or none, with
//! the crates `mcap` itself uses): the crate reserves memory for sizes it reads before it can
//! know they are wrong, so one flipped bit in a chunk header or inside its compressed data
//! aborted the process ("memory allocation of 7018360988691164012 bytes failed"). A corrupt
//! chunk is [`LogError::Corrupt`] with its byte offset; a record whose length runs past the
//! end of the file is left to the crate (a killed run's cut last chunk: the prefix is read).
//! Reading decompresses each chunk twice; reading is not on a hot path.
use std::io::Read as _;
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
    check_chunk_sizes(&bytes)?;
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

/// Largest uncompressed chunk accepted (bytes): far above what any writer uses (ours: 1 MiB),
/// far below what a corrupt header can claim.
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Largest ratio of a chunk's uncompressed to compressed size accepted (zstd on this
/// project's JSON: about 20; on long runs of one byte a few thousand).
pub const MAX_COMPRESSION_RATIO: u64 = 1 << 16;

/// Walks the top-level records (opcode u8, length u64, body), bounds each chunk's uncompressed
/// size by [`MAX_CHUNK_BYTES`] and [`MAX_COMPRESSION_RATIO`], and checks its CRC.
fn check_chunk_sizes(bytes: &[u8]) -> Result<(), LogError> {
    const CHUNK: u8 = 0x06;
    let u64_at = |at: usize| -> Option<u64> {
        bytes
            .get(at..at.checked_add(8)?)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    };
    let u32_at = |at: usize| -> Option<u32> {
        bytes
            .get(at..at.checked_add(4)?)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
    };
    let mut at = mcap::MAGIC.len();
    while at < bytes.len() {
        let offset = at;
        let opcode = bytes[at];
        let Some(len) = u64_at(at + 1) else {
            return Ok(()); // a cut header: the crate reports the truncation
        };
        let body = at + 9;
        let Some(end) = usize::try_from(len).ok().and_then(|l| body.checked_add(l)) else {
            return Ok(());
        };
        if end > bytes.len() {
            return Ok(()); // a record cut by a kill, or a corrupt length: the crate stops there
        }
        if opcode == CHUNK {
            // message_start_time u64, message_end_time u64, uncompressed_size u64,
            // uncompressed_crc u32, compression (u32 length + bytes), records length u64.
            let corrupt = |reason: String| LogError::Corrupt { offset, reason };
            let uncompressed = u64_at(body + 16)
                .ok_or_else(|| corrupt("chunk header shorter than its fields".into()))?;
            let compression_len = u32_at(body + 28)
                .ok_or_else(|| corrupt("chunk header shorter than its fields".into()))?;
            let records_len = (body + 32)
                .checked_add(compression_len as usize)
                .and_then(u64_at)
                .ok_or_else(|| corrupt("chunk header shorter than its fields".into()))?;
            if records_len > len {
                return Err(corrupt(format!(
                    "chunk declares {records_len} bytes of records in a {len}-byte record"
                )));
            }
            let bound = MAX_CHUNK_BYTES.min(
                records_len
                    .saturating_mul(MAX_COMPRESSION_RATIO)
                    .max(1 << 20),
            );
            if uncompressed > bound {
                return Err(corrupt(format!(
                    "chunk declares an uncompressed size of {uncompressed} bytes for {records_len} compressed (at most {bound} accepted)"
                )));
            }
            let crc = u32_at(body + 24).expect("inside the checked header");
            let compression = &bytes[body + 32..body + 32 + compression_len as usize];
            let records_at = body + 32 + compression_len as usize + 8;
            let records = bytes
                .get(records_at..records_at + records_len as usize)
                .ok_or_else(|| corrupt("chunk records run past the record".into()))?;
            check_chunk_crc(compression, records, uncompressed, crc).map_err(corrupt)?;
        }
        at = end;
    }
    Ok(())
}

/// Decompresses a chunk's records into a buffer of the declared size and compares their CRC-32
/// with the declared one (0: none declared). The `mcap` crate parses the records as it
/// decompresses them, so a corrupt byte inside the compressed data became a record length it
/// reserved memory for (another abort); a chunk that does not match its CRC is refused whole.
fn check_chunk_crc(
    compression: &[u8],
    records: &[u8],
    uncompressed: u64,
    crc: u32,
) -> Result<(), String> {
    if crc == 0 {
        return Ok(());
    }
    let size = uncompressed as usize; // bounded by MAX_CHUNK_BYTES
    let data = match compression {
        b"" => std::borrow::Cow::Borrowed(records),
        b"zstd" => std::borrow::Cow::Owned(
            zstd::bulk::decompress(records, size).map_err(|e| format!("zstd: {e}"))?,
        ),
        b"lz4" => {
            let mut out = Vec::with_capacity(size);
            let mut decoder = lz4::Decoder::new(records).map_err(|e| format!("lz4: {e}"))?;
            std::io::Read::take(&mut decoder, uncompressed + 1)
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4: {e}"))?;
            std::borrow::Cow::Owned(out)
        }
        other => {
            return Err(format!(
                "unknown chunk compression '{}'",
                String::from_utf8_lossy(other)
            ))
        }
    };
    if data.len() as u64 != uncompressed {
        return Err(format!(
            "chunk decompresses to {} bytes, declares {uncompressed}",
            data.len()
        ));
    }
    let calculated = crc32fast::hash(&data);
    if calculated != crc {
        return Err(format!(
            "chunk CRC {calculated:#010x} does not match the declared {crc:#010x}"
        ));
    }
    Ok(())
}
