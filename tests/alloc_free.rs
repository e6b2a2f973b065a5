//! Proves the hot paths allocate nothing after `Data::new`: a counting global allocator.
mod common;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::Ordering;

struct Counting;

thread_local! {
    // Per thread: the test harness runs tests in parallel threads.
    static ALLOCATIONS_HERE: Cell<usize> = const { Cell::new(0) };
}

/// Allocations made by the calling thread so far.
struct Allocations;
impl Allocations {
    fn load(&self, _: Ordering) -> usize {
        ALLOCATIONS_HERE.with(|c| c.get())
    }
}
static ALLOCATIONS: Allocations = Allocations;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS_HERE.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_tick_does_not_allocate() {
    use coopgrasp::sim::{scenario::Scenario, system::System};
    for name in ["paper_three_supports.toml", "paper_two_robots.toml"] {
        let scenario = Scenario::load(common::data_path("../../scenarios").join(name)).unwrap();
        let mut system = System::new(&scenario).unwrap();
        let mut state = system.initial_state().unwrap();
        let mut cmd = system.new_command();
        system.control_into(&state, &mut cmd); // the first tick sizes the mid-step buffer
        let dt = scenario.simulation.dt.0;
        let mut counted = 0;
        for _ in 0..20 {
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            system.control_into(&state, &mut cmd);
            counted += ALLOCATIONS.load(Ordering::SeqCst) - before;
            // The plant step (not the controller) may allocate; it is not counted.
            state = system.step_model_plant(&state, &cmd.torques, dt).0;
        }
        assert_eq!(counted, 0, "{name}: {counted} allocations in 20 ticks");
        assert!(
            cmd.distribution.status.is_optimal(),
            "{name}: {}",
            cmd.distribution.status
        );
    }
}
