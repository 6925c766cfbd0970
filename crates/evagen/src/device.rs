//! Tensor devices by their config name.

use burn::tensor::Device;

use crate::error::Error;

/// The tensor device called `name` (`flex`; `cuda` and `wgpu` with those cargo features).
pub fn device(name: &str) -> Result<Device, Error> {
    match name {
        "flex" => Ok(Device::flex()),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(Device::cuda(0)),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(Device::wgpu(Default::default())),
        other => Err(Error::InvalidValue {
            key: "device".into(),
            value: other.to_string(),
            reason: format!(
                "this build has: flex{}{}",
                if cfg!(feature = "cuda") { ", cuda" } else { "" },
                if cfg!(feature = "wgpu") { ", wgpu" } else { "" }
            ),
        }),
    }
}
