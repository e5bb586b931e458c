//! Scene Object Spectra of the environment's viewpoints: the glue between `me-env`'s object
//! annotations and `me-sos` (which knows nothing of scans), for both box sources.

use me_env::geometry::{distance, elevation_of, heading_of, sub};
use me_env::objects::ObjectAnnot;
use me_env::scene_objects::{in_sight, ObjposConfig};
use me_env::World;
use me_sos::pano::{view_box_to_pano, PanoRect};
use me_sos::reference::StatsBuilder;
use me_sos::{BoxSource, InvalidConfig, Skipped, Sos, SosConfig, SosExtractor, SosStats, ViewBox};
use rayon::prelude::*;
use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, TAU};

/// Closest distance used to scale an `objpos` box: nearer objects would cover the panorama.
pub const MIN_OBJECT_DISTANCE: f64 = 0.5;

/// The BBox boxes of one viewpoint's objects, as `me-sos` boxes.
pub fn bbox_view_boxes(objects: &[ObjectAnnot]) -> Vec<ViewBox> {
    objects
        .iter()
        .flat_map(|o| {
            o.boxes.iter().map(|b| ViewBox {
                category: o.category,
                view: b.view as usize,
                bbox: b.bbox,
            })
        })
        .collect()
}

/// Median panorama box sizes (and object distances) per category over `scans`' BBox boxes.
pub fn build_stats(world: &World, scans: &[String], config: &SosConfig) -> SosStats {
    let (w, h) = (config.width(), config.height());
    let ann = &world.annotations;
    let builder = scans
        .par_iter()
        .map(|scan| {
            let mut b = StatsBuilder::default();
            let Ok(g) = world.graph(scan) else {
                return b;
            };
            let positions = ann.objpos.get(scan.as_str());
            for (vp, objects) in ann.viewpoints(scan) {
                let here = g.node(vp).map(|n| g.viewpoints[n].position);
                for o in objects {
                    let d = match (here, positions.and_then(|p| p.get(&o.id))) {
                        (Some(a), Some(&p)) => Some(distance(a, p)),
                        _ => None,
                    };
                    for vb in &o.boxes {
                        if let Ok(r) = view_box_to_pano(vb.view as usize, vb.bbox, w, h) {
                            b.add(o.category, &r, w, d);
                        }
                    }
                }
            }
            b
        })
        .reduce(StatsBuilder::default, StatsBuilder::merge);
    builder.finish(&format!(
        "BBox boxes of {} training scans, {}x{} mask",
        scans.len(),
        w,
        h
    ))
}

/// Computes the SOS of any viewpoint of a world with the configured box source.
pub struct SpectrumMaker<'a> {
    world: &'a World,
    config: SosConfig,
    stats: &'a SosStats,
    /// scan -> object id -> mpcat40 category, from the BBox entries (objpos has no names).
    categories: HashMap<&'a str, HashMap<&'a str, u8>>,
    /// scan -> object id -> the graph node nearest the object (`sos.occlusion` only).
    anchors: HashMap<&'a str, HashMap<&'a str, usize>>,
    /// Cloned per thread (the FFT plans are shared).
    extractor: SosExtractor,
}

impl<'a> SpectrumMaker<'a> {
    /// Fails on an SOS config that [`SosConfig::validate`] rejects.
    pub fn new(
        world: &'a World,
        config: &SosConfig,
        stats: &'a SosStats,
    ) -> Result<Self, InvalidConfig> {
        let extractor = SosExtractor::new(config)?;
        let mut categories: HashMap<&str, HashMap<&str, u8>> = HashMap::new();
        if config.boxes == BoxSource::Objpos {
            for scan in world.annotations.scans() {
                let m = categories.entry(scan).or_default();
                for (_, objects) in world.annotations.viewpoints(scan) {
                    for o in objects {
                        m.insert(o.id.as_str(), o.category);
                    }
                }
            }
        }
        let mut anchors = HashMap::new();
        if config.boxes == BoxSource::Objpos && config.occlusion {
            for (scan, ids) in &categories {
                let (Ok(g), Some(pos)) = (world.graph(scan), world.annotations.objpos.get(*scan))
                else {
                    continue;
                };
                let m: HashMap<&str, usize> = ids
                    .keys()
                    .filter_map(|&id| Some((id, g.nearest(*pos.get(id)?)?)))
                    .collect();
                anchors.insert(*scan, m);
            }
        }
        Ok(SpectrumMaker {
            world,
            config: config.clone(),
            stats,
            categories,
            anchors,
            extractor,
        })
    }

