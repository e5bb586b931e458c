//! Per-view visual features `[36, D]` of a viewpoint, from one of two sources:
//!
//! - `objects`: built from the object boxes (a perfect detector; no images needed). For view
//!   `v` the vector has `D = 80` entries: `[0, 40)` the box-area-weighted mpcat40 histogram,
//!   entry `k - 1` = sum over the boxes of category `k` in view `v` of `w * h / (640 * 480)`,
//!   clamped to 1; `[40, 80)` the box-count histogram, entry `40 + k - 1` = number of boxes of
//!   category `k` in view `v`, divided by 4 and clamped to 1 (so both halves share a scale).
//!   Objects of category 0 (unmapped names) are left out.
//! - `objects_named`: `objects` plus each view's mean object-name embedding
//!   ([`crate::names`]), optionally followed by the instruction-object match channels of
//!   [`crate::word_match`].
//! - `file`: a safetensors file with one float32 tensor `[36, D]` per `"{scan}_{viewpoint}"`
//!   (`scripts/convert_h5_features.py` writes it from DUET-style HDF5 features). The file is
//!   memory-mapped; a lookup copies one viewpoint.

use crate::categories::NUM_CATEGORIES;
use crate::error::{EnvError, Result};
use crate::geometry::{IMAGE_HEIGHT, IMAGE_WIDTH, VIEWS};
use crate::names::NameEmbeddings;
use crate::objects::{Annotations, ObjectAnnot};
use crate::word_match::{match_channels, WORD_MATCH_DIM};
use safetensors::{Dtype, SafeTensors};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Width of the `objects` feature vector of one view.
pub const OBJECT_FEATURE_DIM: usize = 2 * NUM_CATEGORIES;

/// The `objects` features of one viewpoint, `[36, 80]` row-major.
pub fn object_view_features(objects: &[ObjectAnnot]) -> Vec<f32> {
    let mut out = vec![0f32; VIEWS * OBJECT_FEATURE_DIM];
    let image = (IMAGE_WIDTH * IMAGE_HEIGHT) as f32;
    for o in objects.iter().filter(|o| o.category > 0) {
        let k = o.category as usize - 1;
        for b in &o.boxes {
            let row = &mut out[b.view as usize * OBJECT_FEATURE_DIM..][..OBJECT_FEATURE_DIM];
            row[k] += (b.bbox[2] * b.bbox[3]) as f32 / image;
            row[NUM_CATEGORIES + k] += 0.25;
        }
    }
    out.iter_mut().for_each(|x| *x = x.min(1.0));
    out
}

/// A memory-mapped safetensors file of `[36, D]` float32 tensors keyed `"{scan}_{viewpoint}"`.
#[derive(Debug)]
pub struct FeatureFile {
    path: PathBuf,
    map: memmap2::Mmap,
    /// key -> byte range inside the map.
    index: HashMap<String, (usize, usize)>,
    /// `(R, D)` of every matrix.
    shape: (usize, usize),
    /// The file's string metadata (e.g. the SOS config that produced it).
    pub metadata: HashMap<String, String>,
}

