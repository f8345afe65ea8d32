//! `vff bench`: how often the robot reaches its target, on benchmark worlds.
//!
//! A benchmark is a set of suites ([`Suite`]: `barn`, `tb3`, `generated`, `classic`), a set
//! of configurations (the `--set` overrides, and every combination of the `--matrix` values),
//! and a number of repeats (each with its own `sim.seed`). Every world of every suite runs
//! under every configuration and repeat; each run gives one [`Row`]. The rows are summarised
//! per suite and configuration ([`summary`]) as outcome rates with 95 % Wilson intervals,
//! mean scores and the median time to the goal.
//!
//! Outcomes follow the BARN Challenge's rules: a run ends by arrival (the robot's centre
//! within the suite's success radius of the goal), by a collision, or at the time limit.
//! A timeout in which the robot got no closer to the goal over its last 20 s is reported as
//! `stuck` (a trap, or a robot that stopped), any other as `timeout`. The classic suite's
//! scenarios keep their own settings, including their own stuck detection.
//!
//! Score of a run (BARN's): `success * t_opt / clip(t, 2 t_opt, 8 t_opt)`, reported twice:
//! `score` with the challenge's `t_opt = reference_length / 2 m/s`, and `score_vmax` with
//! `t_opt = reference_length / v_max` of the robot in use.
//!
//! Beside its outcome, each run measures its own map ([`vff_core::map_score`]): the final
//! certainty grid's precision and recall against the true world over the area the sensor
//! covered, and how often the cells of the reference path's corridor near the robot were
//! marked occupied on the way (false blocking).
//!
//! Runs are independent and deterministic: a row depends only on its world, configuration
//! and seed, never on the thread count or the order in which the threads take the runs.

pub mod barn;
pub mod classic;
pub mod generated;
pub mod paths;
pub mod pictures;
pub mod report;
pub mod stats;
pub mod suite;
pub mod tb3;

use core::fmt;
use core::sync::atomic::AtomicBool;
use core::time::Duration;

use std::path::Path;
use vff_core::grid::{CertaintyGrid, GridSource, GridUpdate};
use vff_core::map_score::{MapQuality, MapScore};
use vff_core::metrics::Outcome;
use vff_core::scenario::{Scenario, ScenarioError};

use vff_core::sim::{RunResult, Setup, run as simulate};

use crate::load::file_safe_name;
use crate::pool::{self, CancelObserver, SpawnError};
use crate::record::{RecordOptions, Recorder};
pub use pictures::FinalMap;
pub use stats::{Rate, score, wilson};
pub use suite::{Suite, SuiteWorld, WorldFilter};

/// The speed of the BARN Challenge's optimal time, m/s.
pub const BARN_OPTIMAL_SPEED: f64 = 2.0;

/// The points of a run's path kept for the contact sheets (evenly thinned).
pub const PATH_POINTS: usize = 400;

/// What to benchmark.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchSpec {
    /// The suites, in order.
    pub suites: Vec<Suite>,
    /// `--set KEY=VALUE` overrides, applied to every run before the matrix.
    pub overrides: Vec<(String, String)>,
    /// `--matrix KEY=V1,V2,...`: every combination of these values is a configuration.
    pub matrix: Vec<(String, Vec<String>)>,
    /// Runs per world and configuration, each with its own `sim.seed` (`seed + repeat`).
    pub repeats: u32,
    /// The first `sim.seed`.
    pub seed: u64,
    /// Which worlds of each suite to run.
    pub worlds: WorldFilter,
}

impl Default for BenchSpec {
    fn default() -> Self {
        Self {
            suites: Vec::new(),
            overrides: Vec::new(),
            matrix: Vec::new(),
            repeats: 1,
            seed: 0,
            worlds: WorldFilter::all(),
        }
    }
}

/// One configuration: a label and its overrides (after the `--set` ones).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Configuration {
    /// `KEY=VALUE` pairs joined with `;`, or `default` for none.
    pub label: String,
    /// The matrix values of this configuration, in matrix order.
    pub overrides: Vec<(String, String)>,
}

/// One run to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// Index into [`Plan::worlds`].
    pub world: usize,
    /// Index into [`Plan::configs`].
    pub config: usize,
    /// The run's `sim.seed`.
    pub seed: u64,
}

