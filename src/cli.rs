//! The `vff` command line: argument definitions and the commands `run`, `list`, `check`,
//! `show`, `inspect` and `bench` (in [`bench`](mod@bench)).
//!
//! Results go to stdout; errors, notes and progress to stderr. See [`crate::error::Exit`]
//! for the exit codes.

use std::collections::{HashMap, HashSet};
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use clap::builder::PossibleValuesParser;
use clap::{Args, Parser, Subcommand};
use vff_core::metrics::{Outcome, Sample};
use vff_core::navigator::Navigator;
use vff_core::scenario::{BUILTIN_GROUPS, Scenario, builtin, builtin_group, builtin_names};
use vff_core::sim::{Observer, ReadingRecord, SimError, run as simulate};
use vff_io::record::live::{DEFAULT_ADDR, Discard, LiveView, Pace};
use vff_io::record::{RecordError, RecordOptions, Recorder, summarize};

pub mod bench;

use crate::error::{CliError, EXIT_CODES_HELP, Exit};
use crate::load::{Loaded, file_safe_name, load_builtin, load_file, parse_override, unique_name};
use crate::output::{OutputFiles, inspect_text, readings_csv, run_json, run_table, trajectory_csv};
use crate::plot::render_svg;
use crate::progress::Progress;

/// The built-in scenario `vff run` runs when given none.
pub const DEFAULT_SCENARIO: &str = "paper-fig2b";
/// The run log `vff run` without scenarios writes into `--out` (unless `--no-record`).
pub const DEFAULT_LOG: &str = "run.mcap";

/// Virtual Force Field obstacle avoidance: simulate a robot, a room and a target.
#[derive(Debug, Parser)]
#[command(
    name = "vff",
    version,
    about = "Virtual Force Field obstacle avoidance: simulate a robot, a room and a target",
    long_about = "Virtual Force Field (Borenstein & Koren) obstacle avoidance for a \
differential-drive robot with one rotating sonar. Describe the robot, the world and the \
target in a TOML scenario file (or take a built-in one), run it, and get the outcome, the \
metrics, the trajectory (CSV) and a picture (SVG).\n\n\
Start with `vff run` (the built-in paper-fig2b into ./out), `vff list` and \
`vff show paper-fig2b > mine.toml`.",
    after_help = EXIT_CODES_HELP,
    arg_required_else_help = true
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run scenarios: print the outcome and metrics, write trajectory, readings and picture.
    #[command(after_help = RUN_AFTER_HELP)]
    Run(RunArgs),
    /// List the built-in scenarios with their descriptions.
    #[command(after_help = EXIT_CODES_HELP)]
    List,
    /// Validate scenario files (parse them and build the simulation) without running them.
    #[command(after_help = EXIT_CODES_HELP)]
    Check(CheckArgs),
    /// Print a built-in scenario's TOML (to copy and edit).
    #[command(after_help = EXIT_CODES_HELP)]
    Show(ShowArgs),
    /// Summarise a run log (.mcap): topics, message counts, duration, the scenario.
    #[command(after_help = INSPECT_AFTER_HELP)]
    Inspect(InspectArgs),
    /// Benchmark the navigator on suites of worlds (BARN, TurtleBot3, generated, the
    /// built-ins): how often it reaches the target, collides, times out or gets stuck.
    #[command(after_help = bench::BENCH_AFTER_HELP)]
    Bench(bench::BenchArgs),
}

const INSPECT_AFTER_HELP: &str = "\
Prints whether the log is complete (a run killed part way leaves a file without its summary
section; every completed chunk of it is still read), the message total, the duration, each
topic with its schema and message count, and the first lines of the scenario the run came
from. --scenario prints the whole scenario instead, so a run can be repeated from its log:
  vff inspect out/run.mcap --scenario > again.toml && vff run again.toml

Exit codes:
  0  the log was read
  2  not an MCAP file, or (--scenario) a log without a scenario
  3  the file could not be read";

const RUN_AFTER_HELP: &str = "\
Output files, in --out DIR (created if missing) for each scenario NAME:
  NAME.csv           trajectory, one row per control update: t,x,y,theta,v,omega,clearance
                     (s, m, m, rad, m/s, rad/s, m)
  NAME-readings.csv  range readings: t,angle,bearing,range,x,y,theta
                     (s, rad robot frame, rad world, m or empty = no echo, robot pose)
  NAME.svg           picture: certainty grid, obstacles, path coloured by speed, start,
                     target and tolerance
