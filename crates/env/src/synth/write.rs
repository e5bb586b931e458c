//! Writes a synthetic world in the real on-disk formats (connectivity JSON, R2R episodes,
//! REVERIE-style BBox files, objpos, category mapping, SOON episodes in DUET's form), so
//! `World::load` reads it back.

use super::catalog::raw_names;
use super::{SoonPath, SynthWorld};
use crate::categories::MPCAT40;
use crate::error::{EnvError, Result};
use crate::io::write_atomic;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::path::Path;

fn write_json(path: &Path, v: &Value) -> Result<()> {
    write_atomic(
        path,
        serde_json::to_string(v)
            .expect("JSON serialises")
            .as_bytes(),
    )
}

fn mkdir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| EnvError::io(p, e))
}

/// A SOON path in DUET's preprocessed form: `instructions` with SOON's five parts, `bboxes` a
/// list of goal viewpoints (`image_id`) with the target's angles in radians.
fn soon_record(p: &SoonPath) -> Value {
    let angle = |a: [f64; 2]| json!({"heading": a[0], "elevation": a[1]});
    json!({
        "path_id": p.path_id,
        "scan": p.scan,
        "path": p.path,
        "heading": p.heading,
        "instructions": p.instructions.iter().map(|t| json!({
            "full": t.full, "attr": t.attr, "relation": t.relation,
            "region": t.region, "nb_region": t.nb_region,
        })).collect::<Vec<_>>(),
        "bboxes": p.boxes.iter().map(|(vp, b)| json!({
            "image_id": vp,
            "obj_name": p.obj_name,
            "target": {
                "center": angle(b.center),
                "left_top": angle(b.left_top),
                "right_top": angle(b.right_top),
                "left_bottom": angle(b.left_bottom),
                "right_bottom": angle(b.right_bottom),
            },
        })).collect::<Vec<_>>(),
    })
}

