//! `ipva status DIR`: which shards are done, partial (running or interrupted), failed or
//! missing, with the command that (re)runs each unfinished one.

use anyhow::Result;

use crate::cli::DirArgs;
use crate::merge::POINTS_FILE;
use crate::sweep::{self, ShardState, rerun_command};

pub fn run(args: DirArgs) -> Result<()> {
    let plan = sweep::stored_plan(&args.dir)?;
    println!(
        "sweep {}: {} points in {} shards, spec hash {}",
        plan.name,
        plan.points.len(),
        plan.shards.len(),
        plan.hash_hex()
    );
    let mut unfinished = Vec::new();
    let mut done = 0;
    for id in plan.shard_ids() {
        let points = plan.shard_points(id).len();
        let state = sweep::shard_state(&plan, id);
        let text = match &state {
            ShardState::Done => {
                done += 1;
                "done".to_string()
            }
            ShardState::Failed(message) => {
                let count = message.lines().count();
                let first = message.lines().next().unwrap_or("").trim();
                match count {
                    0 | 1 => format!("failed: {first}"),
                    _ => format!(
                        "failed: {first} (and {} more, see {})",
                        count - 1,
                        plan.shards_dir().join(id.failed_marker()).display()
                    ),
                }
            }
            ShardState::Partial(k) => {
                format!("partial: {k} of {points} points checkpointed (running, or interrupted)")
            }
            ShardState::Missing => "missing".to_string(),
        };
        println!("  shard {id}: {text}");
        if state != ShardState::Done {
            unfinished.push(id);
        }
    }
    println!("{done} of {} shards done", plan.shards.len());
    if unfinished.is_empty() {
        let merged = args.dir.join(POINTS_FILE);
        if merged.exists() {
            println!("merged: {}", merged.display());
        } else {
            println!("all shards done; merge with: ipva merge {}", args.dir.display());
        }
    } else {
        println!("to finish, run (finished points are kept):");
        for id in unfinished {
            println!("  {}", rerun_command(&args.dir, id));
        }
        println!("then: ipva merge {}", args.dir.display());
    }
    Ok(())
}