/// A benchmark ready to run: its worlds, configurations and runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Every selected world of every suite, in suite order.
    pub worlds: Vec<SuiteWorld>,
    /// The configurations, in matrix order (the last key varies fastest).
    pub configs: Vec<Configuration>,
    /// The `--set` overrides.
    pub overrides: Vec<(String, String)>,
    /// The runs: suites, then worlds, then configurations, then repeats.
    pub jobs: Vec<Job>,
    /// `--worlds` items that selected no world of any suite.
    pub unmatched_worlds: Vec<String>,
}

/// Why a benchmark could not be planned.
#[derive(Debug)]
pub enum BenchError {
    /// A suite name, suite parameter, `--worlds` or `--matrix` argument is wrong.
    Usage(String),
    /// A `--set` or `--matrix` override is not a valid scenario key or value.
    Scenario(Box<ScenarioError>),
    /// A suite's worlds could not be built (the message says which).
    Suite(String),
    /// The worker threads could not be started.
    Spawn(SpawnError),
}

impl fmt::Display for BenchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Usage(m) | Self::Suite(m) => f.write_str(m),
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Spawn(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for BenchError {}

/// Split a `--matrix` argument `KEY=V1,V2,...` into its key and values. Commas inside
/// brackets or quotes belong to the value (`robot.start=[0,0,0],[1,0,0]`).
pub fn parse_matrix(arg: &str) -> Result<(String, Vec<String>), String> {
    let Some((key, values)) = arg.split_once('=') else {
        return Err(format!(
            "`{arg}` is not KEY=V1,V2,... (e.g. sensor.kind=rotating,ring,ideal)"
        ));
    };
    let key = key.trim();
    if key.is_empty() {
        return Err(format!("`{arg}`: the key is empty"));
    }
    let mut out = Vec::new();
    let (mut depth, mut quote, mut cur) = (0i32, None::<char>, String::new());
    for c in values.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(core::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur);
    let out: Vec<String> = out.into_iter().map(|v| v.trim().to_owned()).collect();
    if out.iter().any(String::is_empty) {
        return Err(format!("`{arg}`: an empty value in the list"));
    }
    Ok((key.to_owned(), out))
}

/// Every combination of the matrix values, the last key varying fastest.
pub fn configurations(matrix: &[(String, Vec<String>)]) -> Vec<Configuration> {
    let mut configs = vec![Vec::<(String, String)>::new()];
    for (key, values) in matrix {
        let mut next = Vec::with_capacity(configs.len() * values.len());
        for c in &configs {
            for v in values {
                let mut c = c.clone();
                c.push((key.clone(), v.clone()));
                next.push(c);
            }
        }
        configs = next;
    }
    configs
        .into_iter()
        .map(|overrides| Configuration {
            label: if overrides.is_empty() {
                "default".to_owned()
            } else {
                overrides
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(";")
            },
            overrides,
        })
        .collect()
}

/// Build the plan of `spec`: load the suites' worlds, apply the world filter, form the
/// configurations and check every override against the scenario schema (a typo is an error
/// here, before anything runs).
pub fn plan(spec: &BenchSpec) -> Result<Plan, BenchError> {
    if spec.suites.is_empty() {
        return Err(BenchError::Usage(format!(
            "no suite given; the suites are {}",
            suite::SUITE_NAMES.join(", ")
        )));
    }
    if spec.repeats == 0 {
        return Err(BenchError::Usage("--repeats must be at least 1".to_owned()));
    }
    let mut worlds = Vec::new();
    let mut names: Vec<String> = Vec::new();
    for s in &spec.suites {
        let all = s.worlds().map_err(BenchError::Suite)?;
        names.extend(all.iter().map(|w| w.world.clone()));
        worlds.extend(all.into_iter().filter(|w| spec.worlds.matches(&w.world)));
    }
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let unmatched_worlds = spec.worlds.unmatched(&name_refs);
    if worlds.is_empty() {
        return Err(BenchError::Usage(format!(
            "--worlds selects no world of {}",
            spec.suites
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let configs = configurations(&spec.matrix);
    // Keys and value types are the same for every world: check them once.
    let mut probe = worlds[0].scenario.clone();
    for (k, v) in &spec.overrides {
        probe
            .set_override(k, v)
            .map_err(|e| BenchError::Scenario(Box::new(e)))?;
    }
    for c in &configs {
        let mut p = probe.clone();
        for (k, v) in &c.overrides {
            p.set_override(k, v)
                .map_err(|e| BenchError::Scenario(Box::new(e)))?;
        }
    }
    let mut jobs = Vec::new();
    for w in 0..worlds.len() {
        for c in 0..configs.len() {
            for r in 0..spec.repeats {
                jobs.push(Job {
                    world: w,
                    config: c,
                    seed: spec.seed.wrapping_add(u64::from(r)),
                });
            }
        }
    }
    Ok(Plan {
        worlds,
        configs,
        overrides: spec.overrides.clone(),
        jobs,
        unmatched_worlds,
    })
}

/// One run's result: a row of `runs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The suite.
    pub suite: &'static str,
    /// The world within the suite.
    pub world: String,
    /// The configuration's label.
    pub configuration: String,
    /// The run's `sim.seed`.
    pub seed: u64,
    /// `reached`, `collided`, `timeout`, `stuck`, or `error` (the run could not be made).
    pub outcome: &'static str,
    /// The outcome the world is meant to show (classic suite), if any.
    pub expected: Option<&'static str>,
    /// When the outcome was decided, s (arrival, collision, the time limit).
    pub time: f64,
    /// Time to the goal, s (NaN unless reached).
    pub time_to_goal: f64,
    /// Length of the path driven, m.
    pub path_length: f64,
    /// Length of the world's reference path, m.
    pub reference_length: f64,
    /// Path driven to the goal over the straight line to the goal's circle (see the metrics).
    pub path_ratio: f64,
    /// Smallest clearance along the path, m.
    pub min_clearance: f64,
    /// Turn-rate reversals per metre.
    pub zigzag_index: f64,
    /// BARN's score with `t_opt = reference_length / 2 m/s`.
    pub score: f64,
    /// BARN's score with `t_opt = reference_length / v_max`.
    pub score_vmax: f64,
    /// The robot's speed limit, m/s.
    pub v_max: f64,
    /// Range readings per second.
    pub readings_per_second: f64,
    /// Distance from the end of the run to the goal, m.
    pub final_distance: f64,
    /// Why the run could not be made (`outcome = "error"`).
    pub error: Option<String>,
    /// Of the final map's marked cells in the covered area, the fraction within one cell
    /// size of an obstacle surface (NaN: none marked); see [`vff_core::map_score`].
    pub map_precision: f64,
    /// Of the truly occupied cells in the covered area, the fraction with a marked cell of the
    /// final map within one cell (NaN: none).
    pub map_recall: f64,
    /// Of the reference corridor's cells within 2 m of the robot, checked once a second, the
    /// fraction the map marked occupied at the time (NaN: no reference path).
    pub false_blocking: f64,
    /// The path, thinned to at most [`PATH_POINTS`] points, m (for the pictures).
    pub path: Vec<[f32; 2]>,
    /// The final certainty grid's marked cells (for the pictures); `None` for an error.
    pub map: Option<FinalMap>,
}

impl Row {
    /// Whether the outcome is the expected one (`None` without an expectation).
    pub fn as_expected(&self) -> Option<bool> {
        self.expected.map(|e| e == self.outcome)
    }
}

/// The scenario of `job`: the world's, with the `--set` overrides, the configuration's and
/// the seed applied.
pub fn job_scenario(plan: &Plan, job: &Job) -> Result<Scenario, Box<ScenarioError>> {
    let mut s = plan.worlds[job.world].scenario.clone();
    for (k, v) in plan
        .overrides
        .iter()
        .chain(&plan.configs[job.config].overrides)
    {
        s.set_override(k, v).map_err(Box::new)?;
    }
    s.set_override("sim.seed", &job.seed.to_string())
        .map_err(Box::new)?;
    Ok(s)
}

/// Make one run of the plan; `cancel` stops it early (then `None`).
pub fn run_job(plan: &Plan, job: &Job, cancel: &AtomicBool) -> Option<Row> {
    run_job_recorded(plan, job, cancel, None)
}

/// [`run_job`], and with `logs` record the run to `logs/`[`log_name`] (an MCAP log with the
/// run's scenario, as `vff run --record` writes). A log that cannot be created or finished
/// makes the row an error that says so.
pub fn run_job_recorded(
    plan: &Plan,
    job: &Job,
    cancel: &AtomicBool,
    logs: Option<&Path>,
) -> Option<Row> {
    let w = &plan.worlds[job.world];
    let mut row = error_row(w, &plan.configs[job.config], job.seed);
    let scenario = match job_scenario(plan, job) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(e.to_string());
            return Some(row);
        }
    };
    let setup = match scenario.to_setup_with_map(w.map.as_deref()) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(e.to_string());
            return Some(row);
        }
    };
    row.v_max = setup.navigator.controller.v_max;
    let mut cancel = CancelObserver { cancel };
    let mut score = match map_score(&setup, &w.rules.reference_path) {
        Ok(s) => s,
        Err(e) => {
            row.error = Some(e);
            return Some(row);
        }
    };
    let result = match logs {
        None => simulate(&setup, &mut (&mut cancel, &mut score)),
        Some(dir) => {
            let path = dir.join(log_name(plan, job));
            let options = RecordOptions {
                scenario_toml: scenario.to_toml_string().ok(),
                ..RecordOptions::default()
            };
            let mut rec = match Recorder::create(&path, &setup, options) {
                Ok(r) => r,
                Err(e) => {
                    row.error = Some(format!("cannot record the run: {e}"));
                    return Some(row);
                }
            };
            let result = simulate(&setup, &mut (&mut cancel, (&mut rec, &mut score)));
            if let Err(e) = rec.finish() {
                row.error = Some(format!("the log {} failed: {e}", path.display()));
                return Some(row);
            }
            result
        }
    };
    let result = match result {
        Ok(r) => r,
        Err(vff_core::sim::SimError::Cancelled { .. }) => return None,
        Err(e) => {
            row.error = Some(e.to_string());
            return Some(row);
        }
    };
    fill(&mut row, &result, setup.target);
    let quality = score.finish(&result.grid, result.outcome.time());
    fill_map(&mut row, &quality, &result.grid);
    Some(row)
}

