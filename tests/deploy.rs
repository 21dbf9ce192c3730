//! The deploy files (issue 7): deploy/slurm runs a campaign as a job array plus an afterok merge
//! job on a real one-node Slurm cluster and gives the single run's result; the Kubernetes
//! manifests (as written and as rendered for N shards) validate against the Kubernetes schema
//! offline, with completions and DPMC_SHARDS equal.
//!
//! These need root with slurm-wlm + munge, and `kubernetes-validate` (PyPI). `.ci/run` installs
//! them; where `DPMC_CI` is set a missing tool fails the test, elsewhere it is skipped and says why.

mod common;

use std::path::Path;
use std::process::Command;

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Whether the tools are there; without them a CI run fails and a local run is skipped, saying why.
fn tools_present(tools: &[&str], why: &str) -> bool {
    let missing: Vec<&str> = tools.iter().copied().filter(|t| !have(t)).collect();
    if missing.is_empty() {
        return true;
    }
    let msg = format!("{} not found: {why}", missing.join(", "));
    if std::env::var_os("DPMC_CI").is_some() {
        panic!("{msg} (DPMC_CI is set: .ci/run must install them)");
    }
    common::say_uncaptured(&format!("SKIPPED: {msg}"));
    false
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

#[test]
fn slurm_job_array_and_merge_job_reproduce_a_single_run() {
    if !tools_present(
        &["munged", "slurmctld", "slurmd", "sbatch"],
        "apt-get install slurm-wlm munge to run deploy/slurm on a one-node cluster",
    ) {
        return;
    }
    if !is_root() {
        assert!(
            std::env::var_os("DPMC_CI").is_none(),
            "the Slurm test runs as root in CI"
        );
        common::say_uncaptured("SKIPPED: the one-node Slurm cluster needs root");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("c.toml");
    std::fs::write(
        &campaign,
        common::small_campaign_text("slurm", &common::vessel_path(), 3, 30.0),
    )
    .unwrap();
    let o = Command::new(common::repo().join("deploy/slurm/local-cluster-test.sh"))
        .args([
            campaign.to_str().unwrap(),
            "3",
            dir.path().join("cluster").to_str().unwrap(),
        ])
        .env("DPMC", env!("CARGO_BIN_EXE_dpmc"))
        .output()
        .unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "stdout:\n{out}\nstderr:\n{err}");
    assert!(out.contains("ok: 3 Slurm array tasks"), "{out}");
}

fn validate(what: &str, manifest: &[u8]) {
    use std::io::Write;
    let mut child = Command::new("kubernetes-validate")
        .args(["--strict", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(manifest).unwrap();
    let o = child.wait_with_output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success() && text.contains("passed"), "{what}: {text}");
}

fn render(args: &[&str]) -> String {
    let o = Command::new(common::repo().join("deploy/k8s/render.sh"))
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The value on the line after `name: <name>` (an env entry), or of `key:`.
fn yaml_value(text: &str, key: &str) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    if let Some(i) = lines.iter().position(|l| l.trim() == format!("- name: {key}")) {
        return lines
            .get(i + 1)?
            .trim()
            .strip_prefix("value:")
            .map(|v| v.trim().trim_matches('"').to_string());
    }
    lines
        .iter()
        .find_map(|l| l.trim().strip_prefix(&format!("{key}:")).map(|v| v.trim().to_string()))
}

#[test]
fn kubernetes_manifests_validate_and_keep_the_shard_count_consistent() {
    if !tools_present(
        &["kubernetes-validate"],
        "pip install kubernetes-validate to check deploy/k8s offline",
    ) {
        return;
    }
    let k8s = common::repo().join("deploy/k8s");
    for f in ["pvc.yaml", "shards-job.yaml", "merge-job.yaml"] {
        validate(f, &std::fs::read(k8s.join(f)).unwrap());
    }
    for n in ["1", "3", "64"] {
        let job = render(&[n, "registry.example/dpmc:test"]);
        validate(&format!("shards job for {n}"), job.as_bytes());
        assert_eq!(yaml_value(&job, "completions").as_deref(), Some(n), "{job}");
        assert_eq!(yaml_value(&job, "parallelism").as_deref(), Some(n), "{job}");
        assert_eq!(yaml_value(&job, "DPMC_SHARDS").as_deref(), Some(n), "{job}");
        assert_eq!(yaml_value(&job, "completionMode").as_deref(), Some("Indexed"));
        assert!(
            job.contains("registry.example/dpmc:test") && job.contains("- auto"),
            "{job}"
        );
    }
    let merge = render(&["--merge", "registry.example/dpmc:test"]);
    validate("merge job", merge.as_bytes());
    assert!(merge.contains("- merge") && merge.contains("/results/run/merged"));
    // A wrong manifest is caught (the validator is not a rubber stamp).
    let broken = render(&["3"]).replace("completionMode: Indexed", "completionMod: Indexed");
    let o = Command::new("sh")
        .args(["-c", "kubernetes-validate --strict -"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .and_then(|mut c| {
            use std::io::Write;
            c.stdin.take().unwrap().write_all(broken.as_bytes())?;
            c.wait_with_output()
        })
        .unwrap();
    assert!(!o.status.success(), "a misspelt key must fail validation");
    assert!(Path::new(&k8s.join("submit.sh")).exists());
}

/// Each pod's JOB_COMPLETION_INDEX (0..N-1) with the manifest's DPMC_SHARDS picks a distinct shard
/// folder 1..N: the mapping the Indexed Job relies on.
#[test]
fn job_completion_index_maps_to_each_shard_once() {
    let n = 3;
    let mut seen = Vec::new();
    for index in 0..n {
        let s = dpmc::run::Shard::parse("auto", &|k| match k {
            "JOB_COMPLETION_INDEX" => Some(index.to_string()),
            "DPMC_SHARDS" => Some(n.to_string()),
            _ => None,
        })
        .unwrap();
        seen.push(s.folder(Path::new("/results/run")));
    }
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), n);
    assert!(seen[0].ends_with("shard-1-of-3") && seen[2].ends_with("shard-3-of-3"));
}
