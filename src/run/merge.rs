//! `dpmc merge`: combine the shards of one campaign (`run --shard I/N`, or `capability --shard
//! I/N`) into the outputs of a single run. Shards are checked before anything is written: same
//! kind, dpmc version, campaign, seeds, shard count and inputs (campaign, vessel and data-file
//! hashes), every shard 1..N present exactly once and finished, and each holding exactly its own
//! work. The merged files are identical to a single run's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{write_outputs, Manifest, OrRefuse, RunError, Shard};
use crate::io::Sources;
use crate::report::RunExporter;
use crate::scenario::Scenario;

/// A kind of sharded work that `merge` can combine: a run's realisations ([`RunShards`]), or a
/// study's results (the capability study implements it). `merge` reads the shards' manifests
/// and hands them to the one whose [`kind`](MergeKind::kind) they record.
pub trait MergeKind {
    /// The manifest's `kind` this merges (`None`: a run).
    fn kind(&self) -> Option<&str>;
    /// The inputs the work depends on: checked against what the shards recorded.
    fn sources(&self) -> &Sources;
    /// Combine the checked shards into `out`; returns how many results were merged.
    fn merge(&self, shards: &[ShardDir], out: &Path) -> Result<usize, RunError>;
}

/// The shards of a run of `scenario` from `sources`, merged into the single run's files with
/// the same exporters a run writes.
pub struct RunShards<'a> {
    pub scenario: &'a Scenario,
    pub sources: Sources,
    pub exporters: Vec<Box<RunExporter>>,
}

/// What a merge did.
#[derive(Debug)]
pub struct Merged {
    pub out: PathBuf,
    pub shards: usize,
    /// Realisations (runs) or (configuration, heading) results (capability studies) merged.
    pub realisations: usize,
}

/// A finished shard on disk.
pub struct ShardDir {
    pub dir: PathBuf,
    pub shard: Shard,
    pub manifest: Manifest,
}

/// The shard folders named by `args`: each is a shard's folder, or a run's `--out` holding
/// `shard-I-of-N` folders.
pub fn shard_dirs(args: &[PathBuf]) -> Result<Vec<PathBuf>, RunError> {
    let mut dirs = Vec::new();
    for a in args {
        if !a.is_dir() {
            refuse!(
                "{}: no such folder; give shard folders or the --out of a sharded run",
                a.display()
            );
        }
        if a.join(Manifest::NAME).exists() || a.join(super::store::PartialFile::NAME).exists() {
            dirs.push(a.clone());
            continue;
        }
        let mut inside: Vec<PathBuf> = std::fs::read_dir(a)
            .or_refuse(|| format!("cannot list {}", a.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("shard-")))
            .collect();
        if inside.is_empty() {
            refuse!(
                "{} holds no shard: neither a manifest.toml nor shard-I-of-N folders; give the --out of `dpmc run --shard`",
                a.display()
            );
        }
        inside.sort();
        dirs.extend(inside);
    }
    Ok(dirs)
}

fn read_shard(dir: &Path) -> Result<ShardDir, RunError> {
    let Some(manifest) = Manifest::read(dir)? else {
        let partial = dir.join(super::store::PartialFile::NAME);
        let rows = std::fs::read_to_string(&partial)
            .map(|t| t.lines().filter(|l| !l.starts_with('#')).count().saturating_sub(1))
            .unwrap_or(0);
        refuse!(
            "{} has not finished (no manifest.toml; {rows} realisations in {}): rerun its `dpmc ... --shard` command to resume it, then merge",
            dir.display(),
            super::store::PartialFile::NAME
        );
    };
    let Some(text) = manifest.shard.clone() else {
        refuse!(
            "{} holds a whole run of `{}`, not a shard; merge the folders written with --shard",
            dir.display(),
            manifest.campaign_name
        );
    };
    let shard = Shard::parse(&text, &|_| None).or_refuse(|| format!("{}: manifest shard `{text}`", dir.display()))?;
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        shard,
        manifest,
    })
}