NAME is the scenario's `name` key, else the file name without extension.

Run logs (MCAP, for Foxglove; see `vff inspect`): --record FILE records a single run to FILE;
--record-all records every run of a batch to DIR/NAME.mcap. `vff run` without scenarios
records to DIR/run.mcap unless --no-record. The log holds the scenario with the --set
overrides applied. A log that cannot be created fails before the run (exit 3).

Live view: --live streams the run to the Foxglove app while it runs (in Foxglove: Open
connection > Foxglove WebSocket > ws://127.0.0.1:8765), paced to simulated time (--speed 1,
real time, by default; --speed 4 or --speed max go faster); --wait holds the run until a
client subscribes. The server listens on 127.0.0.1 (this machine) unless another address is
given (--live=0.0.0.0:8765 lets other machines watch).

--json prints one JSON object per run and line: scenario, source, outcome, outcome_time,
outcome_position ([x, y] for collided/stuck, else null), metrics (by name, NaN as null),
stats (nfev, naccept, nreject), samples, readings, files.

A scenario's `[world] map = \"map.yaml\"` (a ROS map_server map) is resolved relative to the
scenario file's folder; one set with --set relative to the current directory.

Examples:
  vff run                                  the built-in paper-fig2b into ./out
  vff run --builtin u-trap --json
  vff run my.toml --set controller.k1=5 --set sim.mode=continuous --out results
  vff run --builtin corridor --live --wait  watch it in Foxglove

Exit codes:
  0  every run reached its target
  1  a run ended without reaching its target (collided, timeout, stuck)
  2  bad usage, or a bad scenario or map file (file:line:column: key = value: message)
  3  a file could not be read or written
  4  the simulation failed (integrator error)
In a batch every scenario is attempted; the exit code is the highest of them.";

/// Arguments of `vff run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario files (TOML). With none and no --builtin, runs the built-in paper-fig2b.
    #[arg(value_name = "FILE", conflicts_with = "builtin")]
    pub files: Vec<PathBuf>,
    /// Run a built-in scenario, or a group of them such as `quadrants` (repeatable; see
    /// `vff list`).
    #[arg(long, value_name = "NAME", value_parser = PossibleValuesParser::new(run_names()))]
    pub builtin: Vec<String>,
    /// Override a scenario key, e.g. `controller.k1=5` or `world.obstacles[0].radius=0.2`
    /// (repeatable; applied in order, to every scenario).
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
    pub set: Vec<(String, String)>,
    /// Folder for the output files (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// Print one JSON object per run (one per line) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Print nothing on stdout and show no progress (errors still go to stderr; the exit
    /// code and the files tell the result).
    #[arg(long, short, conflicts_with = "json")]
    pub quiet: bool,
    /// Record the run to this MCAP log (one scenario only; for a batch use --record-all).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["record_all", "no_record"])]
    pub record: Option<PathBuf>,
    /// Record every run to `--out`/NAME.mcap.
    #[arg(long, conflicts_with = "no_record")]
    pub record_all: bool,
    /// Do not write the default log (`vff run` without scenarios records to
    /// `--out`/run.mcap).
    #[arg(long)]
    pub no_record: bool,
    /// Stream the run live to the Foxglove app (open a connection to ws://ADDR). ADDR is
    /// HOST:PORT, default 127.0.0.1:8765: this machine only. Any other address (e.g.
    /// 0.0.0.0:8765) lets other machines watch, so it must be given explicitly. One
    /// scenario only; write --live=ADDR, or put --live after the scenario files.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_ADDR)]
    pub live: Option<String>,
    /// With --live: simulated seconds per second of wall clock (default 1: real time), or
    /// `max` for as fast as the simulator goes.
    #[arg(long, value_name = "X|max", requires = "live", value_parser = parse_speed)]
    pub speed: Option<Pace>,
    /// With --live: wait until a Foxglove client subscribes before the run starts.
    #[arg(long, requires = "live")]
    pub wait: bool,
}

