//! Reading logs that are cut or corrupt: a cut file gives its prefix and `complete = false`;
//! a chunk whose header, sizes, CRC or inner record lengths are wrong is `LogError::Corrupt`
//! with its byte offset — before the mcap crate reserves memory for what it claims (each of
//! these aborted the process: found by flipping bytes and by the `mcap_reader` fuzz target).
use coopgrasp_sim::output::{read_log_bytes, LogError};
use coopgrasp_sim::run::{run_with, RunOptions};
use coopgrasp_sim::scenario::{Positive, Scenario};

fn log() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut s = Scenario::default_paper();
    s.simulation.duration = Positive(2.5);
    run_with(
        &s,
        &RunOptions {
            mcap: Some(path.clone()),
            reproducible: true,
            ..Default::default()
        },
    )
    .unwrap();
    std::fs::read(path).unwrap()
}

/// Offsets of the top-level records with `opcode`.
fn records(bytes: &[u8], opcode: u8) -> Vec<usize> {
    let (mut at, mut out) = (8, Vec::new());
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == opcode {
            out.push(at);
        }
        at += 9 + len;
    }
    out
}

fn chunks(bytes: &[u8]) -> Vec<usize> {
    records(bytes, 0x06)
}

#[test]
fn a_cut_log_gives_its_prefix() {
    let bytes = log();
    let whole = read_log_bytes(&bytes).unwrap();
    assert!(whole.complete, "complete");
    assert!(whole.summary.is_some(), "summary");
    assert!(whole.scenario.is_some(), "scenario");
    let c = chunks(&bytes);
    assert!(c.len() >= 3, "{c:?}");
    // Cut inside the third chunk: the first two chunks' messages, and the scenario.
    let cut = read_log_bytes(&bytes[..c[2] + 100]).unwrap();
    assert!(!cut.complete && cut.summary.is_none());
    assert!(!cut.messages.is_empty() && cut.messages.len() < whole.messages.len());
    assert_eq!(cut.messages[..], whole.messages[..cut.messages.len()]);
}

#[test]
fn corrupt_chunks_are_errors_naming_the_offset() {
    let bytes = log();
    let c = chunks(&bytes)[1];
    let corrupt = |edit: &dyn Fn(&mut Vec<u8>), keep: usize| -> String {
        let mut b = bytes.clone();
        edit(&mut b);
        b.truncate(keep);
        match read_log_bytes(&b) {
            Err(e @ LogError::Corrupt { .. }) => e.to_string(),
            other => panic!("{:?}", other.map(|x| x.messages.len())),
        }
    };
    let huge =
        |b: &mut Vec<u8>| b[c + 9 + 16..c + 9 + 24].copy_from_slice(&(7u64 << 60).to_le_bytes());
    // A declared uncompressed size of 8e18 bytes, in a whole chunk and in a cut one.
    let e = corrupt(&huge, bytes.len());
    assert!(e.starts_with(&format!("corrupt MCAP record at byte {c}: chunk declares an uncompressed size of 8070450532247928832 bytes")), "{e}");
    let e = corrupt(&huge, c + 200);
    assert!(
        e.contains("uncompressed size of 8070450532247928832"),
        "{e}"
    );
    // A string claiming 3 GB in the header record (found by the fuzzer: out of memory).
    let e = corrupt(
        &|b: &mut Vec<u8>| b[8 + 9..8 + 13].copy_from_slice(&0xC000_0000u32.to_le_bytes()),
        bytes.len(),
    );
    assert!(
        e.starts_with("corrupt MCAP record at byte 8: a field at byte 4 declares 3221225472 bytes"),
        "{e}"
    );
    // A chunk index whose map length is not a whole number of its 10-byte entries: the crate
    // would read every later field misaligned (a 3 GB string: found by the long fuzz run).
    let index = records(&bytes, 0x08)[0];
    let e = corrupt(
        &|b: &mut Vec<u8>| b[index + 9 + 32..index + 9 + 36].copy_from_slice(&24u32.to_le_bytes()),
        bytes.len(),
    );
    assert!(e.starts_with(&format!("corrupt MCAP record at byte {index}: a field at byte 32 declares 24 bytes of 10-byte entries")), "{e}");
    // A flipped bit inside the compressed records: the CRC (or zstd) says so.
    let e = corrupt(&|b: &mut Vec<u8>| b[c + 2000] ^= 0x10, bytes.len());
    assert!(
        e.contains(&format!("at byte {c}")) && (e.contains("CRC") || e.contains("zstd")),
        "{e}"
    );
}

/// The outputs are written on their own thread: a write that fails there is still the run's
/// error, naming the file's directory and the reason (here `object.csv` is /dev/full, whose
/// writes fail with "No space left on device").
#[cfg(target_os = "linux")]
#[test]
fn a_failed_write_on_the_output_thread_is_the_runs_error() {
    let dir = std::env::temp_dir().join(format!("coopgrasp-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let _ = std::fs::remove_file(dir.join("object.csv"));
    std::os::unix::fs::symlink("/dev/full", dir.join("object.csv")).unwrap();
    let s = Scenario::default_paper();
    let e = run_with(
        &s,
        &RunOptions {
            duration: Some(2.0),
            csv: Some(dir.clone()),
            ..Default::default()
        },
    )
    .err()
    .expect("the CSV cannot be written");
    let message = e.to_string();
    assert!(
        message.contains(&format!("CSV series in {}", dir.display()))
            && message.contains("No space left on device"),
        "{message}"
    );
    assert_eq!(e.kind(), coopgrasp_sim::run::FailureKind::Internal);
    std::fs::remove_dir_all(&dir).unwrap();
}
