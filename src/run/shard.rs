//! Shards: a deterministic 1/N of a realisation matrix, so that one campaign can run as N jobs of
//! a scheduler (Slurm job array, Kubernetes Indexed Job) and be merged (`run::merge`) into the
//! result of a single run. Shard I of N (I from 1) holds the realisations whose matrix index is
//! I - 1 modulo N: every condition is spread evenly over the shards, whatever the matrix order.

use std::path::{Path, PathBuf};

use super::{OrRefuse, RunError};
use crate::scenario::matrix::Realisation;

/// Shard `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The environment variables `--shard auto` reads, in the order tried.
pub const SLURM_ID: &str = "SLURM_ARRAY_TASK_ID";
pub const SLURM_MIN: &str = "SLURM_ARRAY_TASK_MIN";
pub const SLURM_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";
/// The shard count of a Kubernetes Indexed Job (set it to `spec.completions`; Kubernetes does
/// not export the count itself).
pub const SHARD_COUNT: &str = "DPMC_SHARDS";

impl Shard {
    pub fn new(index: u32, count: u32) -> Result<Self, RunError> {
        if count == 0 || index == 0 || index > count {
            refuse!("--shard {index}/{count}: give I/N with 1 <= I <= N, e.g. --shard 2/8");
        }
        Ok(Self { index, count })
    }

    /// `I/N`, or `auto`: from a Slurm job array (`SLURM_ARRAY_TASK_ID` - `SLURM_ARRAY_TASK_MIN`
    /// + 1 of `SLURM_ARRAY_TASK_COUNT`) or a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX` + 1 of
    /// `DPMC_SHARDS`). `env` looks a variable up (`std::env::var` in the command line).
    pub fn parse(text: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<Self, RunError> {
        if text != "auto" {
            let (i, n) = text
                .split_once('/')
                .or_refuse(|| format!("--shard {text}: give I/N (e.g. 2/8) or auto"))?;
            let num = |s: &str| {
                s.trim()
                    .parse::<u32>()
                    .or_refuse(|| format!("--shard {text}: `{s}` is not a whole number; give I/N, e.g. 2/8"))
            };
            return Self::new(num(i)?, num(n)?);
        }
        let read = |name: &str| -> Result<Option<u32>, RunError> {
            match env(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse::<u32>()
                    .map(Some)
                    .or_refuse(|| format!("--shard auto: {name}={v:?} is not a whole number")),
            }
        };
        if let Some(id) = read(SLURM_ID)? {
            let min = read(SLURM_MIN)?.unwrap_or(0);
            let count = read(SLURM_COUNT)?.or_refuse(|| {
                format!("--shard auto: {SLURM_ID} is set but {SLURM_COUNT} is not; submit with sbatch --array")
            })?;
            if id < min {
                refuse!("--shard auto: {SLURM_ID}={id} is below {SLURM_MIN}={min}");
            }
            return Self::new(id - min + 1, count).or_refuse(|| {
                format!("--shard auto from {SLURM_ID}={id}, {SLURM_MIN}={min}, {SLURM_COUNT}={count}: the array must be contiguous (e.g. --array=1-8)")
            });
        }
        if let Some(index) = read(K8S_INDEX)? {
            let count = read(SHARD_COUNT)?.or_refuse(|| {
                format!("--shard auto: {K8S_INDEX} is set but {SHARD_COUNT} is not; set {SHARD_COUNT} to the Job's completions")
            })?;
            return Self::new(index + 1, count);
        }
        refuse!(
            "--shard auto: none of {SLURM_ID} (Slurm job array) or {K8S_INDEX} (Kubernetes Indexed Job) is set; give --shard I/N outside a scheduler"
        )
    }

    /// Whether realisation `r` belongs to this shard.
    pub fn holds(&self, r: &Realisation) -> bool {
        self.holds_index(r.index)
    }

    /// The one shard rule: the unit of work at position `i` (a realisation's matrix index, a
    /// capability study's unit) belongs to shard `i mod N + 1`.
    pub fn holds_index(&self, i: u64) -> bool {
        i % self.count as u64 == (self.index - 1) as u64
    }

    /// The shard's own folder inside a run's `--out`.
    pub fn folder(&self, out: &Path) -> PathBuf {
        out.join(format!("shard-{}-of-{}", self.index, self.count))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_of<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn parses_explicit_and_scheduler_shards() {
        let none = env_of(&[]);
        assert_eq!(Shard::parse("2/8", &none).unwrap(), Shard { index: 2, count: 8 });
        assert!(Shard::parse("0/8", &none).is_err());
        assert!(Shard::parse("9/8", &none).is_err());
        assert!(Shard::parse("x/8", &none).is_err());
        assert!(Shard::parse("auto", &none).is_err());
        // sbatch --array=0-2 and --array=1-3 both give shards 1..3.
        let slurm0 = env_of(&[(SLURM_ID, "0"), (SLURM_MIN, "0"), (SLURM_COUNT, "3")]);
        assert_eq!(Shard::parse("auto", &slurm0).unwrap(), Shard { index: 1, count: 3 });
        let slurm1 = env_of(&[(SLURM_ID, "3"), (SLURM_MIN, "1"), (SLURM_COUNT, "3")]);
        assert_eq!(Shard::parse("auto", &slurm1).unwrap(), Shard { index: 3, count: 3 });
        let k8s = env_of(&[(K8S_INDEX, "0"), (SHARD_COUNT, "4")]);
        assert_eq!(Shard::parse("auto", &k8s).unwrap(), Shard { index: 1, count: 4 });
        let k8s_last = env_of(&[(K8S_INDEX, "3"), (SHARD_COUNT, "4")]);
        assert_eq!(Shard::parse("auto", &k8s_last).unwrap(), Shard { index: 4, count: 4 });
        let k8s_no_count = env_of(&[(K8S_INDEX, "0")]);
        let e = Shard::parse("auto", &k8s_no_count).unwrap_err().to_string();
        assert!(e.contains(SHARD_COUNT), "{e}");
    }

    #[test]
    fn shards_partition_the_matrix() {
        let matrix: Vec<Realisation> = (0..103)
            .map(|i| Realisation {
                index: i,
                case: (i / 10) as usize,
                seed: (i % 10) as u32,
            })
            .collect();
        for n in 1..6 {
            let mut seen = vec![0; matrix.len()];
            for i in 1..=n {
                let s = Shard::new(i, n).unwrap();
                for r in matrix.iter().filter(|r| s.holds(r)) {
                    seen[r.index as usize] += 1;
                }
            }
            assert!(
                seen.iter().all(|&c| c == 1),
                "N = {n}: every realisation in exactly one shard"
            );
        }
    }
}