/// The first difference between two shards' manifests that forbids merging them.
fn mismatch(a: &ShardDir, b: &ShardDir) -> Option<String> {
    let (ma, mb) = (&a.manifest, &b.manifest);
    let differ = |what: &str, x: &str, y: &str| {
        Some(format!(
            "{what} differ: {} has {x}, {} has {y}",
            a.dir.display(),
            b.dir.display()
        ))
    };
    let kind = |m: &Manifest| m.kind.clone().unwrap_or_else(|| "run".into());
    if kind(ma) != kind(mb) {
        return differ("kinds of work", &kind(ma), &kind(mb));
    }
    if ma.dpmc_version != mb.dpmc_version {
        return differ("dpmc versions", &ma.dpmc_version, &mb.dpmc_version);
    }
    if ma.campaign_name != mb.campaign_name {
        return differ("campaigns", &ma.campaign_name, &mb.campaign_name);
    }
    if ma.seeds_per_condition != mb.seeds_per_condition {
        return differ(
            "seeds per condition",
            &ma.seeds_per_condition.to_string(),
            &mb.seeds_per_condition.to_string(),
        );
    }
    if a.shard.count != b.shard.count {
        return differ("shard counts", &a.shard.count.to_string(), &b.shard.count.to_string());
    }
    sources_mismatch(&ma.sources, &mb.sources).map(|key| {
        format!(
            "inputs differ: `{key}` of {} is not that of {} (a campaign, vessel or data file changed between shards)",
            a.dir.display(),
            b.dir.display()
        )
    })
}

/// The first source (input) that differs between two manifests.
fn sources_mismatch(a: &BTreeMap<String, String>, b: &BTreeMap<String, String>) -> Option<String> {
    a.keys().chain(b.keys()).find(|k| a.get(*k) != b.get(*k)).cloned()
}

/// The shards in `args`, checked to be one piece of work from `sources`, in shard order.
fn checked_shards(args: &[PathBuf], sources: &Sources) -> Result<Vec<ShardDir>, RunError> {
    let shards = shard_dirs(args)?
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, RunError>>()?;
    let first = &shards[0];
    for s in &shards[1..] {
        if let Some(why) = mismatch(first, s) {
            refuse!("cannot merge: {why}");
        }
    }
    let n = first.shard.count;
    let mut by_index: BTreeMap<u32, ShardDir> = BTreeMap::new();
    for s in shards {
        let (index, dir) = (s.shard.index, s.dir.clone());
        if let Some(other) = by_index.insert(index, s) {
            refuse!(
                "cannot merge: shard {index}/{n} is given twice ({} and {}); give each shard once",
                other.dir.display(),
                dir.display()
            );
        }
    }
    let missing: Vec<u32> = (1..=n).filter(|i| !by_index.contains_key(i)).collect();
    if let Some(&i) = missing.first() {
        let parent = by_index
            .values()
            .next()
            .unwrap()
            .dir
            .parent()
            .unwrap_or(Path::new("."))
            .to_path_buf();
        refuse!(
            "cannot merge: shard(s) {} missing (expected e.g. {}); run them (or resubmit the failed array tasks), then merge",
            missing.iter().map(|i| format!("{i}/{n}")).collect::<Vec<_>>().join(", "),
            Shard::new(i, n)?.folder(&parent).display()
        );
    }
    let shards: Vec<ShardDir> = by_index.into_values().collect();
    // The campaign given is the one the shards ran.
    let given: BTreeMap<String, String> = sources.texts.iter().cloned().collect();
    if let Some(key) = sources_mismatch(&given, &shards[0].manifest.sources) {
        refuse!(
            "cannot merge: `{key}` of {} is not what the shards ran (recorded in {}); merge with the campaign and the flags the shards ran with (--effect, --calibration, --no-transients)",
            sources.origin,
            shards[0].dir.join(Manifest::NAME).display()
        );
    }
    Ok(shards)
}

/// The kind of work the first shard in `args` recorded (`None`: a run).
pub fn kind_of(args: &[PathBuf]) -> Result<Option<String>, RunError> {
    Ok(shard_dirs(args)?
        .first()
        .map(|d| read_shard(d))
        .transpose()?
        .and_then(|s| s.manifest.kind))
}

