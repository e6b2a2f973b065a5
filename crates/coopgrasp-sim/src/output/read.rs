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
    read_log_bytes(&std::fs::read(path)?)
}

/// [`read_log`] of the file's bytes.
pub fn read_log_bytes(bytes: &[u8]) -> Result<LogContents, LogError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not an MCAP file (bad magic)",
        )));
    }
    // The crate reads only the checked prefix: a record cut by a kill (or by a corrupt length)
    // ends it, so the cut last chunk's messages are lost (≤ 1 s of a run: the writer closes a
    // chunk every simulated second).
    let checked = check_chunk_sizes(bytes)?;
    let cut = checked < bytes.len();
    let bytes = &bytes[..checked];
    let mut out = LogContents {
        complete: !cut,
        ..Default::default()
    };
    let options = if cut {
        mcap::read::Options::IgnoreEndMagic.into()
    } else {
        Default::default()
    };
    let stream = mcap::MessageStream::new_with_options(bytes, options)?;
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
    let options = if cut {
        mcap::read::Options::IgnoreEndMagic.into()
    } else {
        Default::default()
    };
    if let Ok(reader) = mcap::read::LinearReader::new_with_options(bytes, options) {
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
fn check_chunk_sizes(bytes: &[u8]) -> Result<usize, LogError> {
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
        if &bytes[at..] == mcap::MAGIC {
            break; // the closing magic after the footer
        }
        let offset = at;
        let opcode = bytes[at];
        let Some(len) = u64_at(at + 1) else {
            return Ok(offset); // a cut header
        };
        let body = at + 9;
        let Some(end) = usize::try_from(len).ok().and_then(|l| body.checked_add(l)) else {
            return Ok(offset);
        };
        // A chunk cut by a kill (or a corrupt length) still has its header: its declared
        // sizes are bounded before the crate reserves them; its CRC cannot be checked.
        let cut = end > bytes.len();
        if opcode == CHUNK {
            // message_start_time u64, message_end_time u64, uncompressed_size u64,
            // uncompressed_crc u32, compression (u32 length + bytes), records length u64.
            let corrupt = |reason: String| LogError::Corrupt { offset, reason };
            let header = |field: Option<u64>| {
                field.ok_or_else(|| corrupt("chunk header shorter than its fields".into()))
            };
            let (Some(uncompressed), Some(compression_len)) =
                (u64_at(body + 16), u32_at(body + 28))
            else {
                return if cut {
                    Ok(offset)
                } else {
                    Err(corrupt("chunk header shorter than its fields".into()))
                };
            };
            let records_field = (body + 32).checked_add(compression_len as usize);
            let records_len = match records_field.and_then(u64_at) {
                Some(r) => r,
                None if cut => return Ok(offset),
                None => header(None)?,
            };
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
            if cut {
                return Ok(offset);
            }
            let crc = u32_at(body + 24).expect("inside the checked header");
            let compression = &bytes[body + 32..body + 32 + compression_len as usize];
            let records_at = body + 32 + compression_len as usize + 8;
            let records = bytes
                .get(records_at..records_at + records_len as usize)
                .ok_or_else(|| corrupt("chunk records run past the record".into()))?;
            check_chunk_crc(compression, records, uncompressed, crc).map_err(corrupt)?;
        } else if cut {
            return Ok(offset); // a record cut by a kill, or a corrupt length
        } else {
            check_record_fields(opcode, &bytes[body..end])
                .map_err(|reason| LogError::Corrupt { offset, reason })?;
        }
        at = end;
    }
    Ok(bytes.len())
}