/// `--speed`: a positive number or `max`.
fn parse_speed(s: &str) -> Result<Pace, String> {
    if s == "max" {
        return Ok(Pace::Max);
    }
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(Pace::Speed(x)),
        _ => Err(format!(
            "`{s}`: expected a speed > 0 (1 = real time) or `max`"
        )),
    }
}

/// Arguments of `vff inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The run log (.mcap).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Print the whole scenario TOML the run came from (and nothing else).
    #[arg(long)]
    pub scenario: bool,
}

/// Arguments of `vff check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Scenario files to validate.
    #[arg(value_name = "FILE", required = true)]
    pub files: Vec<PathBuf>,
    /// Override keys before checking, as for `vff run`.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
    pub set: Vec<(String, String)>,
}

/// Arguments of `vff show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// The built-in scenario's name (see `vff list`).
    #[arg(value_name = "NAME", value_parser = PossibleValuesParser::new(builtin_names()))]
    pub name: String,
}

/// Run the parsed command line; returns the exit status. Errors have been printed to stderr.
pub fn execute(cli: Cli) -> Exit {
    match cli.command {
        Command::Run(args) => cmd_run(&args),
        Command::List => cmd_list(),
        Command::Check(args) => cmd_check(&args),
        Command::Show(args) => cmd_show(&args),
        Command::Inspect(args) => cmd_inspect(&args),
        Command::Bench(args) => bench::cmd_bench(&args),
    }
}

/// The largest run log `vff inspect` reads, bytes (1 GiB; a 120 s run logs a few MB).
pub const MAX_LOG_BYTES: u64 = 1 << 30;

/// Read a run log of at most [`MAX_LOG_BYTES`]; a file that does not start with the MCAP
/// magic is refused after its first 8 bytes (kind `InvalidData`), so `/dev/zero` is not
/// read on.
fn read_log_bytes(path: &Path) -> io::Result<Vec<u8>> {
    use std::io::Read;
    let magic: &[u8] = b"\x89MCAP0\r\n";
    let mut f = File::open(path)?;
    let mut bytes = Vec::new();
    let _ = (&mut f).take(magic.len() as u64).read_to_end(&mut bytes)?;
    if bytes != magic {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "not an MCAP run log ({} bytes that are not the 8-byte MCAP magic)",
                bytes.len()
            ),
        ));
    }
    let _ = f.take(MAX_LOG_BYTES).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_LOG_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("larger than {MAX_LOG_BYTES} bytes, the most a run log may be"),
        ));
    }
    Ok(bytes)
}

fn cmd_inspect(args: &InspectArgs) -> Exit {
    let path = &args.file;
    let bytes = match read_log_bytes(path) {
        Ok(b) => b,
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::FileTooLarge | io::ErrorKind::InvalidData
            ) =>
        {
            return report(&CliError::Usage(format!("{}: {e}", path.display())));
        }
        Err(e) => return report(&CliError::io(path, "read", e)),
    };
    let summary = match summarize(&bytes) {
        Ok(s) => s,
        Err(e) => {
            return report(&CliError::Usage(format!("{}: {e}", path.display())));
        }
    };
    if args.scenario {
        return match summary.scenario() {
            Some(text) => {
                out(text);
                if !text.ends_with('\n') {
                    out("\n");
                }
                Exit::Success
            }
            None => report(&CliError::Usage(format!(
                "{}: the log holds no scenario (metadata `vff` / `scenario`)",
                path.display()
            ))),
        };
    }
    out(&inspect_text(&path.display().to_string(), &summary));
    Exit::Success
}

fn report(e: &CliError) -> Exit {
    eprintln!("error: {e}");
    e.exit()
}

/// Write to stdout, ignoring a closed pipe (`vff list | head`).
fn out(text: &str) {
    let mut so = io::stdout().lock();
    let _ = so.write_all(text.as_bytes());
    let _ = so.flush();
}

/// The names `vff run --builtin` takes: every built-in scenario and every group.
fn run_names() -> Vec<&'static str> {
    builtin_names()
        .chain(BUILTIN_GROUPS.iter().map(|(n, _)| *n))
        .collect()
}