/// Writes `world` under `out` with the layout of a data directory.
pub fn write_dir(world: &SynthWorld, out: &Path) -> Result<()> {
    for d in ["connectivity", "r2r", "reverie/BBox", "matterport", "soon"] {
        mkdir(&out.join(d))?;
    }
    let mut scans = Vec::new();
    for h in &world.houses {
        let g = world.world.graph(&h.scan)?;
        let n = g.len();
        let records: Vec<Value> = (0..n)
            .map(|i| {
                let p = g.position(i);
                let links: Vec<bool> = (0..n).map(|j| g.is_edge(i, j)).collect();
                json!({
                    "image_id": g.id(i),
                    "pose": [1.0, 0.0, 0.0, p[0], 0.0, 1.0, 0.0, p[1], 0.0, 0.0, 1.0, p[2], 0.0, 0.0, 0.0, 1.0],
                    "included": true,
                    "visible": links,
                    "unobstructed": links,
                    "height": g.viewpoints[i].height,
                })
            })
            .collect();
        write_json(
            &out.join(format!("connectivity/{}_connectivity.json", h.scan)),
            &Value::Array(records),
        )?;
        for (vp, objects) in world.world.annotations.viewpoints(&h.scan) {
            let mut m = Map::new();
            for o in objects {
                m.insert(
                    o.id.clone(),
                    json!({
                        "name": o.name,
                        "visible_pos": o.boxes.iter().map(|b| b.view).collect::<Vec<_>>(),
                        "bbox2d": o.boxes.iter().map(|b| b.bbox.to_vec()).collect::<Vec<_>>(),
                    }),
                );
            }
            write_json(
                &out.join(format!("reverie/BBox/{}_{vp}.json", h.scan)),
                &json!({ vp: m }),
            )?;
        }
        scans.push(h.scan.clone());
    }
    write_atomic(
        &out.join("connectivity/scans.txt"),
        (scans.join("\n") + "\n").as_bytes(),
    )?;
    let objpos: BTreeMap<&String, BTreeMap<&String, Vec<f64>>> = world
        .world
        .annotations
        .objpos
        .iter()
        .map(|(s, m)| (s, m.iter().map(|(k, v)| (k, v.to_vec())).collect()))
        .collect();
    write_json(
        &out.join("reverie/objpos.json"),
        &serde_json::to_value(objpos).unwrap(),
    )?;
    for (split, eps) in &world.splits {
        // One record per path with its instructions, as R2R files are.
        let mut by_path: BTreeMap<usize, Value> = BTreeMap::new();
        for e in eps {
            let pid: usize = e.path_id.parse().expect("synthetic path ids are numbers");
            let rec = by_path.entry(pid).or_insert_with(|| {
                json!({
                    "distance": e.distance, "scan": e.scan, "path_id": pid, "path": e.path,
                    "heading": e.heading, "instructions": []
                })
            });
            rec["instructions"]
                .as_array_mut()
                .unwrap()
                .push(json!(e.instruction));
        }
        write_json(
            &out.join(format!("r2r/R2R_{split}.json")),
            &Value::Array(by_path.into_values().collect()),
        )?;
    }
    for (split, paths) in &world.soon {
        let records: Vec<Value> = paths.iter().map(soon_record).collect();
        write_json(
            &out.join(format!("soon/SOON_{split}.json")),
            &Value::Array(records),
        )?;
    }
    let mut tsv = String::from("index\traw_category\tcategory\tmpcat40index\tmpcat40\n");
    for (i, (name, k)) in raw_names().into_iter().enumerate() {
        let raw = name.replace('#', " ");
        tsv.push_str(&format!(
            "{}\t{raw}\t{raw}\t{k}\t{}\n",
            i + 1,
            MPCAT40[k as usize]
        ));
    }
    write_atomic(&out.join("matterport/category_mapping.tsv"), tsv.as_bytes())?;
    write_atomic(
        &out.join("matterport/scenes_train.txt"),
        (world.train_scans.join("\n") + "\n").as_bytes(),
    )?;
    write_atomic(
        &out.join("matterport/scenes_val.txt"),
        (world.unseen_scans.join("\n") + "\n").as_bytes(),
    )?;
    let readme = format!(
        "Synthetic Meta-Explore world written by `meta-explore data synth`.\n\nconfig: {}\n",
        serde_json::to_string(&world.config).unwrap()
    );
    write_atomic(&out.join("README.md"), readme.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::super::{SynthConfig, SynthWorld};
    use crate::datasets::DataDir;
    use crate::episode::Dataset;
    use crate::world::World;

    #[test]
    fn written_world_loads_back_identically() {
        let cfg = SynthConfig {
            train_houses: 2,
            unseen_houses: 1,
            train_paths_per_house: 4,
            ..Default::default()
        };
        let synth = SynthWorld::generate(&cfg);
        let dir = tempfile::tempdir().unwrap();
        super::write_dir(&synth, dir.path()).unwrap();
        let data = DataDir::open(dir.path()).unwrap();
        let loaded = World::load(&data, true).unwrap();
        assert_eq!(loaded.graphs.len(), synth.world.graphs.len());
        for (scan, g) in &synth.world.graphs {
            let l = loaded.graph(scan).unwrap();
            assert_eq!(l.viewpoints, g.viewpoints);
            assert_eq!(l.edge_count(), g.edge_count());
            for v in &g.viewpoints {
                assert_eq!(
                    loaded.annotations.objects(scan, &v.id),
                    synth.world.annotations.objects(scan, &v.id)
                );
            }
        }
        for (split, eps) in &synth.splits {
            assert_eq!(
                &loaded.episodes(&data, Dataset::R2r, split).unwrap(),
                eps,
                "{split}"
            );
        }
        for split in synth.soon.keys() {
            let want = synth.soon_episodes(split).unwrap();
            assert!(!want.is_empty(), "{split}");
            assert_eq!(
                loaded.episodes(&data, Dataset::Soon, split).unwrap(),
                want,
                "SOON {split}"
            );
        }
        assert_eq!(loaded.annotations.objpos, synth.world.annotations.objpos);
        assert!(loaded.annotations.unknown_names.is_empty());
    }
}
