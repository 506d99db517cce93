//! [`OnnxModel`] in a build without the `onnx` Cargo feature: the type exists, so code that
//! takes a model compiles the same, but it has no values: loading one is an error naming the
//! feature ([`crate::Problem::FeatureDisabled`]).

use std::path::Path;

use image::RgbImage;

use crate::error::{Error, Result};
use crate::model::{LoadOptions, ModelSpec, Prediction, StereoModel};

/// A stereo model run by ONNX Runtime; in this build (no `onnx` feature) none can be loaded.
#[derive(Debug)]
pub enum OnnxModel {}

impl OnnxModel {
    /// Always an error naming the `onnx` feature.
    pub fn load(path: &Path, _opts: &LoadOptions) -> Result<Self> {
        Err(Error::feature_disabled("onnx", "onnx").at(path))
    }

    /// The spec it is fed through (never called: there are no values).
    pub fn spec(&self) -> &ModelSpec {
        match *self {}
    }

    /// The ONNX Runtime library (never called: there are no values).
    pub fn library(&self) -> &Path {
        match *self {}
    }
}

impl StereoModel for OnnxModel {
    fn predict(&self, _left: &RgbImage, _right: &RgbImage) -> Result<Prediction> {
        match *self {}
    }
    fn has_occlusion(&self) -> bool {
        match *self {}
    }
    fn describe(&self) -> serde_json::Value {
        match *self {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loading_without_the_feature_names_it() {
        let e = OnnxModel::load(Path::new("m.onnx"), &LoadOptions::default()).unwrap_err();
        assert_eq!(
            e.problem(),
            Some(crate::Problem::FeatureDisabled { feature: "onnx" })
        );
        assert!(e.to_string().contains("`onnx` Cargo feature"), "{e}");
    }
}