fn cmd_list() -> Exit {
    let mut rows = Vec::new();
    let mut worst = Exit::Success;
    for name in builtin_names() {
        match Scenario::builtin(name) {
            Some(Ok(s)) => rows.push((name, s.description.unwrap_or_default())),
            Some(Err(e)) => worst = worst.max(report(&CliError::from(e))),
            None => {}
        }
    }
    for (group, members) in BUILTIN_GROUPS {
        rows.push((group, format!("group: {}", members.join(", "))));
    }
    let width = rows.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    let mut text = String::new();
    for (name, desc) in rows {
        text.push_str(format!("{name:<width$}  {desc}").trim_end());
        text.push('\n');
    }
    out(&text);
    worst
}

fn cmd_show(args: &ShowArgs) -> Exit {
    match builtin(&args.name) {
        Some(text) => {
            out(text);
            if !text.ends_with('\n') {
                out("\n");
            }
            Exit::Success
        }
        None => report(&CliError::Usage(format!(
            "no built-in scenario `{}`; see `vff list`",
            args.name
        ))),
    }
}

fn cmd_check(args: &CheckArgs) -> Exit {
    let mut worst = Exit::Success;
    for path in &args.files {
        match load_file(path, &args.set) {
            Ok(_) => out(&format!("{}: ok\n", path.display())),
            Err(e) => worst = worst.max(report(&CliError::from(e))),
        }
    }
    worst
}

/// Something to run: a file or a built-in.
enum Input<'a> {
    File(&'a Path),
    Builtin(&'a str),
}

/// Where each run of `vff run` is recorded.
enum LogPlan {
    /// Nowhere.
    None,
    /// The single run into this file.
    File(PathBuf),
    /// Every run into `--out`/NAME.mcap.
    All,
}

fn cmd_run(args: &RunArgs) -> Exit {
    let mut inputs: Vec<Input<'_>> = args.files.iter().map(|p| Input::File(p)).collect();
    for name in &args.builtin {
        match builtin_group(name) {
            Some(members) => inputs.extend(members.iter().map(|m| Input::Builtin(m))),
            None => inputs.push(Input::Builtin(name)),
        }
    }
    let main_job = inputs.is_empty();
    if main_job {
        inputs.push(Input::Builtin(DEFAULT_SCENARIO));
    }
    let plan = match (&args.record, args.record_all) {
        (Some(_), _) if inputs.len() > 1 => {
            return report(&CliError::Usage(format!(
                "--record FILE records one run, but {} scenarios were given; use --record-all \
                 to record each run to {}/NAME.mcap",
                inputs.len(),
                args.out.display()
            )));
        }
        (Some(p), _) => LogPlan::File(p.clone()),
        (None, true) => LogPlan::All,
        (None, false) if main_job && !args.no_record => LogPlan::File(args.out.join(DEFAULT_LOG)),
        (None, false) => LogPlan::None,
    };
    let live = match &args.live {
        Some(_) if inputs.len() > 1 => {
            return report(&CliError::Usage(format!(
                "--live streams one run, but {} scenarios were given",
                inputs.len()
            )));
        }
        Some(addr) => match LiveView::start(addr) {
            Ok(view) => Some(view),
            Err(e) => {
                let hint = if Path::new(addr).exists() {
                    " (a file: put --live after the scenario files, or write --live=ADDR)"
                } else {
                    ""
                };
                return report(&CliError::Usage(format!("{e}{hint}")));
            }
        },
        None => None,
    };
    if let Some(view) = &live {
        if !args.quiet {
            eprintln!(
                "vff: live view on {}: in Foxglove, Open connection > Foxglove WebSocket",
                view.url()
            );
        }
        if args.wait {
            if !args.quiet {
                eprintln!("vff: waiting for a client to subscribe (--wait)");
            }
            let _ = view.wait_for_subscriber(None);
        }
    }
    let mut progress = Progress::new(inputs.len(), Progress::stderr_enabled(args.quiet));
    let mut used_names: HashMap<String, usize> = HashMap::new();
    let mut worst = Exit::Success;
    let mut tally: Vec<&'static str> = Vec::new();
    if let Err(e) = fs::create_dir_all(&args.out) {
        return report(&CliError::io(&args.out, "create the folder", e));
    }
    for (i, input) in inputs.iter().enumerate() {
        let loaded = match input {
            Input::File(p) => load_file(p, &args.set),
            Input::Builtin(n) => load_builtin(n, &args.set),
        }
        .map_err(CliError::from);
        let loaded = match loaded {
            Ok(l) => l,
            Err(e) => {
                progress.clear();
                let bad_override = matches!(&e, CliError::Scenario(s) if s.file == "--set");
                worst = worst.max(report(&e));
                if bad_override {
                    // The same override fails for every scenario: say it once.
                    break;
                }
                continue;
            }
        };
        let stem = unique_name(&mut used_names, &file_safe_name(&loaded.name));
        progress.start_run(i, &loaded.name, loaded.setup.sim.t_max);
        let log = match &plan {
            LogPlan::None => None,
            LogPlan::File(p) => Some(p.clone()),
            LogPlan::All => Some(args.out.join(format!("{stem}.mcap"))),
        };
        let pace = args.speed.unwrap_or(Pace::Speed(1.0));
        let live = live.as_ref().map(|v| v.handle(pace));
        let result = run_one(&loaded, &stem, args, log.as_deref(), live, &mut progress);
        progress.clear();
        match result {
            Ok(run) => {
                if !args.json && !run.text.is_empty() && !tally.is_empty() {
                    out("\n");
                }
                out(&run.text);
                tally.push(run.outcome);
                worst = worst.max(run.exit);
                if let Some(e) = &run.log_error {
                    worst = worst.max(report(e));
                }
            }
            Err(e) => worst = worst.max(report(&e)),
        }
    }
    if !args.json && !args.quiet && inputs.len() > 1 {
        out("\n");
        out(&batch_summary(inputs.len(), &tally));
    }
    worst
}

fn batch_summary(total: usize, outcomes: &[&str]) -> String {
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for o in outcomes {
        match counts.iter_mut().find(|(n, _)| n == o) {
            Some((_, c)) => *c += 1,
            None => counts.push((o, 1)),
        }
    }
    let parts: Vec<String> = counts.iter().map(|(n, c)| format!("{c} {n}")).collect();
    let failed = total - outcomes.len();
    let mut s = format!("{total} scenarios: {}", parts.join(", "));
    if failed > 0 {
        if !parts.is_empty() {
            s.push_str(", ");
        }
        s.push_str(&format!("{failed} failed"));
    }
    s.push('\n');
    s
}

/// What one run gives: its exit status, its outcome's name, the text to print, and an error
/// met while finishing its log (the run and its other files are fine).
struct RunReport {
    exit: Exit,
    outcome: &'static str,
    text: String,
    log_error: Option<CliError>,
}

/// The progress line and, when recording, the recorder, as one observer of a run.
struct RunObserver<'a> {
    progress: &'a mut Progress,
    /// The log's recorder, to a file, or only for the live view.
    recorder: Option<&'a mut dyn Observer>,
}

