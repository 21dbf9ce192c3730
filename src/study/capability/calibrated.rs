//! A capability study under a calibration's uncertainty (`dpmc capability --calibration`,
//! docs/physics.md section 14): the study at the calibration's point values and once per draw of
//! its fitted effects (the same seeds, each its own resumable study in `draw-NN/`), and per
//! heading how far the draws move the intact, worst-failure and transient numbers
//! (`calibration.md`, `calibration.csv`).

use std::path::Path;

use super::{run_to_disk, Capability, Plan};
use crate::backend::Backend;
use crate::io::write_atomic;
use crate::progress::Progress;
use crate::run::RunError;
use crate::scenario::calibration::Calibration;
use crate::scenario::effects::{apply_all, Applied};

/// One heading's numbers at the point values and under each draw.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HeadingSpread {
    /// One of [`KINDS`]: `intact`, `worst failure`, `worst transient`, `worst group failure`
    /// or `worst group transient`.
    pub what: String,
    pub heading_deg: f64,
    pub point: u32,
    pub draws: Vec<u32>,
    /// P(hold) at each study's own number (the point values first, then the draws); NaN where
    /// no number holds.
    pub p_hold: Vec<f64>,
}

impl HeadingSpread {
    pub fn min(&self) -> u32 {
        self.draws.iter().copied().chain([self.point]).min().unwrap_or(0)
    }
    pub fn max(&self) -> u32 {
        self.draws.iter().copied().chain([self.point]).max().unwrap_or(0)
    }
    /// Draws whose number differs from the point values'.
    pub fn moved(&self) -> usize {
        self.draws.iter().filter(|&&n| n != self.point).count()
    }
}

/// The study of every draw: draw 0 the point values, then the draws, each with its effects.
pub struct CalibratedStudy {
    pub effects: Vec<Vec<Applied>>,
    pub studies: Vec<Capability>,
}

impl CalibratedStudy {
    /// Per heading, each of the [`KINDS`] (intact, worst failure, ... ) over the draws.
    pub fn spread(&self) -> Vec<HeadingSpread> {
        type Rows = fn(&Capability) -> Vec<(f64, u32, super::Config)>;
        let of: [Rows; 5] = [
            Capability::intact,
            Capability::worst_failure,
            Capability::worst_transient,
            Capability::worst_group_failure,
            Capability::worst_group_transient,
        ];
        let mut out = Vec::new();
        for (what, rows) in KINDS.into_iter().zip(of) {
            let per: Vec<Vec<(f64, u32, super::Config)>> = self.studies.iter().map(rows).collect();
            for (k, &(h, n, _)) in per[0].iter().enumerate() {
                let p_hold = per
                    .iter()
                    .zip(&self.studies)
                    .filter_map(|(d, c)| d.get(k).map(|&(h, _, cfg)| held(c, cfg, h)))
                    .collect();
                out.push(HeadingSpread {
                    what: what.into(),
                    heading_deg: h,
                    point: n,
                    draws: per[1..].iter().filter_map(|d| d.get(k).map(|r| r.1)).collect(),
                    p_hold,
                });
            }
        }
        out
    }
}

/// P(hold) of configuration `cfg` at heading `h` at its number (NaN where none holds).
fn held(c: &Capability, cfg: super::Config, h: f64) -> f64 {
    c.results
        .iter()
        .find(|r| r.config == cfg && (r.heading_deg - h).abs() < 1e-9)
        .and_then(|r| r.at_number.as_ref())
        .map_or(f64::NAN, super::Tally::probability)
}

/// A draw whose folder holds its finished study from the same inputs (the manifest's
/// fingerprint): read, not run again, so a calibrated study stopped in a later draw resumes
/// there.
fn finished(dir: &Path, p: &Plan) -> Option<Capability> {
    let m = crate::run::Manifest::read(dir).ok()??;
    let same = m.kind.as_deref() == Some(super::KIND)
        && m.shard.is_none()
        && m.campaign_hash == crate::run::run_fingerprint(&p.sources, p.spec.seeds, None);
    if !same {
        return None;
    }
    serde_json::from_slice(&std::fs::read(dir.join("capability.json")).ok()?).ok()
}