/// Decompresses a chunk's records into a buffer of the declared size, compares their CRC-32
/// with the declared one (0: none declared) and bounds each record's length by the chunk. The `mcap` crate parses the records as it
/// decompresses them, so a corrupt byte inside the compressed data became a record length it
/// reserved memory for (another abort); a chunk that does not match its CRC is refused whole.
fn check_chunk_crc(
    compression: &[u8],
    records: &[u8],
    uncompressed: u64,
    crc: u32,
) -> Result<(), String> {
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
    if crc != 0 {
        let calculated = crc32fast::hash(&data);
        if calculated != crc {
            return Err(format!(
                "chunk CRC {calculated:#010x} does not match the declared {crc:#010x}"
            ));
        }
    }
    // The records inside (opcode u8, length u64): each within the chunk (without a CRC this is
    // the only check; the crate reserves what a length says).
    let mut at = 0usize;
    while at < data.len() {
        let len = data
            .get(at + 1..at + 9)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
            .ok_or_else(|| format!("a record header at chunk byte {at} is cut"))?;
        let remaining = (data.len() - at - 9) as u64;
        if len > remaining {
            return Err(format!(
                "a record at chunk byte {at} declares {len} bytes, {remaining} remain"
            ));
        }
        check_record_fields(data[at], &data[at + 9..at + 9 + len as usize])
            .map_err(|e| format!("the record at chunk byte {at}: {e}"))?;
        at += 9 + len as usize;
    }
    Ok(())
}

/// Checks that every length-prefixed field of an MCAP record body (strings, byte arrays, maps
/// and their entries) fits in the body: the `mcap` crate allocates a field's declared length
/// before reading it (a string claiming 3 GB in a Header record made the fuzzer run out of
/// memory). Layouts from the MCAP specification; unknown opcodes are left to the crate.
fn check_record_fields(opcode: u8, body: &[u8]) -> Result<(), String> {
    #[derive(Clone, Copy)]
    enum Field {
        Fixed(usize),
        Str,
        Bytes32,
        Bytes64,
        Map,
        /// A u32 byte length of fixed-size entries (the crate reads whole entries: a length that
        /// is not a multiple misaligns every field after it).
        Entries(usize),
    }
    use Field::*;
    let layout: &[Field] = match opcode {
        0x01 => &[Str, Str],
        0x03 => &[Fixed(2), Str, Str, Bytes32],
        0x04 => &[Fixed(4), Str, Str, Map],
        0x07 => &[Fixed(2), Entries(16)],
        0x08 => &[Fixed(32), Entries(10), Fixed(8), Str, Fixed(16)],
        0x09 => &[Fixed(16), Str, Str, Bytes64, Fixed(4)],
        0x0A => &[Fixed(40), Str, Str],
        0x0B => &[Fixed(42), Entries(10)],
        0x0C => &[Str, Map],
        0x0D => &[Fixed(16), Str],
        _ => return Ok(()),
    };
    let mut at = 0usize;
    let len_at = |at: usize, width: usize| -> Result<usize, String> {
        let b = body
            .get(at..at + width)
            .ok_or_else(|| format!("field at byte {at} runs past the record"))?;
        let mut raw = [0u8; 8];
        raw[..width].copy_from_slice(b);
        usize::try_from(u64::from_le_bytes(raw))
            .map_err(|_| format!("field at byte {at} is too long"))
    };
    let take = |at: usize, n: usize| -> Result<usize, String> {
        at.checked_add(n)
            .filter(|&end| end <= body.len())
            .ok_or_else(|| {
                format!(
                    "a field at byte {at} declares {n} bytes, {} remain",
                    body.len().saturating_sub(at)
                )
            })
    };
    for field in layout {
        at = match *field {
            Fixed(n) => take(at, n)?,
            Str | Bytes32 => {
                let n = len_at(at, 4)?;
                take(at + 4, n)?
            }
            Entries(size) => {
                let n = len_at(at, 4)?;
                if n % size != 0 {
                    return Err(format!(
                        "a field at byte {at} declares {n} bytes of {size}-byte entries"
                    ));
                }
                take(at + 4, n)?
            }
            Bytes64 => {
                let n = len_at(at, 8)?;
                take(at + 8, n)?
            }
            Map => {
                // A u32 byte length, then string → string entries.
                let n = len_at(at, 4)?;
                let end = take(at + 4, n)?;
                let mut entry = at + 4;
                while entry < end {
                    for _ in 0..2 {
                        let k = len_at(entry, 4)?;
                        entry = take(entry + 4, k)?;
                        if entry > end {
                            return Err(format!("a map entry runs past its map at byte {entry}"));
                        }
                    }
                }
                end
            }
        };
    }
    Ok(())
}
