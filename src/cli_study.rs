//! `cuetwin study …` and `cuetwin bench`.

use anyhow::Result;
use clap::{Args, Subcommand};

#[derive(Subcommand)]
pub enum StudyCommand {
    /// Table III: infeasible QPs per strategy and scenario.
    Feasibility,
}

#[derive(Args)]
pub struct BenchArgs {}

pub fn run_study(_s: StudyCommand) -> Result<()> {
    Ok(())
}

pub fn run_bench(_a: BenchArgs) -> Result<()> {
    Ok(())
}
