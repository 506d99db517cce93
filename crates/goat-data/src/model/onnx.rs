//! [`OnnxModel`]: a stereo ONNX model run by ONNX Runtime, fed and read through its spec.
//!
//! Loading resolves the spec (given, or from the file's metadata), opens a small pool of
//! sessions (`run` needs exclusive access, and the two passes of flipped inference run at the
//! same time), and checks the model's inputs and outputs against the spec; a mismatch is an
//! error that lists what the model actually has.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use image::RgbImage;
use ort::session::Session;
use ort::value::Tensor;

use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::model::adapter::{input_tensors, read_map, Geometry, MapKind};
use crate::model::runtime::{environment, Provider};
use crate::model::spec::{ModelSpec, Port, METADATA_KEY};
use crate::model::{LoadOptions, Prediction, StereoModel};

/// A loaded stereo model.
pub struct OnnxModel {
    path: PathBuf,
    spec: ModelSpec,
    spec_source: &'static str,
    provider: Provider,
    library: PathBuf,
    sessions: Vec<Mutex<Session>>,
    next: AtomicUsize,
    input_names: Vec<String>,
    disparity_output: String,
    occlusion_output: Option<String>,
}

impl std::fmt::Debug for OnnxModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxModel")
            .field("path", &self.path)
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

fn ort_err(path: &Path, what: &str, e: impl std::fmt::Display) -> Error {
    Error::config("onnx", format!("{what}: {e}")).at(path)
}

/// "left: float32[1,3,H,W], right: ..." for error messages.
/// What a session holds beside its weights, at the least: ONNX Runtime's arena and graph state
/// (a KITTI pass of the bundled model holds ~480 MB; 64 MiB is a floor, not an estimate).
const SESSION_OVERHEAD: u64 = 64 << 20;

/// The stack of one ONNX Runtime worker thread (its thread pools use the platform default,
/// 8 MiB on Linux).
const THREAD_STACK: u64 = 8 << 20;

/// Refuses, when the model is loaded, an image input that cannot take what the spec feeds it: a
/// float tensor `[1, C, H, W]` with the spec's channel count (a known dimension that differs is
/// an error naming it, not garbage per frame).
fn check_image_input(outlet: &ort::value::Outlet, channels: usize, path: &Path) -> Result<()> {
    let bad = |why: String| {
        Err(Error::config(
            "onnx",
            format!(
                "input `{}` ({}) {why}; the spec feeds [1, {channels}, H, W] float images",
                outlet.name(),
                outlet.dtype()
            ),
        )
        .at(path))
    };
    let dtype = outlet.dtype();
    let Some(shape) = dtype.tensor_shape() else {
        return bad("is not a tensor".into());
    };
    if dtype.tensor_type() != Some(ort::value::TensorElementType::Float32) {
        return bad("is not float32".into());
    }
    if shape.len() != 4 {
        return bad(format!("has rank {}", shape.len()));
    }
    if shape[0] > 1 {
        return bad(format!("takes a batch of {}", shape[0]));
    }
    if shape[1] >= 0 && shape[1] as usize != channels {
        return bad(format!("has {} channel(s)", shape[1]));
    }
    Ok(())
}

/// Refuses a `--spec` that contradicts the model's own metadata spec (the one it was exported
/// with) in how the model must be fed and read: other input tensors, channel order or value
/// range, or another disparity output, channel or sign (`--spec raft-stereo` on the bundled
/// model would negate every disparity and write confident garbage). Ports are compared as the
/// outlets they resolve to; the size policy, the thread count and leaving out the occlusion
/// output are the user's to choose.
fn check_against_metadata(session: &Session, given: &ModelSpec, path: &Path) -> Result<()> {
    let Ok(own) = metadata_spec(session, path) else {
        return Ok(()); // no metadata: the given spec is the only one
    };
    let feeding = |s: &ModelSpec| -> Result<Vec<(&'static str, serde_json::Value)>> {
        let inputs: Vec<String> = s
            .inputs
            .ports()
            .iter()
            .map(|p| resolve(p, session.inputs(), "input", path))
            .collect::<Result<_>>()?;
        let read = |o: &crate::model::spec::OutputSpec| -> Result<serde_json::Value> {
            let name = resolve(&o.output, session.outputs(), "output", path)?;
            Ok(serde_json::json!([name, o.channel, o.sign]))
        };
        let occlusion = s.occlusion.as_ref().map(read).transpose()?;
        Ok(vec![
            ("inputs", serde_json::json!(inputs)),
            ("color", serde_json::json!(s.color)),
            ("range", serde_json::json!(s.range)),
            ("disparity", read(&s.disparity)?),
            ("occlusion", occlusion.unwrap_or(serde_json::Value::Null)),
        ])
    };
    let (a, b) = (feeding(given)?, feeding(&own)?);
    // Leaving the occlusion output out is the user's choice; naming another is not.
    let differ: Vec<&str> = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x.1 != y.1 && !(x.0 == "occlusion" && x.1.is_null()))
        .map(|(x, _)| x.0)
        .collect();
    if differ.is_empty() {
        return Ok(());
    }
    Err(Error::config(
        "onnx",
        format!(
            "--spec {} contradicts the model's own metadata spec {} in {}: the model would be \
             fed or read otherwise than it was exported for; omit --spec to use the metadata's",
            given.name.as_deref().unwrap_or("(file)"),
            own.name.as_deref().unwrap_or("(unnamed)"),
            differ.join(", ")
        ),
    )
    .at(path))
}

