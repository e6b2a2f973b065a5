//! A run's file outputs on a thread of their own. Encoding the MCAP log (JSON, zstd) and the
//! CSV series took as long as simulating, so the run loop hands each step's sample over a
//! bounded channel and goes on. Samples travel in boxes that come back to be refilled: past the
//! first [`DEPTH`] steps no sample is allocated. They go over in batches of [`BATCH`], so that
//! the writer is woken once a batch, not once a step (a wake-up and its context switch cost as
//! much as writing a sample). One writer writes in the order it receives, so the files are
//! byte-identical to writing them in the loop.
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::sync::Arc;
use std::thread::JoinHandle;

use super::csv::CsvSeries;
use super::{LogError, McapLog};
use crate::record::{Sample, Summary};

/// Samples queued for the writer at most, in batches of [`BATCH`] (besides the batch being
/// filled and the one being written): the loop waits when the writer is this far behind.
pub const DEPTH: usize = 256;

/// Samples handed over at once.
pub const BATCH: usize = 16;

/// One sample to write to the MCAP log (`mcap`) and/or the CSV series (`csv`).
struct Entry {
    sample: Box<Sample>,
    mcap: bool,
    csv: bool,
}

enum Job {
    /// Write the samples, in order.
    Samples(Vec<Entry>),
    /// Answer, with the seconds spent writing so far, once everything before is written.
    Drain(SyncSender<f64>),
    /// Write the summary and close the files.
    Finish(Box<Summary>),
}

/// The writer thread of a run's MCAP log and CSV series.
pub struct OutputThread {
    jobs: Option<SyncSender<Job>>,
    empty: Receiver<Box<Sample>>,
    /// Batch vectors back from the writer, emptied.
    empty_batches: Receiver<Vec<Entry>>,
    /// The batch being filled.
    pending: Vec<Entry>,
    failed: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<(), LogError>>>,
}

/// A CSV series could not be written into `dir` (or created there).
pub(crate) fn csv_error(dir: &std::path::Path, e: std::io::Error) -> LogError {
    LogError::Io(std::io::Error::new(
        e.kind(),
        format!("CSV series in {}: {e}", dir.display()),
    ))
}

impl OutputThread {
    /// Starts the writer of `mcap` and of the CSV series `csv` (with its directory, for
    /// messages); fails where the system cannot start a thread.
    pub fn spawn(
        mut mcap: Option<McapLog>,
        csv: Option<(CsvSeries, PathBuf)>,
    ) -> Result<Self, LogError> {
        let (jobs, incoming) = sync_channel::<Job>(DEPTH / BATCH);
        let (give_back, empty) = sync_channel::<Box<Sample>>(DEPTH + 3 * BATCH);
        let (give_back_batch, empty_batches) = sync_channel::<Vec<Entry>>(DEPTH / BATCH + 3);
        let failed = Arc::new(AtomicBool::new(false));
        let flag = failed.clone();
        let handle = std::thread::Builder::new()
            .name("coopgrasp-output".into())
            .spawn(move || {
                let mut csv = csv;
                let mut busy = std::time::Duration::ZERO;
                let work = || -> Result<(), LogError> {
                    for job in incoming {
                        let start = std::time::Instant::now();
                        match job {
                            Job::Samples(mut batch) => {
                                for entry in batch.drain(..) {
                                    if let (true, Some(log)) = (entry.mcap, mcap.as_mut()) {
                                        log.log(&entry.sample)?;
                                    }
                                    if let (true, Some((series, dir))) = (entry.csv, csv.as_mut()) {
                                        series
                                            .write(&entry.sample)
                                            .map_err(|e| csv_error(dir, e))?;
                                    }
                                    // The loop may have stopped taking them back: then it is
                                    // done.
                                    let _ = give_back.try_send(entry.sample);
                                }
                                let _ = give_back_batch.try_send(batch);
                                busy += start.elapsed();
                            }
                            Job::Drain(done) => {
                                let _ = done.send(busy.as_secs_f64());
                            }
                            Job::Finish(summary) => {
                                if let Some((series, dir)) = csv.take() {
                                    series.finish().map_err(|e| csv_error(&dir, e))?;
                                }
                                if let Some(log) = mcap.take() {
                                    log.finish(&summary)?;
                                }
                                return Ok(());
                            }
                        }
                    }
                    // The run stopped early (its error is its own): the files are closed as
                    // they are dropped, as they were when written in the loop.
                    Ok(())
                };
                let result = work();
                if result.is_err() {
                    flag.store(true, Ordering::Release);
                }
                result
            })
            .map_err(|e| {
                LogError::Io(std::io::Error::new(
                    e.kind(),
                    format!("cannot start the output thread: {e}"),
                ))
            })?;
        Ok(OutputThread {
            jobs: Some(jobs),
            empty,
            empty_batches,
            pending: Vec::with_capacity(BATCH),
            failed,
            handle: Some(handle),
        })
    }