    /// An extractor for this maker's config, for one thread.
    pub fn extractor(&self) -> SosExtractor {
        self.extractor.clone()
    }

    pub fn config(&self) -> &SosConfig {
        &self.config
    }

    /// The viewpoints this source gives a spectrum: those with BBox annotations (`bbox`), or
    /// every viewpoint of every scan with object positions (`objpos`). Sorted.
    pub fn viewpoints(&self) -> Vec<(String, String)> {
        let ann = &self.world.annotations;
        let mut out: Vec<(String, String)> = match self.config.boxes {
            BoxSource::Bbox => ann
                .scans()
                .flat_map(|s| {
                    ann.viewpoints(s)
                        .map(move |(v, _)| (s.to_string(), v.to_string()))
                })
                .collect(),
            BoxSource::Objpos => self
                .world
                .graphs
                .iter()
                .filter(|(s, _)| ann.objpos.contains_key(s.as_str()))
                .flat_map(|(s, g)| g.viewpoints.iter().map(move |v| (s.clone(), v.id.clone())))
                .collect(),
        };
        out.sort();
        out
    }

    /// The SOS of one viewpoint (a zero matrix when nothing is seen from it).
    pub fn spectrum(&self, ex: &mut SosExtractor, scan: &str, vp: &str) -> (Sos, Skipped) {
        match self.config.boxes {
            BoxSource::Bbox => {
                ex.spectrum(&bbox_view_boxes(self.world.annotations.objects(scan, vp)))
            }
            BoxSource::Objpos => {
                let (rects, skipped) = self.objpos_rects(scan, vp);
                (ex.from_rects(&rects), skipped)
            }
        }
    }

    /// `objpos` boxes: every object within `objpos_radius` metres, centred on its direction,
    /// of its category's median panorama size scaled by (median distance / distance).
    /// Without `sos.occlusion` an object behind a wall counts as seen; with it, objects that
    /// fail the graph's walk test ([`in_sight`]) are dropped.
    fn objpos_rects(&self, scan: &str, vp: &str) -> (Vec<Vec<PanoRect>>, Skipped) {
        let c = &self.config;
        let (w, h) = (c.width() as f64, c.height() as f64);
        let mut rects = vec![Vec::new(); c.rows().len()];
        let mut skipped = Skipped::default();
        let graph = self.world.graph(scan).ok();
        let node = graph.and_then(|g| g.node(vp));
        let here = graph.zip(node).map(|(g, n)| g.viewpoints[n].position);
        let (Some(here), Some(objects)) = (here, self.world.annotations.objpos.get(scan)) else {
            return (rects, skipped);
        };
        let names = self.categories.get(scan);
        let anchors = self.anchors.get(scan);
        let sight = ObjposConfig::default();
        let hidden = |id: &str| match (graph, node, anchors.and_then(|a| a.get(id))) {
            (Some(g), Some(n), Some(&a)) => !in_sight(g, n, a, &sight),
            _ => false,
        };
        let cell = w / me_sos::config::PANO_WIDTH as f64;
        for (id, &pos) in objects {
            let d = distance(here, pos);
            if d > c.objpos_radius || d < 1e-6 || (c.occlusion && hidden(id)) {
                continue;
            }
            let category = names.and_then(|m| m.get(id.as_str())).copied().unwrap_or(0);
            let (Some(row), Some(st)) = (c.row_of(category), self.stats.get(category)) else {
                skipped.unknown_category += 1;
                continue;
            };
            let scale = st.median_distance.unwrap_or(d) / d.max(MIN_OBJECT_DISTANCE);
            let (bw, bh) = (
                st.median_width * cell * scale,
                st.median_height * cell * scale,
            );
            let dir = sub(pos, here);
            let u = w * heading_of(dir) / TAU;
            let r = h * (0.5 - elevation_of(dir) / FRAC_PI_2);
            rects[row].push(PanoRect {
                u0: u - bw.min(w) / 2.0,
                u1: u + bw.min(w) / 2.0,
                r0: (r - bh / 2.0).clamp(0.0, h),
                r1: (r + bh / 2.0).clamp(0.0, h),
            });
        }
        (rects, skipped)
    }