fn describe_outlets(outlets: &[ort::value::Outlet]) -> String {
    outlets
        .iter()
        .enumerate()
        .map(|(i, o)| format!("#{i} `{}` {}", o.name(), o.dtype()))
        .collect::<Vec<_>>()
        .join(", ")
}

fn resolve(port: &Port, outlets: &[ort::value::Outlet], what: &str, path: &Path) -> Result<String> {
    let found = match port {
        Port::Index(i) => outlets.get(*i).map(|o| o.name().to_string()),
        Port::Name(n) => outlets
            .iter()
            .find(|o| o.name() == n)
            .map(|o| o.name().to_string()),
    };
    found.ok_or_else(|| {
        Error::config(
            "onnx",
            format!(
                "the spec's {what} {port} is not in the model; the model has {}",
                describe_outlets(outlets)
            ),
        )
        .at(path)
    })
}

impl OnnxModel {
    /// Loads `path` with `opts`.
    pub fn load(path: &Path, opts: &LoadOptions) -> Result<Self> {
        let bytes = crate::io::read_file(path)?;
        // Each session holds its own copy of the weights and its own arena, and each of its
        // intra-op threads a stack: both bounded before the first session starts.
        let limits = crate::Limits::default();
        let per_session = bytes.len() as u64 + SESSION_OVERHEAD;
        let sessions = opts.sessions.max(1) as u64;
        limits.check_flag(
            "onnx",
            "--sessions",
            sessions,
            ("model sessions (weights and arena)", 0, per_session),
        )?;
        let threads = opts.threads.unwrap_or(1) as u64;
        limits.check_flag(
            "onnx",
            "--threads",
            threads,
            (
                "ONNX Runtime threads in each session (a stack each, in every session)",
                0,
                THREAD_STACK.saturating_mul(sessions),
            ),
        )?;
        let (library, env) = environment(opts.ort_lib.as_deref())?;
        let open = |threads: usize| -> Result<Session> {
            let mut builder = Session::builder(env).map_err(|e| ort_err(path, "session", e))?;
            // ORT's memory pattern pre-plans one block for the whole run: for the bundled model
            // that raised the peak of a KITTI pass from ~560 MB to ~890 MB and ran slower.
            builder = builder
                .with_intra_threads(threads)
                .map_err(|e| ort_err(path, "threads", e))?
                .with_memory_pattern(false)
                .map_err(|e| ort_err(path, "memory pattern", e))?;
            if opts.provider == Provider::Cuda {
                builder = cuda(builder, path)?;
            }
            builder
                .commit_from_memory(&bytes)
                .map_err(|e| ort_err(path, "cannot load the model", e))
        };
        let threads_for =
            |spec: Option<&ModelSpec>| opts.threads.or(spec.and_then(|s| s.threads)).unwrap_or(1);
        // The first session also tells the spec when it comes from the metadata; it is reopened
        // if that spec asks for another thread count.
        let first_threads = threads_for(opts.spec.as_ref());
        let mut first = open(first_threads)?;
        let (spec, spec_source) = match &opts.spec {
            Some(s) => (s.clone(), "given"),
            None => (metadata_spec(&first, path)?, "metadata"),
        };
        let threads = threads_for(Some(&spec));
        if threads != first_threads {
            first = open(threads)?;
        }
        let ports = spec.inputs.ports();
        if first.inputs().len() != ports.len() {
            return Err(Error::config(
                "onnx",
                format!(
                    "the spec feeds {} input(s) but the model has {}: {}",
                    ports.len(),
                    first.inputs().len(),
                    describe_outlets(first.inputs())
                ),
            )
            .at(path));
        }
        let input_names = ports
            .iter()
            .map(|p| resolve(p, first.inputs(), "input", path))
            .collect::<Result<Vec<_>>>()?;
        for name in &input_names {
            let outlet = first.inputs().iter().find(|o| o.name() == name);
            check_image_input(outlet.expect("resolved"), spec.color.channels(), path)?;
        }
        if let (Some(given), "given") = (&opts.spec, spec_source) {
            check_against_metadata(&first, given, path)?;
        }
        let disparity_output = resolve(&spec.disparity.output, first.outputs(), "output", path)?;
        let occlusion_output = spec
            .occlusion
            .as_ref()
            .map(|o| resolve(&o.output, first.outputs(), "occlusion output", path))
            .transpose()?;
        // More sessions only once the model is known to fit its spec.
        let mut sessions = vec![first];
        for _ in 1..opts.sessions.max(1) {
            sessions.push(open(threads)?);
        }
        Ok(Self {
            path: path.to_path_buf(),
            spec,
            spec_source,
            provider: opts.provider,
            library: library.clone(),
            sessions: sessions.into_iter().map(Mutex::new).collect(),
            next: AtomicUsize::new(0),
            input_names,
            disparity_output,
            occlusion_output,
        })
    }

