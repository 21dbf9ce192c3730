//! `dpmc capability CAMPAIGN --out DIR`: the DP capability study (or one shard of it) to disk.

use super::args::CapabilityArgs;
use super::progress::{stop_flag, CliProgress};
use dpmc::campaign::Campaign;
use dpmc::study::capability::{self, Plan};

/// The capability study of campaign `c`: its `[capability]` table (or the defaults).
pub fn plan(c: &Campaign) -> anyhow::Result<Plan<'_>> {
    let spec = c.spec.capability.clone().unwrap_or_default();
    Ok(Plan {
        origin: &c.scenario,
        scenario: c.capability_scenario(&spec)?,
        spec,
        sources: c.sources(),
    })
}

pub fn run(a: CapabilityArgs) -> super::Done {
    let c = Campaign::load(&a.campaign)?;
    let plan = plan(&c)?;
    let shard = super::shard(a.shard.as_deref())?;
    let backend = a.engine.backend()?;
    let stop = stop_flag()?;
    let progress = CliProgress::new();
    let study = capability::run_to_disk(&plan, backend.as_ref(), &progress, shard, &a.out, a.fresh, Some(&stop))?;
    match shard {
        Some(s) => eprintln!(
            "dpmc: shard {s} of the capability study written to {}",
            s.folder(&a.out).display()
        ),
        None => print!("{}", capability::to_markdown(&study, &plan.title())),
    }
    Ok(())
}
