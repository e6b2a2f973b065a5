//! The embedded example's entry points: the firmware (`target_os = "none"`: cortex-m-rt,
//! semihosting for output and exit, SysTick under QEMU's `-icount` for instruction counts,
//! stack painting for peak stack) and the host program printing the same values.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]

#[cfg(target_os = "none")]
mod firmware {
    use core::sync::atomic::{AtomicU32, Ordering};

    use coopgrasp_embedded::{run, Meter, Workload};
    use cortex_m::peripheral::syst::SystClkSource;
    use cortex_m_rt::{entry, exception};
    use cortex_m_semihosting::{debug, hio};

    /// SysTick wraps (its counter is 24 bits).
    static WRAPS: AtomicU32 = AtomicU32::new(0);
    /// The whole workload, built at compile time (no allocator, no stack temporary).
    static mut WORKLOAD: Workload = Workload::new();
    /// The stack-painting pattern.
    const PAINT: u32 = 0xC0FF_EE00;

    extern "C" {
        static mut __sheap: u32;
        static _stack_start: u32;
    }

    #[exception]
    fn SysTick() {
        WRAPS.fetch_add(1, Ordering::Relaxed);
    }

    /// Elapsed SysTick ticks since it started.
    #[inline(never)]
    fn ticks() -> u64 {
        loop {
            let before = WRAPS.load(Ordering::Relaxed);
            let current = cortex_m::peripheral::SYST::get_current();
            if WRAPS.load(Ordering::Relaxed) == before {
                return u64::from(before) * (1 << 24) + u64::from(0x00FF_FFFF - current);
            }
        }
    }

    /// Fills the free stack below the current frame with the pattern.
    #[inline(never)]
    fn paint() {
        let bottom = core::ptr::addr_of_mut!(__sheap);
        let sp = cortex_m::register::msp::read() as usize - 256;
        let mut p = bottom;
        while (p as usize) < sp {
            // SAFETY: [__sheap, sp) is RAM below the live stack, owned by nobody else.
            unsafe {
                p.write_volatile(PAINT);
                p = p.add(1);
            }
        }
    }

    /// Bytes of stack ever used since the last paint (from the top of RAM).
    fn peak_stack() -> usize {
        let mut p = core::ptr::addr_of_mut!(__sheap) as *const u32;
        // SAFETY: reads the painted RAM region word by word up to the first overwritten word.
        unsafe {
            while p.read_volatile() == PAINT {
                p = p.add(1);
            }
        }
        core::ptr::addr_of!(_stack_start) as usize - p as usize
    }

    /// SysTick ticks → instructions, calibrated at start-up on a loop of known length.
    struct Counter {
        start: u64,
        /// Stack depth (bytes from the top of RAM) where the measured call starts.
        depth: usize,
        /// The deepest stack seen (bytes from the top of RAM), over all measurements.
        deepest: usize,
        overhead: u64,
        ticks_per_65536_instructions: u64,
    }

    impl Counter {
        fn calibrate() -> Self {
            let mut c = Counter {
                start: 0,
                depth: 0,
                deepest: 0,
                overhead: 0,
                ticks_per_65536_instructions: 65536,
            };
            c.start = ticks();
            c.overhead = ticks() - c.start;
            // 2 instructions per iteration (subs, bne), 2^20 iterations.
            let n: u32 = 1 << 20;
            let t0 = ticks();
            // SAFETY: a register-only countdown loop.
            unsafe {
                core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _);
            }
            let t1 = ticks();
            c.ticks_per_65536_instructions = (t1 - t0 - c.overhead) * 65536 / (2 * u64::from(n));
            c
        }
    }

    impl Meter for Counter {
        fn start(&mut self) {
            paint();
            self.depth = core::ptr::addr_of!(_stack_start) as usize
                - cortex_m::register::msp::read() as usize;
            self.start = ticks();
        }
        fn stop(&mut self) -> Option<(u64, usize)> {
            let elapsed = ticks() - self.start - self.overhead;
            let instructions = (elapsed * 65536 + self.ticks_per_65536_instructions / 2)
                / self.ticks_per_65536_instructions;
            let peak = peak_stack();
            self.deepest = self.deepest.max(peak);
            // The call's own stack: below the depth where it started.
            Some((instructions, peak.saturating_sub(self.depth)))
        }
    }

    #[entry]
    fn main() -> ! {
        let mut core = cortex_m::Peripherals::take().expect("taken once");
        core.SYST.set_clock_source(SystClkSource::Core);
        core.SYST.set_reload(0x00FF_FFFF);
        core.SYST.clear_current();
        core.SYST.enable_interrupt();
        core.SYST.enable_counter();
        let mut out = hio::hstdout().expect("semihosting");
        let mut counter = Counter::calibrate();
        let _ = core::fmt::Write::write_fmt(
            &mut out,
            format_args!(
                "calibration {} ticks per 65536 instructions\n",
                counter.ticks_per_65536_instructions
            ),
        );
        // SAFETY: the only reference to the workload, taken once before anything else runs.
        let workload = unsafe { &mut *core::ptr::addr_of_mut!(WORKLOAD) };
        let code = match run(workload, &mut out, &mut counter) {
            Ok(()) => {
                let _ = core::fmt::Write::write_fmt(
                    &mut out,
                    format_args!("deepest-stack {}\n", counter.deepest),
                );
                debug::EXIT_SUCCESS
            }
            Err(e) => {
                let _ = core::fmt::Write::write_fmt(&mut out, format_args!("error {e}\n"));
                debug::EXIT_FAILURE
            }
        };
        debug::exit(code);
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[panic_handler]
    fn panic(info: &core::panic::PanicInfo) -> ! {
        if let Ok(mut out) = hio::hstderr() {
            let _ = core::fmt::Write::write_fmt(&mut out, format_args!("panic {info}\n"));
        }
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    use coopgrasp_embedded::{run, NoMeter, Workload};
    let mut workload = Box::new(Workload::new());
    let mut out = String::new();
    if let Err(e) = run(&mut workload, &mut out, &mut NoMeter) {
        eprintln!("error {e}");
        std::process::exit(1);
    }
    print!("{out}");
}
