//! The command line's view of long work: a progress bar on a terminal, else (CI, nohup, Slurm
//! logs) a line with count, rate and ETA every `DPMC_PROGRESS_SECONDS` (default 30) seconds;
//! messages with the elapsed time; and the SIGINT/SIGTERM stop flag.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dpmc::progress::{Done, Plan, Progress};

/// Progress on stderr.
pub struct CliProgress {
    start: Instant,
    bar: indicatif::ProgressBar,
    lines: Option<ProgressLines>,
}

/// Progress as plain lines.
struct ProgressLines {
    every: Duration,
    /// done, total, done at the start, time of the last line
    state: Mutex<(u64, u64, u64, Instant)>,
}

fn format_duration(s: f64) -> String {
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

impl CliProgress {
    pub fn new() -> Self {
        use std::io::IsTerminal;
        let start = Instant::now();
        if !std::io::stderr().is_terminal() {
            let every = match std::env::var("DPMC_PROGRESS_SECONDS") {
                Err(_) => 30.0,
                Ok(v) => match v.trim().parse::<f64>() {
                    Ok(s) if s > 0.0 && s.is_finite() => s,
                    _ => {
                        eprintln!("dpmc: DPMC_PROGRESS_SECONDS={v} is not a number of seconds above 0; progress lines every 30 s");
                        30.0
                    }
                },
            };
            return Self {
                start,
                bar: indicatif::ProgressBar::hidden(),
                lines: Some(ProgressLines {
                    every: Duration::from_secs_f64(every),
                    state: Mutex::new((0, 0, 0, start)),
                }),
            };
        }
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} realisations  {per_sec}  elapsed {elapsed}  left {eta}",
            )
            .expect("a valid template"),
        );
        Self {
            start,
            bar,
            lines: None,
        }
    }

    /// A plain progress line: count, percentage, rate, elapsed and ETA.
    fn line(&self, done: u64, total: u64, at_start: u64) -> String {
        let secs = self.start.elapsed().as_secs_f64();
        let rate = (done - at_start) as f64 / secs.max(1e-9);
        let eta = if rate > 0.0 {
            format_duration(total.saturating_sub(done) as f64 / rate)
        } else {
            "unknown".into()
        };
        format!(
            "dpmc: {done}/{total} realisations ({:.0}%), {rate:.2}/s, elapsed {}, ETA {eta}",
            100.0 * done as f64 / total.max(1) as f64,
            format_duration(secs)
        )
    }
}

impl Progress for CliProgress {
    fn message(&self, msg: &str) {
        eprintln!("dpmc: [{:6.1} s] {msg}", self.start.elapsed().as_secs_f64());
    }

    fn planned(&self, p: &Plan) {
        let shard = p.shard.as_ref().map_or(String::new(), |s| format!(" (shard {s})"));
        eprintln!(
            "dpmc: campaign `{}`{shard}: {} conditions x {} seeds; {} realisations here ({} already done) on {}",
            p.name, p.cases, p.seeds, p.realisations, p.resumed, p.backend
        );
        self.bar.set_length(p.realisations as u64);
        self.bar.set_position(p.resumed as u64);
        if let Some(l) = &self.lines {
            let (done, total) = (p.resumed as u64, p.realisations as u64);
            *l.state.lock().unwrap() = (done, total, done, Instant::now());
        }
    }

    fn advanced(&self, n: u64) {
        self.bar.inc(n);
        if let Some(l) = &self.lines {
            let mut st = l.state.lock().unwrap();
            st.0 += n;
            if st.3.elapsed() >= l.every || st.0 == st.1 {
                st.3 = Instant::now();
                eprintln!("{}", self.line(st.0, st.1, st.2));
            }
        }
    }

    fn finished(&self, r: &Done) {
        self.bar.finish_and_clear();
        eprintln!(
            "dpmc: {} realisations in {:.1} s ({:.3e} realisation-steps/s); wrote {}",
            r.computed,
            r.wall_seconds,
            r.realisation_steps_per_second,
            r.out.display()
        );
        if r.diverged > 0 {
            eprintln!(
                "dpmc: warning: {} realisation(s) diverged and are kept out of the statistics; see {}",
                r.diverged,
                r.out.join("diverged.csv").display()
            );
        }
    }
}

/// SIGINT/SIGTERM set a flag the work checks between batches (a second SIGINT exits at once).
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, flag.clone())?;
        signal_hook::flag::register(sig, flag.clone())?;
    }
    Ok(flag)
}
