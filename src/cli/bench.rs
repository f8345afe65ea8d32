//! `vff bench`: run benchmark suites and write their tables and pictures.

use core::sync::atomic::{AtomicBool, Ordering};
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;

use crate::bench::pictures::{contact_sheet, outcomes_svg};
use crate::bench::report::{runs_csv, summary_csv, summary_json, summary_table};
use crate::bench::{self, BenchError, BenchSpec, Row, Suite, SuiteWorld, WorldFilter};
use crate::error::{CliError, Exit};
use crate::load::{file_safe_name, parse_override};
use crate::pool::default_threads;

use super::{out, report};

pub(super) const BENCH_AFTER_HELP: &str = "\
Suites:
  barn       the 150 BARN worlds (data/barn, MIT): cylinders of radius 0.075 m; start (-2, 3)
             heading +y, success within 1 m of (-2, 13), 100 s; robot radius 0.2 m
  tb3        the TurtleBot3 world map (builtin:turtlebot3_world) with 24 start/target pairs;
             success within 0.3 m, 100 s; robot radius 0.105 m
  generated  worlds from BARN's cellular automaton, each checked solvable; parameters after a
             colon: generated:count=50,seed=1,fill=0.2,smooth=4,size=30,radius=0.2
  classic    the built-in scenarios with their own settings and expected outcomes

Every world runs under every configuration (--set applies to all; --matrix values combine)
and every repeat (sim.seed = --seed + repeat). A run ends by arrival, collision or the time
limit; a timeout with no progress toward the goal in its last 20 s counts as `stuck`.
Score (BARN's): success * t_opt / clip(t, 2 t_opt, 8 t_opt); `score` with t_opt =
reference path / 2 m/s, `score_vmax` with t_opt = reference path / controller.v_max.

Output, in --out DIR (created if missing):
  runs.csv              one row per run: suite, world, configuration, seed, outcome, times,
                        path ratio, min clearance, zigzag, both scores, readings per second,
                        and the map's precision, recall and false blocking (see below)
  summary.csv           per suite and configuration: rates with 95 % Wilson intervals, mean
                        scores, median time to goal, mean map figures
  outcomes.svg          the rates side by side
  sheet-SUITE-CONF.svg  a contact sheet: every world with the final map (magenta, CV > 0) over
                        its obstacles and its path, coloured by outcome
  logs/NAME.mcap        with --record-all: every run's MCAP log (NAME: the world, then the
                        configuration when there are several, then the seed when runs
                        repeat), for Foxglove or `vff inspect`
The table of the summary goes to stdout (--json: the summary as JSON).

The map's figures, over the cells the readings' cones covered (s: the cell size):
  map_precision   marked cells (CV > 0) of the final map within s of an obstacle surface,
                  over all marked cells
  map_recall      truly occupied cells (centre within s sqrt(2)/2 of a surface) with a marked
                  cell within one cell, over all truly occupied cells
  false_blocking  once a second, the reference path's corridor (robot radius wide, obstacles
                  and their neighbour cells left out) within 2 m of the robot: the share the
                  map marked at the time

Results do not depend on --threads. Ctrl-C stops the runs and writes what finished.
--export DIR writes the selected worlds as scenario files (DIR/barn-0.toml, ...) and runs
nothing: `vff run DIR/barn-0.toml` then makes that one run.

Examples:
  vff bench barn --matrix sensor.kind=rotating,ring,ideal
  vff bench barn --worlds 0-98 --set controller.v_max=0.2 --out dev
  vff bench generated:count=20,seed=7 classic --repeats 3 --set sensor.noise_std=0.01

Exit codes:
  0    the benchmark ran (the rates are the result, whatever they are)
  2    bad usage: an unknown suite, key or value
  3    a file could not be written
  130  interrupted (Ctrl-C): the runs that finished were written";