impl Observer for RunObserver<'_> {
    fn on_sample(&mut self, sample: &Sample, navigator: &Navigator) {
        self.progress.on_sample(sample, navigator);
        if let Some(r) = self.recorder.as_deref_mut() {
            r.on_sample(sample, navigator);
        }
    }

    fn on_reading(&mut self, reading: &ReadingRecord, navigator: &Navigator) {
        self.progress.on_reading(reading, navigator);
        if let Some(r) = self.recorder.as_deref_mut() {
            r.on_reading(reading, navigator);
        }
    }

    fn on_outcome(&mut self, outcome: &Outcome) {
        self.progress.on_outcome(outcome);
        if let Some(r) = self.recorder.as_deref_mut() {
            r.on_outcome(outcome);
        }
    }

    fn keep_going(&mut self, t: f64) -> bool {
        self.progress.keep_going(t)
    }
}

/// The scenario text a log keeps: the scenario with its overrides applied, and a map it
/// names pointed at the map file actually loaded (absolute), so the text runs from anywhere.
fn scenario_text(loaded: &Loaded) -> Result<String, CliError> {
    let mut scenario = loaded.scenario.clone();
    if scenario.world.map.is_some() {
        // `inputs` ends with the map's YAML and image (see `load`).
        let n = loaded.inputs.len();
        if let Some(yaml) = n.checked_sub(2).and_then(|i| loaded.inputs.get(i)) {
            let abs = fs::canonicalize(yaml).unwrap_or_else(|_| yaml.clone());
            scenario.world.map = Some(abs.display().to_string());
        }
    }
    Ok(scenario.to_toml_string()?)
}

