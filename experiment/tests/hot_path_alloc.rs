//! The hot path allocates nothing: a counting global allocator (this test binary's own)
//! counts the allocations made on this thread while the closed loop runs (measure, control
//! step, metrics push, plant step, on the `LoopWorld` the runs fly), in every case and
//! profile, saturation on and off, on the paper and on random scenarios.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use controller::experiment::{FormationPlant, Sample};
use controller::metrics::MetricsAccumulator;
use controller::types::{FormationCommand, FormationMeasurement};
use controller::{Profile, UavCase};
use experiment::args::ScenarioArg;
use experiment::run::{prepare, Flight};
use experiment::RunSpec;
use sitl_plant::LoopWorld;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the allocator may run while this thread's locals are being torn down.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counter is a
// thread-local Cell with a const initialiser (no allocation, no destructor).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Allocations made on this thread by `f`.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|on| on.set(true));
    f();
    COUNTING.with(|on| on.set(false));
    COUNT.with(|c| c.get())
}

const DT: f64 = 0.005;
/// 2 s: the transient (funnel, re-anchors, saturation) is where the branches are.
const STEPS: usize = 400;

fn spec(scenario: ScenarioArg, case: UavCase, profile: Profile, saturation: bool) -> RunSpec {
    RunSpec {
        name: String::new(),
        scenario,
        case,
        profile,
        saturation,
        initial_error_m: None,
        dt: DT,
        duration: STEPS as f64 * DT,
        seed: 7,
        out: std::env::temp_dir(),
    }
}

#[test]
fn closed_loop_steps_allocate_nothing() {
    let mut checked = 0;
    for scenario in [ScenarioArg::Paper, ScenarioArg::Random] {
        for case in [UavCase::Case1, UavCase::Case2, UavCase::Case3] {
            for profile in [Profile::Paper, Profile::Improved] {
                for saturation in [false, true] {
                    let spec = spec(scenario, case, profile, saturation);
                    let Flight {
                        plant,
                        mut formation,
                        info,
                        ..
                    } = prepare(&spec).expect("a valid run");
                    // The plant as the runs fly it (`experiment::run::run_metrics`).
                    let mut plant = LoopWorld::new(plant);
                    let n = plant.usv_count();
                    let mut acc = MetricsAccumulator::new(info);
                    let mut m = FormationMeasurement {
                        t: 0.0,
                        usvs: vec![Default::default(); n],
                        uav: Default::default(),
                    };
                    let mut cmd = FormationCommand {
                        usvs: vec![Default::default(); n],
                        uav: Default::default(),
                    };
                    let count = allocations(|| {
                        for _ in 0..STEPS {
                            plant.measure(&mut m);
                            formation.step(DT, &m, &mut cmd);
                            acc.push(&Sample {
                                measurement: &m,
                                command: &cmd,
                                status: formation.status(),
                                truth: plant.truth(),
                            });
                            FormationPlant::step(&mut plant, DT, &cmd);
                        }
                    });
                    let metrics = acc.finish();
                    assert_eq!(metrics.samples, STEPS as u64);
                    assert_eq!(
                        count,
                        0,
                        "{} allocations in {STEPS} steps: {}",
                        count,
                        spec.title()
                    );
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 24);
    // The counter counts: one allocation on this thread is seen.
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 16]))), 1);
}