/// The instrument that measures a run's map: its covered area takes the cone the grid
/// update uses ([`covered_half_angle`]), its corridor the robot's radius about
/// `reference_path`.
pub fn map_score<'w>(
    setup: &'w Setup,
    reference_path: &[vff_core::Vec2],
) -> Result<MapScore<'w>, String> {
    let grid = CertaintyGrid::new(setup.navigator.grid).map_err(|e| e.to_string())?;
    Ok(MapScore::new(
        &setup.world,
        &grid,
        reference_path,
        setup.robot.radius,
        covered_half_angle(setup),
        setup.sonar.max_range,
    ))
}

/// The half-angle (rad) of the cone one reading updates in the grid, and so covers: the
/// oracle's, else the cone or Bayesian update's or the conical arc's; 0 for the paper's
/// update along the acoustic axis (the default with the ideal sensor's exact rays).
pub fn covered_half_angle(setup: &Setup) -> f64 {
    let g = &setup.navigator.grid;
    if let GridSource::Truth { half_angle } = g.source {
        return half_angle;
    }
    match g.update {
        GridUpdate::Cone(c) => c.half_angle,
        GridUpdate::Bayes(b) => b.half_angle,
        GridUpdate::Axis => g.conical.map_or(0.0, |c| c.half_angle),
    }
}

