//! `dpmc twin CAMPAIGN --out FILE`: twin data (simulated statistics in the measured format),
//! optionally hiding effects and adding measurement noise.

use super::args::{DataArgs, TwinArgs};

pub fn run(a: TwinArgs) -> super::Done {
    let data_args = DataArgs {
        measured: a.items.clone(),
        uncertainty: a.uncertainty.clone(),
        seeds: a.seeds,
        effects: a.effects.clone(),
        quantities: Vec::new(),
    };
    let (c, mut data) = super::validate::load(&a.campaign, &data_args)?;
    let all = data.items.len();
    data.keep_cases_of(&c.scenario);
    if data.items.is_empty() {
        bail!("no item of the measured file has a case in {}", a.campaign.display());
    }
    if data.items.len() < all {
        eprintln!(
            "dpmc: {} of {all} items have a case in this campaign; the twin has those",
            data.items.len()
        );
    }
    let noise = match a.noise.as_str() {
        "none" => None,
        "paper" => Some(a.seed_offset),
        other => bail!("--noise {other}: use `none` or `paper`"),
    };
    let mut truth = c.scenario.clone();
    for v in &a.variants {
        let Some(variant) = dpmc::study::calibrate::twin::Variant::parse(v) else {
            bail!(
                "--variant {v}: use one of {}",
                dpmc::study::calibrate::twin::Variant::ALL.map(|v| v.name()).join(", ")
            );
        };
        truth = variant.apply(&truth);
    }
    let backend = a.engine.backend()?;
    if a.seeds <= 1 {
        dpmc::study::calibrate::workflow::basin_twin_to_disk(
            &truth,
            &data.items,
            &data.uncertainties,
            a.seed_offset,
            noise,
            backend.as_ref(),
            &a.out,
        )?;
    } else {
        let seeds: Vec<u32> = (a.seed_offset..a.seed_offset + a.seeds).collect();
        dpmc::study::calibrate::workflow::twin_to_disk(&truth, &data.items, &seeds, noise, backend.as_ref(), &a.out)?;
    }
    eprintln!("dpmc: wrote {} twin items to {}", data.items.len(), a.out.display());
    Ok(())
}
