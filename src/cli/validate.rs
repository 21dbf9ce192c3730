//! `dpmc validate CAMPAIGN --measured FILE --out DIR`: the campaign against measured data, item
//! by item.

use super::args::{DataArgs, DataRunArgs};
use dpmc::campaign::Campaign;
use dpmc::study::calibrate::workflow::{self, Data};

/// The campaign with the `--effect` flags, and the measured data at its scale.
pub fn load(campaign: &std::path::Path, data: &DataArgs) -> anyhow::Result<(Campaign, Data)> {
    let c = super::load(campaign, &data.effects)?;
    let d = Data::load(
        &data.measured,
        data.uncertainty.as_deref(),
        c.data_scale(),
        &data.quantities,
    )?;
    Ok((c, d))
}

pub fn run(a: DataRunArgs) -> super::Done {
    let (c, data) = load(&a.campaign, &a.data)?;
    let seeds: Vec<u32> = (0..a.data.seeds).collect();
    eprintln!(
        "dpmc: validating {} items of {} with {} seeds per case",
        data.items.len(),
        data.measured.display(),
        seeds.len()
    );
    let title = format!(
        "Validation of {} against {}",
        a.campaign.display(),
        data.measured.display()
    );
    let backend = a.engine.backend()?;
    print!(
        "{}",
        workflow::validate_to_disk(&c.scenario, &data, &seeds, backend.as_ref(), &a.out, &title)?
    );
    Ok(())
}