/// Merge the shards in `args` (shard folders, or the `--out` of a sharded run) into `out`, with
/// the one of `kinds` that the shards' manifests name. Its sources must be the inputs the shards
/// ran (the campaign with the same effects); they are checked against what the shards recorded.
pub fn merge(args: &[PathBuf], kinds: &[&dyn MergeKind], out: &Path) -> Result<Merged, RunError> {
    let recorded = kind_of(args)?;
    let Some(kind) = kinds.iter().find(|k| k.kind() == recorded.as_deref()) else {
        refuse!(
            "cannot merge: the shards hold `{}` work, which this command does not merge",
            recorded.as_deref().unwrap_or("run")
        );
    };
    let shards = checked_shards(args, kind.sources())?;
    std::fs::create_dir_all(out).or_refuse(|| format!("cannot create output folder {}", out.display()))?;
    let merged = kind.merge(&shards, out)?;
    Ok(Merged {
        out: out.to_path_buf(),
        shards: shards.len(),
        realisations: merged,
    })
}

/// The merged manifest: the first shard's, as a whole run, with the shards' backends and events.
pub fn merged_manifest(shards: &[ShardDir], sources: &Sources, scenario: &Scenario) -> Manifest {
    let m = &shards[0].manifest;
    let mut backends: Vec<&str> = Vec::new();
    for s in shards {
        if !backends.contains(&s.manifest.backend.as_str()) {
            backends.push(&s.manifest.backend);
        }
    }
    Manifest {
        kind: m.kind.clone(),
        backend_events: shards
            .iter()
            .flat_map(|s| {
                s.manifest
                    .backend_events
                    .iter()
                    .map(move |e| format!("shard {}: {e}", s.shard))
            })
            .collect(),
        ..Manifest::new(
            scenario,
            sources,
            m.seeds_per_condition,
            None,
            format!("merged from {} shards ({})", shards.len(), backends.join("; ")),
            shards.iter().map(|s| s.manifest.wall_seconds).sum(),
        )
    }
}

impl MergeKind for RunShards<'_> {
    fn kind(&self) -> Option<&str> {
        None
    }

    fn sources(&self) -> &Sources {
        &self.sources
    }

    fn merge(&self, shards: &[ShardDir], out: &Path) -> Result<usize, RunError> {
        let seeds = shards[0].manifest.seeds_per_condition;
        let matrix = self.scenario.realisations(seeds)?;
        let mut rows = Vec::with_capacity(matrix.len());
        for s in shards {
            let path = s.dir.join("realisations.csv");
            let text = String::from_utf8(s.manifest.read_sealed(&s.dir, "realisations.csv")?)
                .or_refuse(|| format!("{}: not UTF-8 text", path.display()))?;
            let got = super::store::rows_of_csv(&text, &matrix).or_refuse(|| format!("{}", path.display()))?;
            let want = matrix.iter().filter(|r| s.shard.holds(r)).count();
            if let Some((r, _)) = got.iter().find(|(r, _)| !s.shard.holds(r)) {
                refuse!(
                    "cannot merge: {} holds realisation {} which belongs to another shard; rerun shard {} with --fresh",
                    path.display(),
                    r.index,
                    s.shard
                );
            }
            if got.len() != want {
                refuse!(
                    "cannot merge: {} holds {} of the {want} realisations of shard {}; rerun it with --fresh",
                    path.display(),
                    got.len(),
                    s.shard
                );
            }
            rows.extend(got);
        }
        let mut manifest = merged_manifest(shards, &self.sources, self.scenario);
        manifest.realisations = rows.len();
        manifest.matrix_realisations = matrix.len();
        manifest.realisation_steps_per_second =
            rows.len() as f64 * manifest.steps_per_realisation as f64 / manifest.wall_seconds.max(1e-9);
        write_outputs(self.scenario, &mut rows, out, manifest, &self.exporters)?;
        Ok(matrix.len())
    }
}