/// Arguments of `vff bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Suites to run: barn, tb3, generated[:KEY=VALUE,...], classic.
    #[arg(value_name = "SUITE", required = true, value_parser = parse_suite)]
    pub suites: Vec<Suite>,
    /// Override a scenario key in every run, e.g. `controller.v_max=0.2` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
    pub set: Vec<(String, String)>,
    /// Run every combination of these values, e.g. `sensor.kind=rotating,ring,ideal`
    /// (repeatable).
    #[arg(long, value_name = "KEY=V1,V2,...", value_parser = bench::parse_matrix)]
    pub matrix: Vec<(String, Vec<String>)>,
    /// Runs per world and configuration, each with its own sim.seed.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub repeats: u32,
    /// The first sim.seed.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Which worlds to run: comma-separated names or integer ranges, e.g. `0-98,u-trap`.
    #[arg(long, value_name = "LIST", value_parser = parse_worlds)]
    pub worlds: Option<WorldFilter>,
    /// Print the summary as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Folder for the output files (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/bench")]
    pub out: PathBuf,
    /// Print nothing on stdout and show no progress.
    #[arg(long, short, conflicts_with = "json")]
    pub quiet: bool,
    /// Record every run to --out/logs/NAME.mcap, as `vff run --record` would (the threads
    /// record at once, each log on its own writer).
    #[arg(long, conflicts_with = "export")]
    pub record_all: bool,
    /// Run nothing: write each selected world's scenario (with the --set overrides) to
    /// DIR/NAME.toml, for `vff run` or to edit.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["matrix", "json"])]
    pub export: Option<PathBuf>,
}

fn parse_suite(s: &str) -> Result<Suite, String> {
    s.parse()
}

fn parse_worlds(s: &str) -> Result<WorldFilter, String> {
    s.parse()
}

/// The progress line on a terminal: `[120/450] runs  8 s`.
struct Progress {
    enabled: bool,
    started: Instant,
    last: Option<Instant>,
}

impl Progress {
    fn draw(&mut self, done: usize, total: usize) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        if self
            .last
            .is_some_and(|l| now.duration_since(l).as_millis() < 100 && done < total)
        {
            return;
        }
        self.last = Some(now);
        let mut e = std::io::stderr().lock();
        let _ = write!(
            e,
            "\r[{done}/{total}] runs  {:.0} s\x1b[K",
            self.started.elapsed().as_secs_f64()
        );
        let _ = e.flush();
    }

    fn clear(&mut self) {
        if self.enabled && self.last.is_some() {
            let mut e = std::io::stderr().lock();
            let _ = write!(e, "\r\x1b[K");
            let _ = e.flush();
            self.last = None;
        }
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    fs::write(path, text).map_err(|e| CliError::io(path, "write", e))
}

pub(super) fn cmd_bench(args: &BenchArgs) -> Exit {
    let spec = BenchSpec {
        suites: args.suites.clone(),
        overrides: args.set.clone(),
        matrix: args.matrix.clone(),
        repeats: args.repeats,
        seed: args.seed,
        worlds: args.worlds.clone().unwrap_or_default(),
    };
    let plan = match bench::plan(&spec) {
        Ok(p) => p,
        Err(BenchError::Scenario(e)) => return report(&CliError::Scenario(e)),
        Err(e) => return report(&CliError::Usage(e.to_string())),
    };
    for w in &plan.unmatched_worlds {
        eprintln!("note: --worlds item `{w}` selects no world");
    }
    if let Some(dir) = &args.export {
        return export(&plan, dir, args.quiet);
    }
    if let Err(e) = fs::create_dir_all(&args.out) {
        return report(&CliError::io(&args.out, "create the folder", e));
    }
    let logs = args.record_all.then(|| args.out.join("logs"));
    if let Some(dir) = &logs
        && let Err(e) = fs::create_dir_all(dir)
    {
        return report(&CliError::io(dir, "create the folder", e));
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    // Ctrl-C stops the runs; what finished is written. A second Ctrl-C goes to the default
    // handler (the process ends) only if registering failed, which leaves the default.
    let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupted));
    let mut progress = Progress {
        enabled: !args.quiet && !args.json && std::io::stderr().is_terminal(),
        started: Instant::now(),
        last: None,
    };
    let threads = args.threads.unwrap_or_else(default_threads).max(1);
    let result = bench::run_recorded(
        &plan,
        threads,
        logs.as_deref(),
        |done, total| progress.draw(done, total),
        || !interrupted.load(Ordering::Relaxed),
    );
    progress.clear();
    let result = match result {
        Ok(r) => r,
        Err(e) => return report(&CliError::Usage(e.to_string())),
    };
    let summaries = bench::summary(&result.rows);
    let mut worst = Exit::Success;
    for r in result.rows.iter().filter(|r| r.error.is_some()).take(5) {
        eprintln!(
            "warning: {} world {} ({}) could not run: {}",
            r.suite,
            r.world,
            r.configuration,
            r.error.as_deref().unwrap_or("")
        );
    }
    let files = write_outputs(
        &args.out,
        &plan.worlds,
        &plan.configs,
        &result.rows,
        &summaries,
    );
    if let Err(e) = files {
        worst = worst.max(report(&e));
    }
    if args.json {
        out(&summary_json(
            &summaries,
            result.rows.len(),
            result.unfinished,
        ));
        out("\n");
    } else if !args.quiet {
        out(&summary_table(&summaries));
        out(&format!(
            "{} runs in {:.1} s on {threads} threads; files in {}\n",
            result.rows.len(),
            progress.started.elapsed().as_secs_f64(),
            args.out.display()
        ));
    }
    if result.unfinished > 0 {
        eprintln!(
            "interrupted: {} of {} runs finished and were written",
            result.rows.len(),
            plan.jobs.len()
        );
        worst = worst.max(Exit::Interrupted);
    }
    worst
}

