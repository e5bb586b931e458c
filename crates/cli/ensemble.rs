//! `eval --ensemble`: more agents averaged with the checkpoint's at every decision
//! (`me_train::ensemble`), loaded by `me_train::members`.

use crate::run::comma_paths;
use anyhow::Result;
use burn::prelude::Device;
use me_train::members::Members;
use me_train::setup::Setup;

/// `--ensemble FILES` (comma-separated weights; none: no members).
pub fn load(setup: &Setup, device: &Device, list: Option<&str>) -> Result<Members> {
    Ok(Members::load(
        setup,
        device,
        &comma_paths(list),
        "--ensemble",
    )?)
}
