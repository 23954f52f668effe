//! Criterion benchmarks: one control step of the whole formation (4 USVs and the UAV, every
//! loop and estimator) and the whole 30-s Case 1 run (6000 steps, RK4 plant).
//!
//! `cargo bench -p controller --bench formation`; figures in docs/performance.md.

use controller::experiment::{run, FormationPlant};
use controller::types::{FormationCommand, FormationMeasurement};
use controller::{Formation, FormationConfig, Profile, UavCase};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use sitl_plant::scenario::PaperScenario;

const DT: f64 = 0.005;

fn formation_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("formation_step");
    for profile in [Profile::Paper, Profile::Improved] {
        let config = FormationConfig::paper(profile, UavCase::Case1);
        let mut formation = Formation::new(config).expect("valid");
        let mut plant = PaperScenario::paper(1).build();
        // Warm the loop up to t = 1 s so that the state is a mid-transient one.
        run(&mut plant, &mut formation, DT, 200, |_| {});
        let mut m = FormationMeasurement {
            usvs: vec![Default::default(); 4],
            ..Default::default()
        };
        plant.measure(&mut m);
        let mut cmd = FormationCommand {
            usvs: vec![Default::default(); 4],
            ..Default::default()
        };
        group.bench_function(format!("{profile:?}").to_lowercase(), |b| {
            b.iter(|| {
                m.t += DT;
                formation.step(DT, black_box(&m), &mut cmd);
                black_box(&cmd);
            })
        });
    }
    group.finish();
}

fn case1_run(c: &mut Criterion) {
    let mut group = c.benchmark_group("case1_30s_run");
    group.sample_size(20);
    for profile in [Profile::Paper, Profile::Improved] {
        group.bench_function(format!("{profile:?}").to_lowercase(), |b| {
            b.iter(|| {
                let config = FormationConfig::paper(profile, UavCase::Case1);
                let mut formation = Formation::new(config).expect("valid");
                let mut plant = PaperScenario::paper(1).build();
                run(&mut plant, &mut formation, DT, 6000, |_| {});
                black_box(plant.truth())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, formation_step, case1_run);
criterion_main!(benches);