/// The map's figures and its picture into `row`.
fn fill_map(row: &mut Row, quality: &MapQuality, grid: &CertaintyGrid) {
    row.map_precision = quality.precision;
    row.map_recall = quality.recall;
    row.false_blocking = quality.false_blocking;
    row.map = Some(FinalMap::of_grid(grid));
}

/// The file name of a job's log: the world, then the configuration's label when the plan
/// has more than one, then the seed when it repeats runs (`barn-6.mcap`,
/// `barn-6-sensor.kind_rotating-seed1.mcap`), made safe for any file system.
pub fn log_name(plan: &Plan, job: &Job) -> String {
    let w = &plan.worlds[job.world];
    let mut name = w.scenario.name.clone().unwrap_or_else(|| w.world.clone());
    if plan.configs.len() > 1 {
        name.push('-');
        name.push_str(&plan.configs[job.config].label);
    }
    let cells = (plan.worlds.len() * plan.configs.len()).max(1);
    if plan.jobs.len() > cells {
        name.push_str(&format!("-seed{}", job.seed));
    }
    format!("{}.mcap", file_safe_name(&name))
}

fn fill(row: &mut Row, result: &RunResult, target: vff_core::Vec2) {
    let m = &result.metrics;
    row.outcome = classify(result, target);
    row.time = result.outcome.time();
    row.time_to_goal = m.time_to_goal;
    row.path_length = m.path_length;
    row.path_ratio = m.path_ratio;
    row.min_clearance = m.min_clearance;
    row.zigzag_index = m.zigzag_index;
    row.readings_per_second = m.readings_per_second;
    row.final_distance = m.final_distance;
    let reached = matches!(result.outcome, Outcome::Reached { .. });
    let l = row.reference_length;
    row.score = score(reached, m.time_to_goal, l / BARN_OPTIMAL_SPEED);
    row.score_vmax = score(reached, m.time_to_goal, l / row.v_max);
    let n = result.samples.len();
    let step = n.div_ceil(PATH_POINTS).max(1);
    row.path = result
        .samples
        .iter()
        .enumerate()
        .filter(|(i, _)| i % step == 0 || *i + 1 == n)
        .map(|(_, s)| [s.x as f32, s.y as f32])
        .collect();
}