/// Run the study at the point values and `draws` draws of `cal` into `out/draw-NN` (00 the point
/// values), each journaled and resumable as `dpmc capability` is, then write
/// `out/calibration.{md,csv,json}`.
#[allow(clippy::too_many_arguments)]
pub fn run_calibrated(
    plan: &Plan,
    cal: &Calibration,
    draws: usize,
    backend: &dyn Backend,
    progress: &dyn Progress,
    out: &Path,
    fresh: bool,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<CalibratedStudy, RunError> {
    crate::io::create_dir(out)?;
    let mut sets = vec![cal.point()];
    sets.extend(cal.draws(draws, plan.scenario.settings.campaign_seed));
    let mut studies = Vec::new();
    for (j, effects) in sets.iter().enumerate() {
        let mut sources = plan.sources.clone();
        sources.texts.push((
            "calibration_draw".into(),
            format!("{j}: {effects:?} from {}", cal.source),
        ));
        let p = Plan {
            origin: plan.origin,
            scenario: apply_all(&plan.scenario, effects),
            spec: plan.spec.clone(),
            sources,
        };
        progress.message(&format!(
            "calibration draw {j} of {draws}: {}",
            effects
                .iter()
                .map(|a| format!("{} {:?}", a.name, a.parameters))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        let dir = out.join(format!("draw-{j:02}"));
        crate::io::create_output_subdir(&dir)?;
        if let Some(done) = (!fresh).then(|| finished(&dir, &p)).flatten() {
            progress.message(&format!("draw {j}: finished earlier, read from {}", dir.display()));
            studies.push(done);
            continue;
        }
        studies.push(run_to_disk(&p, backend, progress, None, &dir, fresh, stop)?);
    }
    let study = CalibratedStudy { effects: sets, studies };
    let spread = study.spread();
    write_atomic(
        &out.join("calibration.md"),
        to_markdown(&study, &spread, &plan.title()).as_bytes(),
    )?;
    write_atomic(&out.join("calibration.csv"), &to_csv(&spread)?)?;
    let json = serde_json::json!({ "draws": study.effects, "headings": spread });
    write_atomic(&out.join("calibration.json"), &serde_json::to_vec_pretty(&json)?)?;
    Ok(study)
}

/// The spread's kinds, in the report's order.
const KINDS: [&str; 5] = [
    "intact",
    "worst failure",
    "worst transient",
    "worst group failure",
    "worst group transient",
];

fn to_csv(rows: &[HeadingSpread]) -> Result<Vec<u8>, crate::report::ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["what", "heading_deg", "point", "min", "max", "moved", "draws", "p_hold"])?;
    for r in rows {
        w.write_record([
            r.what.clone(),
            r.heading_deg.to_string(),
            r.point.to_string(),
            r.min().to_string(),
            r.max().to_string(),
            r.moved().to_string(),
            r.draws.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" "),
            r.p_hold.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(" "),
        ])?;
    }
    Ok(w.into_inner()?)
}

fn to_markdown(study: &CalibratedStudy, rows: &[HeadingSpread], title: &str) -> String {
    let n = study.studies.len() - 1;
    let mut s = format!(
        "# {title}: the calibration's uncertainty\n\n\
         The study at the calibration's point values (draw 0) and under {n} Latin-hypercube draws of the calibrated \
         effects from their fitted distribution, on the same seeds (docs/physics.md section 14). Per heading: the number \
         at the point values, the lowest and highest over the draws, and how many draws move it.\n\n\
         | draw | effects | realisations |\n|---|---|---|\n"
    );
    for (j, (e, c)) in study.effects.iter().zip(&study.studies).enumerate() {
        let fx: Vec<String> = e
            .iter()
            .flat_map(|a| {
                a.parameters
                    .iter()
                    .map(move |(k, v)| format!("{}.{k} = {v:.4}", a.name))
            })
            .collect();
        s += &format!("| {j} | {} | {} |\n", fx.join(", "), c.realisations);
    }
    for what in KINDS {
        let sel: Vec<&HeadingSpread> = rows.iter().filter(|r| r.what == what).collect();
        if sel.is_empty() {
            continue;
        }
        let moved = sel.iter().filter(|r| r.moved() > 0).count();
        s += &format!(
            "\n## {what}\n\nThe draws move the number at {moved} of {} headings.\n\n\
             | heading (deg) | point | lowest | highest | draws that move it | numbers over the draws | P(hold) at the number: point, over the draws |\n|---|---|---|---|---|---|---|\n",
            sel.len()
        );
        for r in sel {
            let p = |v: f64| if v.is_nan() { "-".to_string() } else { format!("{v:.2}") };
            let rest: Vec<f64> = r.p_hold.iter().skip(1).copied().filter(|v| !v.is_nan()).collect();
            let range = match (
                rest.iter().copied().reduce(f64::min),
                rest.iter().copied().reduce(f64::max),
            ) {
                (Some(a), Some(b)) => format!("{} to {}", p(a), p(b)),
                _ => "-".to_string(),
            };
            s += &format!(
                "| {} | {} | {} | {} | {} of {n} | {} | {}, {range} |\n",
                r.heading_deg,
                r.point,
                r.min(),
                r.max(),
                r.moved(),
                r.draws.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" "),
                p(r.p_hold.first().copied().unwrap_or(f64::NAN))
            );
        }
    }
    s
}
