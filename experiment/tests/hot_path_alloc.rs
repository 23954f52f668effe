//! The hot path allocates nothing: `allocation_counter` (this test binary's global
//! allocator) counts the allocations made on this thread while the closed loop runs
//! (measure, control step, metrics push, plant step, on the `LoopWorld` the runs fly), in
//! every case and profile, saturation on and off, on the paper and on random scenarios.

use controller::experiment::{FormationPlant, Sample};
use controller::metrics::MetricsAccumulator;
use controller::types::{FormationCommand, FormationMeasurement};
use controller::{Profile, UavCase};
use experiment::args::ScenarioArg;
use experiment::run::{prepare, Flight};
use experiment::RunSpec;
use sitl_plant::LoopWorld;

/// Allocations made on this thread by `f`.
fn allocations(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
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