/// The outcome's name, a timeout without progress over its last
/// [`suite::STUCK_WINDOW`] s being `stuck`.
fn classify(result: &RunResult, target: vff_core::Vec2) -> &'static str {
    let Outcome::Timeout { time } = result.outcome else {
        return result.outcome.name();
    };
    let dist = |s: &vff_core::metrics::Sample| (target - vff_core::Vec2::new(s.x, s.y)).norm();
    let cut = time - suite::STUCK_WINDOW;
    let before = result
        .samples
        .iter()
        .filter(|s| s.t <= cut)
        .map(dist)
        .fold(f64::INFINITY, f64::min);
    let after = result
        .samples
        .iter()
        .filter(|s| s.t > cut)
        .map(dist)
        .fold(f64::INFINITY, f64::min);
    if before.is_finite() && after > before - suite::STUCK_PROGRESS {
        "stuck"
    } else {
        "timeout"
    }
}

/// What [`run`] returns.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// The finished runs, in plan order (runs cut short by a cancel are left out).
    pub rows: Vec<Row>,
    /// Runs that never finished (cancelled).
    pub unfinished: usize,
}

/// Run every job of `plan` on `threads` threads. `progress(done, total)` is called as runs
/// finish; `keep_going()` is asked at least every 100 ms and stops the benchmark when it
/// says `false` (what finished is kept).
pub fn run(
    plan: &Plan,
    threads: usize,
    progress: impl FnMut(usize, usize),
    keep_going: impl FnMut() -> bool,
) -> Result<BenchResult, BenchError> {
    run_recorded(plan, threads, None, progress, keep_going)
}

/// [`run`], and with `logs` (a folder that exists) record every run to
/// `logs/`[`log_name`] (`vff bench --record-all`). Each log has its own writer, so the
/// threads record at once.
pub fn run_recorded(
    plan: &Plan,
    threads: usize,
    logs: Option<&Path>,
    mut progress: impl FnMut(usize, usize),
    keep_going: impl FnMut() -> bool,
) -> Result<BenchResult, BenchError> {
    let cancel = AtomicBool::new(false);
    let total = plan.jobs.len();
    let mut done = 0;
    let results = pool::run(
        total,
        threads,
        &cancel,
        |i| run_job_recorded(plan, &plan.jobs[i], &cancel, logs),
        |_, _| {
            done += 1;
            progress(done, total);
        },
        keep_going,
        Duration::from_millis(100),
    )
    .map_err(BenchError::Spawn)?;
    let mut rows = Vec::with_capacity(total);
    let mut unfinished = 0;
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok(Some(row))) => rows.push(row),
            Some(Ok(None)) | None => unfinished += 1,
            Some(Err(panic)) => {
                let job = &plan.jobs[i];
                let w = &plan.worlds[job.world];
                rows.push(Row {
                    outcome: "error",
                    error: Some(format!(
                        "internal error in vff (please report it): {}",
                        panic.0
                    )),
                    ..error_row(w, &plan.configs[job.config], job.seed)
                });
            }
        }
    }
    Ok(BenchResult { rows, unfinished })
}

/// A row for `w` under `c` with nothing measured yet: outcome `error`, NaN figures.
fn error_row(w: &SuiteWorld, c: &Configuration, seed: u64) -> Row {
    Row {
        suite: w.suite,
        world: w.world.clone(),
        configuration: c.label.clone(),
        seed,
        outcome: "error",
        expected: w.rules.expected,
        time: f64::NAN,
        time_to_goal: f64::NAN,
        path_length: f64::NAN,
        reference_length: w.rules.reference_length,
        path_ratio: f64::NAN,
        min_clearance: f64::NAN,
        zigzag_index: f64::NAN,
        score: 0.0,
        score_vmax: 0.0,
        v_max: f64::NAN,
        readings_per_second: f64::NAN,
        final_distance: f64::NAN,
        error: None,
        map_precision: f64::NAN,
        map_recall: f64::NAN,
        false_blocking: f64::NAN,
        path: Vec::new(),
        map: None,
    }
}

