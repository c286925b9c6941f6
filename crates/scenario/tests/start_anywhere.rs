//! Start anywhere: the deployable CES-MPC, started at rest in random
//! postures within the limits (each at least 0.3 rad from the path's start),
//! joins the path through the scenario's `[approach]` without a step beyond a
//! position or speed limit, under the real-arm conditions of `ur5-real` and
//! `panda-real` (model mismatch, friction, encoder noise, no velocity sensor,
//! delays; the estimator on), and reaches the 1 mm contour tube within
//! `SETTLE_AFTER_APPROACH` of the approach's end and stays there.

use std::path::Path;

use cesmpc_model::Vector;
use cesmpc_scenario::{ApproachSpec, Robot, Scenario, Setup, SetupVisitor};

/// The time after the approach's end by which every start is in the 1 mm
/// tube for good (the settle time), s.
const SETTLE_AFTER_APPROACH: f64 = 0.1;
/// The path's part of each run, s: the ramp and a second (shorter than
/// the scenarios' 3 s, to keep the test's time in CI down).
const PATH_DURATION: f64 = 1.5;

/// Starting postures per arm (`START_ANYWHERE_STARTS` overrides, e.g. for a
/// longer run by hand).
fn starts() -> usize {
    std::env::var("START_ANYWHERE_STARTS").ok().and_then(|s| s.parse().ok()).unwrap_or(100)
}

/// SplitMix64: a seeded, dependency-free source of the random postures.
struct SplitMix(u64);

impl SplitMix {
    /// Uniform in `[-1, 1)`.
    fn symmetric(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        2.0 * (z >> 11) as f64 / (1u64 << 53) as f64 - 1.0
    }
}

/// One start: its offset from the path's start (rad), the approach's
/// duration and the run's settle time (s), the worst speed and position use,
/// the steps beyond a limit.
#[derive(Debug)]
struct Start {
    offset: Vec<f64>,
    approach: f64,
    settle: Option<f64>,
    speed_use: f64,
    position_use: f64,
    steps_beyond: usize,
}

struct Starts {
    count: usize,
    seed: u64,
}

impl SetupVisitor for Starts {
    type Output = Vec<Start>;

    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let mut rng = SplitMix(self.seed);
        let first = setup.reference.at(setup.reference.approach_steps()).q;
        let mut out = Vec::new();
        while out.len() < self.count {
            // Up to 1 rad on every joint, within the kept position limits
            // (`starting_at` refuses the others), at least 0.3 rad away.
            let offset = Vector::<N>::from_fn(|_, _| rng.symmetric());
            if offset.norm() < 0.3 {
                continue;
            }
            let Ok(start) = setup.starting_at(first + offset) else { continue };
            let mut controller = start.controller("ces-mpc-deployable").unwrap().unwrap();
            let run = start.run(controller.as_mut()).unwrap();
            let limits = run.metrics.limit_use.expect("the arm has limits");
            out.push(Start {
                offset: offset.iter().copied().collect(),
                approach: start.reference.approach_steps() as f64 * start.reference.period(),
                settle: run.metrics.settle_time,
                speed_use: limits.velocity_worst,
                position_use: limits.position_worst,
                steps_beyond: limits.position_steps + limits.velocity_steps,
            });
        }
        out
    }
}

fn check(file: &str, seed: u64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(file);
    let scenario = Scenario::load(&path)
        .unwrap()
        .edited(|spec| {
            spec.controller.0.retain(|(name, _)| name == "ces-mpc-deployable");
            spec.approach = Some(ApproachSpec::default());
            spec.run.duration = PATH_DURATION;
        })
        .unwrap();
    let count = starts();
    let runs = scenario.build().unwrap().visit(Starts { count, seed });
    assert_eq!(runs.len(), count);
    let worst_speed = runs.iter().max_by(|a, b| a.speed_use.total_cmp(&b.speed_use)).unwrap();
    let late = |s: &Start| s.settle.map_or(f64::INFINITY, |t| t - s.approach);
    let latest = runs.iter().max_by(|a, b| late(a).total_cmp(&late(b))).unwrap();
    let longest = runs.iter().map(|s| s.approach).fold(0.0, f64::max);
    eprintln!(
        "{file}: {count} starts; worst speed use {:.3} (position use {:.3}); settle at most {:.3} s after the approach \
         ({:.3} s from the start, approach {:.3} s); longest approach {longest:.3} s",
        worst_speed.speed_use,
        runs.iter().map(|s| s.position_use).fold(0.0, f64::max),
        late(latest),
        latest.settle.unwrap_or(f64::NAN),
        latest.approach,
    );
    for s in &runs {
        let from = format!("from the offset {:?} rad ({s:?})", s.offset);
        assert_eq!(s.steps_beyond, 0, "{file}: a step beyond a limit {from}");
        assert!(late(s) <= SETTLE_AFTER_APPROACH, "{file}: not in the 1 mm tube soon enough {from}");
    }
}

#[test]
fn the_deployable_ces_mpc_joins_the_ur5_path_from_anywhere() {
    check("ur5-real.toml", 1);
}

#[test]
fn the_deployable_ces_mpc_joins_the_panda_path_from_anywhere() {
    check("panda-real.toml", 2);
}