/// Create the log at `path` for `loaded`: fails before the run, naming the path.
fn start_log(
    loaded: &Loaded,
    path: &Path,
    protected: &HashSet<PathBuf>,
    live: Option<vff_io::record::live::Live>,
) -> Result<Recorder<BufWriter<File>>, CliError> {
    if let Ok(canon) = fs::canonicalize(path)
        && protected.contains(&canon)
    {
        return Err(CliError::WouldOverwriteInput {
            path: path.to_path_buf(),
        });
    }
    let options = RecordOptions {
        scenario_toml: Some(scenario_text(loaded)?),
        live,
        ..RecordOptions::default()
    };
    Recorder::create(path, &loaded.setup, options).map_err(|e| log_error(path, e))
}

/// A recorder's error as the command's: I/O errors exit 3 naming the log.
fn log_error(path: &Path, e: RecordError) -> CliError {
    match e {
        RecordError::Create { source, .. } => CliError::io(path, "create the run log", source),
        RecordError::Write(w) => {
            CliError::io(path, "write the run log", io::Error::other(w.to_string()))
        }
        RecordError::Param(p) => CliError::Usage(format!("{}: {p}", path.display())),
        RecordError::NotMcap => CliError::Usage(format!("{}: {e}", path.display())),
        RecordError::Encode(_) => {
            CliError::io(path, "write the run log", io::Error::other(e.to_string()))
        }
    }
}

/// Run one loaded scenario (recording it to `log` if given), write its files and make its
/// report (table or JSON line).
fn run_one(
    loaded: &Loaded,
    stem: &str,
    args: &RunArgs,
    log: Option<&Path>,
    live: Option<vff_io::record::live::Live>,
    progress: &mut Progress,
) -> Result<RunReport, CliError> {
    let protected = protected_paths(&loaded.inputs);
    let (mut recorder, mut watched) = match (log, live) {
        (Some(path), live) => (Some(start_log(loaded, path, &protected, live)?), None),
        // Watched live without a log file: a recorder that keeps nothing.
        (None, Some(live)) => {
            let options = RecordOptions {
                live: Some(live),
                ..RecordOptions::default()
            };
            let r = Recorder::new(Discard::default(), &loaded.setup, options)
                .map_err(|e| CliError::Usage(format!("{}: live view: {e}", loaded.name)))?;
            (None, Some(r))
        }
        (None, None) => (None, None),
    };
    let mut observer = RunObserver {
        progress,
        recorder: match (recorder.as_mut(), watched.as_mut()) {
            (Some(r), _) => Some(r as &mut dyn Observer),
            (None, Some(w)) => Some(w as &mut dyn Observer),
            (None, None) => None,
        },
    };
    let result = simulate(&loaded.setup, &mut observer).map_err(|e| match e {
        SimError::Ode(_) | SimError::Cancelled { .. } => CliError::Sim {
            scenario: loaded.name.clone(),
            error: Box::new(e),
        },
        other => CliError::from(loaded.scenario.locate_sim_error(&other)),
    });
    // The log is finished after the other files are written: its writer thread encodes and
    // compresses what is still queued meanwhile.
    let finish_log = |recorder: Option<Recorder<BufWriter<File>>>| match (recorder, log) {
        (Some(r), Some(path)) => r
            .finish()
            .and_then(|mut w| w.flush().map_err(|e| RecordError::Write(e.into())))
            .err()
            .map(|e| log_error(path, e)),
        _ => None,
    };
    if let Some(w) = watched.take() {
        // Everything queued goes to the viewer before the run's report.
        let _ = w.finish();
    }
    let result = match result {
        Ok(result) => result,
        Err(e) => {
            let _ = finish_log(recorder);
            return Err(e);
        }
    };
    progress.clear();
    let traj = args.out.join(format!("{stem}.csv"));
    let reads = args.out.join(format!("{stem}-readings.csv"));
    let svg_path = args.out.join(format!("{stem}.svg"));
    write_output(
        &traj,
        trajectory_csv(&result.samples).as_bytes(),
        &protected,
    )?;
    write_output(
        &reads,
        readings_csv(&result.readings).as_bytes(),
        &protected,
    )?;
    let svg = render_svg(
        &loaded.name,
        loaded.scenario.description.as_deref(),
        &loaded.setup,
        &result,
    )
    .map_err(|e| CliError::Plot {
        scenario: loaded.name.clone(),
        message: e.0,
    })?;
    write_output(&svg_path, svg.as_bytes(), &protected)?;
    let log_error = finish_log(recorder);
    let files = OutputFiles {
        trajectory: traj.display().to_string(),
        readings: reads.display().to_string(),
        svg: svg_path.display().to_string(),
        log: log.map(|p| p.display().to_string()),
    };
    let source = loaded.source.label();
    let text = if args.json {
        let mut line = run_json(&loaded.name, &source, &result, &files);
        line.push('\n');
        line
    } else if args.quiet {
        String::new()
    } else {
        run_table(&loaded.name, &source, &result, &files)
    };
    let exit = if result.outcome.name() == "reached" {
        Exit::Success
    } else {
        Exit::NotReached
    };
    Ok(RunReport {
        exit,
        outcome: result.outcome.name(),
        text,
        log_error,
    })
}

