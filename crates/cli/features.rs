//! `features sos`: Scene Object Spectra of every annotated viewpoint, or of one; `features
//! views`: the per-view `objects` / `objpos` features of every viewpoint as a feature file
//! that `data.features = "file"` reads.

use crate::score::open;
use crate::DataArgs;
use anyhow::{anyhow, bail, Context, Result};
use clap::Subcommand;
use me_env::categories::MPCAT40;
use me_env::features::{object_view_features, write_tensor_file, OBJECT_FEATURE_DIM};
use me_env::geometry::VIEWS;
use me_env::io::write_atomic;
use me_env::scene_objects::{dense_annotations, ObjposConfig};
use me_env::source::Loaded;
use me_report::spectra::{build_stats, SpectrumMaker};
use me_sos::{BoxSource, SosConfig, SosStats};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The SOS knobs every SOS command shares.
#[derive(clap::Args, Clone, Debug)]
pub struct SosArgs {
    /// Box source: bbox (REVERIE BBox/ annotations), objpos (every object of objpos.json
    /// within --radius, placed by direction, sized by distance; ignores occlusion), or
    /// objpos+occlusion (the same without the objects the graph puts behind a wall).
    #[arg(long, default_value = "bbox")]
    pub boxes: String,
    /// objpos: objects within this many metres.
    #[arg(long, default_value_t = SosConfig::default().objpos_radius)]
    pub radius: f64,
    /// Masks are 2048x512 / DOWNSAMPLE cells.
    #[arg(long, default_value_t = SosConfig::default().downsample)]
    pub downsample: usize,
    /// Horizontal frequencies kept per category.
    #[arg(long, default_value_t = SosConfig::default().eta)]
    pub eta: usize,
    /// Median box statistics to use (JSON from an earlier run); without it they are computed
    /// from the training scans' BBox boxes.
    #[arg(long, value_name = "FILE")]
    pub stats: Option<PathBuf>,
}

impl SosArgs {
    pub fn config(&self, boxes: &str) -> Result<SosConfig> {
        let (boxes, occlusion) = match boxes {
            "bbox" => (BoxSource::Bbox, false),
            "objpos" => (BoxSource::Objpos, false),
            "objpos+occlusion" => (BoxSource::Objpos, true),
            other => bail!("unknown box source `{other}`: use bbox, objpos or objpos+occlusion"),
        };
        let c = SosConfig {
            downsample: self.downsample,
            eta: self.eta,
            boxes,
            occlusion,
            objpos_radius: self.radius,
            ..Default::default()
        };
        c.validate().map_err(|e| anyhow!(e))?;
        Ok(c)
    }

    /// Loads `--stats` or builds the statistics from the training scans.
    pub fn stats(&self, loaded: &Loaded, config: &SosConfig) -> Result<SosStats> {
        match &self.stats {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("cannot read {}", p.display()))?;
                SosStats::from_json(&text).map_err(|e| anyhow!("{}: {e}", p.display()))
            }
            None => {
                let scans = loaded.train_scans()?;
                let pb = crate::spinner("median box sizes over the training scans");
                let s = build_stats(&loaded.world, &scans, config);
                pb.finish_and_clear();
                Ok(s)
            }
        }
    }
}