/// The summary of one suite under one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The suite.
    pub suite: &'static str,
    /// The configuration's label.
    pub configuration: String,
    /// Runs made (errors excluded).
    pub runs: usize,
    /// Runs that could not be made.
    pub errors: usize,
    /// Reached the goal.
    pub reached: Rate,
    /// Collided.
    pub collided: Rate,
    /// Timed out while still making progress.
    pub timeout: Rate,
    /// Timed out without progress, or stuck by the scenario's own detection.
    pub stuck: Rate,
    /// Ended as the world expects (classic suite only).
    pub as_expected: Option<Rate>,
    /// Mean BARN score (`t_opt` at 2 m/s), over every run.
    pub mean_score: f64,
    /// Mean score with `t_opt` at the robot's `v_max`.
    pub mean_score_vmax: f64,
    /// Median time to the goal of the runs that reached it, s.
    pub median_time_to_goal: f64,
    /// Mean readings per second.
    pub mean_readings_per_second: f64,
    /// Mean map precision, over the runs where it is finite (NaN: none).
    pub mean_map_precision: f64,
    /// Mean map recall, over the runs where it is finite (NaN: none).
    pub mean_map_recall: f64,
    /// Mean false blocking, over the runs where it is finite (NaN: none).
    pub mean_false_blocking: f64,
}