    /// Hands `sample` to the writer (for the MCAP log where `mcap`, the CSV series where
    /// `csv`). Fails with the writer's error once it has failed.
    pub fn send(&mut self, sample: &Sample, mcap: bool, csv: bool) -> Result<(), LogError> {
        if self.failed.load(Ordering::Acquire) {
            return Err(self.join_error());
        }
        let boxed = match self.empty.try_recv() {
            Ok(mut b) => {
                b.copy_from(sample);
                b
            }
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => Box::new(sample.clone()),
        };
        self.pending.push(Entry {
            sample: boxed,
            mcap,
            csv,
        });
        if self.pending.len() == BATCH {
            self.flush()
        } else {
            Ok(())
        }
    }

    /// Hands the batch being filled (if any) to the writer.
    fn flush(&mut self) -> Result<(), LogError> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let next = match self.empty_batches.try_recv() {
            Ok(batch) => batch,
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => Vec::with_capacity(BATCH),
        };
        let full = std::mem::replace(&mut self.pending, next);
        match self.jobs.as_ref().map(|j| j.send(Job::Samples(full))) {
            Some(Ok(())) => Ok(()),
            // The writer stopped: it failed.
            _ => Err(self.join_error()),
        }
    }

    /// Waits until every sample handed over so far is written (so that a run's wall time
    /// includes its outputs) and returns the seconds the writer has spent writing; fails with
    /// the writer's error.
    pub fn drain(&mut self) -> Result<f64, LogError> {
        self.flush()?;
        let (done, wait) = sync_channel(1);
        let sent = self.jobs.as_ref().map(|j| j.send(Job::Drain(done)));
        match (sent, wait.recv()) {
            (Some(Ok(())), Ok(busy)) if !self.failed.load(Ordering::Acquire) => Ok(busy),
            _ => Err(self.join_error()),
        }
    }

    /// Writes `summary`, closes the files and waits for the writer.
    pub fn finish(mut self, summary: &Summary) -> Result<(), LogError> {
        self.flush()?;
        let finish = Job::Finish(Box::new(summary.clone()));
        if let Some(jobs) = self.jobs.take() {
            // A failed writer has dropped its end: its error comes from the join.
            let _ = jobs.send(finish);
        }
        self.join()
    }

    fn join(&mut self) -> Result<(), LogError> {
        self.jobs = None;
        match self.handle.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(LogError::Io(std::io::Error::other(
                "the output thread panicked",
            ))),
            None => Ok(()),
        }
    }

    fn join_error(&mut self) -> LogError {
        match self.join() {
            Err(e) => e,
            Ok(()) => LogError::Io(std::io::Error::other(
                "the output thread stopped without an error",
            )),
        }
    }
}

impl Drop for OutputThread {
    /// A run that stops early still leaves its files written up to where it stopped.
    fn drop(&mut self) {
        if !self.failed.load(Ordering::Acquire) {
            let _ = self.flush();
        }
        let _ = self.join();
    }
}