#[derive(Subcommand)]
pub enum FeaturesCommand {
    /// Scene Object Spectrum (Sec. 3.3) of every viewpoint with boxes, one [K, eta] float32
    /// tensor per "{scan}_{viewpoint}" in a safetensors file (the config in its metadata), and
    /// the median box statistics beside it (FILE.stats.json). With --scan and --viewpoint,
    /// prints one viewpoint's matrix instead.
    Sos {
        #[command(flatten)]
        data: DataArgs,
        #[command(flatten)]
        sos: SosArgs,
        /// Only these scans (comma-separated).
        #[arg(long, value_delimiter = ',')]
        scans: Vec<String>,
        /// Output safetensors file.
        #[arg(long, value_name = "FILE", required_unless_present = "viewpoint")]
        out: Option<PathBuf>,
        /// One viewpoint: its scan.
        #[arg(long, requires = "viewpoint")]
        scan: Option<String>,
        /// One viewpoint: its id.
        #[arg(long, requires = "scan")]
        viewpoint: Option<String>,
        /// One viewpoint: print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Per-view features [36, 80] of every viewpoint (one float32 tensor per
    /// "{scan}_{viewpoint}", the settings in the metadata), for `data.features = "file"`:
    /// `objects` from the BBox boxes, or `objpos`, the dense objects of objpos.json in sight
    /// (me_env::scene_objects). Training then reads the file instead of placing the objects.
    Views {
        #[command(flatten)]
        data: DataArgs,
        /// objects or objpos.
        #[arg(long, default_value = "objpos")]
        source: String,
        #[command(flatten)]
        objpos: ObjposArgs,
        /// Output safetensors file.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
}

/// The `[data.objpos]` knobs as flags.
#[derive(clap::Args, Clone, Debug)]
pub struct ObjposArgs {
    /// Objects farther than this many metres are not seen.
    #[arg(long, default_value_t = ObjposConfig::default().radius)]
    pub radius: f64,
    /// See through walls (no graph occlusion test).
    #[arg(long)]
    pub no_occlusion: bool,
    /// Occlusion test: the walk to the object's nearest viewpoint is at most DETOUR x the
    /// straight line + SLACK metres.
    #[arg(long, default_value_t = ObjposConfig::default().detour)]
    pub detour: f64,
    #[arg(long, default_value_t = ObjposConfig::default().slack)]
    pub slack: f64,
}

impl ObjposArgs {
    pub fn config(&self) -> Result<ObjposConfig> {
        let c = ObjposConfig {
            radius: self.radius,
            occlusion: !self.no_occlusion,
            detour: self.detour,
            slack: self.slack,
        };
        c.validate().map_err(|e| anyhow!(e))?;
        Ok(c)
    }
}

/// `features views`: every viewpoint's `[36, 80]` features into one file.
fn write_views(data: &DataArgs, source: &str, objpos: &ObjposArgs, out: &Path) -> Result<()> {
    let loaded = open(data, true)?;
    let world = &loaded.world;
    let (annotations, settings) = match source {
        "objects" => (world.annotations.clone(), "{}".to_string()),
        "objpos" => {
            if world.annotations.objpos.is_empty() {
                bail!("no reverie/objpos.json here: the objpos source needs it");
            }
            let c = objpos.config()?;
            let pb = crate::spinner("placing the objpos objects in sight of every viewpoint");
            let a = dense_annotations(world, &c);
            pb.finish_and_clear();
            (std::sync::Arc::new(a), serde_json::to_string(&c)?)
        }
        other => bail!("--source {other}: use objects or objpos"),
    };
    let mut features = Vec::new();
    for (scan, g) in &world.graphs {
        for v in &g.viewpoints {
            let f = object_view_features(annotations.objects(scan, &v.id));
            features.push((format!("{scan}_{}", v.id), f));
        }
    }
    let seen = features
        .iter()
        .filter(|f| f.1.iter().any(|&x| x > 0.0))
        .count();
    let tensors: Vec<(String, [usize; 2], &[f32])> = features
        .iter()
        .map(|(k, f)| (k.clone(), [VIEWS, OBJECT_FEATURE_DIM], f.as_slice()))
        .collect();
    let mut meta = HashMap::new();
    meta.insert("features".into(), source.to_string());
    meta.insert("objpos_config".into(), settings);
    meta.insert("source".into(), loaded.describe());
    write_tensor_file(out, &tensors, Some(meta))?;
    println!(
        "wrote {source} features [{VIEWS}, {OBJECT_FEATURE_DIM}] of {} viewpoints ({seen} see an object) to {}",
        features.len(),
        out.display()
    );
    Ok(())
}

pub fn row_names(config: &SosConfig) -> Vec<&'static str> {
    config.rows().iter().map(|&k| MPCAT40[k as usize]).collect()
}

fn stats_path(out: &Path) -> PathBuf {
    out.with_extension("stats.json")
}

pub fn run(cmd: FeaturesCommand) -> Result<ExitCode> {
    let (data, sos, scans, out, scan, viewpoint, json) = match cmd {
        FeaturesCommand::Views {
            data,
            source,
            objpos,
            out,
        } => {
            write_views(&data, &source, &objpos, &out)?;
            return Ok(ExitCode::SUCCESS);
        }
        FeaturesCommand::Sos {
            data,
            sos,
            scans,
            out,
            scan,
            viewpoint,
            json,
        } => (data, sos, scans, out, scan, viewpoint, json),
    };
    let config = sos.config(&sos.boxes)?;
    let loaded = open(&data, true)?;
    let world = &loaded.world;
    if world.annotations.files == 0 && world.annotations.objpos.is_empty() {
        bail!("no object annotations here (reverie/BBox/ and objpos.json are missing)");
    }
    let needs_stats = config.boxes == BoxSource::Objpos || out.is_some();
    let stats = if needs_stats {
        sos.stats(&loaded, &config)?
    } else {
        SosStats::default()
    };
    let maker = SpectrumMaker::new(world, &config, &stats)?;
    if let (Some(scan), Some(vp)) = (scan, viewpoint) {
        let g = world.graph(&scan)?;
        g.require(&vp)?;
        let mut ex = maker.extractor();
        let (s, skipped) = maker.spectrum(&mut ex, &scan, &vp);
        let names = row_names(&config);
        if json {
            let rows: Vec<&[f32]> = (0..s.rows).map(|k| s.row(k)).collect();
            let v = serde_json::json!({
                "scan": scan, "viewpoint": vp, "rows": names, "eta": s.eta,
                "sos": rows, "skipped": skipped, "config": config,
            });
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            let header = [
                "category", "row", "DC", "f1", "f2", "f3", "f4", "f5", "f6", "f7",
            ];
            let rows: Vec<Vec<String>> = s
                .present()
                .into_iter()
                .map(|k| {
                    let mut r = vec![names[k].to_string(), k.to_string()];
                    r.extend(s.row(k).iter().take(8).map(|v| format!("{v:.4}")));
                    r
                })
                .collect();
            println!(
                "{scan} {vp}: {} categories present, {} boxes skipped",
                rows.len(),
                skipped.total()
            );
            print!("{}", crate::table::render(&header, &rows));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let out = out.expect("clap requires --out without --viewpoint");
    let mut keys = maker.viewpoints();
    if !scans.is_empty() {
        for s in &scans {
            world.graph(s)?;
        }
        keys.retain(|(s, _)| scans.contains(s));
    }
    if keys.is_empty() {
        bail!("no viewpoints with boxes in the selected scans");
    }
    let pb = indicatif::ProgressBar::new(keys.len() as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "SOS {bar:40} {pos}/{len} viewpoints [{elapsed} < {eta}]",
        )
        .unwrap(),
    );
    let t0 = std::time::Instant::now();
    let (spectra, skipped) = maker.spectra(&keys, || pb.inc(1));
    pb.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let names: Vec<String> = keys.iter().map(|(s, v)| format!("{s}_{v}")).collect();
    let tensors: Vec<(String, [usize; 2], &[f32])> = names
        .iter()
        .zip(&spectra)
        .map(|(k, s)| (k.clone(), [s.rows, s.eta], s.data.as_slice()))
        .collect();
    let mut meta = HashMap::new();
    meta.insert("sos_config".into(), serde_json::to_string(&config)?);
    meta.insert("rows".into(), row_names(&config).join(","));
    meta.insert("skipped".into(), serde_json::to_string(&skipped)?);
    meta.insert("source".into(), loaded.describe());
    write_tensor_file(&out, &tensors, Some(meta))?;
    let sp = stats_path(&out);
    write_atomic(&sp, stats.to_json().as_bytes())?;
    println!(
        "wrote {} viewpoints of SOS [{}, {}] to {} in {seconds:.1} s ({} boxes skipped: {}); stats in {}",
        keys.len(),
        config.rows().len(),
        config.eta,
        out.display(),
        skipped.total(),
        serde_json::to_string(&skipped)?,
        sp.display()
    );
    Ok(ExitCode::SUCCESS)
}
