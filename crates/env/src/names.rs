//! The `objects_named` view features: the `objects` histograms followed, per view, by the
//! mean embedding of the names of the objects seen in it. The boxes' raw labels
//! (`bath#cabinet`) become text, so the detector is perfect and open-vocabulary: an
//! instruction's "vase" can match a vase, which mpcat40's coarse `objects` class cannot tell
//! from a clock. The embeddings come from outside (the train crate runs the language encoder).

use crate::error::{EnvError, Result};
use crate::features::{object_view_features, OBJECT_FEATURE_DIM};
use crate::geometry::VIEWS;
use crate::objects::{Annotations, ObjectAnnot};
use std::collections::{BTreeSet, HashMap};

/// A fixed-width vector per raw object name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NameEmbeddings {
    dim: usize,
    by_name: HashMap<String, Vec<f32>>,
}

/// The text a raw name stands for: `#` joins its words.
pub fn name_text(raw: &str) -> String {
    raw.split('#')
        .filter(|w| !w.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The distinct raw names with a box in each of the 36 views.
pub fn names_by_view(objects: &[ObjectAnnot]) -> Vec<BTreeSet<&str>> {
    let mut seen: Vec<BTreeSet<&str>> = vec![BTreeSet::new(); VIEWS];
    for o in objects {
        for b in &o.boxes {
            seen[b.view as usize].insert(&o.name);
        }
    }
    seen
}

/// Every distinct raw name of the annotations, sorted (the order embeddings are made in).
pub fn distinct_names(ann: &Annotations) -> Vec<String> {
    let mut names = BTreeSet::new();
    for scan in ann.scans() {
        for (_, objects) in ann.viewpoints(scan) {
            names.extend(objects.iter().map(|o| o.name.as_str()));
        }
    }
    names.into_iter().map(str::to_string).collect()
}

impl NameEmbeddings {
    /// Fails naming the first vector whose width differs from `dim`.
    pub fn new(dim: usize, by_name: HashMap<String, Vec<f32>>) -> Result<Self> {
        if let Some((n, v)) = by_name.iter().find(|(_, v)| v.len() != dim) {
            return Err(EnvError::Invalid(format!(
                "name embedding of {n:?} has {} values, expected {dim}",
                v.len()
            )));
        }
        Ok(NameEmbeddings { dim, by_name })
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn len(&self) -> usize {
        self.by_name.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_name.is_empty()
    }

    /// The vector of a raw name (`None` for a name it does not hold).
    pub fn get(&self, raw: &str) -> Option<&[f32]> {
        self.by_name.get(raw).map(Vec::as_slice)
    }

    /// `[36, 80 + E]` row-major: [`object_view_features`], then for each view the mean of the
    /// embeddings of the distinct names with a box in it (zeros for a view without objects).
    /// Unlike the histograms, unmapped names (mpcat40 category 0) count: their text is known.
    pub fn view_features(&self, objects: &[ObjectAnnot]) -> Vec<f32> {
        let base = object_view_features(objects);
        let width = OBJECT_FEATURE_DIM + self.dim;
        let mut out = vec![0f32; VIEWS * width];
        for (v, names) in names_by_view(objects).iter().enumerate() {
            let row = &mut out[v * width..(v + 1) * width];
            row[..OBJECT_FEATURE_DIM]
                .copy_from_slice(&base[v * OBJECT_FEATURE_DIM..(v + 1) * OBJECT_FEATURE_DIM]);
            let vecs: Vec<&[f32]> = names.iter().filter_map(|n| self.get(n)).collect();
            for e in &vecs {
                for (x, y) in row[OBJECT_FEATURE_DIM..].iter_mut().zip(*e) {
                    *x += y / vecs.len() as f32;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::categories::NUM_CATEGORIES;
    use crate::objects::ViewBox;

    fn obj(id: &str, name: &str, category: u8, views: &[u8]) -> ObjectAnnot {
        ObjectAnnot {
            id: id.into(),
            name: name.into(),
            category,
            boxes: views
                .iter()
                .map(|&view| ViewBox {
                    view,
                    bbox: [0.0, 0.0, 64.0, 48.0],
                })
                .collect(),
        }
    }

    #[test]
    fn names_become_text_and_are_listed_once() {
        assert_eq!(name_text("bath#cabinet"), "bath cabinet");
        assert_eq!(name_text("vase"), "vase");
        let mut ann = Annotations::default();
        ann.insert(
            "s",
            "a",
            vec![obj("1", "vase", 39, &[0]), obj("2", "sofa", 10, &[1])],
        );
        ann.insert("s", "b", vec![obj("1", "vase", 39, &[3])]);
        assert_eq!(
            distinct_names(&ann),
            vec!["sofa".to_string(), "vase".into()]
        );
    }

    #[test]
    fn each_view_gets_the_mean_of_its_distinct_names() {
        let e = NameEmbeddings::new(
            2,
            HashMap::from([
                ("vase".to_string(), vec![1.0, 0.0]),
                ("sofa".to_string(), vec![0.0, 1.0]),
            ]),
        )
        .unwrap();
        // Two vases and a sofa in view 0 (the vase name counts once), a vase alone in view 5,
        // an unmapped "lamp#shade" without an embedding in view 7.
        let objects = [
            obj("1", "vase", 39, &[0, 5]),
            obj("2", "vase", 39, &[0]),
            obj("3", "sofa", 10, &[0]),
            obj("4", "lamp#shade", 0, &[7]),
        ];
        let f = e.view_features(&objects);
        let w = OBJECT_FEATURE_DIM + 2;
        assert_eq!(f.len(), VIEWS * w);
        assert_eq!(&f[OBJECT_FEATURE_DIM..w], &[0.5, 0.5]);
        assert_eq!(&f[5 * w + OBJECT_FEATURE_DIM..6 * w], &[1.0, 0.0]);
        assert_eq!(&f[7 * w + OBJECT_FEATURE_DIM..8 * w], &[0.0, 0.0]);
        // The histogram part is the `objects` features: vase (category 39) in view 0 twice.
        let base = object_view_features(&objects);
        assert_eq!(&f[..OBJECT_FEATURE_DIM], &base[..OBJECT_FEATURE_DIM]);
        assert_eq!(f[NUM_CATEGORIES + 38], 0.5);
        assert!(NameEmbeddings::new(3, HashMap::from([("x".into(), vec![0.0])])).is_err());
    }
}