/// `--export DIR`: every world's scenario, with the `--set` overrides, as DIR/NAME.toml.
fn export(plan: &bench::Plan, dir: &Path, quiet: bool) -> Exit {
    if let Err(e) = fs::create_dir_all(dir) {
        return report(&CliError::io(dir, "create the folder", e));
    }
    let mut worst = Exit::Success;
    let mut written = 0;
    for (i, w) in plan.worlds.iter().enumerate() {
        let job = bench::Job {
            world: i,
            config: 0,
            seed: 0,
        };
        let text =
            bench::job_scenario(plan, &job).and_then(|s| s.to_toml_string().map_err(Box::new));
        let name = file_safe_name(w.scenario.name.as_deref().unwrap_or(&w.world));
        match text {
            Ok(t) => match write_file(&dir.join(format!("{name}.toml")), &t) {
                Ok(()) => written += 1,
                Err(e) => worst = worst.max(report(&e)),
            },
            Err(e) => worst = worst.max(report(&CliError::Scenario(e))),
        }
    }
    if !quiet {
        out(&format!(
            "{written} scenarios written to {}\n",
            dir.display()
        ));
    }
    worst
}

/// `runs.csv`, `summary.csv`, `outcomes.svg` and the contact sheets.
fn write_outputs(
    dir: &Path,
    worlds: &[SuiteWorld],
    configs: &[bench::Configuration],
    rows: &[Row],
    summaries: &[bench::Summary],
) -> Result<(), CliError> {
    write_file(&dir.join("runs.csv"), &runs_csv(rows))?;
    write_file(&dir.join("summary.csv"), &summary_csv(summaries))?;
    write_file(&dir.join("outcomes.svg"), &outcomes_svg(summaries))?;
    let mut suites: Vec<&'static str> = Vec::new();
    for w in worlds {
        if !suites.contains(&w.suite) {
            suites.push(w.suite);
        }
    }
    for suite in suites {
        let ws: Vec<&SuiteWorld> = worlds.iter().filter(|w| w.suite == suite).collect();
        for (k, c) in configs.iter().enumerate() {
            let rs: Vec<&Row> = rows
                .iter()
                .filter(|r| r.suite == suite && r.configuration == c.label)
                .collect();
            if rs.is_empty() {
                continue;
            }
            let safe = file_safe_name(&c.label);
            let name = if safe.len() <= 80 {
                format!("sheet-{suite}-{safe}.svg")
            } else {
                format!("sheet-{suite}-config{k}.svg")
            };
            let title = format!("{suite}, {}: {} runs", c.label, rs.len());
            write_file(&dir.join(name), &contact_sheet(&title, &ws, &rs))?;
        }
    }
    Ok(())
}
