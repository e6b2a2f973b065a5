//! How a run shows where it is: a bar on a terminal, a line per tenth of the run elsewhere (a
//! log file, a CI job), or a counter a caller reads and shows itself (the Python binding
//! writes lines to `sys.stderr` from it).
use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;

/// How a run shows its progress.
#[derive(Debug, Clone, Default)]
pub enum Progress {
    /// Not at all.
    #[default]
    Off,
    /// On standard error: a bar where it is a terminal, otherwise a line at every tenth of
    /// the run (a log file or a CI job shows where a long run is).
    Stderr,
    /// Into a counter the caller reads and shows (the Python binding does, on `sys.stderr`).
    Counter(std::sync::Arc<ProgressCounter>),
}

/// Steps done out of the run's total, updated every 100 steps.
#[derive(Debug, Default)]
pub struct ProgressCounter {
    /// Steps simulated so far.
    pub done: std::sync::atomic::AtomicUsize,
    /// Steps the run will take (0 until the run has started).
    pub total: std::sync::atomic::AtomicUsize,
}

/// Shows a run's progress as [`Progress`] asks.
pub(crate) enum Shown {
    Off,
    Bar(indicatif::ProgressBar),
    Lines {
        steps: usize,
        dt: f64,
        next_tenth: usize,
        wall: Instant,
    },
    Counter(std::sync::Arc<ProgressCounter>),
}

impl Shown {
    pub(crate) fn new(progress: &Progress, steps: usize, dt: f64) -> Self {
        use std::io::IsTerminal;
        match progress {
            Progress::Off => Shown::Off,
            Progress::Stderr if std::io::stderr().is_terminal() => {
                let bar = indicatif::ProgressBar::new(steps as u64);
                bar.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{bar:40} {pos}/{len} steps ({eta} left)",
                    )
                    .expect("valid template"),
                );
                Shown::Bar(bar)
            }
            Progress::Stderr => Shown::Lines {
                steps,
                dt,
                next_tenth: 1,
                wall: Instant::now(),
            },
            Progress::Counter(counter) => {
                counter.total.store(steps, Relaxed);
                counter.done.store(0, Relaxed);
                Shown::Counter(counter.clone())
            }
        }
    }

    /// `step` steps are done (called every 100 steps and at the end).
    pub(crate) fn update(&mut self, step: usize) {
        match self {
            Shown::Off => {}
            Shown::Bar(bar) => bar.set_position(step as u64),
            Shown::Lines {
                steps,
                dt,
                next_tenth,
                wall,
            } => {
                while *next_tenth <= 10 && step * 10 >= *next_tenth * *steps {
                    eprintln!(
                        "progress: {:>3} % ({:.3} of {:.3} s simulated, {:.1} s wall)",
                        *next_tenth * 10,
                        step as f64 * *dt,
                        *steps as f64 * *dt,
                        wall.elapsed().as_secs_f64()
                    );
                    *next_tenth += 1;
                }
            }
            Shown::Counter(counter) => counter.done.store(step, Relaxed),
        }
    }

    pub(crate) fn finish(self) {
        if let Shown::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}