fn protected_paths(inputs: &[PathBuf]) -> HashSet<PathBuf> {
    inputs
        .iter()
        .filter_map(|p| fs::canonicalize(p).ok())
        .collect()
}

/// Write `bytes` to `path`, unless `path` is one of the (canonical) `protected` inputs.
fn write_output(path: &Path, bytes: &[u8], protected: &HashSet<PathBuf>) -> Result<(), CliError> {
    if let Ok(canon) = fs::canonicalize(path)
        && protected.contains(&canon)
    {
        return Err(CliError::WouldOverwriteInput {
            path: path.to_path_buf(),
        });
    }
    fs::write(path, bytes).map_err(|e| CliError::io(path, "write", e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn command_line_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn run_without_arguments_has_the_documented_defaults() {
        let cli = Cli::try_parse_from(["vff", "run"]).unwrap();
        let Command::Run(a) = cli.command else {
            panic!("not run")
        };
        assert!(a.files.is_empty() && a.builtin.is_empty() && a.set.is_empty());
        assert_eq!(a.out, PathBuf::from("out"));
        assert!(!a.json && !a.quiet);
        assert!(a.record.is_none() && !a.record_all && !a.no_record);
    }

    #[test]
    fn record_and_record_all_conflict() {
        assert!(Cli::try_parse_from(["vff", "run", "--record", "a.mcap", "--record-all"]).is_err());
        assert!(Cli::try_parse_from(["vff", "run", "--record-all", "--no-record"]).is_err());
    }

    #[test]
    fn set_arguments_are_kept_in_order() {
        let cli = Cli::try_parse_from([
            "vff",
            "run",
            "--set",
            "controller.k1=5",
            "--set",
            "controller.k1=6",
        ])
        .unwrap();
        let Command::Run(a) = cli.command else {
            panic!("not run")
        };
        assert_eq!(a.set[0].1, "5");
        assert_eq!(a.set[1].1, "6");
    }

    #[test]
    fn unknown_builtin_is_rejected_by_the_parser() {
        assert!(Cli::try_parse_from(["vff", "run", "--builtin", "nope"]).is_err());
    }

    #[test]
    fn files_and_builtin_conflict() {
        assert!(Cli::try_parse_from(["vff", "run", "a.toml", "--builtin", "paper-fig1"]).is_err());
    }

    #[test]
    fn help_documents_the_exit_codes() {
        let help = Cli::command().render_long_help().to_string();
        assert!(help.contains("Exit codes"), "{help}");
        assert!(help.contains("4  the simulation failed"));
    }

    #[test]
    fn batch_summary_counts_outcomes_and_failures() {
        assert_eq!(
            batch_summary(4, &["reached", "stuck", "reached"]),
            "4 scenarios: 2 reached, 1 stuck, 1 failed\n"
        );
    }

    #[test]
    fn output_never_overwrites_a_protected_input() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        fs::write(&p, "keep").unwrap();
        let protected = protected_paths(core::slice::from_ref(&p));
        let e = write_output(&p, b"new", &protected).unwrap_err();
        assert!(matches!(e, CliError::WouldOverwriteInput { .. }));
        assert_eq!(fs::read_to_string(&p).unwrap(), "keep");
    }
}