/// Summaries of `rows` per suite and configuration, in the order they first appear.
pub fn summary(rows: &[Row]) -> Vec<Summary> {
    let mut keys: Vec<(&'static str, &str)> = Vec::new();
    for r in rows {
        let k = (r.suite, r.configuration.as_str());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(suite, configuration)| {
            let all: Vec<&Row> = rows
                .iter()
                .filter(|r| r.suite == suite && r.configuration == configuration)
                .collect();
            let made: Vec<&Row> = all
                .iter()
                .copied()
                .filter(|r| r.outcome != "error")
                .collect();
            let n = made.len();
            let count = |o: &str| made.iter().filter(|r| r.outcome == o).count();
            let expected: Vec<bool> = made.iter().filter_map(|r| r.as_expected()).collect();
            let mut times: Vec<f64> = made
                .iter()
                .filter(|r| r.outcome == "reached")
                .map(|r| r.time_to_goal)
                .collect();
            let scores: Vec<f64> = made.iter().map(|r| r.score).collect();
            let scores_v: Vec<f64> = made.iter().map(|r| r.score_vmax).collect();
            let rps: Vec<f64> = made.iter().map(|r| r.readings_per_second).collect();
            let finite = |f: fn(&Row) -> f64| -> Vec<f64> {
                made.iter()
                    .map(|r| f(r))
                    .filter(|x| x.is_finite())
                    .collect()
            };
            Summary {
                suite,
                configuration: configuration.to_owned(),
                runs: n,
                errors: all.len() - n,
                reached: wilson(count("reached"), n),
                collided: wilson(count("collided"), n),
                timeout: wilson(count("timeout"), n),
                stuck: wilson(count("stuck"), n),
                as_expected: (!expected.is_empty())
                    .then(|| wilson(expected.iter().filter(|&&e| e).count(), expected.len())),
                mean_score: stats::mean(&scores),
                mean_score_vmax: stats::mean(&scores_v),
                median_time_to_goal: stats::median(&mut times),
                mean_readings_per_second: stats::mean(&rps),
                mean_map_precision: stats::mean(&finite(|r| r.map_precision)),
                mean_map_recall: stats::mean(&finite(|r| r.map_recall)),
                mean_false_blocking: stats::mean(&finite(|r| r.false_blocking)),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_values_split_at_top_level_commas_only() {
        assert_eq!(
            parse_matrix("sensor.kind=rotating,ring, ideal").unwrap(),
            (
                "sensor.kind".to_owned(),
                vec!["rotating".to_owned(), "ring".to_owned(), "ideal".to_owned()]
            )
        );
        let (_, v) = parse_matrix("robot.start=[0,0,0],[1, 0, 0]").unwrap();
        assert_eq!(v, ["[0,0,0]", "[1, 0, 0]"]);
        let (_, v) = parse_matrix("name=\"a,b\",c").unwrap();
        assert_eq!(v, ["\"a,b\"", "c"]);
        assert!(parse_matrix("sensor.kind").is_err());
        assert!(parse_matrix("sensor.kind=a,,b").is_err());
    }

    #[test]
    fn configurations_are_every_combination_last_key_fastest() {
        let m = vec![
            ("a".to_owned(), vec!["1".to_owned(), "2".to_owned()]),
            (
                "b".to_owned(),
                vec!["x".to_owned(), "y".to_owned(), "z".to_owned()],
            ),
        ];
        let c = configurations(&m);
        assert_eq!(c.len(), 6);
        assert_eq!(c[0].label, "a=1;b=x");
        assert_eq!(c[1].label, "a=1;b=y");
        assert_eq!(c[5].label, "a=2;b=z");
        assert_eq!(configurations(&[])[0].label, "default");
    }

    #[test]
    fn a_typo_in_an_override_is_an_error_before_anything_runs() {
        let spec = BenchSpec {
            suites: vec![Suite::Classic],
            overrides: vec![("controller.k3".to_owned(), "1".to_owned())],
            ..BenchSpec::default()
        };
        match plan(&spec) {
            Err(BenchError::Scenario(e)) => {
                assert!(e.to_string().contains("did you mean `k2`"), "{e}");
            }
            other => panic!("{other:?}"),
        }
        let spec = BenchSpec {
            suites: vec![Suite::Classic],
            matrix: vec![("sensor.kind".to_owned(), vec!["sonar".to_owned()])],
            ..BenchSpec::default()
        };
        assert!(matches!(plan(&spec), Err(BenchError::Scenario(_))));
    }

    /// The BARN frame (walls, no cylinders in the grid) as a one-world plan, with the ideal
    /// sensor and `overrides`.
    fn empty_barn_plan(overrides: &[(&str, &str)]) -> Plan {
        use generated::{CaGrid, Layout};
        let layout = Layout { size: 30 };
        let mut grid = CaGrid {
            size: 30,
            cells: vec![false; 900],
        };
        for c in 0..30 {
            grid.set(0, c, true);
            grid.set(29, c, true);
        }
        let mut s = suite::base_scenario(
            "empty".to_owned(),
            "BARN's frame, no cylinders".to_owned(),
            barn::START,
            barn::ROBOT_RADIUS,
            barn::GOAL,
            barn::SUCCESS_RADIUS,
            barn::TIME_LIMIT,
        );
        for c in layout.cylinders(&grid) {
            let mut o =
                vff_core::scenario::ObstacleSpec::new(vff_core::scenario::ObstacleKind::Circle);
            o.center = Some([c.x, c.y]);
            o.radius = Some(barn::CYLINDER_RADIUS);
            s.world.obstacles.push(o);
        }
        s.set_override("sensor.kind", "ideal").unwrap();
        let path = layout.solve(&grid, barn::ROBOT_RADIUS).unwrap();
        Plan {
            worlds: vec![SuiteWorld {
                suite: "barn",
                world: "empty".to_owned(),
                scenario: s,
                map: None,
                rules: suite::Rules {
                    reference_length: paths::path_length(&path),
                    reference_path: path.into(),
                    expected: None,
                },
            }],
            configs: configurations(&[]),
            overrides: overrides
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect(),
            jobs: vec![Job {
                world: 0,
                config: 0,
                seed: 0,
            }],
            unmatched_worlds: Vec::new(),
        }
    }

    #[test]
    fn a_straight_run_in_an_empty_barn_frame_scores_the_formulas_value() {
        let plan = empty_barn_plan(&[]);
        let cancel = AtomicBool::new(false);
        let row = run_job(&plan, &plan.jobs[0], &cancel).unwrap();
        assert_eq!(row.outcome, "reached", "{row:?}");
        // Straight up x = -2 at v_max = 0.3 m/s until the centre is 1 m from the goal: 9 m.
        assert!(
            (row.reference_length - 10.0).abs() < 1e-9,
            "{}",
            row.reference_length
        );
        assert!(
            (row.time_to_goal - 30.0).abs() <= 0.05 + 1e-9,
            "{}",
            row.time_to_goal
        );
        // Ended within 1 m of the goal, and no earlier than 1 m out.
        assert!(
            row.final_distance <= 1.0 && row.final_distance > 0.98,
            "{row:?}"
        );
        let t_opt = 10.0 / 2.0;
        let expect = t_opt / row.time_to_goal.clamp(2.0 * t_opt, 8.0 * t_opt);
        assert_eq!(row.score, expect);
        let t_opt_v = 10.0 / 0.3;
        let expect_v = t_opt_v / row.time_to_goal.clamp(2.0 * t_opt_v, 8.0 * t_opt_v);
        assert_eq!(row.score_vmax, expect_v);
        assert_eq!(
            row.score_vmax, 0.5,
            "faster than 2 t_opt at v_max is clipped"
        );
    }

    #[test]
    fn recorded_runs_on_two_threads_each_write_a_log_that_reruns_to_their_outcome() {
        let mut plan = empty_barn_plan(&[("sensor.kind", "\"rotating\"")]);
        plan.jobs.push(Job {
            world: 0,
            config: 0,
            seed: 1,
        });
        let dir = tempfile::tempdir().unwrap();
        let result = run_recorded(&plan, 2, Some(dir.path()), |_, _| {}, || true).unwrap();
        assert_eq!(result.rows.len(), 2);
        for (row, job) in result.rows.iter().zip(&plan.jobs) {
            assert!(row.error.is_none(), "{row:?}");
            let name = log_name(&plan, job);
            assert_eq!(name, format!("empty-seed{}.mcap", job.seed));
            let bytes = std::fs::read(dir.path().join(&name)).unwrap();
            let log = crate::record::summarize(&bytes).unwrap();
            assert!(log.complete, "{name}");
            // The log's scenario is the run's: it reruns to the row's outcome.
            let text = log.scenario().unwrap();
            let again = Scenario::from_toml_str(text, &name).unwrap();
            let setup = again.to_setup().unwrap();
            let rerun = simulate(&setup, &mut vff_core::sim::NoObserver).unwrap();
            assert_eq!(classify(&rerun, setup.target), row.outcome, "{name}");
            assert_eq!(rerun.outcome.time(), row.time, "{name}");
        }
        // A folder that cannot take the logs makes every row an error that says so.
        let missing = dir.path().join("no/such/folder");
        let result = run_recorded(&plan, 1, Some(&missing), |_, _| {}, || true).unwrap();
        for row in &result.rows {
            let e = row.error.as_deref().unwrap();
            assert!(e.starts_with("cannot record the run:"), "{e}");
            assert!(e.contains("no/such/folder"), "{e}");
        }
    }

    #[test]
    fn a_barn_run_with_the_rotating_sonar_measures_its_map() {
        let spec = BenchSpec {
            suites: vec![Suite::Barn],
            overrides: vec![
                ("sensor.kind".to_owned(), "rotating".to_owned()),
                ("sim.t_max".to_owned(), "30".to_owned()),
            ],
            worlds: "0".parse().unwrap(),
            ..BenchSpec::default()
        };
        let plan = plan(&spec).unwrap();
        assert!(plan.worlds[0].rules.reference_path.len() > 10);
        let cancel = AtomicBool::new(false);
        let row = run_job(&plan, &plan.jobs[0], &cancel).unwrap();
        assert!(row.error.is_none(), "{row:?}");
        for (name, x) in [
            ("map_precision", row.map_precision),
            ("map_recall", row.map_recall),
            ("false_blocking", row.false_blocking),
        ] {
            assert!((0.0..=1.0).contains(&x), "{name} = {x}");
        }
        let map = row.map.as_ref().unwrap();
        assert!(map.marked_cells() > 0);
        // The columns are the last three of runs.csv, and their summary means are finite.
        let csv = report::runs_csv(core::slice::from_ref(&row));
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let line: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(
            head[head.len() - 3..],
            ["map_precision", "map_recall", "false_blocking"]
        );
        for v in &line[line.len() - 3..] {
            assert!(v.parse::<f64>().unwrap().is_finite(), "{v}");
        }
        let s = summary(core::slice::from_ref(&row));
        assert_eq!(s[0].mean_map_precision, row.map_precision);
        assert_eq!(s[0].mean_false_blocking, row.false_blocking);
        // The contact sheet draws the map.
        let w = &plan.worlds[0];
        let sheet = pictures::contact_sheet("t", &[w], &[&row]);
        assert!(sheet.contains(pictures::MAP_COLOUR), "no map drawn");
    }

    #[test]
    fn one_hundred_seconds_is_a_timeout_and_a_robot_that_stops_is_stuck() {
        // At 0.05 m/s the 9 m take 180 s: still driving at 100 s.
        let plan = empty_barn_plan(&[("controller.v_max", "0.05")]);
        let cancel = AtomicBool::new(false);
        let row = run_job(&plan, &plan.jobs[0], &cancel).unwrap();
        assert_eq!(row.outcome, "timeout", "{row:?}");
        assert!((row.time - 100.0).abs() <= 0.05 + 1e-9, "{}", row.time);
        assert_eq!(row.score, 0.0);
        assert!(row.time_to_goal.is_nan());
        // A robot that never moves (no attraction) is stuck at the time limit.
        let plan = empty_barn_plan(&[("vff.fct", "0")]);
        let row = run_job(&plan, &plan.jobs[0], &cancel).unwrap();
        assert_eq!(row.outcome, "stuck", "{row:?}");
    }
}
