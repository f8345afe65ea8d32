//! Run a built-in scenario from Rust and print its outcome and metrics.
//!
//! ```text
//! cargo run --release --example run_builtin -- paper-fig2b
//! ```
use std::process::ExitCode;

use vff::core::scenario::{Scenario, builtin_names};
use vff::core::sim::{NoObserver, run};

fn main() -> ExitCode {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-fig2b".to_owned());
    let Some(parsed) = Scenario::builtin(&name) else {
        eprintln!(
            "no built-in scenario `{name}`; try one of: {}",
            builtin_names().collect::<Vec<_>>().join(", ")
        );
        return ExitCode::from(2);
    };
    let scenario = match parsed {
        Ok(scenario) => scenario,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let setup = match scenario.to_setup() {
        Ok(setup) => setup,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let result = match run(&setup, &mut NoObserver) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{name}: {e}");
            return ExitCode::from(4);
        }
    };
    println!(
        "{name}: {} at t = {:.2} s",
        result.outcome.name(),
        result.outcome.time()
    );
    for (key, value) in result.metrics.fields() {
        println!("  {key:28} {value:10.4}");
    }
    ExitCode::SUCCESS
}