    /// The spec in use.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The ONNX Runtime library that was loaded.
    pub fn library(&self) -> &Path {
        &self.library
    }
}

/// The spec stored in the model's metadata under [`METADATA_KEY`].
fn metadata_spec(session: &Session, path: &Path) -> Result<ModelSpec> {
    let meta = session
        .metadata()
        .map_err(|e| ort_err(path, "metadata", e))?;
    let Some(json) = meta.custom(METADATA_KEY) else {
        return Err(Error::config(
            "onnx",
            format!(
                "the model has no `{METADATA_KEY}` metadata; pass --spec NAME|FILE (built-in: {})",
                ModelSpec::builtin_names().join(", ")
            ),
        )
        .at(path));
    };
    ModelSpec::from_json(&json, &format!("{} metadata", path.display()))
}

fn cuda(
    builder: ort::session::builder::SessionBuilder,
    path: &Path,
) -> Result<ort::session::builder::SessionBuilder> {
    use ort::ep::ExecutionProvider;
    let unavailable = |why: String| {
        Error::config(
            "onnx",
            format!(
                "--provider cuda: the CUDA execution provider is unavailable ({why}); install the \
                 onnxruntime-gpu wheel (`bash tools/setup_ort.sh --gpu`) on a machine with CUDA 12 \
                 and cuDNN 9, or use --provider cpu"
            ),
        )
        .at(path)
    };
    match ort::ep::CUDA::is_available() {
        Ok(true) => {}
        Ok(false) => {
            return Err(unavailable(
                "this ONNX Runtime build has no CUDA support".into(),
            ))
        }
        Err(e) => return Err(unavailable(e.to_string())),
    }
    builder
        .with_execution_providers([ort::ep::CUDA::default().build().error_on_failure()])
        .map_err(|e| unavailable(e.to_string()))
}

fn extract(
    outputs: &ort::session::SessionOutputs<'_>,
    name: &str,
    path: &Path,
) -> Result<(Vec<usize>, Vec<f32>)> {
    let value = outputs
        .get(name)
        .ok_or_else(|| ort_err(path, "run", format!("output `{name}` missing")))?;
    let (shape, data) = value
        .try_extract_tensor::<f32>()
        .map_err(|e| ort_err(path, &format!("output `{name}` is not a float32 tensor"), e))?;
    Ok((
        shape.iter().map(|&d| d.max(0) as usize).collect(),
        data.to_vec(),
    ))
}

impl StereoModel for OnnxModel {
    fn predict(&self, left: &RgbImage, right: &RgbImage) -> Result<Prediction> {
        let (w, h) = (left.width() as usize, left.height() as usize);
        if (right.width() as usize, right.height() as usize) != (w, h) {
            return Err(Error::config(
                "onnx",
                format!(
                    "left image is {w}x{h} but the right one is {}x{}",
                    right.width(),
                    right.height()
                ),
            ));
        }
        let g = Geometry::plan(&self.spec.size, w, h)?;
        let tensors = input_tensors(&self.spec, &g, left, right);
        let mut inputs = Vec::with_capacity(tensors.len());
        for (name, (shape, data)) in self.input_names.iter().zip(tensors) {
            let t = Tensor::from_array((shape, data))
                .map_err(|e| ort_err(&self.path, "input tensor", e))?;
            inputs.push((name.as_str(), t));
        }
        let slot = self.next.fetch_add(1, Ordering::Relaxed) % self.sessions.len();
        let mut session = self.sessions[slot]
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        let outputs = session.run(inputs).map_err(|e| {
            ort_err(
                &self.path,
                &format!(
                    "inference failed at model input {}x{}",
                    g.model_width, g.model_height
                ),
                e,
            )
        })?;
        let (shape, data) = extract(&outputs, &self.disparity_output, &self.path)?;
        let d = &self.spec.disparity;
        let disp = read_map(&shape, &data, d.channel, MapKind::Disparity(d.sign), &g)
            .map_err(|e| e.at(&self.path))?;
        let occlusion = match (&self.occlusion_output, &self.spec.occlusion) {
            (Some(name), Some(o)) => {
                let (shape, data) = extract(&outputs, name, &self.path)?;
                Some(
                    read_map(&shape, &data, o.channel, MapKind::Occlusion, &g)
                        .map_err(|e| e.at(&self.path))?,
                )
            }
            _ => None,
        };
        drop(outputs);
        drop(session);
        // Non-finite predictions become "no disparity" rather than poisoning the check.
        let disp: Vec<f32> = disp.into_iter().map(DisparityMap::canonical).collect();
        Ok(Prediction {
            disparity: DisparityMap::new(w, h, disp)?,
            occlusion,
        })
    }

    fn has_occlusion(&self) -> bool {
        self.occlusion_output.is_some()
    }

    fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "file": self.path,
            "spec": self.spec,
            "spec_source": self.spec_source,
            "provider": self.provider,
            "onnxruntime": self.library,
            "sessions": self.sessions.len(),
        })
    }
}
