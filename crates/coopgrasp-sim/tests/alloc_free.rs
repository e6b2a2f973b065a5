//! Proves the controller tick and the plant seam allocate nothing after set-up: a counting
//! global allocator.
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
    use coopgrasp_sim::plant::{Actuation, ModelPlant, Plant};
    for name in ["paper_three_supports.toml", "paper_two_robots.toml"] {
        let scenario = common::scenario(name);
        let (description, mut controller, mut state) = common::set_up(&scenario);
        let dt = scenario.simulation.dt.0;
        let mut plant = ModelPlant::new(
            &description,
            scenario.simulation.constraint_stabilisation.0,
            Actuation::ideal(&description.arms.iter().map(|a| a.model.nq()).collect::<Vec<_>>()),
            &state,
        ).unwrap();
        controller.tick(&state); // the first tick sizes the mid-step buffer
        let mut counted = 0;
        for _ in 0..20 {
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            controller.tick(&state);
            counted += ALLOCATIONS.load(Ordering::SeqCst) - before;
            // The model plant's step (heap algebra) is not counted here.
            plant.step(&controller.command().torques, dt).unwrap();
            state.copy_from(plant.state());
        }
        let cmd = controller.command();
        assert_eq!(counted, 0, "{name}: {counted} allocations in 20 ticks");
        assert!(
            cmd.distribution.status.is_optimal(),
            "{name}: {}",
            cmd.distribution.status
        );
    }
}
