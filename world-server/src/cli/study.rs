//! `world-server study ...`: the lab's studies, their exit codes and end table.

use super::CliError;
use rendezvous_lab::pool::default_jobs;
use rendezvous_lab::study::{Manifest, StudyCommand, StudyError, cells, run_study};

impl From<StudyError> for CliError {
    fn from(e: StudyError) -> Self {
        match e {
            StudyError::BadInput(s) => CliError::BadInput(s),
            StudyError::Failed(s) => CliError::Failed(s),
        }
    }
}

/// Runs the study (what its folder lacks), prints the end table over all families.
pub fn study(c: &StudyCommand) -> Result<u8, CliError> {
    let StudyCommand::Robustness(a) = c;
    let m = Manifest::from(a);
    let jobs = a.jobs.unwrap_or_else(default_jobs).max(1);
    if !a.quiet {
        eprintln!("{}", m.loss_model.meaning(m.burst_ticks));
    }
    let r = run_study(&m, &a.out, jobs, !a.quiet)?;
    println!("{}", cells::table(&r.cells));
    println!(
        "{} runs ({} found done, {} run now in {:.1} s on {jobs} jobs); wrote cells.csv, runs.csv, study.json and strict-success-*.svg into {}",
        r.runs.len(),
        r.resumed,
        r.ran,
        r.wall_s,
        a.out.display()
    );
    Ok(0)
}
