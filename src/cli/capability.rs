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

/// [`plan`] without the transients when `no_transients` (recorded in the sources, so a journal
/// of the other kind is refused).
pub(super) fn plan_with(c: &Campaign, no_transients: bool) -> anyhow::Result<Plan<'_>> {
    let mut p = plan(c)?;
    if no_transients && p.spec.transients {
        p.spec.transients = false;
        p.sources.texts.push(("--no-transients".into(), "true".into()));
    }
    Ok(p)
}

pub fn run(a: CapabilityArgs) -> super::Done {
    let c = Campaign::load(&a.campaign)?;
    let plan = plan_with(&c, a.no_transients)?;
    let shard = super::shard(a.shard.as_deref())?;
    let backend = a.engine.backend()?;
    let studies = 1 + a
        .calibration
        .calibration
        .as_ref()
        .map_or(0, |_| a.calibration.calibration_draws);
    if a.dry_run {
        return dry_run(&plan, backend.as_ref(), a.pilot, studies);
    }
    let stop = stop_flag()?;
    let progress = CliProgress::new();
    if let Some(path) = &a.calibration.calibration {
        if shard.is_some() {
            bail!("--calibration with --shard: a calibrated study runs one study per draw; run it whole (each draw resumes on its own), or shard each draw's campaign with --effect");
        }
        if a.calibration.discrepancy {
            bail!("--discrepancy: a capability number has no model discrepancy from the diagnosis (it measured forces and positions). Fix: drop --discrepancy");
        }
        let cal = c.load_calibration(path)?;
        let draws = a.calibration.calibration_draws.max(1);
        let study = capability::run_calibrated(
            &plan,
            &cal,
            draws,
            backend.as_ref(),
            &progress,
            &a.out,
            a.fresh,
            Some(&stop),
        )?;
        for r in study.spread().iter().filter(|r| r.moved() > 0) {
            println!(
                "{} at {} deg: {} at the point values, {}-{} over {draws} draws",
                r.what,
                r.heading_deg,
                r.point,
                r.min(),
                r.max()
            );
        }
        eprintln!("dpmc: wrote {}", a.out.join("calibration.md").display());
        return Ok(());
    }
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

/// `--dry-run`: the study's size and wall time from a short pilot; nothing written.
fn dry_run(plan: &Plan, backend: &dyn dpmc::backend::Backend, pilot: usize, studies: usize) -> super::Done {
    let b = capability::budget(plan, backend, pilot)?;
    let [lo, hi] = b.wall_seconds();
    println!(
        "{}: {} (configuration, heading) units; the bisection visits {}-{} of {} numbers per unit, {}-{} seeds each",
        plan.title(),
        b.units,
        b.visits[0],
        b.visits[1],
        b.numbers,
        b.seeds[0],
        b.seeds[1]
    );
    println!(
        "  {}-{} realisations, {:.3e}-{:.3e} realisation-steps",
        b.realisations[0], b.realisations[1], b.steps[0] as f64, b.steps[1] as f64
    );
    println!(
        "  pilot: {} realisations on {} at {:.3e} realisation-steps/s: about {:.1}-{:.1} min",
        b.pilot_realisations,
        backend.describe(),
        b.steps_per_second,
        lo / 60.0,
        hi / 60.0
    );
    if studies > 1 {
        println!(
            "  with --calibration: {studies} studies (the point values and each draw): about {:.1}-{:.1} min in all",
            lo * studies as f64 / 60.0,
            hi * studies as f64 / 60.0
        );
    }
    Ok(())
}