impl FeatureFile {
    /// Opens a `[36, D]` per-view feature file.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_shaped(path, Some(VIEWS))
    }

    /// Opens a file of `[R, D]` matrices, all of one shape; `rows` pins `R` when given (SOS
    /// caches hold `[K, eta]`).
    pub fn open_shaped(path: &Path, rows: Option<usize>) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| EnvError::io(path, e))?;
        // SAFETY: the file is opened read-only and not modified while mapped (documented).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| EnvError::io(path, e))?;
        let st = SafeTensors::deserialize(&map)
            .map_err(|e| EnvError::data(path, format!("not a valid safetensors file: {e}")))?;
        let base = map.as_ptr() as usize;
        let mut index = HashMap::new();
        let mut dim = None;
        for (name, view) in st.tensors() {
            let err = |msg: String| EnvError::data(path, msg).record(format!("tensor {name}"));
            if view.dtype() != Dtype::F32 {
                return Err(err(format!("dtype {:?}, expected F32", view.dtype())));
            }
            let shape = view.shape();
            if shape.len() != 2 || rows.is_some_and(|r| shape[0] != r) {
                let want = rows.map_or("R".to_string(), |r| r.to_string());
                return Err(err(format!("shape {shape:?}, expected [{want}, D]")));
            }
            match dim {
                None => dim = Some((shape[0], shape[1])),
                Some(d) if d != (shape[0], shape[1]) => {
                    return Err(err(format!("shape {shape:?}, other tensors are {d:?}")))
                }
                _ => {}
            }
            let start = view.data().as_ptr() as usize - base;
            index.insert(name.clone(), (start, start + view.data().len()));
        }
        let shape = dim.ok_or_else(|| EnvError::data(path, "the file holds no tensors"))?;
        let metadata = SafeTensors::read_metadata(&map)
            .ok()
            .and_then(|(_, m)| m.metadata().clone())
            .unwrap_or_default();
        Ok(FeatureFile {
            path: path.to_path_buf(),
            map,
            index,
            shape,
            metadata,
        })
    }

    /// `D`, the width of every matrix.
    pub fn dim(&self) -> usize {
        self.shape.1
    }

    /// `(R, D)` of every matrix.
    pub fn shape(&self) -> (usize, usize) {
        self.shape
    }

    pub fn len(&self) -> usize {
        self.index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The `[R, D]` row-major matrix of a viewpoint (`[36, D]` for view features).
    pub fn get(&self, scan: &str, vp: &str) -> Result<Vec<f32>> {
        let key = format!("{scan}_{vp}");
        let &(a, b) = self.index.get(&key).ok_or_else(|| {
            EnvError::data(&self.path, "no features for this viewpoint").record(&key)
        })?;
        Ok(self.map[a..b]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

/// Where per-view features come from (config `features = "objects" | "objects_named" |
/// "objpos" | "objpos_named" | "file"`; the `objpos` ones are `Objects` / `NamedObjects` over
/// [`crate::scene_objects::dense_annotations`]).
#[derive(Debug, Clone)]
pub enum FeatureSource {
    Objects(Arc<Annotations>),
    NamedObjects {
        annotations: Arc<Annotations>,
        names: Arc<NameEmbeddings>,
        /// Instruction-word embeddings: with them each view also gets the
        /// [`crate::word_match`] channels for the episode's instruction (`data.word_match`).
        words: Option<Arc<NameEmbeddings>>,
    },
    File(Arc<FeatureFile>),
    /// Zeros of width `D` everywhere: the blindness check (`eval --blind`) cuts the visual
    /// pathway without changing the network.
    Zeros(usize),
}

impl FeatureSource {
    /// Feature width `D`.
    pub fn dim(&self) -> usize {
        match self {
            FeatureSource::Objects(_) => OBJECT_FEATURE_DIM,
            FeatureSource::NamedObjects { names, words, .. } => {
                OBJECT_FEATURE_DIM + names.dim() + words.as_ref().map_or(0, |_| WORD_MATCH_DIM)
            }
            FeatureSource::File(f) => f.dim(),
            FeatureSource::Zeros(d) => *d,
        }
    }

    /// `[36, D]` row-major features of a viewpoint, seen by an agent following `instruction`
    /// (only the word-match channels read it).
    pub fn view_features(&self, scan: &str, vp: &str, instruction: &str) -> Result<Vec<f32>> {
        match self {
            FeatureSource::Objects(a) => Ok(object_view_features(a.objects(scan, vp))),
            FeatureSource::NamedObjects {
                annotations,
                names,
                words,
            } => {
                let objects = annotations.objects(scan, vp);
                let base = names.view_features(objects);
                let Some(words) = words else { return Ok(base) };
                let m = match_channels(instruction, objects, names, words);
                let w = base.len() / VIEWS;
                let mut out = Vec::with_capacity(VIEWS * (w + WORD_MATCH_DIM));
                for v in 0..VIEWS {
                    out.extend_from_slice(&base[v * w..(v + 1) * w]);
                    out.extend_from_slice(&m[v * WORD_MATCH_DIM..(v + 1) * WORD_MATCH_DIM]);
                }
                Ok(out)
            }
            FeatureSource::File(f) => f.get(scan, vp),
            FeatureSource::Zeros(d) => Ok(vec![0.0; VIEWS * d]),
        }
    }
}

/// Writes `[36, D]` float32 tensors as a safetensors feature file (used by tests and by
/// `data synth`).
pub fn write_feature_file(path: &Path, features: &[(String, Vec<f32>)]) -> Result<()> {
    let dim = features.first().map_or(0, |f| f.1.len() / VIEWS);
    let tensors: Vec<(String, [usize; 2], &[f32])> = features
        .iter()
        .map(|(k, v)| (k.clone(), [VIEWS, dim], v.as_slice()))
        .collect();
    write_tensor_file(path, &tensors, None)
}

/// Writes named float32 `[R, D]` matrices as a safetensors file, atomically, with optional
/// string metadata (e.g. the config that produced them).
pub fn write_tensor_file(
    path: &Path,
    tensors: &[(String, [usize; 2], &[f32])],
    metadata: Option<HashMap<String, String>>,
) -> Result<()> {
    let bytes: Vec<(String, [usize; 2], Vec<u8>)> = tensors
        .iter()
        .map(|(k, shape, v)| {
            if v.len() != shape[0] * shape[1] {
                return Err(EnvError::Invalid(format!(
                    "tensor {k}: {} values for shape {shape:?}",
                    v.len()
                )));
            }
            Ok((
                k.clone(),
                *shape,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ))
        })
        .collect::<Result<_>>()?;
    let views: Vec<(String, safetensors::tensor::TensorView)> = bytes
        .iter()
        .map(|(k, shape, b)| {
            let view = safetensors::tensor::TensorView::new(Dtype::F32, shape.to_vec(), b)
                .map_err(|e| EnvError::Invalid(format!("tensor {k}: {e}")))?;
            Ok((k.clone(), view))
        })
        .collect::<Result<_>>()?;
    let data = safetensors::serialize(views, &metadata)
        .map_err(|e| EnvError::Invalid(format!("cannot serialise tensors: {e}")))?;
    crate::io::write_atomic(path, &data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::ViewBox;

    #[test]
    fn object_features_by_hand() {
        let sofa = ObjectAnnot {
            id: "1".into(),
            name: "sofa".into(),
            category: 10,
            boxes: vec![
                ViewBox {
                    view: 12,
                    bbox: [0.0, 0.0, 320.0, 240.0],
                },
                ViewBox {
                    view: 13,
                    bbox: [0.0, 0.0, 64.0, 48.0],
                },
            ],
        };
        let unknown = ObjectAnnot {
            id: "2".into(),
            name: "?".into(),
            category: 0,
            boxes: vec![ViewBox {
                view: 12,
                bbox: [0.0, 0.0, 10.0, 10.0],
            }],
        };
        let f = object_view_features(&[sofa.clone(), sofa, unknown]);
        let row = |v: usize| &f[v * 80..(v + 1) * 80];
        assert!((row(12)[9] - 0.5).abs() < 1e-6); // two quarter-image boxes
        assert!((row(12)[49] - 0.5).abs() < 1e-6); // two boxes / 4
        assert!((row(13)[9] - 0.02).abs() < 1e-6);
        assert_eq!(row(0).iter().sum::<f32>(), 0.0);
        assert_eq!(f.iter().filter(|&&x| x > 0.0).count(), 4);
    }

    #[test]
    fn feature_file_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.safetensors");
        let a: Vec<f32> = (0..36 * 3).map(|i| i as f32).collect();
        write_feature_file(&p, &[("s_a".into(), a.clone())]).unwrap();
        let f = FeatureFile::open(&p).unwrap();
        assert_eq!(f.dim(), 3);
        assert_eq!(f.get("s", "a").unwrap(), a);
        assert!(f.get("s", "b").unwrap_err().to_string().contains("s_b"));
        std::fs::write(&p, b"\x08\x00\x00\x00\x00\x00\x00\x00{").unwrap();
        assert!(FeatureFile::open(&p)
            .unwrap_err()
            .to_string()
            .contains("f.safetensors"));
    }
}