    /// Spectra of many viewpoints in parallel (one extractor per thread); `tick` is called
    /// once per viewpoint, for progress bars.
    pub fn spectra(
        &self,
        keys: &[(String, String)],
        tick: impl Fn() + Sync,
    ) -> (Vec<Sos>, Skipped) {
        let out: Vec<(Sos, Skipped)> = keys
            .par_iter()
            .map_init(
                || self.extractor(),
                |ex, (s, v)| {
                    let r = self.spectrum(ex, s, v);
                    tick();
                    r
                },
            )
            .collect();
        let mut skipped = Skipped::default();
        let sos = out
            .into_iter()
            .map(|(s, k)| {
                skipped.add(&k);
                s
            })
            .collect();
        (sos, skipped)
    }
}

/// The object-token vocabulary of a world: every raw name of its category map plus the 40
/// mpcat40 names (`chest_of_drawers` read as "chest of drawers"); with `sos.room_objects`,
/// rooms read as the objects that signal them.
pub fn object_vocab(world: &World, config: &SosConfig) -> me_sos::ObjectVocab {
    let names: Vec<(String, u8)> = me_env::categories::MPCAT40
        .iter()
        .enumerate()
        .skip(1)
        .map(|(i, n)| (n.replace('_', " "), i as u8))
        .collect();
    let pairs = world.categories.pairs();
    let vocab = me_sos::ObjectVocab::new(
        pairs
            .into_iter()
            .chain(names.iter().map(|(n, k)| (n.as_str(), *k))),
    );
    if config.room_objects {
        vocab.with_room_objects(me_env::categories::category_index)
    } else {
        vocab
    }
}

/// The SOS of every node of each scan (`None` where the source has nothing), indexed like
/// the scan's graph.
pub type NodeSpectra = HashMap<String, Vec<Option<Sos>>>;

/// Spectra of every viewpoint of `scans`, in parallel, arranged by graph node.
pub fn node_spectra(
    maker: &SpectrumMaker,
    scans: &[String],
    tick: impl Fn() + Sync,
) -> (NodeSpectra, Skipped) {
    let wanted: std::collections::HashSet<&str> = scans.iter().map(String::as_str).collect();
    let keys: Vec<(String, String)> = maker
        .viewpoints()
        .into_iter()
        .filter(|(s, _)| wanted.contains(s.as_str()))
        .collect();
    let (sos, skipped) = maker.spectra(&keys, tick);
    let mut out: NodeSpectra = HashMap::new();
    for ((scan, vp), s) in keys.into_iter().zip(sos) {
        let Ok(g) = maker.world.graph(&scan) else {
            continue;
        };
        let Some(n) = g.node(&vp) else { continue };
        let v = out.entry(scan).or_insert_with(|| vec![None; g.len()]);
        v[n] = Some(s);
    }
    for s in scans {
        if let Ok(g) = maker.world.graph(s) {
            out.entry(s.clone()).or_insert_with(|| vec![None; g.len()]);
        }
    }
    (out, skipped)
}
