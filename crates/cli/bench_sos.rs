//! `bench sos`: SOS throughput against NumPy in the same run, and S_nav throughput.

use crate::bench::python_seconds;
use anyhow::{bail, Result};
use me_env::source::Loaded;
use me_env::synth::SynthConfig;
use me_env::Dataset;
use me_report::augment::AugmentConfig;
use me_report::spectra::{build_stats, SpectrumMaker};
use me_sos::{SosConfig, SosStats};
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

pub fn run(
    data_dir: &Path,
    limit: usize,
    repeat: usize,
    python: &str,
    no_baseline: bool,
) -> Result<ExitCode> {
    let pb = crate::spinner("loading graphs and BBox annotations");
    let t = Instant::now();
    let loaded = Loaded::open(Some(data_dir), &SynthConfig::default(), true)?;
    pb.finish_and_clear();
    println!(
        "load graphs + BBox annotations: {:.2} s",
        t.elapsed().as_secs_f64()
    );
    let world = &loaded.world;
    let config = SosConfig::default();
    let no_stats = SosStats::default();
    let maker = SpectrumMaker::new(world, &config, &no_stats)?;
    let keys = maker.viewpoints();
    if keys.is_empty() {
        bail!("{}: no BBox viewpoints", data_dir.display());
    }
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let (sos, _) = maker.spectra(&keys, || {});
        best = best.min(t.elapsed().as_secs_f64());
        assert_eq!(sos.len(), keys.len());
    }
    println!(
        "rust  SOS, all {} viewpoints: {best:.2} s ({} threads, best of {repeat}; {}x{} masks, eta {})",
        keys.len(),
        rayon::current_num_threads(),
        config.width(),
        config.height(),
        config.eta
    );
    // One thread, first `limit` viewpoints in file-name order (as the NumPy script lists them).
    let sub = &keys[..limit.min(keys.len())];
    let mut ex = maker.extractor();
    let mut one = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        for (s, v) in sub {
            std::hint::black_box(maker.spectrum(&mut ex, s, v));
        }
        one = one.min(t.elapsed().as_secs_f64());
    }
    let rust_ms = 1e3 * one / sub.len() as f64;
    println!(
        "rust  SOS, one thread: {rust_ms:.3} ms per viewpoint ({} viewpoints)",
        sub.len()
    );
    if !no_baseline {
        let n = sub.len().to_string();
        let py = python_seconds(
            python,
            "sos_numpy.py",
            &[
                "--data-dir".as_ref(),
                data_dir.as_os_str(),
                "--limit".as_ref(),
                n.as_ref(),
            ],
        )?;
        let py_ms = 1e3 * py / sub.len() as f64;
        println!(
            "numpy SOS, one thread: {py_ms:.3} ms per viewpoint (np.fft.fft2 per present category)"
        );
        println!(
            "ratio: rust is {:.1}x faster than numpy per viewpoint",
            py_ms / rust_ms
        );
    }
    // S_nav throughput on the Fig. 7 analysis of R2R val_unseen.
    match loaded.episodes(Dataset::R2r, "val_unseen") {
        Ok(mut eps) => {
            eps.retain(|e| e.instr_id.ends_with("_0"));
            let stats = build_stats(world, &loaded.train_scans()?, &config);
            let (r, _) = me_report::nav_analysis::run(
                world,
                &eps,
                &config,
                &stats,
                (&AugmentConfig::default(), &Default::default()),
                |_, _| {},
                || {},
            )?;
            println!(
                "trajectory scores (S_nav, the ordered score and the learned score's features, with nDS): {} trajectories of {} R2R val_unseen paths in {:.2} s = {:.0} trajectories/s",
                r.trajectories, r.episodes, r.seconds, r.trajectories_per_second
            );
        }
        Err(e) => println!("S_nav throughput skipped: {e}"),
    }
    Ok(ExitCode::SUCCESS)
}
