//! The compute device, chosen in the run config (`model.device = "ndarray" | "flex"`).

use burn::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// burn's ndarray CPU backend (the default: the reference the tests run on).
    #[default]
    Ndarray,
    /// burn's flex CPU backend (faster here, see `bench model`).
    Flex,
}

impl DeviceKind {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "ndarray" => Some(DeviceKind::Ndarray),
            "flex" => Some(DeviceKind::Flex),
            _ => None,
        }
    }

    /// The device; with `autodiff`, one that records gradients (for training).
    pub fn device(self, autodiff: bool) -> Device {
        #[allow(deprecated)] // ndarray is deprecated upstream but kept as our reference backend
        let d = match self {
            DeviceKind::Ndarray => Device::ndarray(),
            DeviceKind::Flex => Device::flex(),
        };
        if autodiff {
            d.autodiff()
        } else {
            d
        }
    }
}
