//! A run's cases that differ only in method or wind simulate the same seas: each is transformed
//! once and shared (`model::synthesis::share_signals_within`), with the same bits as a case run
//! alone. Its own test binary: it reads the process's counts of shared tables, which another
//! run in the same process would move (its tests take [`COUNTS`] in turn).

mod common;

use dpmc::backend::cpu::{CpuBackend, CpuEngine};
use dpmc::model::synthesis::{share_signals_within, shared_counts, signals_of, synthesise, Harmonics};
use dpmc::progress::Silent;
use dpmc::run::RunOptions;

/// Held by each test while it reads the process's shared-table counts.
static COUNTS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Threads that ask at once for the same record while it is being transformed wait for the
/// first one's table: one transform, the others found it, all with the transform's bits.
#[test]
fn threads_that_ask_at_once_for_one_sea_transform_it_once() {
    let _turn = COUNTS.lock().unwrap_or_else(|e| e.into_inner());
    let n_fft = 1 << 16;
    let bins: Vec<usize> = (1..400).collect();
    let waves = Harmonics::<7> {
        n_fft,
        omega: bins.iter().map(|&k| k as f64 * 1e-3).collect(),
        coefs: bins
            .iter()
            .map(|&k| std::array::from_fn(|j| [(k * (j + 1)) as f64 * 1e-4, -(k as f64) * 1e-5]))
            .collect(),
        bins,
    };
    let alone = synthesise(n_fft, 50_000, Some(&waves), None);
    let _share = share_signals_within(1 << 30);
    let (made, reused) = shared_counts();
    let barrier = std::sync::Barrier::new(8);
    let tables: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..8)
            .map(|_| {
                s.spawn(|| {
                    barrier.wait();
                    signals_of(n_fft, 50_000, Some(&waves), None)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let (made, reused) = (shared_counts().0 - made, shared_counts().1 - reused);
    assert_eq!((made, reused), (1, 7), "eight threads at once: one transform");
    for t in &tables {
        assert!(std::sync::Arc::ptr_eq(t, &tables[0]), "every thread has the one table");
    }
    assert!(*tables[0] == alone, "the shared table has the transform's bits");
}

/// Each case's `realisations.csv` rows without their index (the rest names the case and seed).
fn rows(dir: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("realisations.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split_once(',').unwrap().1.to_string())
        .collect()
}

#[test]
fn cases_that_share_a_sea_transform_it_once_and_give_the_same_bits() {
    let _turn = COUNTS.lock().unwrap_or_else(|e| e.into_inner());
    let body = format!(
        "methods = [\"dp\", \"mooring_s1\", \"mooring_s2\"]\nheadings_deg = [45.0]\n{}[waves]\nhs_m = 0.092\n\
         tp_s = 1.534\ncomponents = 60\n[[environment]]\nname = \"calm\"\n[[environment]]\nname = \"wind\"\n\
         wind = {{ speed_mps = 1.79, direction_deg = 90.0, gust_components = 16 }}\n",
        common::header(3, 0.05, 30.0, 5.0)
    );
    let c = common::campaign(&body);
    assert_eq!(c.scenario.cases.len(), 6);
    for engine in [CpuEngine::Lanes, CpuEngine::Reference] {
        let cpu = CpuBackend::with_engine(2, engine).unwrap();
        let together = tempfile::tempdir().unwrap();
        let (made, reused) = shared_counts();
        common::run(&c, &cpu, &RunOptions::new(together.path().to_path_buf()), &Silent).unwrap();
        let (made, reused) = (shared_counts().0 - made, shared_counts().1 - reused);
        // Per seed two seas: the calm cases' and the windy cases' (the gusts are in the table).
        assert_eq!((made, reused), (6, 12), "{engine:?}: tables made and reused");
        let together = rows(together.path());
        for (k, case) in c.scenario.cases.iter().enumerate() {
            let mut one = c.clone();
            one.scenario.cases = vec![case.clone()];
            let alone = tempfile::tempdir().unwrap();
            let before = shared_counts();
            common::run(&one, &cpu, &RunOptions::new(alone.path().to_path_buf()), &Silent).unwrap();
            assert_eq!(shared_counts(), before, "a one-case run shares nothing");
            assert_eq!(rows(alone.path()), together[3 * k..3 * k + 3], "{engine:?}: case {k}");
        }
    }
}
