//! The helper scripts under `scripts/`, run for real when their Python modules are present.

mod common;

use common::python_has;
use me_env::features::FeatureFile;
use std::process::Command;

/// A DUET-style HDF5 file (datasets `"{scan}_{viewpoint}"` of shape [36, D']) converts into
/// a feature file that `FeatureFile` reads back exactly, `--dim` keeping the first columns;
/// a dataset of the wrong shape is refused without leaving an output behind.
#[test]
fn convert_h5_features_round_trips() {
    if !python_has("h5py, numpy, safetensors") {
        eprintln!("skipped: python3 with h5py, numpy and safetensors is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let h5 = dir.path().join("feats.hdf5");
    let make = format!(
        r#"
import h5py, numpy as np
with h5py.File({h5:?}, "w") as f:
    for k, key in enumerate(["scanA_vp1", "scanB_vp2"]):
        a = np.arange(36 * 6, dtype=np.float64).reshape(36, 6) / 7.0 + k
        f.create_dataset(key, data=a)
"#,
        h5 = h5.to_str().unwrap()
    );
    let o = Command::new("python3")
        .args(["-c", &make])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("feats.safetensors");
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/convert_h5_features.py"
    );
    let o = Command::new("python3")
        .args([
            script,
            h5.to_str().unwrap(),
            out.to_str().unwrap(),
            "--dim",
            "4",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let f = FeatureFile::open(&out).unwrap();
    assert_eq!((f.len(), f.dim()), (2, 4));
    let b = f.get("scanB", "vp2").unwrap();
    assert_eq!(b.len(), 36 * 4);
    for view in 0..36 {
        for c in 0..4 {
            let want = ((view * 6 + c) as f64 / 7.0 + 1.0) as f32;
            assert_eq!(b[view * 4 + c], want, "view {view} column {c}");
        }
    }
    assert!(f.get("scanA", "nope").is_err());

    // A [10, 6] dataset is not a panorama: clear error, no output file.
    let bad = dir.path().join("bad.hdf5");
    let make = format!(
        r#"
import h5py, numpy as np
with h5py.File({bad:?}, "w") as f:
    f.create_dataset("scanC_vp3", data=np.zeros((10, 6)))
"#,
        bad = bad.to_str().unwrap()
    );
    assert!(Command::new("python3")
        .args(["-c", &make])
        .status()
        .unwrap()
        .success());
    let bad_out = dir.path().join("bad.safetensors");
    let o = Command::new("python3")
        .args([script, bad.to_str().unwrap(), bad_out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("scanC_vp3"), "{err}");
    assert!(!bad_out.exists());
}
